"""Static calibration: from a quasi-static posture to local cluster coordinates.

For one posture (Moltedo & Sakka, section III): average the posture's frames, build both
anatomical frames from the landmarks (recipes in :mod:`probskin.conventions`), and express
each segment's cluster markers and the knee joint centre in that segment's frame.

With probskin's frame recipes both frames have their origin at the knee joint centre, so the
local knee centre is the zero vector in both segments at every posture: the coincidence
constraint of eq. 10 reduces to ``t_thigh = t_shank`` and the tibio-femoral translation is
carried by the posture-dependent cluster shapes. The general formula is kept so that another
origin recipe would need no change here.

References
----------
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and knee
internal/external rotation.
Cappozzo A, Catani F, Della Croce U, Leardini A (1995). Position and orientation in space of
bones during movement: anatomical frame definition and determination. Clin Biomech 10:171-178.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.io.markers import MarkerTrial, read_markers
from probskin.io.model import KneeModel
from probskin.kinematics import knee_angles

#: A calibrated flexion below this (rad) means the side or the lateral/medial labels are swapped.
MIN_PLAUSIBLE_FLEXION = np.deg2rad(-20.0)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Calibration:
    """One calibrated posture.

    Attributes
    ----------
    name : str
        Posture name from the model file.
    side : {"right", "left"}
    angles : ndarray, shape (3,), rad
        Knee flexion, adduction, internal rotation of the posture.
    R_lab_thigh, R_lab_shank : ndarray, shape (3, 3)
        Anatomical frames of the averaged posture.
    kjc_lab : ndarray, shape (3,), m
        Knee joint centre in the lab.
    labels : Mapping[str, tuple of str]
        Cluster marker labels per segment (``"thigh"``, ``"shank"``).
    local : Mapping[str, ndarray of shape (n_markers, 3)], m
        Cluster marker coordinates in each segment's anatomical frame.
    knee_centre : Mapping[str, ndarray of shape (3,)], m
        The knee joint centre in each segment's anatomical frame.
    scatter_mm : Mapping[str, float]
        Per marker (cluster and landmark), RMS distance of its samples from their mean, mm.
    residual_mm : float
        RMS scatter of all cluster markers about their mean positions, mm: how still the
        posture was held.
    n_frames : int
        Frames averaged.
    source : str
        The file (and window) the posture was read from.
    """

    name: str
    side: str
    angles: np.ndarray
    R_lab_thigh: np.ndarray
    R_lab_shank: np.ndarray
    kjc_lab: np.ndarray
    labels: Mapping[str, tuple[str, ...]]
    local: Mapping[str, np.ndarray]
    knee_centre: Mapping[str, np.ndarray]
    scatter_mm: Mapping[str, float]
    residual_mm: float
    n_frames: int
    source: str

    @classmethod
    def from_static(cls, trial: MarkerTrial, model: KneeModel, name: str) -> "Calibration":
        """Calibrate one posture from its static trial.

        Parameters
        ----------
        trial : MarkerTrial
            The posture's frames (already windowed when the model gives a window).
        model : KneeModel
        name : str
            Posture name, used in messages and results.

        Returns
        -------
        Calibration

        Raises
        ------
        ValueError
            If a landmark or cluster label is absent, a needed marker has only gaps, the
            landmarks are degenerate, or the posture's angles are implausible for the side.
        """
        where = f"calibration {name!r} ({trial.source or 'static trial'})"
        labels = {seg: tuple(model.segments[seg]) for seg in cv.SEGMENTS}
        landmark_labels = model.landmark_labels
        needed = list(dict.fromkeys([*landmark_labels.values(), *labels["thigh"], *labels["shank"]]))
        positions = trial.select(needed)  # raises with the closest labels if one is missing
        visible = np.all(np.isfinite(positions), axis=-1)
        for j, label in enumerate(needed):
            if not visible[:, j].any():
                raise ValueError(
                    f"Expected marker {label!r} to be visible in {where}, got only gaps; "
                    "fill the gap or choose another static trial."
                )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(positions, axis=0)
        dev = np.linalg.norm(positions - mean, axis=-1)
        scatter = {
            label: float(np.sqrt(np.mean(dev[visible[:, j], j] ** 2)) * cv.MM_PER_M)
            for j, label in enumerate(needed)
        }
        at = {label: mean[j] for j, label in enumerate(needed)}
        lm = {key: at[label] for key, label in landmark_labels.items()}
        try:
            R_th, kjc = cv.thigh_frame(
                lm[model.proximal_landmark], lm["lateral_epicondyle"], lm["medial_epicondyle"], model.side
            )
            R_sh, origin_sh = cv.shank_frame(kjc, lm["lateral_malleolus"], lm["medial_malleolus"], model.side)
        except ValueError as err:
            raise ValueError(f"In {where}: {err}") from None
        origins = {"thigh": kjc, "shank": origin_sh}
        frames = {"thigh": R_th, "shank": R_sh}
        local = {
            seg: _readonly((np.stack([at[lab] for lab in labels[seg]]) - origins[seg]) @ frames[seg])
            for seg in cv.SEGMENTS
        }
        centre = {seg: _readonly(frames[seg].T @ (kjc - origins[seg])) for seg in cv.SEGMENTS}
        angles = knee_angles(R_th, R_sh, model.side)
        if angles[0] < MIN_PLAUSIBLE_FLEXION:
            raise ValueError(
                f"Expected a knee flexion above {np.rad2deg(MIN_PLAUSIBLE_FLEXION):.0f} deg in {where}, "
                f"got {np.rad2deg(angles[0]):.0f} deg; the model's side ({model.side}) or the "
                "lateral/medial landmark labels are probably swapped."
            )
        cluster = [needed.index(lab) for lab in (*labels["thigh"], *labels["shank"])]
        cdev = dev[:, cluster][visible[:, cluster]]
        return cls(
            name=name,
            side=model.side,
            angles=_readonly(angles),
            R_lab_thigh=_readonly(R_th),
            R_lab_shank=_readonly(R_sh),
            kjc_lab=_readonly(kjc),
            labels=MappingProxyType(labels),
            local=MappingProxyType(local),
            knee_centre=MappingProxyType(centre),
            scatter_mm=MappingProxyType(scatter),
            residual_mm=float(np.sqrt(np.mean(cdev**2)) * cv.MM_PER_M),
            n_frames=trial.n_frames,
            source=trial.source,
        )

    @classmethod
    def from_model(cls, model: KneeModel, name: str) -> "Calibration":
        """Read the posture ``name`` of ``model`` (its file, windowed if asked) and calibrate it."""
        src = model.calibration(name)
        trial = read_markers(src.file)
        if src.frames is not None:
            try:
                trial = trial.window(*src.frames)
            except ValueError as err:
                raise ValueError(f"In calibrations.{name}.frames of the model file: {err}") from None
        return cls.from_static(trial, model, name)


def calibrate(model: KneeModel, names=None) -> dict[str, Calibration]:
    """Calibrate several postures of a model (all of them by default), in the order given.

    Parameters
    ----------
    model : KneeModel
    names : sequence of str, optional

    Returns
    -------
    dict of str to Calibration
    """
    names = model.calibration_names if names is None else tuple(names)
    return {name: Calibration.from_model(model, name) for name in names}
