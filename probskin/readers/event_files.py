"""Gait events: foot strikes and foot offs per side, from a C3D's EVENT group or a small CSV.

Event times are in seconds on a trial's time axis: zero at frame 1, as ``MarkerTrial.time_s``
and the ``time`` column of ``angles.csv``. C3D files measure their event times the same way
(Vicon and Qualisys: ``frame = round(time · POINT:RATE) + 1``, whatever the file's first
frame), so :func:`read_c3d_events` keeps them as written and only drops events outside the
file's frames.

The CSV format (``docs/quantities.md``)::

    side,event,time_s
    right,foot_strike,0.512
    right,foot_off,1.118
    left,foot_strike,1.040

``side`` is ``right`` or ``left`` (or ``R`` / ``L``); ``event`` is ``foot_strike`` or
``foot_off`` (``Foot Strike`` and ``Foot Off``, as Vicon writes them, are read too).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin.conventions import SIDES
from probskin.errors import InputError
from probskin.frozen import FrozenDict
from probskin.messages import clip, shown
from probskin.readers.trial import MarkerTrial

EVENT_KINDS = ("foot_strike", "foot_off")
#: How the EVENT:LABELS of lab systems name the two events (lower case, spaces as written).
_KIND_WORDS = {"foot strike": "foot_strike", "foot_strike": "foot_strike", "foot off": "foot_off",
               "foot_off": "foot_off", "heel strike": "foot_strike", "toe off": "foot_off"}
#: Qualisys-style labels without a context: side letter, then HS/FS (strike) or TO/FO (off).
_CODES = {"HS": "foot_strike", "FS": "foot_strike", "IC": "foot_strike", "TO": "foot_off", "FO": "foot_off"}
_SIDE_WORDS = {"right": "right", "r": "right", "left": "left", "l": "left"}
CSV_COLUMNS = ("side", "event", "time_s")


@dataclass(frozen=True)
class GaitEvents:
    """Foot strikes and foot offs of one trial.

    Attributes
    ----------
    foot_strike_s, foot_off_s : Mapping[str, ndarray], read-only
        ``"right"`` and ``"left"`` to their event times, s, sorted (a side without events has an
        empty array).
    method : str
        What found them, for the output's note (``"the C3D EVENT group of walk.c3d"``).
    notes : tuple of str
        Events read but not used (outside the trial, of unknown kind), one sentence each.
    """

    foot_strike_s: Mapping[str, np.ndarray]
    foot_off_s: Mapping[str, np.ndarray]
    method: str
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self):
        for name in ("foot_strike_s", "foot_off_s"):
            given = getattr(self, name)
            arrays = {}
            for side in SIDES:
                arr = np.sort(np.asarray(given.get(side, ()), float))
                arr.flags.writeable = False
                arrays[side] = arr
            object.__setattr__(self, name, FrozenDict(arrays))
        object.__setattr__(self, "notes", tuple(self.notes))

    @classmethod
    def from_list(cls, events, method: str, notes=()) -> "GaitEvents":
        """Build from ``(side, kind, time_s)`` triples (kinds of :data:`EVENT_KINDS`)."""
        times = {kind: {side: [] for side in SIDES} for kind in EVENT_KINDS}
        for side, kind, t in events:
            times[kind][side].append(float(t))
        return cls(times["foot_strike"], times["foot_off"], method, notes)

    def count(self, side: str) -> int:
        """Foot strikes of ``side``."""
        return int(self.foot_strike_s[side].size)


def event_frame(time_s, rate_hz: float):
    """The 1-based frame number of an event time (s, zero at frame 1): ``round(t · rate) + 1``."""
    return np.rint(np.asarray(time_s, float) * rate_hz).astype(int) + 1


def _event_kind(context: str, label: str) -> tuple[str, str] | None:
    """(side, kind) of one C3D event, or None for an event that is neither (``General``)."""
    side = _SIDE_WORDS.get(context.strip().lower())
    text = label.strip()
    kind = _KIND_WORDS.get(text.lower())
    if side is None and kind is not None:
        return None
    if side is not None and kind is not None:
        return side, kind
    words = text.lower().split(" ", 1)  # "Right Foot Strike"
    if len(words) == 2 and words[0] in _SIDE_WORDS and words[1] in _KIND_WORDS:
        return _SIDE_WORDS[words[0]], _KIND_WORDS[words[1]]
    code = text.upper()
    if len(code) == 3 and code[0] in "RL" and code[1:] in _CODES:  # Qualisys: "RHS", "LTO"
        return ("right" if code[0] == "R" else "left"), _CODES[code[1:]]
    return None


def inside_frames(times_s, first_frame: int, last_frame: int, rate_hz: float) -> np.ndarray:
    """Which event times fall on the frames ``first_frame``-``last_frame`` (1-based, :func:`event_frame`).

    NaN, infinite and huge times are outside, without a numpy warning: a time is compared with
    the frames' span before it is multiplied by the rate.

    Returns
    -------
    ndarray of bool, shape (n_events,)
    """
    t = np.asarray(times_s, float).reshape(-1)
    near = np.isfinite(t) & (np.abs(t) <= (abs(last_frame) + abs(first_frame) + 2) / rate_hz)
    kept = np.zeros(t.shape, bool)
    frames = event_frame(t[near], rate_hz)
    kept[near] = (frames >= first_frame) & (frames <= last_frame)
    return kept


def _c3d_values(group: Mapping, key: str, source: str, kind: str):
    """The values of ``EVENT:key`` as ezc3d reads them, checked to be ``kind`` ("text" or "numbers")."""
    value = group[key]["value"] if key in group and isinstance(group[key], Mapping) and "value" in group[key] else []
    if kind == "text":
        if isinstance(value, np.ndarray) and value.size:
            raise InputError(f"Expected EVENT:{key} of {source} to hold text, got numbers {shown(value.ravel()[:3].tolist())}"
                             "; correct the file's EVENT group, or give its events as an events CSV.")
        return [str(v) for v in value]
    if len(value) and not (isinstance(value, np.ndarray) and value.dtype.kind in "iuf"):
        raise InputError(f"Expected EVENT:{key} of {source} to hold numbers, got text {shown(list(value)[:3])}; "
                         "correct the file's EVENT group, or give its events as an events CSV.")
    return np.asarray(value, float)


def events_from_c3d_group(group: Mapping, source: str, first_frame: int, last_frame: int,
                          rate_hz: float) -> GaitEvents | None:
    """Foot strikes and offs of a C3D EVENT parameter group as ezc3d reads it.

    Parameters
    ----------
    group : Mapping
        ``c3d["parameters"]["EVENT"]``: ``USED``, ``LABELS``, ``TIMES`` (2 × n: minutes,
        seconds) and, as Vicon writes them, ``CONTEXTS`` (``"Right"``, ``"Left"``).
    source : str
        The file, for the method, the notes and the messages.
    first_frame, last_frame : int
        The file's frames (1-based); events outside them (and events whose time is not a
        finite number) are dropped with a note.
    rate_hz : float

    Returns
    -------
    GaitEvents or None
        None when the group holds no foot strike or foot off.

    Raises
    ------
    InputError
        If ``USED`` is not one count, ``LABELS`` or ``CONTEXTS`` hold numbers, or ``TIMES``
        holds text or is not 2 × n for n events; the message names the parameter.
    """
    used = _c3d_values(group, "USED", source, "numbers").ravel()
    labels = _c3d_values(group, "LABELS", source, "text")
    contexts = _c3d_values(group, "CONTEXTS", source, "text")
    times = _c3d_values(group, "TIMES", source, "numbers")
    if used.size > 1 or (used.size and not (np.isfinite(used[0]) and used[0] >= 0 and used[0] == int(used[0]))):
        raise InputError(f"Expected EVENT:USED of {source} to be one count of events, got "
                         f"{shown(used[:3].tolist())}; correct the file's EVENT group, or give its events as an "
                         "events CSV.")
    n = int(used[0]) if used.size else len(labels)
    if times.ndim == 1 and times.size == 2:  # one event, written with dimensions [2]
        times = times.reshape(2, 1)
    if labels and n and (times.ndim != 2 or times.shape[0] != 2):
        raise InputError(f"Expected EVENT:TIMES of {source} to be 2 × n (the minutes and seconds of each event), got "
                         f"an array of shape {times.shape}; correct the file's EVENT group, or give its events as an "
                         "events CSV.")
    n = min(n, len(labels), times.shape[1] if times.ndim == 2 else 0)
    kinds = [_event_kind(contexts[k] if k < len(contexts) else "", labels[k]) for k in range(n)]
    foot = [k for k in range(n) if kinds[k] is not None]
    skipped = n - len(foot)
    minutes, seconds = (times[:, foot] if foot else np.zeros((2, 0)))
    ok = np.isfinite(minutes) & np.isfinite(seconds) & (np.abs(minutes) < 1e9) & (np.abs(seconds) < 1e12)
    t = np.where(ok, 60.0 * np.where(ok, minutes, 0.0) + np.where(ok, seconds, 0.0), np.nan)
    kept = inside_frames(t, first_frame, last_frame, rate_hz)
    found = [(*kinds[k], float(t[i])) for i, k in enumerate(foot) if kept[i]]
    invalid = int((~ok).sum())
    outside = len(foot) - len(found) - invalid
    if not found:
        return None
    notes = []
    if invalid:
        notes.append(f"{invalid} foot event(s) of {source}'s EVENT group have a time that is not a finite number of "
                     "minutes and seconds and were not used")
    if outside:
        notes.append(f"{outside} foot event(s) of {source}'s EVENT group fall outside its frames "
                     f"{first_frame}-{last_frame} and were not used")
    if skipped:
        notes.append(f"{skipped} event(s) of {source}'s EVENT group are neither a foot strike nor a foot off "
                     "and were not used")
    return GaitEvents.from_list(found, f"the C3D EVENT group of {source}", notes)


#: Largest events CSV read (bytes): a trial's events are a few hundred bytes a minute.
MAX_EVENTS_BYTES = 16 << 20


def read_events_csv(path: str | os.PathLike, trial: MarkerTrial | None = None) -> GaitEvents:
    """Read gait events from a CSV with columns ``side,event,time_s`` (see the module docstring).

    Parameters
    ----------
    path : str or path-like
    trial : MarkerTrial, optional
        The trial the events belong to: a file with more events than it has frames is refused
        (before the rest is read), and events outside its frames are dropped with a note, as
        :func:`events_from_c3d_group` drops them.

    Raises
    ------
    InputError
        If the file is missing, larger than :data:`MAX_EVENTS_BYTES`, not UTF-8, has a line or
        field beyond the bounds of :func:`probskin.readers.csvfile.read_table`, more events than the
        trial has frames, lacks a column, or a row has an unknown side or event or a time that
        is not a finite number; the message names the file and the line.
    """
    from probskin.readers.csvfile import read_table

    path = Path(path)
    bound = {} if trial is None else {
        "max_rows": trial.n_frames, "rows_why": f" (no more events than the {trial.n_frames} frames of {trial.source})"}
    table = read_table(path, "an events CSV", "correct the file", max_bytes=MAX_EVENTS_BYTES, text=True, **bound)
    header = {name.strip().lower(): name for name in reversed(list(table.columns))}
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise InputError(f"Expected the columns {', '.join(CSV_COLUMNS)} in the header of {path}, got "
                         f"{clip(', '.join(table.columns)) or 'an empty file'}; write e.g. 'side,event,time_s'.")
    sides, kinds, times = (table.columns[header[c]] for c in CSV_COLUMNS)
    found = []
    for line, side_text, kind_text, time_text in zip(table.lines.tolist(), sides, kinds, times):
        cells = (str(side_text).strip(), str(kind_text).strip(), str(time_text).strip())
        if not any(cells):
            continue
        side = _SIDE_WORDS.get(cells[0].lower())
        kind = _KIND_WORDS.get(cells[1].lower().replace("_", " "))
        try:
            t = float(cells[2])
        except ValueError:
            t = math.nan
        if side is None or kind is None or not math.isfinite(t):
            raise InputError(
                f"Expected on line {line} of {path} a side (right or left), an event (foot_strike or foot_off) "
                f"and a time in s, got {clip(', '.join(cells))!r}; correct the line."
            )
        found.append((side, kind, t))
    method = f"the events file {path}"
    if trial is None:
        return GaitEvents.from_list(found, method)
    first, last = int(trial.frame_numbers[0]), int(trial.frame_numbers[-1])
    kept = inside_frames([t for *_, t in found], first, last, trial.rate_hz)
    notes = () if kept.all() else (f"{int((~kept).sum())} event(s) of {path} fall outside the frames {first}-{last} of "
                                   f"{trial.source} and were not used",)
    return GaitEvents.from_list([e for e, k in zip(found, kept) if k], method, notes)


__all__ = ["EVENT_KINDS", "GaitEvents", "MAX_EVENTS_BYTES", "event_frame", "events_from_c3d_group", "inside_frames",
           "read_events_csv"]
