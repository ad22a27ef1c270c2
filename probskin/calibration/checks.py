"""Checks of a calibrated posture that a user's file can fail: the two legs' labels mixed,
segment lengths and an epicondylar width no knee has (wrong units or labels), implausible knee
angles (the side or the lateral/medial labels swapped).

The pelvis-based side checks and the standing posture's adduction are in :mod:`probskin.sides`.
"""

from __future__ import annotations

import warnings
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.config.model import KneeModel
from probskin.errors import InputError
from probskin.messages import beyond

#: A calibrated flexion below this (rad) means the side or the lateral/medial labels are swapped.
MIN_PLAUSIBLE_FLEXION = np.deg2rad(-20.0)
#: A calibrated adduction or internal rotation beyond these (rad) means the lateral and medial
#: labels of one segment are swapped, which turns its frame half a turn about its long axis.
MAX_PLAUSIBLE_ADDUCTION = np.deg2rad(45.0)
MAX_PLAUSIBLE_ROTATION = np.deg2rad(90.0)
#: Plausible segment lengths (m), children to tall adults: thigh from the hip centre or greater
#: trochanter to the knee centre, shank from the knee to the ankle centre. Outside them the
#: marker units are probably wrong (metres written as millimetres make a thigh 0.4 mm long).
THIGH_LENGTH_M = (0.2, 0.7)
SHANK_LENGTH_M = (0.2, 0.7)
#: Distance between the epicondyle markers (m) that no knee has: outside it the labels name
#: other markers (two on one side of the knee, or a thigh marker) or the units are wrong, and
#: calibrating refuses the static. Skin markers sit on soft tissue and a marker base outside
#: the bone's 60-100 mm, and palpation adds its error: real lab statics measure 104-122 mm
#: (walking2, gait2354) and 139-145 mm on wide knees.
EPICONDYLAR_WIDTH_M = (0.02, 0.25)
#: The usual range of that distance (m), children to wide adult knees; outside it (and inside
#: the limits above) calibrating warns (:class:`PlausibilityWarning`) and goes on.
USUAL_EPICONDYLAR_WIDTH_M = (0.06, 0.17)


class PlausibilityWarning(UserWarning):
    """A calibrated dimension is unusual but possible (a very wide or narrow knee)."""


#: Label prefixes that name a side, right then left; longer words first ("Right" before "R").
SIDE_PREFIXES = (("Right", "Left"), ("right", "left"), ("RIGHT", "LEFT"), ("R", "L"), ("r", "l"))


def other_side_label(label: str) -> tuple[str, str] | None:
    """The side a label's prefix names and the same label for the other side, or None.

    ``"RLFC"`` gives ``("right", "LLFC")``, ``"L.Knee.Lat"`` gives ``("left", "R.Knee.Lat")``,
    ``"RightKnee"`` gives ``("right", "LeftKnee")``; a label whose prefix is no side reads as one
    too (``"Lat"``), which is why a caller keeps only labels whose mirror exists.
    """
    for right, left in SIDE_PREFIXES:
        for side, prefix, other in (("right", right, left), ("left", left, right)):
            if label.startswith(prefix) and len(label) > len(prefix):
                return side, other + label[len(prefix):]
    return None


def check_label_sides(model: KneeModel, labels, where: str) -> None:
    """Refuse a model that mixes the two legs' markers, as the labels' side prefixes tell.

    A landmark or cluster marker whose label names the other side (``"RHJC"`` in a left model)
    while the recording also holds its mirror (``"LHJC"``), among labels that name the model's
    side, is the other leg's marker: its angles would be wrong without any other error (a left
    walk's hip centre taken from the right hip read 18.9 deg of standing adduction, under the
    swapped-label limit). Only labels whose mirror is in ``labels`` count, so a prefix that is no
    side (``"Lat"``, ``"Rear"``) is left alone, and a lab whose every label names the other side
    is left to the side checks.

    Raises
    ------
    InputError
        Naming the first model entry whose label names the other side, and its mirror.
    """
    present = set(labels) | set(model.virtual)
    entries = [(f"landmarks.{key}", label) for key, label in model.landmark_labels.items()]
    entries += [(f"segments.{seg}", label) for seg in cv.SEGMENTS for label in model.segments[seg]]
    sided = [(key, label, *found) for key, label in entries
             if (found := other_side_label(label)) is not None and found[1] in present]
    if not any(side == model.side for _, _, side, _ in sided):
        return
    for key, label, side, mirror in sided:
        if side != model.side:
            raise InputError(
                f"Expected the {model.side} leg's markers in {where}, got {key} = {label!r}, which names the "
                f"{side} side, while the recording also has {mirror!r} and the model's other labels name the "
                f"{model.side} side; use {mirror!r} in the model file, or check its side."
            )


def check_dimensions(lm: Mapping[str, np.ndarray], proximal: str, where: str) -> None:
    """Refuse segment lengths and an epicondylar width no human knee has (wrong units or labels).

    Coincident landmarks (closer than :data:`conventions.MIN_LANDMARK_DISTANCE_M`) are left to
    the frame recipes, whose message says so. Its warning points past its one caller,
    :meth:`~probskin.calibration.Calibration.from_static`, to that method's caller.

    Parameters
    ----------
    lm : mapping of str to ndarray, shape (3,), m
        The averaged landmarks, keyed by model-file landmark name.
    proximal : str
        The thigh's proximal landmark (``"greater_trochanter"`` or ``"hip_centre"``).
    where : str
        The posture, as messages name it.

    Raises
    ------
    InputError
        If a segment length is outside :data:`THIGH_LENGTH_M` / :data:`SHANK_LENGTH_M` or the
        epicondylar width outside :data:`EPICONDYLAR_WIDTH_M`.

    Warns
    -----
    PlausibilityWarning
        If the epicondylar width is outside :data:`USUAL_EPICONDYLAR_WIDTH_M`.
    """
    kjc = 0.5 * (lm["lateral_epicondyle"] + lm["medial_epicondyle"])
    ajc = 0.5 * (lm["lateral_malleolus"] + lm["medial_malleolus"])
    lengths = (
        (f"thigh length ({proximal.replace('_', ' ')} to knee centre)", lm[proximal] - kjc, THIGH_LENGTH_M),
        ("shank length (knee centre to ankle centre)", kjc - ajc, SHANK_LENGTH_M),
    )
    for what, vector, (lo, hi) in lengths:
        length = float(np.linalg.norm(vector))
        if not lo <= length <= hi:
            guess = "metres written as millimetres?" if length < lo else "millimetres written as metres?"
            shown = beyond(length, lo if length < lo else hi, 3, significant=True)
            raise InputError(
                f"Expected a {what} of {lo:g}-{hi:g} m in {where}, got {shown} m; the marker units "
                f"are probably wrong ({guess}), so check the file's units and the model's landmark labels."
            )
    width = float(np.linalg.norm(lm["lateral_epicondyle"] - lm["medial_epicondyle"]))
    if width < cv.MIN_LANDMARK_DISTANCE_M:
        return
    mm = width * cv.MM_PER_M
    lo, hi = (limit * cv.MM_PER_M for limit in EPICONDYLAR_WIDTH_M)
    if not lo <= mm <= hi:
        raise InputError(
            f"Expected an epicondylar width (between the epicondyle markers) of {lo:.0f}-{hi:.0f} mm in {where}, "
            f"got {beyond(mm, lo if mm < lo else hi)} mm; check that the model's epicondyle labels name the "
            "epicondyle markers and that the file's units are right."
        )
    lo, hi = (limit * cv.MM_PER_M for limit in USUAL_EPICONDYLAR_WIDTH_M)
    if not lo <= mm <= hi:
        warnings.warn(PlausibilityWarning(
            f"The epicondyle markers in {where} lie {beyond(mm, lo if mm < lo else hi)} mm apart, outside the "
            f"usual {lo:.0f}-{hi:.0f} mm, so check that the model's epicondyle labels name the epicondyle markers."
        ), stacklevel=3)


def check_angles(angles: np.ndarray, model: KneeModel, where: str) -> None:
    """Refuse a posture's knee angles that mean swapped labels or the wrong side.

    Parameters
    ----------
    angles : ndarray, shape (3,), rad
        Flexion, adduction, internal rotation of the posture.
    model : KneeModel
    where : str
        The posture, as messages name it.

    Raises
    ------
    InputError
        If flexion is below :data:`MIN_PLAUSIBLE_FLEXION` (the model's side or the lateral/medial
        labels swapped), or adduction or internal rotation beyond :data:`MAX_PLAUSIBLE_ADDUCTION`
        or :data:`MAX_PLAUSIBLE_ROTATION` (one segment's lateral/medial labels swapped).
    """
    if angles[0] < MIN_PLAUSIBLE_FLEXION:
        raise InputError(
            f"Expected a knee flexion above {np.rad2deg(MIN_PLAUSIBLE_FLEXION):.0f} deg in {where}, "
            f"got {beyond(np.rad2deg(angles[0]), np.rad2deg(MIN_PLAUSIBLE_FLEXION))} deg; the model's side "
            f"({model.side}) or the lateral/medial landmark labels are probably swapped."
        )
    for i, limit in ((1, MAX_PLAUSIBLE_ADDUCTION), (2, MAX_PLAUSIBLE_ROTATION)):
        if abs(angles[i]) > limit:
            got = beyond(np.rad2deg(angles[i]), np.copysign(np.rad2deg(limit), angles[i]))
            raise InputError(
                f"Expected a knee {cv.ANGLE_NAMES[i].replace('_', ' ')} within ±{np.rad2deg(limit):.0f} deg "
                f"in {where}, got {got} deg; the lateral and medial labels of the "
                "epicondyles or of the malleoli are probably swapped in the model file."
            )
