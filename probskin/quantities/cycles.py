"""Cycles of a trial: gait cycles between foot strikes of one side, or the whole trial as one.

A gait cycle runs from a foot strike to the next foot strike of the same side, with that side's
foot off between them (stance before it, swing after). A seated trial has no events: the whole
trial is one cycle without a foot off, which gives ranges of motion and extremes. Curves are
normalised to 0-100 % of the cycle by linear interpolation in time. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.readers.event_files import GaitEvents

#: Points of a normalised cycle: 0, 1, …, 100 %.
CYCLE_POINTS = 101
#: The label of the whole trial taken as one cycle.
WHOLE_TRIAL = "trial"


@dataclass(frozen=True)
class Cycle:
    """One cycle of a trial: foot strike to the next foot strike of the model's side.

    A trial without events is one cycle, the whole trial (:data:`WHOLE_TRIAL`).

    Attributes
    ----------
    label : str
        ``"1"``, ``"2"``, … in time order, or ``"trial"`` for the whole trial.
    start_s, end_s : float
        Foot strike to the next foot strike (s, on the trial's time axis), or the trial's span.
    foot_off_s : float or None
        The side's foot off inside the cycle; None for the whole trial.
    """

    label: str
    start_s: float
    end_s: float
    foot_off_s: float | None = None

    @property
    def foot_off_percent(self) -> float | None:
        """The foot off in % of the cycle (the end of stance), or None."""
        if self.foot_off_s is None:
            return None
        return 100.0 * (self.foot_off_s - self.start_s) / (self.end_s - self.start_s)


def gait_cycles(events: GaitEvents, side: str) -> tuple[tuple[Cycle, ...], tuple[str, ...]]:
    """The complete gait cycles of one side.

    Parameters
    ----------
    events : GaitEvents
    side : {"right", "left"}

    Returns
    -------
    cycles : tuple of Cycle
        Each pair of consecutive foot strikes with exactly one foot off between them.
    notes : tuple of str
        The pairs left out, and why.
    """
    strikes, offs = events.foot_strike_s[side], events.foot_off_s[side]  # sorted
    # the foot offs strictly between two consecutive strikes, in n log n (the events of a trial
    # may be as many as its frames)
    first = np.searchsorted(offs, strikes[:-1], side="right")
    between = np.searchsorted(offs, strikes[1:], side="left") - first
    cycles, left_out = [], int(np.count_nonzero(between != 1))
    for k in np.flatnonzero(between == 1):
        cycles.append(Cycle(str(len(cycles) + 1), float(strikes[k]), float(strikes[k + 1]), float(offs[first[k]])))
    notes = (f"{left_out} stride(s) of the {side} side without exactly one foot off between their foot strikes "
             "were left out",) if left_out else ()
    return tuple(cycles), notes


def max_cycles(n_frames: int) -> int:
    """The most cycles a trial of ``n_frames`` frames can hold: a cycle needs a foot strike, a foot
    off and the next foot strike, and a trial has no more events than frames (the readers refuse
    more), so ``k`` cycles take ``2k + 1`` of them; the whole trial is one."""
    return max(1, (int(n_frames) - 1) // 2)


def whole_trial(time_s: np.ndarray) -> Cycle:
    """The whole trial as one cycle (a seated trial: no events)."""
    return Cycle(WHOLE_TRIAL, float(time_s[0]), float(time_s[-1]))


def trial_cycles(events: GaitEvents | None, side: str, time_s: np.ndarray) -> tuple[tuple[Cycle, ...], str, tuple[str, ...]]:
    """The cycles a trial's key values are computed on, what found them, and notes.

    Gait cycles of ``side`` inside the trial's time span where the events give at least one;
    else the whole trial as one cycle (a seated trial, or a gait trial too short for a whole
    cycle, with a note).

    Returns
    -------
    cycles : tuple of Cycle
    method : str
        The events' method, or that the whole trial is one cycle.
    notes : tuple of str
    """
    if events is None:
        return (whole_trial(time_s),), "no events: the whole trial as one cycle", ()
    cycles, notes = gait_cycles(events, side)
    notes = (*events.notes, *notes)
    t = np.asarray(time_s, float)
    inside = tuple(c for c in cycles if c.start_s >= t[0] and c.end_s <= t[-1])
    if len(inside) < len(cycles):  # a window of the trial (--frames): cycles beyond it have no frames here
        notes = (*notes, f"{len(cycles) - len(inside)} {side} gait cycle(s) of the events lie outside the frames "
                         f"{t[0]:.3f}-{t[-1]:.3f} s and were left out")
        cycles = tuple(Cycle(str(k + 1), c.start_s, c.end_s, c.foot_off_s) for k, c in enumerate(inside))
    if not cycles:
        return (whole_trial(time_s),), "no events: the whole trial as one cycle", (
            *notes, f"{events.method} gave no complete {side} gait cycle; the whole trial is one cycle")
    return cycles, events.method, notes


def normalise(values: np.ndarray, time_s: np.ndarray, cycle: Cycle, n_points: int = CYCLE_POINTS) -> np.ndarray:
    """Curves of one cycle on 0-100 % of it, by linear interpolation in time.

    Parameters
    ----------
    values : ndarray, shape (n_draws, n_frames, n_angles)
        E.g. posterior draws of the knee angles, deg; NaN at frames without a value (they stay
        gaps on the points next to them).
    time_s : ndarray, shape (n_frames,), s, increasing
    cycle : Cycle
    n_points : int
        Points from 0 % to 100 %.

    Returns
    -------
    ndarray, shape (n_draws, n_points, n_angles)
        NaN at points outside the trial's time span.
    """
    t = np.asarray(time_s, float)
    grid = cycle.start_s + np.linspace(0.0, 1.0, n_points) * (cycle.end_s - cycle.start_s)
    left = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 2)
    w = ((grid - t[left]) / (t[left + 1] - t[left]))[None, :, None]
    out = values[:, left] * (1.0 - w) + values[:, left + 1] * w
    out[:, (grid < t[0]) | (grid > t[-1])] = np.nan
    return out


def frame_runs(frames) -> list[tuple[int, int]]:
    """Runs of consecutive frame numbers, as (first, last) pairs, in order.

    Examples
    --------
    >>> frame_runs([3, 4, 5, 9, 11, 12])
    [(3, 5), (9, 9), (11, 12)]
    """
    f = np.asarray(frames, int)
    if f.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(f) != 1)
    return [(int(a), int(b)) for a, b in zip(f[np.r_[0, breaks + 1]], f[np.r_[breaks, f.size - 1]])]


def runs_text(runs) -> str:
    """``"1-376 and 984-1249"``: runs of frames as a reader says them."""
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in runs]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _why(status) -> str:
    """The commonest reason among frames without draws (``status`` of ``angles.csv``), in words."""
    texts = [str(s).removeprefix("not sampled: ").replace("_", " ") for s in status if str(s) != "ok"]
    if not texts:
        return "not sampled"
    values, counts = np.unique(texts, return_counts=True)
    return str(values[np.argmax(counts)])


def cycle_gap(cycle: Cycle, time_s: np.ndarray, frame_numbers: np.ndarray, has_draws: np.ndarray,
              status=None) -> str:
    """Why ``cycle`` has no key values, in one sentence with what to do; ``""`` when it has them.

    A cycle's key values need draws at every frame its normalised curve is read from (the frames
    from the one at or before its start to the one at or after its end).

    Parameters
    ----------
    cycle : Cycle
    time_s : ndarray, shape (n_frames,), s
    frame_numbers : ndarray, shape (n_frames,), int
    has_draws : ndarray of bool, shape (n_frames,)
    status : sequence of str, optional
        Each frame's status (``angles.csv``'s ``status``: ``ok``, ``not sampled: too_few_markers``,
        failed diagnostics …), for the reason.

    Returns
    -------
    str
    """
    t = np.asarray(time_s, float)
    first = max(int(np.searchsorted(t, cycle.start_s, side="right")) - 1, 0)
    last = min(int(np.searchsorted(t, cycle.end_s, side="left")), t.size - 1)
    idx = np.arange(first, last + 1)
    missing = idx[~np.asarray(has_draws, bool)[idx]]
    if missing.size == 0:
        return ""
    frames = np.asarray(frame_numbers, int)
    why = _why(np.asarray(status, dtype=object)[missing]) if status is not None else "not sampled"
    name = "the trial" if cycle.label == WHOLE_TRIAL else f"cycle {cycle.label}"
    text = (f"frames {runs_text(frame_runs(frames[missing]))} of {name} have no bands ({why}), and key values need "
            "bands at every frame of a cycle")
    if cycle.label != WHOLE_TRIAL:
        return text + "; the mean over cycles leaves this cycle out."
    usable = frame_runs(frames[idx][np.asarray(has_draws, bool)[idx]])
    if not usable or max(b - a for a, b in usable) < 1:
        return text + "; no two consecutive frames have bands: check the markers each segment needs."
    a, b = max(usable, key=lambda r: r[1] - r[0])
    return text + f"; sample the frames {a}-{b} alone (`frames` {a}:{b}), the longest run with bands."


__all__ = ["CYCLE_POINTS", "Cycle", "WHOLE_TRIAL", "cycle_gap", "frame_runs", "gait_cycles", "max_cycles", "normalise",
           "runs_text", "trial_cycles", "whole_trial"]
