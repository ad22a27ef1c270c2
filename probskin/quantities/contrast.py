"""Contrasts of two trials: each key value's difference, its credible interval, and the
posterior probability that it is positive.

Within a session. Two trials calibrated on the same statics (before and after a change of
shoe, say) share what the calibration leaves uncertain: the landmark offset and the shape
discrepancy, both functions of posture pinned by the same static recordings. Their difference
carries neither, so a contrast uses the within-session draws of both trials
(:func:`~probskin.quantities.trajectory.trajectory_draws` with ``band="session"``): the marker
model smoothed in time and the artefact's floor (a random function of time, not shared).

Between sessions. Two sessions (pre and post an intervention, re-palpated, their own statics)
share nothing of the calibration: each trial's landmark and artefact parts are its own, so the
contrast uses both trials' absolute draws (``band="absolute"``), independent of each other.

Either way the two posteriors are independent given what they share, so the difference's draws
pair each draw of the first trial with a draw of the second chosen by a seeded random
permutation.

What is neglected, and when it matters: a shared offset moves two trials alike only where
they pass through the same postures; the difference of a key value taken at different postures
in the two trials (a peak moved by 20° of flexion, say) keeps a part of it, to first order the
change of the offset's effect between the two postures. docs/quantities.md gives the measured
size on simulated trials. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.errors import InputError
from probskin.frozen import freeze_arrays
from probskin.quantities.values import KeyValues
from probskin.results.contrast import CONTRAST_BANDS, CSV_COLUMNS, ContrastResult


@dataclass(frozen=True)
class Contrast:
    """Each key value's difference between two trials, second minus first.

    Attributes
    ----------
    names, units : tuple of str, length n_quantities
    a, b : ndarray, shape (n_draws, n_quantities), read-only
        Each trial's draws of the mean over its complete cycles (within-session band).
    difference : ndarray, shape (n_draws, n_quantities), read-only
        ``b − a``, paired draw by draw.
    cycles : tuple of int
        Complete cycles behind each trial's mean.
    band : {"session", "absolute"}
        The band of both trials' draws (:data:`CONTRAST_BANDS`).
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    a: np.ndarray
    b: np.ndarray
    difference: np.ndarray
    cycles: tuple[int, int]
    band: str = "session"

    def __post_init__(self):
        freeze_arrays(self, "a", "b", "difference", dtype=float)

    def p_positive(self) -> np.ndarray:
        """Posterior probability that ``b − a`` > 0, per quantity, shape (n_quantities,)."""
        return np.mean(self.difference > 0, axis=0)

    def summary(self, ci: float) -> dict[str, np.ndarray]:
        """The ``contrast.csv`` columns: a row per quantity (:data:`CSV_COLUMNS`); ``difference``
        is the median of ``b − a`` and ``lower``, ``upper`` its equal-tailed ``ci`` interval."""
        edge = (1.0 - ci) / 2.0
        q = np.quantile(self.difference, [0.5, edge, 1.0 - edge], axis=0)
        n = len(self.names)
        columns = (self.names, self.units, np.median(self.a, axis=0), np.median(self.b, axis=0), *q,
                   self.p_positive(), [self.cycles[0]] * n, [self.cycles[1]] * n, [self.band] * n)
        return {c: np.array(list(v), dtype=object) for c, v in zip(CSV_COLUMNS, columns)}

    def result(self, ci: float) -> ContrastResult:
        """:meth:`summary` as the ``contrast`` result, which saves and loads its folder."""
        return ContrastResult(self.summary(ci), ci, self.band, self.cycles)


def contrast(a: KeyValues, b: KeyValues, seed: int = 0, band: str = "session") -> Contrast:
    """The difference ``b − a`` of every key value's mean over cycles, draw by draw.

    Parameters
    ----------
    a, b : KeyValues
        The two trials' key values of ``band`` (``KeyValues.from_posterior(..., band=band)``).
    seed : int
        Seeds the random pairing of the two trials' draws.
    band : {"session", "absolute"}
        ``session`` for two trials of one session (calibrated on the same statics), ``absolute``
        for two sessions; recorded with the contrast.

    Returns
    -------
    Contrast

    Raises
    ------
    InputError
        If the two tables hold different quantities (a gait trial and a seated one), or a
        trial has no complete cycle.
    """
    if band not in CONTRAST_BANDS:
        raise InputError(f"Expected the band of a contrast to be one of {', '.join(CONTRAST_BANDS)}, got {band!r}.")
    if a.names != b.names:
        kinds = ["gait cycles" if "peak_flexion_swing" in t.names else "the whole trial" for t in (a, b)]
        raise InputError(f"Expected two trials with the same key values, got {kinds[0]} against {kinds[1]}; "
                         "contrast gait trials with gait trials and seated trials with seated ones.")
    for label, table in (("first", a), ("second", b)):
        if not table.complete().any():
            raise InputError(f"Expected the {label} trial to have a cycle with draws at every frame, got none; "
                             "its key values are undefined (see its quantities.csv).")
    mean_a, mean_b = a.mean_over_cycles(), b.mean_over_cycles()
    n = min(mean_a.shape[0], mean_b.shape[0])
    rng = np.random.default_rng(seed)
    pick_a = rng.permutation(mean_a.shape[0])[:n]
    pick_b = rng.permutation(mean_b.shape[0])[:n]
    da, db = mean_a[pick_a], mean_b[pick_b]
    return Contrast(a.names, a.units, da, db, db - da, (int(a.complete().sum()), int(b.complete().sum())), band)


__all__ = ["CONTRAST_BANDS", "CSV_COLUMNS", "Contrast", "ContrastResult", "contrast"]
