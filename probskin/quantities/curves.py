"""Cycle-normalised knee-angle curves with credible bands, per cycle and averaged over cycles.

:func:`cycle_curves` is a pure function from per-draw trajectories (n_draws, n_frames, 3) deg,
of the absolute band and of the within-session band, and the trial's cycles, to a
:class:`CycleCurves`: for each band, the posterior median and equal-tailed interval of each
cycle's curves on 0-100 % of the cycle (:func:`probskin.quantities.cycles.normalise`) and of
the ``mean`` cycle, which is, per draw, the mean over the complete cycles of their normalised
curves. As each draw is one whole trajectory (:func:`~probskin.quantities.trajectory.posterior_draws`),
the mean cycle's interval carries the posterior's correlations between cycles.

:meth:`CycleCurves.columns` is the tidy table ``cycles_long.csv`` (one value a row, which
pandas and seaborn read directly), and :meth:`CycleCurves.from_columns` reads it back.
NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import readonly
from probskin.quantities.cycles import CYCLE_POINTS, normalise
from probskin.quantities.trajectory import BANDS
from probskin.quantities.values import MEAN

#: The two bands: absolute (all the posterior carries) and within-session (without the
#: calibration's shared parts, for trials calibrated on the same statics).
CURVE_BANDS = BANDS
#: Statistics of each point, over draws.
CURVE_STATISTICS = ("median", "lower", "upper")
#: Columns of ``cycles_long.csv``; ``foot_off_percent`` repeats each cycle's foot off (% cycle,
#: the mean over complete cycles on the ``mean`` rows; empty for the whole trial).
CURVE_COLUMNS = ("cycle", "percent", "angle", "band", "statistic", "value", "foot_off_percent")


@dataclass(frozen=True)
class CycleCurves:
    """Normalised curves of a trial's cycles and of their mean, with both bands.

    Attributes
    ----------
    labels : tuple of str, length n_cycles + 1
        The cycles' labels (``"1"``, ``"2"``, … or ``"trial"``), then ``"mean"``.
    percent : ndarray, shape (n_points,), % of the cycle, read-only
    quantiles : ndarray, shape (2, 3, n_cycles + 1, n_points, 3), deg, read-only
        Axes: band (:data:`CURVE_BANDS`), statistic (:data:`CURVE_STATISTICS`), cycle (as
        ``labels``), point, angle (flexion, adduction, internal rotation). NaN where a cycle has
        frames without draws, and on the mean row when no cycle is complete.
    foot_off_percent : ndarray, shape (n_cycles + 1,), % cycle, read-only
        Each cycle's foot off, then their mean over the complete cycles; NaN for the whole trial.
    ci : float
        Credible mass of the intervals.
    """

    labels: tuple[str, ...]
    percent: np.ndarray
    quantiles: np.ndarray
    foot_off_percent: np.ndarray
    ci: float

    def __post_init__(self):
        for name in ("percent", "quantiles", "foot_off_percent"):
            object.__setattr__(self, name, readonly(getattr(self, name)))
        n = len(self.labels)
        if self.quantiles.shape != (len(CURVE_BANDS), len(CURVE_STATISTICS), n, self.percent.size, 3):
            raise InputError(f"Expected quantiles of shape (2, 3, {n}, {self.percent.size}, 3), got "
                             f"{self.quantiles.shape}.")

    def band(self, band: str = "absolute") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Median, lower and upper of ``band``, each of shape (n_cycles + 1, n_points, 3), deg."""
        if band not in CURVE_BANDS:
            raise InputError(f"Expected band to be one of {', '.join(map(repr, CURVE_BANDS))}, got {band!r}.")
        median, lower, upper = self.quantiles[CURVE_BANDS.index(band)]
        return median, lower, upper

    @property
    def mean(self) -> int:
        """The row of the mean cycle (the last)."""
        return len(self.labels) - 1

    def columns(self) -> dict[str, np.ndarray]:
        """``cycles_long.csv``: one row per cycle × point × angle × band × statistic (:data:`CURVE_COLUMNS`)."""
        b, s, c, p, a = self.quantiles.shape
        # row order: cycle, band, statistic, angle, point (a curve's 101 points are consecutive rows)
        values = self.quantiles.transpose(2, 0, 1, 4, 3)
        idx = np.indices(values.shape).reshape(5, -1)
        labels = np.array(self.labels, dtype=object)
        return {
            "cycle": labels[idx[0]],
            "percent": self.percent[idx[4]],
            "angle": np.array(cv.ANGLE_NAMES, dtype=object)[idx[3]],
            "band": np.array(CURVE_BANDS, dtype=object)[idx[1]],
            "statistic": np.array(CURVE_STATISTICS, dtype=object)[idx[2]],
            "value": values.reshape(-1),
            "foot_off_percent": self.foot_off_percent[idx[0]],
        }

    @classmethod
    def from_columns(cls, columns: Mapping[str, np.ndarray], ci: float = float("nan")) -> "CycleCurves":
        """The curves of a ``cycles_long.csv`` (:meth:`columns`, read by
        :func:`probskin.storage.tables.read_csv`); ``ci`` is not in the file (``diagnostics.json`` has it).

        Raises
        ------
        InputError
            If a column is missing, or the rows are not every cycle × band × statistic × angle ×
            point once.
        """
        missing = [c for c in CURVE_COLUMNS if c not in columns]
        if missing:
            raise InputError(f"Expected the columns {', '.join(CURVE_COLUMNS)} in cycles_long.csv, got none named "
                             f"{', '.join(missing)}.")
        cycle = np.asarray(columns["cycle"]).astype(str)
        labels = tuple(dict.fromkeys(cycle))
        percent = np.unique(np.asarray(columns["percent"], float))
        keys = [(labels, cycle), (CURVE_BANDS, np.asarray(columns["band"]).astype(str)),
                (CURVE_STATISTICS, np.asarray(columns["statistic"]).astype(str)),
                (cv.ANGLE_NAMES, np.asarray(columns["angle"]).astype(str))]
        shape = (len(labels), len(CURVE_BANDS), len(CURVE_STATISTICS), len(cv.ANGLE_NAMES), percent.size)
        index = []
        for names, got in keys:
            lookup = {n: i for i, n in enumerate(names)}
            if not set(got) <= set(lookup):
                raise InputError(f"Expected only {', '.join(names)} in cycles_long.csv, got "
                                 f"{', '.join(sorted(set(got) - set(lookup)))}.")
            index.append(np.array([lookup[g] for g in got], int))
        index.append(np.searchsorted(percent, np.asarray(columns["percent"], float)))
        flat = np.ravel_multi_index(index, shape)
        if cycle.size != np.prod(shape) or np.unique(flat).size != flat.size:
            raise InputError(f"Expected every cycle × band × statistic × angle × percent once in cycles_long.csv "
                             f"({np.prod(shape)} rows), got {cycle.size} rows.")
        values = np.empty(np.prod(shape))
        values[flat] = np.asarray(columns["value"], float)
        off = np.full(len(labels), np.nan)
        off[index[0]] = np.asarray(columns["foot_off_percent"], float)
        return cls(labels, percent, values.reshape(shape).transpose(1, 2, 0, 4, 3), off, ci)


def cycle_curves(draws_abs_deg: np.ndarray, draws_session_deg: np.ndarray, time_s: np.ndarray, cycles,
                 ci: float, n_points: int = CYCLE_POINTS) -> CycleCurves:
    """The normalised curves of every cycle and of their mean, with the absolute and session bands.

    Parameters
    ----------
    draws_abs_deg, draws_session_deg : ndarray, shape (n_draws, n_frames, 3), deg
        Whole trajectories of the absolute band and of the within-session band
        (:func:`~probskin.quantities.trajectory.posterior_draws`), NaN at frames without draws; the
        two may have different numbers of draws.
    time_s : ndarray, shape (n_frames,), s
    cycles : sequence of Cycle
        Gait cycles, or the whole trial alone (:func:`~probskin.quantities.cycles.trial_cycles`).
    ci : float
        Credible mass of the equal-tailed intervals, in (0, 1).
    n_points : int
        Points from 0 % to 100 % of a cycle.

    Returns
    -------
    CycleCurves
        The mean cycle is, per draw, the mean over the complete cycles (draws at every point) of
        their normalised curves; its median and interval are taken over draws.

    Raises
    ------
    InputError
        If the draws are not (n_draws, n_frames, 3) over ``time_s``, there is no cycle, or ``ci``
        is not in (0, 1).
    """
    t = np.asarray(time_s, float)
    cycles = tuple(cycles)
    cv.check_level(ci)
    if not cycles:
        raise InputError("Expected at least one cycle, got none; pass the whole trial as one (whole_trial).")
    edge = (1.0 - ci) / 2.0
    out = np.full((len(CURVE_BANDS), len(CURVE_STATISTICS), len(cycles) + 1, n_points, 3), np.nan)
    for b, draws in enumerate((draws_abs_deg, draws_session_deg)):
        draws = np.asarray(draws, float)
        if draws.ndim != 3 or draws.shape[1:] != (t.size, 3) or t.size < 2:
            raise InputError(f"Expected {CURVE_BANDS[b]} draws of shape (n_draws, {t.size}, 3) over at least two "
                             f"frames, got {draws.shape}; pass every frame of the trial, NaN where it has no draws.")
        curves = np.stack([normalise(draws, t, c, n_points) for c in cycles], axis=1)  # (n_draws, n_cycles, n, 3)
        complete = np.isfinite(curves).all(axis=(0, 2, 3))
        mean = curves[:, complete].mean(axis=1) if complete.any() else np.full_like(curves[:, 0], np.nan)
        with np.errstate(invalid="ignore"):
            out[b] = np.quantile(np.concatenate([curves, mean[:, None]], axis=1), [0.5, edge, 1.0 - edge], axis=0)
    offs = np.array([np.nan if c.foot_off_s is None else c.foot_off_percent for c in cycles], float)
    ok = np.isfinite(offs)
    if complete.any():  # the last band's complete cycles; both bands share the frames with draws
        ok &= complete
    mean_off = offs[ok].mean() if ok.any() else np.nan
    labels = (*(c.label for c in cycles), MEAN)
    return CycleCurves(labels, np.linspace(0.0, 100.0, n_points), out, np.append(offs, mean_off), ci)


__all__ = ["CURVE_BANDS", "CURVE_COLUMNS", "CURVE_STATISTICS", "CycleCurves", "cycle_curves"]
