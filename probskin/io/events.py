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

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin.conventions import SIDES
from probskin.frozen import FrozenDict
from probskin.io.files import check_regular_file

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


def events_from_c3d_group(group: Mapping, source: str, first_frame: int, last_frame: int,
                          rate_hz: float) -> GaitEvents | None:
    """Foot strikes and offs of a C3D EVENT parameter group as ezc3d reads it.

    Parameters
    ----------
    group : Mapping
        ``c3d["parameters"]["EVENT"]``: ``USED``, ``LABELS``, ``TIMES`` (2 × n: minutes,
        seconds) and, as Vicon writes them, ``CONTEXTS`` (``"Right"``, ``"Left"``).
    source : str
        The file, for the method and the notes.
    first_frame, last_frame : int
        The file's frames (1-based); events outside them are dropped with a note.
    rate_hz : float

    Returns
    -------
    GaitEvents or None
        None when the group holds no foot strike or foot off.
    """
    value = lambda key: group[key]["value"] if key in group else []  # noqa: E731
    used = value("USED")
    labels = [str(v) for v in value("LABELS")]
    n = int(np.asarray(used).ravel()[0]) if len(used) else len(labels)
    times = np.asarray(value("TIMES"), float).reshape(2, -1) if len(labels) else np.zeros((2, 0))
    contexts = [str(v) for v in value("CONTEXTS")]
    n = min(n, len(labels), times.shape[1])
    found, skipped, outside = [], 0, 0
    for k in range(n):
        kind = _event_kind(contexts[k] if k < len(contexts) else "", labels[k])
        if kind is None:
            skipped += 1
            continue
        t = 60.0 * times[0, k] + times[1, k]
        if not first_frame <= int(event_frame(t, rate_hz)) <= last_frame:
            outside += 1
            continue
        found.append((*kind, t))
    if not found:
        return None
    notes = []
    if outside:
        notes.append(f"{outside} foot event(s) of {source}'s EVENT group fall outside its frames "
                     f"{first_frame}-{last_frame} and were not used")
    if skipped:
        notes.append(f"{skipped} event(s) of {source}'s EVENT group are neither a foot strike nor a foot off "
                     "and were not used")
    return GaitEvents.from_list(found, f"the C3D EVENT group of {source}", notes)


def read_events_csv(path: str | os.PathLike) -> GaitEvents:
    """Read gait events from a CSV with columns ``side,event,time_s`` (see the module docstring).

    Raises
    ------
    ValueError
        If the file is missing, lacks a column, or a row has an unknown side or event or a time
        that is not a finite number; the message names the file and the line.
    """
    path = Path(path)
    check_regular_file(path, "an events CSV file", "give the events file")
    with open(path, newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.reader(fh))
    header = [cell.strip().lower() for cell in rows[0]] if rows else []
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"Expected the columns {', '.join(CSV_COLUMNS)} in the header of {path}, got "
                         f"{', '.join(header) or 'an empty file'}; write e.g. 'side,event,time_s'.")
    col = {c: header.index(c) for c in CSV_COLUMNS}
    found = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        cell = lambda c: row[col[c]].strip() if col[c] < len(row) else ""  # noqa: E731
        side = _SIDE_WORDS.get(cell("side").lower())
        kind = _KIND_WORDS.get(cell("event").lower().replace("_", " "))
        try:
            t = float(cell("time_s"))
        except ValueError:
            t = math.nan
        if side is None or kind is None or not math.isfinite(t):
            raise ValueError(
                f"Expected on line {line} of {path} a side (right or left), an event (foot_strike or foot_off) "
                f"and a time in s, got {', '.join(row)!r}; correct the line."
            )
        found.append((side, kind, t))
    return GaitEvents.from_list(found, f"the events file {path}")


__all__ = ["EVENT_KINDS", "GaitEvents", "event_frame", "events_from_c3d_group", "read_events_csv"]
