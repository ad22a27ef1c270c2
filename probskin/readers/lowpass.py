"""Low-pass filtering of marker trajectories, as gait labs do before any kinematics.

A second-order Butterworth filter run forward and backward (:func:`scipy.signal.sosfiltfilt`):
zero lag, fourth order in effect. Each pass attenuates the cut-off by 3 dB, so the design
frequency is raised by Winter's correction, ``1 / (2^(1/2) − 1)^(1/4) ≈ 1.247`` for two passes
of a second-order filter, and the filter as applied is 3 dB down at the cut-off asked for
(Winter 2009, section 3.4.4.3). A zero-lag Butterworth near 6 Hz is the common choice for
walking; faster tasks need more (running and landing 10-20 Hz), or their peaks are cut.

Gaps (NaN) are never bridged: each gap-free run of each marker coordinate is filtered on its
own, padded at both ends by odd reflection over at most the filter's default pad length (less
for a short run). A run of fewer than :data:`MIN_RUN_FRAMES` frames is left as it is. NumPy and
SciPy only.

References
----------
Winter DA (2009). Biomechanics and Motor Control of Human Movement, 4th ed. Wiley, ch. 3.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from probskin.errors import InputError
from probskin.readers.trial import MarkerTrial

#: Order of each pass (run twice: zero lag, fourth order in effect).
ORDER = 2
#: Winter's correction of the design frequency for two passes of a filter of order ORDER.
TWO_PASS_CORRECTION = 1.0 / (2.0 ** (1.0 / ORDER) - 1.0) ** 0.25
#: Gap-free runs shorter than this (frames) are left unfiltered: too short to hold a cycle of
#: anything the filter would remove.
MIN_RUN_FRAMES = 4


def check_cutoff(cutoff_hz, rate_hz: float, where: str = "the low-pass cut-off") -> float:
    """The cut-off as a float if the filter can be built at ``rate_hz``, else a ``ValueError``.

    The corrected design frequency must lie below the Nyquist frequency: at most
    ``rate_hz / 2 / TWO_PASS_CORRECTION`` (24 Hz at 60 Hz, 40 Hz at 100 Hz).
    """
    if isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, (int, float, np.integer, np.floating)) \
            or not math.isfinite(cutoff_hz) or cutoff_hz <= 0:
        raise InputError(f"Expected {where} to be a positive number of Hz, got {cutoff_hz!r}; labs use about 6 Hz "
                         "for walking.")
    highest = rate_hz / 2.0 / TWO_PASS_CORRECTION
    if cutoff_hz >= highest:
        raise InputError(f"Expected {where} below {highest:.3g} Hz for markers sampled at {rate_hz:g} Hz (the "
                         f"Nyquist frequency, {rate_hz / 2:g} Hz, over the two-pass correction), got {cutoff_hz:g} Hz; "
                         "lower it.")
    return float(cutoff_hz)


def butterworth(cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """The second-order sections of one pass: Butterworth of order :data:`ORDER`, designed at
    ``cutoff_hz × TWO_PASS_CORRECTION`` so that forward and backward it is 3 dB down at ``cutoff_hz``."""
    check_cutoff(cutoff_hz, rate_hz)
    return signal.butter(ORDER, cutoff_hz * TWO_PASS_CORRECTION, btype="low", fs=rate_hz, output="sos")


def filter_runs(values: np.ndarray, sos: np.ndarray) -> np.ndarray:
    """Zero-lag filtering of every gap-free run of each column of ``values``.

    Parameters
    ----------
    values : ndarray, shape (n_frames, ...)
        Time first; NaN marks a gap.
    sos : ndarray
        Second-order sections (:func:`butterworth`).

    Returns
    -------
    ndarray, same shape
        NaN where ``values`` is NaN; runs shorter than :data:`MIN_RUN_FRAMES` unchanged.
    """
    x = np.asarray(values, float)
    flat = x.reshape(x.shape[0], -1)
    out = flat.copy()
    default_pad = 3 * (2 * len(sos) + 1)
    for j in range(flat.shape[1]):
        seen = np.isfinite(flat[:, j])
        if not seen.any():
            continue
        edges = np.flatnonzero(np.diff(np.r_[0, seen.astype(int), 0]))
        for start, stop in zip(edges[::2], edges[1::2]):
            if stop - start >= MIN_RUN_FRAMES:
                out[start:stop, j] = signal.sosfiltfilt(sos, flat[start:stop, j],
                                                        padlen=min(default_pad, stop - start - 1))
    return out.reshape(x.shape)


def lowpass(trial: MarkerTrial, cutoff_hz: float, where: str = "the low-pass cut-off") -> MarkerTrial:
    """The trial with every marker low-pass filtered at ``cutoff_hz``, zero lag, gaps kept.

    Parameters
    ----------
    trial : MarkerTrial
    cutoff_hz : float
        Where the filter as applied is 3 dB down, Hz.
    where : str
        What names the cut-off in an error message (the option, or the model file's key).

    Returns
    -------
    MarkerTrial
        Same labels, frames and source; a note says how it was filtered (estimation passes it
        on to the result's notes).

    Raises
    ------
    InputError
        If the cut-off is not a positive number below the Nyquist frequency over
        :data:`TWO_PASS_CORRECTION` (:func:`check_cutoff`).

    Examples
    --------
    >>> t = np.arange(600) / 100.0
    >>> wave = np.sin(2 * np.pi * 1.0 * t) + 0.1 * np.sin(2 * np.pi * 30.0 * t)
    >>> trial = MarkerTrial.from_arrays(["M"], np.repeat(wave[:, None, None], 3, axis=2), 100.0)
    >>> smooth = lowpass(trial, 6.0).marker("M")[:, 0]
    >>> bool(np.max(np.abs(smooth - np.sin(2 * np.pi * t))[50:-50]) < 0.01)
    True
    """
    cutoff_hz = check_cutoff(cutoff_hz, trial.rate_hz, where)
    positions = filter_runs(trial.positions_m, butterworth(cutoff_hz, trial.rate_hz))
    note = (f"markers low-pass filtered at {cutoff_hz:g} Hz (Butterworth, order {ORDER} forward and backward: zero "
            "lag), each gap-free run on its own")
    return MarkerTrial(trial.labels, trial.rate_hz, positions, trial.time_s, trial.frame_numbers, trial.source,
                       (*trial.notes, note))


__all__ = ["MIN_RUN_FRAMES", "ORDER", "TWO_PASS_CORRECTION", "butterworth", "check_cutoff", "filter_runs", "lowpass"]
