"""OpenSim TRC marker files: read into a :class:`~probskin.io.markers.MarkerTrial`, and write.

A TRC file is tab-separated text::

    PathFileType  4  (X/Y/Z)  <name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    <values of line 2>
    Frame#  Time  <label 1>  ""  ""  <label 2>  ""  ""  ...
    ""  ""  X1  Y1  Z1  X2  Y2  Z2  ...
    <blank line>
    <frame>  <time>  <x1>  <y1>  <z1>  <x2>  ...

Positions are in the header's units (mm, cm or m) and become metres; an empty field or NaN
is a gap. Time is derived from the frame numbers and ``DataRate`` (the Time column is often
rounded, e.g. to 1 ms), starting at the first row's Time value.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from probskin.conventions import units_per_metre
from probskin.io.atomic import atomic_path
from probskin.io.markers import MarkerTrial

#: Decimals written per unit: a resolution of 1e-12 m, far below any lab's accuracy.
_DECIMALS = {"mm": 9, "cm": 10, "m": 12}
_N_HEADER_LINES = 5
_AXES = "XYZ"


def _read_lines(path: Path) -> list[str]:
    if path.is_dir():
        raise ValueError(f"Expected a TRC file at {path}, got a folder; give the trial's file.")
    if not path.is_file():
        raise ValueError(f"Expected a TRC file at {path}, got no such file; check the path.")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ValueError(
            f"Expected a readable TRC file at {path}, got an error ({err.strerror}); check the file's permissions."
        ) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise ValueError(f"Expected a TRC file at {path}, got an empty file; re-export the trial.")
    return lines


def _header(path: Path, lines: list[str]) -> dict[str, str]:
    if not lines[0].startswith("PathFileType"):
        raise ValueError(
            f"Expected line 1 of {path} to start with 'PathFileType', got {lines[0][:40]!r}; "
            "the file is not a TRC file, export the trial as TRC or C3D."
        )
    if len(lines) < _N_HEADER_LINES:
        raise ValueError(
            f"Expected {_N_HEADER_LINES} header lines in {path}, got {len(lines)}; "
            "the file is not a complete TRC file, re-export it."
        )
    keys = [k.strip() for k in lines[1].split("\t")]
    values = [v.strip() for v in lines[2].split("\t")]
    return {k: v for k, v in zip(keys, values) if k}


def _header_value(path: Path, header: dict[str, str], key: str) -> str:
    value = header.get(key, "")
    if not value:
        raise ValueError(
            f"Expected a {key} field on lines 2-3 of {path}, got none; add it to the header."
        )
    return value


def _rate(path: Path, header: dict[str, str]) -> float:
    text = _header_value(path, header, "DataRate")
    value = _to_float(text)
    if value is None or not value > 0:
        raise ValueError(
            f"Expected DataRate on line 3 of {path} to be a positive number (Hz), got {text!r}; "
            "correct the header."
        )
    return value


def _count(path: Path, header: dict[str, str], key: str, minimum: int) -> int:
    text = _header_value(path, header, key)
    value = _to_float(text)
    if value is None or not (value >= minimum and value == int(value)):
        raise ValueError(
            f"Expected {key} on line 3 of {path} to be an integer of at least {minimum}, "
            f"got {text!r}; correct the header."
        )
    return int(value)


def _labels(path: Path, line: str) -> list[str]:
    fields = [f.strip() for f in line.split("\t")]
    if fields[:2] != ["Frame#", "Time"]:
        raise ValueError(
            f"Expected line 4 of {path} to start with 'Frame#' and 'Time', got {fields[:2]}; "
            "the marker-label line is missing or malformed."
        )
    labels = fields[2::3]
    while labels and not labels[-1]:
        labels.pop()
    for k, label in enumerate(labels):
        if not label:
            raise ValueError(
                f"Expected a marker label in column {3 + 3 * k} of line 4 of {path}, "
                "got an empty field; name the marker."
            )
    return labels


def _to_float(text: str) -> float | None:
    """The number in ``text`` (NaN allowed), or None if it is not a number or is infinite."""
    try:
        value = float(text)
    except ValueError:
        return None
    return None if math.isinf(value) else value


def _not_a_number(path: Path, lineno: int, column: int, what: str, text: str, advice: str) -> ValueError:
    return ValueError(
        f"Expected a number for {what} at line {lineno}, column {column} of {path}, got {text!r}; {advice}."
    )


def _parse_row(path: Path, lineno: int, fields: list[str], labels: list[str]):
    frame_text, time_text = fields[0].strip(), fields[1].strip()
    frame = _to_float(frame_text)
    if frame is None or not math.isfinite(frame) or frame != int(frame):
        raise ValueError(
            f"Expected an integer frame number at line {lineno}, column 1 of {path}, "
            f"got {frame_text!r}; renumber the frames."
        )
    time = _to_float(time_text)
    if time is None or math.isnan(time):
        raise _not_a_number(path, lineno, 2, "Time", time_text, "fix the value")
    coords = [f.strip() for f in fields[2 : 2 + 3 * len(labels)]]
    xyz = [_to_float(text) if text else math.nan for text in coords]
    for k, value in enumerate(xyz):
        if value is None:
            what = f"marker {labels[k // 3]!r} {_AXES[k % 3]}"
            advice = "fix it or leave the field empty for a gap"
            raise _not_a_number(path, lineno, 3 + k, what, coords[k], advice)
    return int(frame), time, xyz


def read_trc(path: str | os.PathLike) -> MarkerTrial:
    """Read an OpenSim TRC marker file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    MarkerTrial
        Positions in metres, shape (n_frames, n_markers, 3), NaN in all three coordinates
        of a marker in a frame where any of them is missing. Frame numbers as in the file;
        ``time_s = (frame - first_frame) / DataRate + t0`` with t0 the first row's Time.

    Raises
    ------
    ValueError
        If the file is missing, empty, not a TRC file, has unsupported units, a header that
        disagrees with the labels or the data, non-numeric values or rows of the wrong length.
    """
    path = Path(path)
    lines = _read_lines(path)
    header = _header(path, lines)
    rate = _rate(path, header)
    n_frames = _count(path, header, "NumFrames", 1)
    n_markers = _count(path, header, "NumMarkers", 0)
    per_m = units_per_metre(_header_value(path, header, "Units"), f"the Units field on line 3 of {path}")
    labels = _labels(path, lines[3])
    if len(labels) != n_markers:
        raise ValueError(
            f"Expected {n_markers} marker labels on line 4 of {path} (NumMarkers on line 3), "
            f"got {len(labels)}; correct NumMarkers or the labels."
        )

    n_fields = 2 + 3 * n_markers
    first_data = _N_HEADER_LINES
    while first_data < len(lines) and not lines[first_data].strip():
        first_data += 1
    frames, times, rows = [], [], []
    for lineno, line in enumerate(lines[first_data:], start=first_data + 1):
        fields = line.split("\t")
        if len(fields) < n_fields or any(f.strip() for f in fields[n_fields:]):
            raise ValueError(
                f"Expected {n_fields} tab-separated fields (frame, time, 3 per marker) at line "
                f"{lineno} of {path}, got {len(fields)}; fix the row."
            )
        frame, time, xyz = _parse_row(path, lineno, fields, labels)
        if frames and frame != frames[-1] + 1:
            raise ValueError(
                f"Expected frame number {frames[-1] + 1} at line {lineno} of {path}, got {frame}; "
                "frames must be consecutive."
            )
        frames.append(frame)
        times.append(time)
        rows.append(xyz)

    if len(rows) < n_frames:
        raise ValueError(
            f"Expected {n_frames} data rows in {path} (NumFrames on line 3), got {len(rows)}; "
            "the file looks truncated, re-export it."
        )
    if len(rows) > n_frames:
        raise ValueError(
            f"Expected {n_frames} data rows in {path} (NumFrames on line 3), got {len(rows)}; "
            "correct NumFrames."
        )

    positions = np.array(rows, dtype=float).reshape(len(rows), n_markers, 3) / per_m
    positions[np.isnan(positions).any(axis=-1)] = np.nan
    frame_numbers = np.array(frames, dtype=int)
    time_s = (frame_numbers - frames[0]) / rate + times[0]
    return MarkerTrial(tuple(labels), rate, positions, time_s, frame_numbers, str(path))


def _format_number(value: float) -> str:
    """Shortest text that reads back as ``value`` (e.g. ``60`` or ``59.94``)."""
    return np.format_float_positional(value, trim="-")


def write_trc(path: str | os.PathLike, trial: MarkerTrial, units: str = "mm") -> None:
    """Write a trial as an OpenSim TRC file, atomically.

    Parameters
    ----------
    path : str or path-like
    trial : MarkerTrial
    units : {"mm", "cm", "m"}
        Units of the written positions. Positions are written with a resolution of 1e-12 m;
        gaps (any non-finite coordinate) as empty fields.

    Raises
    ------
    ValueError
        If ``units`` is not one of the accepted units, the trial has no frames, or a label
        has surrounding whitespace, a tab or a line break (it would not read back).
    """
    path = Path(path)
    per_m = units_per_metre(units, "the units argument of write_trc")
    units = units.strip().lower()
    decimals = _DECIMALS[units]
    n = trial.n_frames
    if n == 0:
        raise ValueError(f"Expected a trial with at least one frame to write to {path}, got none.")
    for label in trial.labels:
        if not label or label != label.strip() or any(c in label for c in "\t\n\r"):
            raise ValueError(
                f"Expected marker labels without surrounding whitespace, tabs or line breaks "
                f"to write to {path}, got {label!r}; rename the marker."
            )
    first = int(trial.frame_numbers[0])
    rate = _format_number(trial.rate_hz)
    out = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{rate}\t{rate}\t{n}\t{trial.n_markers}\t{units}\t{rate}\t{first}\t{n}",
        "Frame#\tTime\t" + "".join(f"{label}\t\t\t" for label in trial.labels),
        "\t\t" + "".join(f"X{k}\tY{k}\tZ{k}\t" for k in range(1, trial.n_markers + 1)),
        "",
    ]
    scaled = trial.positions_m * per_m
    gap = ~np.isfinite(scaled).all(axis=-1)
    for i in range(n):
        cells = [
            "\t\t" if gap[i, j] else "\t".join(f"{v:.{decimals}f}" for v in scaled[i, j])
            for j in range(trial.n_markers)
        ]
        out.append(f"{trial.frame_numbers[i]}\t{trial.time_s[i]:.9f}\t" + "".join(c + "\t" for c in cells))
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(out) + "\n", encoding="utf-8")
