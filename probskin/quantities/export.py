"""A posterior's angles and cycle curves in the files gait labs read: OpenSim MOT and tidy CSV.

- ``angles.mot``: time, and per angle its posterior median and band edges as columns
  (``knee_flexion_median``, ``knee_flexion_lower``, ``knee_flexion_upper``, …; degrees), which
  OpenSim's plotter opens (:func:`mot_columns`);
- ``angles_long.csv``: one value a row, ``frame, time_s, angle, statistic, value`` with
  statistic ``median``, ``lower``, ``upper`` or ``map`` (:func:`angles_long`), which pandas and
  seaborn read directly;
- ``cycles_long.csv``: the cycle-normalised curves (:mod:`probskin.quantities.curves`).

:func:`write_exports` writes all three into a ``sample`` folder. Only the reshaping here is
new: the values are ``angles.csv``'s and the draws'.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin import conventions as cv

#: Columns of ``angles_long.csv``.
ANGLES_LONG_COLUMNS = ("frame", "time_s", "angle", "statistic", "value")
#: Statistics of ``angles_long.csv`` -> the suffix of their ``angles.csv`` column.
ANGLE_STATISTICS = {"median": "", "lower": "_lower", "upper": "_upper", "map": "_map"}
#: Statistics of ``angles.mot``, each angle's columns in this order.
MOT_STATISTICS = ("median", "lower", "upper")
#: Prefix of the MOT columns (OpenSim's coordinates are ``knee_angle_r`` and the like; these are
#: probskin's own Grood & Suntay angles, named as ``estimate --format mot`` names them).
MOT_PREFIX = "knee_"


def angles_long(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``angles.csv``'s medians, band edges and MAP as a tidy table (:data:`ANGLES_LONG_COLUMNS`).

    Parameters
    ----------
    columns : Mapping[str, ndarray of shape (n_frames,)]
        ``angles.csv`` of a posterior (:meth:`PosteriorResult.columns`, or the file read back).

    Returns
    -------
    dict
        One row per angle × statistic × frame (a curve's frames are consecutive rows), deg; NaN
        (an empty field) where a frame has no band.
    """
    frame, time = np.asarray(columns["frame"]), np.asarray(columns["time"], float)
    n = frame.size
    parts = [(angle, stat, np.asarray(columns[f"{angle}{suffix}"], float))
             for angle in cv.ANGLE_NAMES for stat, suffix in ANGLE_STATISTICS.items()]
    return {
        "frame": np.tile(frame, len(parts)),
        "time_s": np.tile(time, len(parts)),
        "angle": np.repeat(np.array([a for a, _, _ in parts], dtype=object), n),
        "statistic": np.repeat(np.array([s for _, s, _ in parts], dtype=object), n),
        "value": np.concatenate([v for _, _, v in parts]),
    }


def mot_columns(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The ``angles.mot`` columns after ``time``: ``knee_<angle>_<median|lower|upper>``, deg."""
    return {f"{MOT_PREFIX}{angle}_{stat}": np.asarray(columns[f"{angle}{ANGLE_STATISTICS[stat]}"], float)
            for angle in cv.ANGLE_NAMES for stat in MOT_STATISTICS}


def write_exports(folder: str | os.PathLike, result, cycles=(), events: str = "") -> tuple[dict[str, Path], object]:
    """Write what ``probskin sample`` adds beside a posterior, atomically: ``angles.mot``,
    ``angles_long.csv`` and, given cycles, ``quantities.csv`` and ``cycles_long.csv`` (empty
    values, each with its reason, where frames have no draws).

    The key values and the cycle curves of both bands come from one computation of each band's
    whole-trajectory draws (:func:`probskin.quantities.trajectory.posterior_draws`), relative to
    the result's standing zero if it has one (:func:`probskin.inference.zero.zero_deg`).

    Parameters
    ----------
    folder : path
        The ``sample`` folder (or its staging folder); it must exist.
    result : PosteriorResult
    cycles : sequence of Cycle
        The trial's cycles (:func:`probskin.quantities.trial_cycles`).
    events : str
        How the cycles were found.

    Returns
    -------
    paths : dict
        ``mot``, ``angles_long`` (and ``quantities``, ``cycles_long``) -> written path.
    table : KeyValues or None
        The absolute band's key values; None without cycles.
    """
    from probskin.inference.zero import zero_deg
    from probskin.quantities.curves import cycle_curves
    from probskin.quantities.trajectory import band_draws
    from probskin.quantities.values import KeyValues
    from probskin.storage.tables import write_csv, write_mot

    folder = Path(folder)
    cols = result.columns()
    paths = {"mot": folder / "angles.mot", "angles_long": folder / "angles_long.csv"}
    write_mot(paths["mot"], np.asarray(cols["time"], float), mot_columns(cols), name="probskin posterior")
    write_csv(paths["angles_long"], angles_long(cols))
    table = None
    if len(cycles):
        if result.datatree is not None:
            draws, _ = band_draws(result, ("absolute", "session"))
        else:  # no frame has draws: the files still say which cycles there were, and why they are empty
            draws = dict.fromkeys(("absolute", "session"), np.full((1, result.frame_numbers.size, 3), np.nan))
        zero = zero_deg(result)
        draws = {band: d - zero for band, d in draws.items()}
        tables = KeyValues.from_draws(draws, result.time_s, cycles, events, frame_numbers=result.frame_numbers,
                                      status=cols["status"])
        table, session = tables["absolute"], tables["session"]
        paths["quantities"] = folder / "quantities.csv"
        table.save(paths["quantities"], result.ci, session)
        paths["cycles_long"] = folder / "cycles_long.csv"
        write_csv(paths["cycles_long"], cycle_curves(draws["absolute"], draws["session"], result.time_s, cycles,
                                                     result.ci).columns())
    return paths, table


__all__ = ["ANGLES_LONG_COLUMNS", "ANGLE_STATISTICS", "MOT_STATISTICS", "angles_long", "mot_columns",
           "write_exports"]
