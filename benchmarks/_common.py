"""Shared set-up of the benchmarks: simulated subjects calibrated in memory, and a cluster's motion
on its bone."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from probskin.calibration import Calibration
from probskin.kinematics.rigid import RigidFit, fit_rigid
from probskin.simulate import POSTURES, SimOptions, Subject

CORNERS = ("flexed_internal", "flexed_external", "extended_internal", "extended_external")


def two_postures(trial: str) -> tuple[str, str]:
    """The seed's choice of postures for a trial: rotation trials use internal/external."""
    return ("internal", "external") if trial.startswith("rotation") else ("extended", "flexed")


def subjects(n: int, seed: int = 2026, options: SimOptions = SimOptions()):
    """Yield (index, subject, calibrations by posture, rng) for ``n`` simulated subjects."""
    for k, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(child)
        subject = Subject.random(rng, options)
        model = subject.model(Path("memory"))
        cals = {p: Calibration.from_static(subject.static(p, rng), model, p) for p in POSTURES}
        yield k, subject, cals, rng


def cluster_motion(markers: np.ndarray, reference: int) -> RigidFit:
    """Each frame's cluster fitted rigidly onto its shape at frame ``reference``: ``markers[t] ≈
    R @ markers[reference] + t``, the markers seen in both frames only.

    Parameters
    ----------
    markers : ndarray, shape (n_frames, n_markers, 3), m
        In a frame fixed to the bone; NaN = gap.
    """
    first = np.asarray(markers, float)[reference]
    seen = np.all(np.isfinite(first), axis=1)
    return fit_rigid(np.where(seen[:, None], first, 0.0), markers, weights=seen.astype(float))
