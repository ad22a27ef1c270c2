"""Shared set-up of the benchmarks: simulated subjects calibrated in memory."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from probskin.calibration import Calibration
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
