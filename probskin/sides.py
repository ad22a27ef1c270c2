"""Whether a static's markers are those of the leg the model says: the geometry's side check.

A right and a left leg are mirror images, so one leg's markers alone cannot tell them apart:
the side shows only against the body. Where a static holds the pelvis (both ASIS, and both
PSIS or the sacrum), its right and anterior directions are the pelvic frame's
(:func:`probskin.kinematics.virtual.pelvic_frame`); where it holds only the model leg's heel and
toe, the anterior direction is the foot's and the right one follows from the thigh's long
axis (weaker evidence: a foot can turn out by 20° or more). Against those directions:

- the lateral epicondyle lies to the subject's right of the medial one on a right leg and to
  the left on a left leg, and likewise the malleoli: a model whose lateral markers are on the
  medial side is the other leg's (or has every lateral and medial label swapped), so the
  markers "look like" the other side;
- a standing posture (flexion under :data:`STANDING_FLEXION_DEG`) with more adduction than
  :data:`STANDING_ADDUCTION_DEG` is not a standing knee (a thigh axis drawn to the other hip,
  as a hip centre regressed for the wrong side makes, gave 19.5°).

With the pelvis, both segments agreeing and the axes within 60° of the body's medio-lateral
direction, a wrong side is refused (:func:`check_side`, a ``ValueError``); with weaker
evidence (only the feet, one segment, a skewed axis) it is a :class:`SideWarning`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.readers.markersets import recognise, split_side

#: A posture with less flexion than this (deg) is a standing one for :func:`check_standing`.
STANDING_FLEXION_DEG = 30.0
#: Standing adduction (deg) beyond which the side or the hip centre is doubted. Quiet standing
#: shows a few degrees (the Plug-in Gait statics of pyCGM and BTK: -7 to 4 deg); a hip centre
#: regressed for the other hip tilts the thigh axis by some 20 deg.
STANDING_ADDUCTION_DEG = 15.0
#: The cosine between a landmark axis and the body's medio-lateral direction above which the
#: axis's direction is strong evidence (60°).
MIN_ALIGNMENT = 0.5


class SideWarning(UserWarning):
    """The static's geometry suggests the other leg, on evidence too weak to refuse the model."""


@dataclass(frozen=True)
class BodyAxes:
    """The subject's anterior and right directions in the lab, and where they came from.

    Attributes
    ----------
    anterior, right : ndarray, shape (3,)
        Unit vectors.
    source : str
        E.g. ``"The pelvis (RASI, LASI, SACR)"``.
    strong : bool
        True for the pelvis, False for the foot.
    """

    anterior: np.ndarray
    right: np.ndarray
    source: str
    strong: bool


def _unit(v: np.ndarray) -> np.ndarray | None:
    norm = float(np.linalg.norm(v))
    return None if not np.isfinite(norm) or norm < cv.MIN_LANDMARK_DISTANCE_M else v / norm


def _pelvis_labels(model, labels) -> tuple[str, str, tuple[str, ...]] | None:
    """Right ASIS, left ASIS and the posterior markers: a regression's, else recognised by name
    among the markers that are not the model's landmarks or cluster markers."""
    for point in model.virtual.values():
        if point.kind == "regression":
            return point.inputs[0], point.inputs[1], tuple(point.inputs[2:])
    own = set(model.landmarks.values()) | set(model.cluster_labels)
    found = recognise(label for label in labels if label not in own)
    right, left = found.labels("asis", "right"), found.labels("asis", "left")
    rear = [found.labels("psis", "right"), found.labels("psis", "left")]
    sacrum = found.labels("sacrum")
    if not (right and left):
        return None
    if rear[0] and rear[1]:
        return right[0], left[0], (rear[0][0], rear[1][0])
    return (right[0], left[0], (sacrum[0],)) if sacrum else None


def body_axes(model, means: Mapping[str, np.ndarray], up: np.ndarray) -> BodyAxes | None:
    """The subject's anterior and right directions from a static's markers, or None.

    Parameters
    ----------
    model : KneeModel
    means : mapping of label to ndarray (3,), m
        Mean positions of the static's markers (NaN for one never seen).
    up : ndarray, shape (3,)
        The thigh's long axis (proximal), for the foot's right direction.
    """
    pelvis = _pelvis_labels(model, means)
    if pelvis is not None and all(label in means for label in (pelvis[0], pelvis[1], *pelvis[2])):
        rasis, lasis = means[pelvis[0]], means[pelvis[1]]
        rear = np.mean([means[label] for label in pelvis[2]], axis=0)
        right = _unit(rasis - lasis)
        if right is not None:
            depth = 0.5 * (rasis + lasis) - rear
            anterior = _unit(depth - (depth @ right) * right)
            if anterior is not None:
                return BodyAxes(anterior, right, f"The pelvis ({', '.join((pelvis[0], pelvis[1], *pelvis[2]))})", True)
    found = recognise(means)
    leg = split_side(model.landmarks["lateral_malleolus"])[0] or model.side  # the foot of the marked leg
    heel, toe = found.labels("heel", leg), found.labels("toe", leg)
    if heel and toe and heel[0] in means and toe[0] in means:
        forward = means[toe[0]] - means[heel[0]]
        anterior = _unit(forward - (forward @ up) * up)
        if anterior is not None:
            return BodyAxes(anterior, np.cross(anterior, up), f"The foot ({heel[0]} to {toe[0]})", False)
    return None


def _looks_like(lateral: np.ndarray, medial: np.ndarray, right: np.ndarray) -> tuple[str, float]:
    """The side whose lateral marker is where ``lateral`` is, and how aligned the axis is (cosine)."""
    axis = lateral - medial
    cosine = float(axis @ right / max(float(np.linalg.norm(axis)), 1e-12))
    return ("right" if cosine > 0 else "left"), abs(cosine)


def check_side(model, landmarks: Mapping[str, np.ndarray], means: Mapping[str, np.ndarray], up: np.ndarray,
               where: str) -> None:
    """Refuse (or warn about) a model whose side the static's geometry contradicts.

    Parameters
    ----------
    model : KneeModel
    landmarks : mapping of landmark name to ndarray (3,), m
        The posture's averaged landmarks.
    means : mapping of label to ndarray (3,), m
        Mean positions of the static's markers over the frames averaged.
    up : ndarray, shape (3,)
        The thigh's long axis.
    where : str
        The calibration, for messages.

    Raises
    ------
    InputError
        When the pelvis shows the lateral markers of both segments on the medial side.

    Warns
    -----
    SideWarning
        When weaker evidence (the foot, one segment, an axis skewed by more than 60°) does.
    """
    axes = body_axes(model, {k: v for k, v in means.items() if np.all(np.isfinite(v))}, up)
    if axes is None:
        return
    pairs = (("epicondyles", "lateral_epicondyle", "medial_epicondyle"),
             ("malleoli", "lateral_malleolus", "medial_malleolus"))
    verdicts = {name: _looks_like(landmarks[lat], landmarks[med], axes.right) for name, lat, med in pairs}
    wrong = [name for name, (side, _) in verdicts.items() if side != model.side]
    if not wrong:
        return
    other = "left" if model.side == "right" else "right"
    keys = [pair for pair in pairs if pair[0] in wrong]
    lateral = ", ".join(repr(model.landmarks[lat]) for _, lat, _ in keys)
    sentence = (f"{axes.source} puts the lateral {'marker' if len(keys) == 1 else 'markers'} of the "
                f"{' and '.join(wrong)} ({lateral}) to the subject's {other} of the medial "
                f"{'one' if len(keys) == 1 else 'ones'}, which on a {model.side} leg is the medial side")
    strong = axes.strong and len(wrong) == 2 and all(verdicts[name][1] > MIN_ALIGNMENT for name in wrong)
    if strong:
        raise InputError(
            f"Expected the {model.side} leg's markers in {where}, got markers that look like a {other} leg's: "
            f"{sentence[0].lower()}{sentence[1:]}; set side = \"{other}\" in the model file, or swap its lateral and medial labels."
        )
    warnings.warn(SideWarning(
        f"The markers of {where} may be a {other} leg's, not the model's {model.side}: {sentence[0].lower()}"
        f"{sentence[1:]}; check the "
        f"model's side and its lateral and medial labels."), stacklevel=3)


def check_standing(angles: np.ndarray, model, where: str) -> None:
    """Warn about a standing posture whose adduction no standing knee shows (see the module docstring).

    Parameters
    ----------
    angles : ndarray, shape (3,), rad
    model : KneeModel
    where : str
    """
    flexion, adduction = np.rad2deg(angles[:2])
    if abs(flexion) < STANDING_FLEXION_DEG and abs(adduction) > STANDING_ADDUCTION_DEG:
        hip = " or a hip centre regressed for the other hip" if any(
            p.kind == "regression" for p in model.virtual.values()) else ""
        warnings.warn(SideWarning(
            f"The standing posture of {where} has {adduction:+.1f} deg of knee adduction, more than the "
            f"{STANDING_ADDUCTION_DEG:.0f} deg a standing knee shows: a model of the wrong side{hip}, or a proximal "
            "landmark on the wrong marker, tilts the thigh's axis; check the model's side and its landmarks."),
            stacklevel=3)


__all__ = ["BodyAxes", "MIN_ALIGNMENT", "STANDING_ADDUCTION_DEG", "STANDING_FLEXION_DEG", "SideWarning", "body_axes",
           "check_side", "check_standing"]
