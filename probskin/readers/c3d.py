"""C3D marker files, read through ezc3d into a :class:`~probskin.readers.trial.MarkerTrial`.

Only the 3D points are read (analogs and force plates are ignored; :func:`read_c3d_events`
reads the gait events of the EVENT group, :func:`read_c3d_measurements` the subject's knee and
ankle widths and marker diameter of the PROCESSING group). Positions are
converted from ``POINT:UNITS`` to metres; a point is a gap in a frame where ezc3d reports a
negative residual (−1 marks an unreconstructed point) or a NaN coordinate. Frame numbers are
1-based as in the C3D header. Float and integer files read alike (ezc3d applies
``POINT:SCALE``); labels continue in ``LABELS2``, ``LABELS3``… past 255 points.

What lab systems write beyond the standard is read with a note in the trial's ``notes``:
units spelled out or cut to the parameter's width (``"millimeters"``, ``"mete"``), no
``POINT:UNITS`` at all (read as millimetres, the C3D default of every major system), one
subject prefix on every label (``"Matt:C7"``, Vicon's subject labels, read as ``"C7"``) and
duplicate labels (the second ``"C7"`` read as ``"C7#2"``), and a header that counts analog
samples per frame which the ANALOG parameters do not (BTS, c3d.org sample28): where the
header's frame size fills the file and the parameters' does not, ezc3d would read every frame
after the first shifted, so the points are read at the header's frame size. A file with analog
channels but no points is refused, naming what it holds; a file shorter than its header's
frame range is refused as truncated.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import NamedTuple

import ezc3d
import numpy as np

from probskin.conventions import UNITS_PER_M, spelled_unit, units_per_metre
from probskin.errors import InputError
from probskin.readers.c3d_check import check_c3d
from probskin.readers.files import check_regular_file
from probskin.readers.trial import MarkerTrial, check_rate

#: The unit of a file without POINT:UNITS: millimetres, what Vicon, Qualisys, Motion Analysis
#: and BTS write.
_DEFAULT_UNIT = "mm"


def _point_labels(point: dict) -> list[str]:
    """``POINT:LABELS`` continued by ``LABELS2``, ``LABELS3``… (files with more than 255 points)."""
    labels = list(point["LABELS"]["value"]) if "LABELS" in point else []
    k = 2
    while f"LABELS{k}" in point:
        labels.extend(point[f"LABELS{k}"]["value"])
        k += 1
    return [label.strip() for label in labels]


def _unit(path: Path, point: dict, notes: list[str]) -> float:
    """Units per metre of the points, from POINT:UNITS or its common variants."""
    units = [str(u).strip() for u in point["UNITS"]["value"]] if "UNITS" in point else []
    if not units or not units[0]:
        notes.append(f"{path} has no POINT:UNITS; read its points as millimetres, the C3D default")
        return UNITS_PER_M[_DEFAULT_UNIT]
    unit = units[0].lower()
    spelled = spelled_unit(unit)
    if spelled is not None:
        notes.append(f"{path} gives POINT:UNITS as {units[0]!r}; read as {spelled}")
        unit = spelled
    return units_per_metre(unit, f"POINT:UNITS of {path}")


def _clean_labels(path: Path, labels: list[str], notes: list[str]) -> list[str]:
    """Drop one subject prefix shared by every label; number duplicate labels (``C7#2``)."""
    prefixes = {label.split(":", 1)[0] for label in labels if ":" in label}
    if len(prefixes) == 1 and all(":" in label for label in labels):
        bare = [label.split(":", 1)[1] for label in labels]
        if len(set(bare)) == len(bare):
            notes.append(f"{path} prefixes every label with the subject {prefixes.pop()!r}; read without it")
            labels = bare
    empty = [k for k, label in enumerate(labels) if not label]
    if empty:
        notes.append(f"{path} has {len(empty)} point(s) without a label; read as 'point<number>'")
        labels = [label or f"point{k + 1}" for k, label in enumerate(labels)]
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label}#{seen[label]}")
    twice = [label for label, count in seen.items() if count > 1]
    if twice:
        notes.append(
            f"{path} has {len(twice)} duplicate point label(s) ({', '.join(repr(t) for t in twice[:5])}"
            f"{', …' if len(twice) > 5 else ''}); the second of each is read as '<label>#2', so check which "
            "point the model file means"
        )
    return out


#: Processor type (byte 4 of the parameter section) -> byte order of the header's words.
_BYTE_ORDER = {84: "<", 85: "<", 86: ">"}  # Intel, DEC, MIPS
_DEC = 85
_BLOCK = 512
#: A header frame number of 65535 means "see POINT:FRAMES" (long files), where no check is made.
_FRAME_OVERFLOW = 0xFFFF


class _Layout(NamedTuple):
    """What the raw header says of the data section (ezc3d rewrites its header on reading)."""

    order: str  # byte order of the words, "<" or ">"
    processor: int  # 84 Intel, 85 DEC, 86 MIPS
    n_points: int
    analog_words: int  # analog samples per frame, all channels (header word 3)
    first: int  # first and last frame (header words 4 and 5)
    last: int
    data_start: int  # byte offset of the data section (header word 9)
    size: int  # bytes in the file


def _raw_layout(path: Path) -> _Layout | None:
    """The header's words and the processor type, or None where they cannot be read."""
    with open(path, "rb") as f:
        head = f.read(_BLOCK)
        if len(head) < 20:
            return None
        f.seek((head[0] - 1) * _BLOCK + 3)
        processor = int.from_bytes(f.read(1) or b"\0", "little")
    order = _BYTE_ORDER.get(processor)
    if order is None:
        return None
    n_points, analogs, first, last = struct.unpack(order + "4H", head[2:10])
    (data_block,) = struct.unpack(order + "H", head[16:18])
    if data_block < 1:
        return None
    return _Layout(order, processor, n_points, analogs, first, last, (data_block - 1) * _BLOCK, path.stat().st_size)


def _announced_frames(layout: _Layout | None, float_data: bool) -> tuple[int, int] | None:
    """Frames the raw header announces and frames the file holds, or None if not checkable.

    ezc3d reads a truncated file without complaint and rewrites its header to the frames it
    found, so the check reads the header words itself: first and last frame, points and
    analog samples per frame, and the first data block give the size the data must have.
    """
    if layout is None or layout.last == _FRAME_OVERFLOW or layout.last < layout.first:
        return None
    frame_bytes = (4 * layout.n_points + layout.analog_words) * (4 if float_data else 2)
    if frame_bytes == 0:
        return None
    held = (layout.size - layout.data_start) // frame_bytes
    return layout.last - layout.first + 1, max(int(held), 0)


def _fits(layout: _Layout, n_frames: int, frame_bytes: int) -> bool:
    """Whether ``n_frames`` frames of ``frame_bytes`` fill the data section (up to a block's padding)."""
    need = n_frames * frame_bytes
    return need <= layout.size - layout.data_start < need + _BLOCK


def _points_at_header_stride(path: Path, layout: _Layout | None, shape: tuple[int, int], ezc3d_analog_words: int,
                             float_data: bool, scale: float, notes: list[str]) -> np.ndarray | None:
    """The points read at the header's frame size where ezc3d's frame size does not fit the file.

    ezc3d steps through the data by ``ANALOG:USED`` channels per frame. A file whose header
    counts analog samples that its parameters do not (a BTS file, c3d.org sample28, with 6 in
    the header and ``ANALOG:USED`` 0) is then read one frame right and every later frame
    shifted. Where the header's frame size fills the data section and ezc3d's does not, the
    points are read at the header's, as (4, n_points, n_frames) like ezc3d's, the fourth row
    −1 for a gap; None otherwise.
    """
    n_points, n_frames = shape
    if layout is None or layout.n_points != n_points or n_frames == 0:
        return None
    word = 4 if float_data else 2
    ours = 4 * n_points + layout.analog_words
    theirs = 4 * n_points + ezc3d_analog_words
    if ours == theirs or not _fits(layout, n_frames, ours * word) or _fits(layout, n_frames, theirs * word):
        return None
    if float_data and layout.processor == _DEC:
        raise InputError(
            f"Expected the analog samples per frame of {path} to agree between its header ({layout.analog_words}) "
            f"and its parameters ({ezc3d_analog_words}), got a DEC float file where they do not; re-export it."
        )
    dtype = np.dtype(layout.order + ("f4" if float_data else "i2"))
    words = np.frombuffer(path.read_bytes(), dtype=dtype, count=n_frames * ours, offset=layout.data_start)
    words = words.reshape(n_frames, ours)[:, : 4 * n_points].reshape(n_frames, n_points, 4).astype(float)
    points = np.transpose(words, (2, 1, 0)).copy()
    if not float_data:
        points[:3] *= scale  # integer coordinates count POINT:SCALE steps
    points[3] = np.where(points[3] < 0, -1.0, 0.0)
    notes.append(
        f"{path}'s header counts {layout.analog_words} analog sample(s) per frame, its ANALOG parameters "
        f"{ezc3d_analog_words}; the data fill the file at the header's frame size, so the points were read at it"
    )
    return points


def _open(path: Path):
    """The file as ezc3d reads it, or a ``ValueError`` for a path that is not a readable C3D file."""
    check_regular_file(path, "a C3D file", "give the trial's file")
    check_c3d(path)  # what the header and parameters declare, before ezc3d allocates it
    try:
        return ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises OSError or RuntimeError for unreadable files
        raise InputError(
            f"Expected a C3D file at {path}, got a file ezc3d cannot read ({exc}); "
            "check that it is a C3D file and not truncated."
        ) from None


def read_c3d(path: str | os.PathLike) -> MarkerTrial:
    """Read the marker trajectories of a C3D file.

    Parameters
    ----------
    path : str or path-like
        A C3D file (ezc3d reads it).

    Returns
    -------
    MarkerTrial
        Positions in metres, shape (n_frames, n_points, 3), NaN where a point is not
        reconstructed; frame numbers from the header's first frame (1-based); time from
        ``POINT:RATE``, zero at frame 1.

    Raises
    ------
    InputError
        If the file is missing, not a regular file, not a C3D file or truncated (shorter than
        its header's frame range needs), has no points (an analog-only file), unsupported
        units, an implausible POINT:RATE (0 Hz, for one), or a label count that disagrees
        with the points.
    """
    path = Path(path)
    c3d = _open(path)
    point = c3d["parameters"]["POINT"]
    scale = point["SCALE"]["value"] if "SCALE" in point else [-1.0]
    float_data = float(scale[0]) < 0
    layout = _raw_layout(path)
    counts = _announced_frames(layout, float_data)
    if counts is not None and counts[1] < counts[0]:
        raise InputError(
            f"Expected {counts[0]} frames in {path} (its header's frame range), got a file that ends after "
            f"{counts[1]}; the file is truncated, copy or export it again."
        )
    points = c3d["data"]["points"]  # (4, n_points, n_frames), homogeneous
    residuals = c3d["data"]["meta_points"]["residuals"]  # (1, n_points, n_frames)
    if points.shape[1] == 0:
        n_analogs = c3d["data"]["analogs"].shape[1] if "analogs" in c3d["data"] else 0
        holds = f"only {n_analogs} analog channel(s)" if n_analogs else "neither points nor analog channels"
        raise InputError(
            f"Expected 3D marker points in {path}, got {holds}; export the trial with its markers."
        )
    notes: list[str] = []
    analogs = c3d["data"].get("analogs")
    analog_words = analogs.shape[1] * (analogs.shape[2] // points.shape[2]) if analogs is not None and points.shape[2] else 0
    reread = _points_at_header_stride(path, layout, points.shape[1:], analog_words, float_data, abs(float(scale[0])), notes)
    if reread is not None:
        points, residuals = reread, reread[3:]
    labels = _point_labels(point)
    if len(labels) < points.shape[1]:
        raise InputError(
            f"Expected {points.shape[1]} labels in POINT:LABELS of {path}, got {len(labels)}; "
            "the file's parameters are inconsistent, re-export it."
        )
    labels = _clean_labels(path, labels[: points.shape[1]], notes)  # labels past POINT:USED name no point
    per_m = _unit(path, point, notes)
    rates = point["RATE"]["value"] if "RATE" in point else []
    if len(rates) == 0:
        raise InputError(f"Expected a sampling rate in POINT:RATE of {path}, got none; re-export the file.")
    rate_hz = check_rate(float(rates[0]), f"POINT:RATE of {path}")

    positions = np.transpose(points[:3], (2, 1, 0)) / per_m
    gap = np.isnan(positions).any(axis=-1) | (residuals[0].T < 0)
    positions[gap] = np.nan
    first_frame = int(c3d["header"]["points"]["first_frame"]) + 1
    return MarkerTrial.from_arrays(
        labels, positions, rate_hz, first_frame=first_frame, source=str(path), notes=notes
    )


def read_c3d_events(path: str | os.PathLike):
    """Read the foot strikes and foot offs of a C3D file's EVENT group.

    Vicon writes ``EVENT:CONTEXTS`` (``"Right"``, ``"Left"``) and ``EVENT:LABELS``
    (``"Foot Strike"``, ``"Foot Off"``); Qualisys writes labels alone (``"RHS"``, ``"LTO"``).
    ``EVENT:TIMES`` holds minutes and seconds (2 × n) from frame 1 at ``POINT:RATE``; events
    outside the file's frames are dropped with a note (:func:`probskin.readers.event_files.events_from_c3d_group`).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    GaitEvents or None
        None when the file has no EVENT group or no foot event in it.

    Raises
    ------
    InputError
        As :func:`read_c3d` for a file that is missing or not a C3D file.
    """
    from probskin.readers.event_files import events_from_c3d_group

    path = Path(path)
    c3d = _open(path)
    group = c3d["parameters"].get("EVENT")
    rates = c3d["parameters"]["POINT"]["RATE"]["value"] if "RATE" in c3d["parameters"]["POINT"] else []
    if group is None or len(rates) == 0:
        return None
    header = c3d["header"]["points"]
    first, last = int(header["first_frame"]) + 1, int(header["last_frame"]) + 1
    return events_from_c3d_group(group, path.name, first, last, check_rate(float(rates[0]), f"POINT:RATE of {path}"))


#: PROCESSING parameters of the subject measurements Plug-in Gait uses, by what they measure and
#: side, as their names read lower-case without spaces or underscores: Vicon Nexus writes
#: ``RKneeWidth`` and ``Marker Diameter``, Qualisys's CGM2 pipeline ``Knee width right`` and
#: ``Marker diameter``, pyCGM2 ``RightKneeWidth``.
MEASUREMENT_NAMES = {
    ("knee_width_mm", "right"): ("rkneewidth", "rightkneewidth", "kneewidthright"),
    ("knee_width_mm", "left"): ("lkneewidth", "leftkneewidth", "kneewidthleft"),
    ("ankle_width_mm", "right"): ("ranklewidth", "rightanklewidth", "anklewidthright"),
    ("ankle_width_mm", "left"): ("lanklewidth", "leftanklewidth", "anklewidthleft"),
    ("marker_diameter_mm", None): ("markerdiameter",),
}


class Measurements(NamedTuple):
    """The subject measurements of a C3D file's PROCESSING group for one leg, mm.

    Each is None where the file has none, or 0 (what Nexus and QTM write for a width not
    measured). ``names`` maps each found measurement to the parameter it was read from.
    """

    knee_width_mm: float | None
    ankle_width_mm: float | None
    marker_diameter_mm: float | None
    names: dict


def read_c3d_measurements(path: str | os.PathLike, side: str) -> Measurements:
    """Read the knee width, ankle width and marker diameter of one leg from a C3D's PROCESSING group.

    Parameters
    ----------
    path : str or path-like
    side : {"right", "left"}

    Returns
    -------
    Measurements
        All None for a file without a PROCESSING group (or a TRC file's C3D export without one).

    Raises
    ------
    InputError
        As :func:`read_c3d` for a file that is missing or not a C3D file.
    """
    c3d = _open(Path(path))
    group = c3d["parameters"].get("PROCESSING") or {}
    found, names = {}, {}
    for name, entry in group.items():
        if not isinstance(entry, dict) or "value" not in entry:
            continue
        key = name.lower().replace(" ", "").replace("_", "")
        for (what, which), spellings in MEASUREMENT_NAMES.items():
            if key in spellings and which in (None, side) and what not in found:
                try:
                    value = float(np.asarray(entry["value"], dtype=float).ravel()[0])
                except (TypeError, ValueError, IndexError):
                    continue
                if np.isfinite(value) and value > 0:
                    found[what], names[what] = value, name
    return Measurements(found.get("knee_width_mm"), found.get("ankle_width_mm"), found.get("marker_diameter_mm"), names)
