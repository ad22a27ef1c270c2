"""What the trials of one marker placement tell about its landmark offsets.

A session's trials (the sampled one, the others recorded with the same markers, and the model
file's functional trials) share one palpation, so each of them is evidence on the landmark
offsets (:func:`probskin.inference.landmarks.landmark_posterior`): its cross-talk of flexion into
adduction and internal rotation, and, where it moves as a hinge through a range, its functional
flexion axis in the anatomical frames. :func:`trial_evidence` reduces one estimated trial to
that (:class:`~probskin.inference.landmarks.TrialEvidence`); :func:`session_evidence` estimates
the other trials with the sampled trial's calibrations and method first.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from probskin.estimation import EstimateResult
from probskin.estimation.estimate import estimate
from probskin.inference.discrepancy.draws import draw_perturbations
from probskin.inference.landmarks import (AXIS_MAX_HINGE_RATIO, AXIS_MIN_FLEXION_RANGE_DEG, COUPLING_FRAMES,
                                          TrialEvidence)
from probskin.inference.posterior import build_posterior, knee_centre_sensitivity, noise_sigma
from probskin.kinematics.axis import FunctionalAxis
from probskin.readers.trial import MarkerTrial
from probskin.shapes import ShapeModel


def angle_rate(angles: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Time derivative of the knee angles (n, 3) rad -> rad/s; zero where a neighbour is missing."""
    if angles.shape[0] < 2:
        return np.zeros_like(angles)
    with np.errstate(invalid="ignore"):
        rate = np.gradient(angles, time_s, axis=0)
    return np.nan_to_num(rate, nan=0.0)


def functional_axis(map_result: EstimateResult) -> tuple[FunctionalAxis | None, str]:
    """The trial's functional flexion axis in its estimated anatomical frames, where it counts as
    evidence (the knee moved as a hinge through a range), else None and why not."""
    ok = map_result.ok
    flexion = np.rad2deg(map_result.angles[ok, 0])
    if flexion.size < 10:
        return None, f"functional axis not used: {flexion.size} frames with an estimate"
    lo, hi = np.percentile(flexion, [5.0, 95.0])
    if hi - lo < AXIS_MIN_FLEXION_RANGE_DEG:
        return None, (f"functional axis not used: the knee flexes over {hi - lo:.0f} deg (5th to 95th percentile), "
                      f"under {AXIS_MIN_FLEXION_RANGE_DEG:.0f}")
    axis = FunctionalAxis.from_poses(map_result.R_lab_thigh[ok], map_result.R_lab_shank[ok])
    if axis.hinge_ratio > AXIS_MAX_HINGE_RATIO:
        return None, (f"functional axis not used: the knee moved as a hinge too little (hinge ratio "
                      f"{axis.hinge_ratio:.2f} > {AXIS_MAX_HINGE_RATIO})")
    return axis, ""


def trial_evidence(name: str, map_result: EstimateResult, observed: np.ndarray, shape: ShapeModel,
                   calibrations: Sequence, settings, time_s: np.ndarray, n_draws: int,
                   rng: np.random.Generator, sigma: np.ndarray | None = None,
                   amplitude: np.ndarray | None = None) -> TrialEvidence | None:
    """One estimated trial as evidence on the landmark offsets.

    The cross-talk is fitted on up to :data:`~probskin.inference.landmarks.COUPLING_FRAMES`
    evenly spaced estimated frames, whose knee-centre sensitivity is found as the sampler finds
    it, with ``n_draws`` draws of the discrepancy (without landmarks) beside them.

    Parameters
    ----------
    name : str
        What to call the trial in the diagnostics.
    map_result : EstimateResult
        The trial's estimate with ``calibrations``.
    observed : ndarray, shape (n_frames, n_markers, 3), m
        Its cluster markers, thigh then shank, as the estimate saw them.
    shape : ShapeModel
    calibrations : sequence of Calibration
        In ``shape.calibration_names`` order.
    settings : SamplerSettings
        Its discrepancy prior, τ and likelihood.
    time_s : ndarray, shape (n_frames,), s
    n_draws : int
    rng : numpy Generator
    sigma : ndarray, shape (2,), m, optional
        The trial's marker noise (default :func:`~probskin.inference.posterior.noise_sigma`).
    amplitude : ndarray, shape (n_draws, 2), optional
        Draws of the artefact's amplitude the discrepancy's draws are scaled by (:mod:`.amplitude`).

    Returns
    -------
    TrialEvidence or None
        None where fewer than three frames have an estimate.
    """
    ok = np.flatnonzero(map_result.ok)
    if ok.size < 3:
        return None
    chosen = ok[np.unique(np.linspace(0, ok.size - 1, min(ok.size, COUPLING_FRAMES)).round().astype(int))]
    mask = np.zeros(map_result.n_frames, bool)
    mask[chosen] = True
    subset = map_result.select(mask)
    sigma = noise_sigma(map_result, calibrations) if sigma is None else sigma
    post = build_posterior(subset, observed[mask], shape, sigma, settings.tau, settings.likelihood, settings.nu)
    sensitivity = knee_centre_sensitivity(post, shape, settings.tau, settings.nu)
    rate = angle_rate(map_result.angles, time_s)[mask]
    artefact = draw_perturbations(replace(settings.discrepancy, landmarks=False), shape, calibrations, subset.angles,
                                  rate, n_draws, rng, time_s=time_s[mask], amplitude=amplitude)
    axis, note = functional_axis(map_result)
    weights = shape.posture_weights(map_result.angles[map_result.ok]).mean(axis=0)
    return TrialEvidence(name, subset.angles, sensitivity, artefact, axis, weights, note)


def session_evidence(trials: Sequence[MarkerTrial], calibrations: Sequence, shape: ShapeModel, settings,
                     method: str, delta: str | None, n_draws: int, rng: np.random.Generator,
                     amplitude: np.ndarray | None = None) -> list[TrialEvidence]:
    """The other trials of a placement as evidence: each estimated with the sampled trial's
    calibrations and method (:func:`trial_evidence`).

    Parameters
    ----------
    trials : sequence of MarkerTrial
        Recorded with the same marker placement as the sampled trial (their model's cluster
        markers; virtual points already added).
    calibrations, shape, settings
        As for :func:`trial_evidence`.
    method : {"lu", "proposed"}
    delta : str or None
        As for :func:`~probskin.estimation.estimate.estimate`.
    n_draws : int
    rng : numpy Generator
    amplitude : ndarray, shape (n_draws, 2), optional
        As for :func:`trial_evidence`.

    Returns
    -------
    list of TrialEvidence
        One per trial with three frames or more estimated.

    Raises
    ------
    InputError
        If a trial lacks the model's cluster markers (the message names the trial).
    """
    labels = [*shape.labels["thigh"], *shape.labels["shank"]]
    out = []
    for trial in trials:
        map_result = estimate(trial, calibrations, method=method, delta=delta)
        observed = trial.with_sentinels_as_gaps(()).select(labels)
        found = trial_evidence(Path(str(trial.source)).name, map_result, observed, shape, calibrations, settings,
                               trial.time_s, n_draws, rng, amplitude=amplitude)
        if found is not None:
            out.append(found)
    return out


__all__ = ["angle_rate", "functional_axis", "session_evidence", "trial_evidence"]
