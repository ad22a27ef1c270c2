"""Whether a calibration posture was held still, and where in a recording it could be.

A posture should be held still: :meth:`~probskin.calibration.Calibration.from_static` measures
the cluster markers' speed over the frames averaged (:func:`quasi_static_speed_mm_s`) and warns
(:class:`QuasiStaticWarning`) when its 95th percentile exceeds :data:`QUASI_STATIC_SPEED_MM_S`,
which happens when a window of a motion trial is used as a calibration; it then points to the
recording's stillest window (:func:`stillest_window`).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from probskin import conventions as cv
from probskin.calibration.trials import needed_labels, with_virtual_points
from probskin.config.model import KneeModel
from probskin.readers.trial import MarkerTrial

#: Above this 95th-percentile cluster-marker speed (mm/s) a posture is not quasi-static. Quiet
#: standing moves thigh and shank markers by a few mm/s (4 mm/s in the gait2354 standing
#: static), and marker noise adds an apparent speed of about 7 mm/s at 0.3 mm and 20 mm/s at
#: 1 mm over the baseline below; walking moves them by about 240 mm/s (gait2354 walk) to
#: 1200 mm/s (walking2) even in its quietest tenth of a second.
QUASI_STATIC_SPEED_MM_S = 50.0
#: Length (s) of the held window a calibration that moves is pointed to (:func:`stillest_window`).
STILL_WINDOW_S = 1.0
#: Percentile of the per-frame, per-marker speeds compared with the threshold.
QUASI_STATIC_PERCENTILE = 95.0
#: Speeds are central differences over this baseline (s), which averages out marker noise
#: while quiet-standing sway (below 1 Hz) passes.
SPEED_BASELINE_S = 0.2


class QuasiStaticWarning(UserWarning):
    """A calibration posture moved more than a quasi-static posture should."""


def marker_speed(trial: MarkerTrial, labels: Iterable[str]) -> np.ndarray:
    """Speed of markers by central differences over :data:`SPEED_BASELINE_S`.

    Parameters
    ----------
    trial : MarkerTrial
    labels : iterable of str

    Returns
    -------
    ndarray, shape (n_frames, n_labels), m/s
        NaN at the trial's ends (within half a baseline, shortened for trials under one
        baseline), where either end of a difference is a gap, and everywhere in a trial of
        fewer than three frames.
    """
    positions = trial.select(list(labels))
    n = trial.n_frames
    half = min(max(1, int(0.5 * SPEED_BASELINE_S * trial.rate_hz + 0.5)), (n - 1) // 2)
    speed = np.full(positions.shape[:2], np.nan)
    if half >= 1:
        step = positions[2 * half :] - positions[: n - 2 * half]
        speed[half : n - half] = np.linalg.norm(step, axis=-1) * trial.rate_hz / (2 * half)
    return speed


def quasi_static_speed_mm_s(trial: MarkerTrial, labels: Iterable[str]) -> float:
    """The :data:`QUASI_STATIC_PERCENTILE` percentile of :func:`marker_speed`, mm/s (NaN if none)."""
    speed = marker_speed(trial, labels)
    finite = speed[np.isfinite(speed)]
    return float(np.percentile(finite, QUASI_STATIC_PERCENTILE) * cv.MM_PER_M) if finite.size else float("nan")


def stillest_window(trial: MarkerTrial, model: KneeModel, duration_s: float = STILL_WINDOW_S):
    """The window of a recording in which every marker a calibration needs is seen and the
    clusters move least.

    A window's speed is the one a calibration is checked with (:func:`quasi_static_speed_mm_s`
    of the cluster markers); windows start every tenth of their length.

    Parameters
    ----------
    trial : MarkerTrial
        The whole recording.
    model : KneeModel
    duration_s : float
        Window length, s (the whole trial if it is shorter).

    Returns
    -------
    tuple (first, last, speed) or None
        First and last frame numbers of the window and its speed, mm/s; None when no window
        has every needed marker seen in all its frames.
    """
    needed = needed_labels(model)
    try:
        trial = with_virtual_points(trial.with_sentinels_as_gaps(needed), model, required=needed)
        seen = np.all(np.isfinite(trial.select(needed)), axis=(1, 2))
    except ValueError:
        return None
    n, frames = trial.n_frames, trial.frame_numbers
    k = min(max(int(round(duration_s * trial.rate_hz)), 1), n)
    best = None
    for i in sorted({*range(0, n - k + 1, max(1, k // 10)), n - k}):
        if not seen[i : i + k].all():
            continue
        # the speed a calibration of this window would be checked with
        speed = quasi_static_speed_mm_s(trial.window(int(frames[i]), int(frames[i + k - 1])), model.cluster_labels)
        if np.isfinite(speed) and (best is None or speed < best[2]):
            best = (int(frames[i]), int(frames[i + k - 1]), speed)
    return best


def still_hint(whole: MarkerTrial | None, model: KneeModel, name: str, duration_s: float) -> str:
    """Where in ``whole`` a calibration could be taken instead, as a sentence; empty without
    ``whole`` or when it is no longer than the window sought.

    It looks for a window as long as the one that moved, up to :data:`STILL_WINDOW_S`."""
    duration_s = min(duration_s, STILL_WINDOW_S)
    if whole is None or round(duration_s * whole.rate_hz) >= whole.n_frames:
        return ""  # the recording is no longer than the window that moved: nowhere else to look
    found = stillest_window(whole, model, duration_s)
    if found is None:
        return ""
    first, last, speed = found
    where = f"its stillest {duration_s:.2g} s is frames {first}-{last} ({speed:.0f} mm/s)"
    if speed > QUASI_STATIC_SPEED_MM_S:
        return f" No {duration_s:.2g} s of {whole.source or 'the recording'} holds still: {where}."
    return f" In {whole.source or 'the recording'}, {where}: frames = [{first}, {last}] in calibrations.{name}."
