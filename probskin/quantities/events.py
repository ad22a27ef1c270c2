"""Gait events of a trial: given with it (C3D EVENT group, an events CSV) or detected from markers.

Detection follows Zeni et al. (2008): along the walking direction, the heel is farthest ahead
of the pelvis at foot strike (the foot stops while the pelvis goes on) and the toe farthest
behind it at foot off. The walking direction is the principal axis of the heel's motion about
the pelvis (so treadmill and overground trials both work), pointing from heel to toe. Linear in
frames; NumPy and SciPy only.

References
----------
Zeni JA, Richards JG, Higginson JS (2008). Two simple methods for determining gait events during
treadmill and overground walking using kinematic data. Gait & Posture 27:710-714.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks

from probskin.config.model import EventMarkers, KneeModel
from probskin.readers.event_files import GaitEvents, read_events_csv
from probskin.readers.trial import MarkerTrial

#: Shortest stride (s) between two foot strikes (or two foot offs) of one side.
MIN_STRIDE_S = 0.5
#: An extremum is an event only if it stands out by this fraction of the signal's 5-95 % range.
MIN_PROMINENCE = 0.3
ZENI = "Zeni et al. 2008"


def _filled(values: np.ndarray) -> np.ndarray:
    """A signal with its gaps (NaN) filled by linear interpolation (held at the ends)."""
    ok = np.isfinite(values)
    idx = np.arange(values.size)
    return np.interp(idx, idx[ok], values[ok])


def _extrema(signal: np.ndarray, gap: np.ndarray, rate_hz: float) -> np.ndarray:
    """Frame indices of the prominent maxima of ``signal`` outside gaps."""
    low, high = np.percentile(signal, [5, 95])
    peaks, _ = find_peaks(signal, distance=max(1, int(MIN_STRIDE_S * rate_hz)),
                          prominence=MIN_PROMINENCE * max(high - low, 1e-9))
    return peaks[~gap[peaks]]


def detect_events(trial: MarkerTrial, markers: EventMarkers, side: str) -> GaitEvents:
    """Foot strikes and foot offs of one side from its heel and toe markers (Zeni et al. 2008).

    Parameters
    ----------
    trial : MarkerTrial
    markers : EventMarkers
        The side's heel and toe, and the pelvis marker(s) (averaged).
    side : {"right", "left"}

    Returns
    -------
    GaitEvents
        Events of ``side`` only, at frame times (s); none where the markers are missing in
        more than half of the frames.

    Raises
    ------
    InputError
        If a marker is not in the trial (the message names it).
    """
    heel, toe = trial.marker(markers.heel), trial.marker(markers.toe)
    pelvis = trial.select(markers.pelvis)
    seen = np.isfinite(pelvis).all(axis=-1)
    pelvis = np.where(seen[..., None], pelvis, 0.0).sum(axis=1) / np.maximum(seen.sum(axis=1), 1)[:, None]
    pelvis[~seen.any(axis=1)] = np.nan
    ahead, behind = heel - pelvis, toe - pelvis  # (n, 3)
    gap = ~(np.isfinite(ahead).all(axis=1) & np.isfinite(behind).all(axis=1))
    method = f"{ZENI} (heel and toe against the pelvis) from {markers.heel}, {markers.toe}, {', '.join(markers.pelvis)}"
    if gap.mean() > 0.5:
        return GaitEvents({}, {}, method, (f"{side} heel, toe or pelvis markers are missing in most frames of "
                                           f"{trial.source}; no events were detected",))
    centred = ahead[~gap] - ahead[~gap].mean(axis=0)
    direction = np.linalg.svd(centred, full_matrices=False)[2][0]
    if np.mean((toe - heel)[~gap] @ direction) < 0:
        direction = -direction
    heel_ahead = _filled(ahead @ direction)
    toe_ahead = _filled(behind @ direction)
    strikes = _extrema(heel_ahead, gap, trial.rate_hz)
    offs = _extrema(-toe_ahead, gap, trial.rate_hz)
    return GaitEvents({side: trial.time_s[strikes]}, {side: trial.time_s[offs]}, method)


def trial_events(trial_path: str | os.PathLike, trial: MarkerTrial, model: KneeModel,
                 events_file: str | os.PathLike | None = None) -> GaitEvents | None:
    """The gait events of a trial, from the first source that has them for the model's side.

    In order: ``events_file`` (an events CSV, :func:`probskin.readers.event_files.read_events_csv`, no
    more events than the trial's frames, those outside them dropped), the trial's own C3D EVENT
    group, detection from the model's ``[events]`` markers (:func:`detect_events`). None when
    none applies: a seated trial.
    """
    from probskin.readers.c3d import read_c3d_events

    if events_file is not None:
        return read_events_csv(events_file, trial)
    if Path(trial_path).suffix.lower() == ".c3d":
        events = read_c3d_events(trial_path)
        if events is not None and events.count(model.side):
            return events
    if model.events is not None:
        return detect_events(trial, model.events, model.side)
    return None


__all__ = ["detect_events", "trial_events"]
