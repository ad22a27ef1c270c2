"""One calibrated posture (:class:`Calibration`): from a static trial to local cluster coordinates.

For one posture (Moltedo & Sakka, section III): average the posture's frames, build both
anatomical frames from the landmarks (recipes in :mod:`probskin.conventions`), and express
each segment's cluster markers and the knee joint centre in that segment's frame.

The model's virtual points are added to the static first
(:func:`~probskin.calibration.trials.with_virtual_points`); the posture is checked for
stillness (:mod:`probskin.calibration.stillness`) and plausibility
(:mod:`probskin.calibration.checks`, :mod:`probskin.sides`).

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
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.calibration.checks import check_angles, check_dimensions, check_label_sides
from probskin.calibration.stillness import (QUASI_STATIC_PERCENTILE, QUASI_STATIC_SPEED_MM_S, QuasiStaticWarning,
                                            quasi_static_speed_mm_s, still_hint)
from probskin.calibration.trials import needed_labels, with_virtual_points
from probskin.config.model import KneeModel
from probskin.errors import InputError
from probskin.frozen import FrozenDict, readonly
from probskin.kinematics import fit_rigid, knee_angles
from probskin.kinematics.axis import AxisCorrection
from probskin.kinematics.rigid import MIN_SPREAD_RATIO, spread_ratio
from probskin.landmark_sources import LandmarkSources, landmark_sources
from probskin.messages import beyond
from probskin.readers.markers import read_markers
from probskin.readers.trial import MarkerTrial
from probskin.sides import check_side, check_standing

#: Largest per-coordinate scatter (mm) of a static's cluster markers about a rigid copy of their
#: mean cluster (:attr:`Calibration.noise_mm`). A held posture gives 0.2-1 mm (the gait2354
#: standing static, walking2's quietest window 0.2-0.4 mm); a segment that turns by ±10° under a
#: 100 mm cluster gives about 10 mm; walking2 averaged over the whole walk 400 mm. Above it, the
#: averaged shape and landmarks describe no posture.
MAX_STATIC_NOISE_MM = 20.0


def _mean_positions(trial: MarkerTrial, frames: np.ndarray) -> dict[str, np.ndarray]:
    """Each marker's mean position over ``frames`` (a mask), m; markers never seen, or only at
    an exporter's (0, 0, 0), are left out."""
    positions = np.asarray(trial.positions_m)[frames]
    positions = np.where(np.all(positions == 0.0, axis=-1, keepdims=True), np.nan, positions)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(positions, axis=0)
    return {label: mean[k] for k, label in enumerate(trial.labels) if np.all(np.isfinite(mean[k]))}


def _rigid_noise_mm(cluster: np.ndarray) -> float:
    """Per-coordinate SD (mm) of a static's cluster markers about a rigid copy of their mean.

    ``cluster`` (n_frames, n_markers, 3), m, NaN = gap. Each frame's rigid pose is fitted to
    the mean cluster and removed, so the segment's sway does not count as noise; the degrees
    of freedom of those fits (6 per frame) and of the mean shape (3 per marker, less 6) are
    taken off. NaN when there are fewer degrees of freedom than one.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(cluster, axis=0)
    fit = fit_rigid(mean, cluster)
    ok = fit.valid
    dof = 3 * fit.n_visible[ok].sum() - 6 * ok.sum() - max(3 * cluster.shape[1] - 6, 0)
    if dof < 1:
        return float("nan")
    return float(np.sqrt(np.sum(fit.residual[ok]) / dof) * cv.MM_PER_M)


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
    noise_mm : Mapping[str, float]
        Per segment, the standard deviation per coordinate of its cluster markers about a
        rigid copy of their mean cluster fitted to each frame, mm: measurement noise and
        tremor, with the segment's rigid sway removed (degrees of freedom of the fits and the
        mean shape taken off). Empty for calibrations built by hand.
    landmarks_local : Mapping[str, ndarray of shape (3,)], m
        Each landmark in its own segment's anatomical frame (the proximal landmark and the
        epicondyles in the thigh's, the malleoli in the shank's), keyed by model-file
        landmark name: what landmark uncertainty is propagated from
        (:mod:`probskin.inference.discrepancy`). Empty for calibrations built by hand.
    landmark_sd_mm : Mapping[str, float]
        The model file's palpation SDs (mm per coordinate) for landmarks that differ from the
        literature defaults (``[landmark_sd_mm]``); empty: the defaults.
    n_frames : int
        Frames averaged: those of the static (or window) in which every landmark and cluster
        marker is visible.
    source : str
        The file (and window) the posture was read from.
    speed_mm_s : float
        95th-percentile speed of the cluster markers over the frames averaged, mm/s
        (:func:`quasi_static_speed_mm_s`); NaN for fewer than three frames.
    axis_correction : AxisCorrection or None
        The flexion-axis correction the frames are turned by (model file ``flexion_axis``,
        :meth:`with_axis_correction`); None for the landmarks' frames.
    landmark_sources : LandmarkSources or None
        For landmarks computed by Plug-in Gait's chord function, their sensitivity to the errors
        they are computed from (:mod:`probskin.landmark_sources`), which the landmark part of
        the band draws; None where every landmark is a palpated marker of its own.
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
    speed_mm_s: float = float("nan")
    noise_mm: Mapping[str, float] = field(default_factory=lambda: FrozenDict({}))
    landmarks_local: Mapping[str, np.ndarray] = field(default_factory=lambda: FrozenDict({}))
    landmark_sd_mm: Mapping[str, float] = field(default_factory=lambda: FrozenDict({}))
    axis_correction: AxisCorrection | None = None
    landmark_sources: LandmarkSources | None = None

    def with_axis_correction(self, correction: AxisCorrection) -> "Calibration":
        """The posture in both segments' frames turned by ``correction`` (``R_thigh R_c``, ``R_shank R_c``).

        Local cluster coordinates, knee centres and landmarks are re-expressed in the turned
        frames and the posture's angles recomputed; the lab geometry is unchanged.
        """
        R = correction.matrix
        turned = lambda points: FrozenDict({k: readonly(np.asarray(v) @ R) for k, v in points.items()})  # noqa: E731
        R_thigh, R_shank = self.R_lab_thigh @ R, self.R_lab_shank @ R
        return replace(
            self, angles=readonly(knee_angles(R_thigh, R_shank, self.side)), R_lab_thigh=readonly(R_thigh),
            R_lab_shank=readonly(R_shank), local=turned(self.local), knee_centre=turned(self.knee_centre),
            landmarks_local=turned(self.landmarks_local), axis_correction=correction,
            landmark_sources=None if self.landmark_sources is None else self.landmark_sources.turned(R),
        )

    @classmethod
    def from_static(cls, trial: MarkerTrial, model: KneeModel, name: str,
                    whole: MarkerTrial | None = None) -> "Calibration":
        """Calibrate one posture from its static trial.

        The model's virtual points are added to the trial first (:func:`with_virtual_points`).

        Parameters
        ----------
        trial : MarkerTrial
            The posture's frames (already windowed when the model gives a window).
        model : KneeModel
        name : str
            Posture name, used in messages and results.
        whole : MarkerTrial, optional
            The recording ``trial`` was cut from: a posture that moves is then pointed to the
            recording's stillest window (:func:`stillest_window`).

        Returns
        -------
        Calibration

        Raises
        ------
        InputError
            If a landmark or cluster label is absent (or an input of the virtual point that
            stands for it), a needed marker has only gaps, the landmarks are degenerate or give
            segment lengths no knee has (wrong units), the posture's angles are implausible
            (the side or lateral/medial labels swapped), the model mixes the two legs' markers
            (:func:`check_label_sides`), or the pelvis shows the lateral markers on the medial side
            (:func:`probskin.sides.check_side`).

        Warns
        -----
        QuasiStaticWarning
            If the cluster markers' 95th-percentile speed exceeds
            :data:`QUASI_STATIC_SPEED_MM_S`: the frames are not a held posture.
        SideWarning
            If weaker evidence (the foot) suggests the other leg, or a standing posture's
            adduction is implausible (:mod:`probskin.sides`).
        """
        where = f"calibration {name!r} ({trial.source or 'static trial'})"
        labels = {seg: tuple(model.segments[seg]) for seg in cv.SEGMENTS}
        landmark_labels = model.landmark_labels
        needed = needed_labels(model)
        at_origin = {label for label in needed if label in trial.labels and np.all(trial.marker(label) == 0.0)}
        check_label_sides(model, trial.labels, where)
        trial = with_virtual_points(trial.with_sentinels_as_gaps(needed), model, required=needed)
        positions = trial.select(needed)  # raises with the closest labels if one is missing
        visible = np.all(np.isfinite(positions), axis=-1)
        for j, label in enumerate(needed):
            if not visible[:, j].any():
                zeros = " (its coordinates are (0, 0, 0) throughout, an exporter's mark of a gap)"
                raise InputError(
                    f"Expected marker {label!r} to be visible in {where}, got only gaps"
                    f"{zeros if label in at_origin else ''}; fill the gap or choose another static trial."
                )
        # average the frames where every needed marker is seen: a landmark and a cluster averaged
        # over different frames of a moving leg put the landmark in the wrong place on the cluster
        common = visible.all(axis=1)
        if not common.any():
            rarest = int(np.argmin(visible.sum(axis=0)))
            raise InputError(
                f"Expected frames in {where} in which every landmark and cluster marker is visible, got none "
                f"(each frame has a gap in one of them; {needed[rarest]!r} is seen in only "
                f"{int(visible[:, rarest].sum())} of {trial.n_frames}); choose a window where all of them are seen, "
                "or fill the gaps."
            )
        positions, visible = positions[common], visible[common]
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
        check_dimensions(lm, model.proximal_landmark, where)
        try:
            R_th, kjc = cv.thigh_frame(
                lm[model.proximal_landmark], lm["lateral_epicondyle"], lm["medial_epicondyle"], model.side
            )
            R_sh, origin_sh = cv.shank_frame(kjc, lm["lateral_malleolus"], lm["medial_malleolus"], model.side)
        except ValueError as err:
            raise InputError(f"In {where}: {err}") from None
        means = _mean_positions(trial, common)
        check_side(model, lm, means, R_th[:, 1], where)
        origins = {"thigh": kjc, "shank": origin_sh}
        frames = {"thigh": R_th, "shank": R_sh}
        local = {
            seg: readonly((np.stack([at[lab] for lab in labels[seg]]) - origins[seg]) @ frames[seg])
            for seg in cv.SEGMENTS
        }
        for seg in cv.SEGMENTS:
            ratio = spread_ratio(local[seg])
            if ratio < MIN_SPREAD_RATIO:
                raise InputError(
                    f"Expected the {seg} cluster markers {', '.join(labels[seg])} in {where} to span a plane, got "
                    f"them nearly on one line (spread ratio s2/s1 {ratio:.3f}, below {MIN_SPREAD_RATIO}), which "
                    "leaves the rotation about that line undetermined; move or add a marker off the line."
                )
        centre = {seg: readonly(frames[seg].T @ (kjc - origins[seg])) for seg in cv.SEGMENTS}
        landmark_segment = {key: "shank" if key in cv.SHANK_LANDMARKS else "thigh" for key in lm}
        landmarks_local = {key: readonly(frames[seg].T @ (lm[key] - origins[seg]))
                           for key, seg in landmark_segment.items()}
        sources = landmark_sources(model, means, {key: frames[seg] for key, seg in landmark_segment.items()})
        angles = knee_angles(R_th, R_sh, model.side)
        check_angles(angles, model, where)
        check_standing(angles, model, where)
        column = {lab: k for k, lab in enumerate(needed)}  # a dict: linear in the labels, however many
        cluster = [column[lab] for lab in model.cluster_labels]
        cdev = dev[:, cluster][visible[:, cluster]]
        noise = {seg: _rigid_noise_mm(positions[:, [column[lab] for lab in labels[seg]]]) for seg in cv.SEGMENTS}
        worst = max(cv.SEGMENTS, key=lambda seg: np.nan_to_num(noise[seg]))
        if noise[worst] > MAX_STATIC_NOISE_MM:
            raise InputError(
                f"Expected the {worst} cluster in {where} to keep its shape over the frames it averages (scatter "
                f"about a rigid copy at most {MAX_STATIC_NOISE_MM:.0f} mm), got "
                f"{beyond(noise[worst], MAX_STATIC_NOISE_MM)} mm: the segment turned, or markers were relabelled, during these frames; choose frames where the subject holds "
                "still (frames = [a, b] in the model file) or check the labels."
                + still_hint(whole, model, name, trial.n_frames / trial.rate_hz)
            )
        speed = quasi_static_speed_mm_s(trial, model.cluster_labels)
        if speed > QUASI_STATIC_SPEED_MM_S:
            warnings.warn(
                QuasiStaticWarning(
                    f"Calibration {name!r} ({trial.source or 'static trial'}) is not quasi-static: its "
                    f"cluster markers move at {speed:.0f} mm/s ({QUASI_STATIC_PERCENTILE:.0f}th percentile), "
                    f"above {QUASI_STATIC_SPEED_MM_S:.0f} mm/s, so choose frames where the subject holds still."
                    + still_hint(whole, model, name, trial.n_frames / trial.rate_hz)
                ),
                stacklevel=2,
            )
        return cls(
            name=name,
            side=model.side,
            angles=readonly(angles),
            R_lab_thigh=readonly(R_th),
            R_lab_shank=readonly(R_sh),
            kjc_lab=readonly(kjc),
            labels=FrozenDict(labels),
            local=FrozenDict(local),
            knee_centre=FrozenDict(centre),
            scatter_mm=FrozenDict(scatter),
            residual_mm=float(np.sqrt(np.mean(cdev**2)) * cv.MM_PER_M),
            n_frames=int(common.sum()),
            source=trial.source,
            speed_mm_s=speed,
            noise_mm=FrozenDict(noise),
            landmarks_local=FrozenDict(landmarks_local),
            landmark_sd_mm=FrozenDict(dict(model.landmark_sd_mm)),
            landmark_sources=sources,
        )

    @classmethod
    def from_model(cls, model: KneeModel, name: str) -> "Calibration":
        """Read the posture ``name`` of ``model`` (its file, windowed if asked) and calibrate it."""
        src = model.calibration(name)
        if not src.file.exists() and src.file.is_symlink():
            raise InputError(
                f"Expected the static trial of calibrations.{name} in {model.path or 'the model file'} at "
                f"{src.file}, got a symbolic link that leads nowhere (a loop or a missing target); point the "
                "link at the recording."
            )
        if not src.file.exists():
            raise InputError(
                f"Expected the static trial of calibrations.{name} in {model.path or 'the model file'} at "
                f"{src.file}, got no such file; correct the file name (relative to the model file)."
            )
        whole = trial = read_markers(src.file)
        if src.frames is not None:
            try:
                trial = trial.window(*src.frames)
            except ValueError as err:
                raise InputError(f"In calibrations.{name}.frames of the model file: {err}") from None
        return cls.from_static(trial, model, name, whole=whole)
