"""OpenSim TRC marker files: read into a :class:`~probskin.readers.trial.MarkerTrial`, and write.

A TRC file is tab-separated text::

    PathFileType  4  (X/Y/Z)  <name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    <values of line 2>
    Frame#  Time  <label 1>  ""  ""  <label 2>  ""  ""  ...
    ""  ""  X1  Y1  Z1  X2  Y2  Z2  ...
    <blank line>
    <frame>  <time>  <x1>  <y1>  <z1>  <x2>  ...

Positions are in the header's units (mm, cm or m, or spelled out: ``millimeters``) and become
metres; an empty field or NaN is a gap. Time is derived from the frame numbers and ``DataRate``
(the Time column is often rounded, e.g. to 1 ms), starting at the first row's Time value.

The reader accepts what OpenSim's TRC adapter accepts, and what lab systems write beyond it:
runs of tabs or spaces between the header's keys and values, padding around fields, trailing
separators, counts written as floats (``100.0``), marker names with spaces. Where the file
says more than OpenSim would take, the trial's ``notes`` say what was done: coordinate columns
after the last labelled marker (unlabelled markers, as Motion Analysis Cortex exports them)
are ignored, and a missing or contradicting ``NumFrames`` or ``NumMarkers`` is taken from the
data. A file with fewer rows than ``NumFrames`` is refused as truncated.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from probskin.conventions import spelled_unit, units_per_metre
from probskin.errors import InputError
from probskin.messages import short_number, shown
from probskin.readers.files import check_regular_file
from probskin.readers.trial import MAX_FRAME_NUMBER, MarkerTrial, check_rate
from probskin.storage.atomic import atomic_path

#: Decimals written per unit: a resolution of 1e-12 m, far below any lab's accuracy.
_DECIMALS = {"mm": 9, "cm": 10, "m": 12}
_N_HEADER_LINES = 5
_AXES = "XYZ"


def _read_lines(path: Path) -> list[str]:
    check_regular_file(path, "a TRC file", "give the trial's file")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise InputError(
            f"Expected a readable TRC file at {path}, got an error ({err.strerror}); check the file's permissions."
        ) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    nul = text.find("\x00")
    if nul >= 0:  # no text format holds NUL bytes: a UTF-16 export, or a file overwritten with zeros
        line = text.count("\n", 0, nul) + 1
        raise InputError(
            f"Expected a text TRC file at {path}, got a file that holds NUL bytes (the first at line {line}); "
            "the file is binary or damaged (a UTF-16 export, or zeros from an interrupted copy), export it again "
            "as UTF-8 or ASCII text."
        )
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(f"Expected a TRC file at {path}, got an empty file; re-export the trial.")
    return lines


def _header(path: Path, lines: list[str]) -> dict[str, str]:
    """The keys of line 2 with the values of line 3.

    Keys and values are split at runs of tabs and spaces, as OpenSim does; when the two lines
    then hold different numbers of items (a value left empty between two tabs), they are
    paired by tab position instead.
    """
    first = lines[0].split()
    if not first or first[0] != "PathFileType":
        raise InputError(
            f"Expected line 1 of {path} to start with 'PathFileType', got {lines[0][:40]!r}; "
            "the file is not a TRC file, export the trial as TRC or C3D."
        )
    if len(lines) < _N_HEADER_LINES:
        raise InputError(
            f"Expected {_N_HEADER_LINES} header lines in {path}, got {len(lines)}; "
            "the file is not a complete TRC file, re-export it."
        )
    keys, values = lines[1].split(), lines[2].split()
    if len(keys) != len(values):
        keys = [k.strip() for k in lines[1].split("\t")]
        values = [v.strip() for v in lines[2].split("\t")]
    return {k: v for k, v in zip(keys, values) if k}


def _header_value(path: Path, header: dict[str, str], key: str) -> str:
    value = header.get(key, "")
    if not value:
        raise InputError(
            f"Expected a {key} field on lines 2-3 of {path}, got none; add it to the header."
        )
    return value


def _rate(path: Path, header: dict[str, str]) -> float:
    text = _header_value(path, header, "DataRate")
    value = _to_float(text)
    if value is None or not value > 0:
        raise InputError(
            f"Expected DataRate on line 3 of {path} to be a positive number (Hz), got {shown(text)}; "
            "correct the header."
        )
    return check_rate(value, f"DataRate on line 3 of {path}")


def _count(path: Path, header: dict[str, str], key: str, minimum: int) -> int | None:
    """The count under ``key`` (``"100"`` or ``"100.0"``), or None when the header has none."""
    text = header.get(key, "")
    if not text:
        return None
    value = _to_float(text)
    if value is None or not (value >= minimum and value == int(value)):
        raise InputError(
            f"Expected {key} on line 3 of {path} to be an integer of at least {minimum}, "
            f"got {shown(text)}; correct the header."
        )
    return int(value)  # a count of 1e300 is shown as such (short_number) where messages name it


def _labels(path: Path, line: str, announced: int | None) -> list[str]:
    """Marker labels of line 4: one at the start of each X/Y/Z triplet of columns.

    A line whose labels do not sit on the triplets (single tabs between them) is read as
    OpenSim reads it, one label per non-empty field, when NumMarkers confirms the count.
    """
    fields = [f.strip() for f in line.split("\t")]
    if fields[:2] != ["Frame#", "Time"]:
        raise InputError(
            f"Expected line 4 of {path} to start with 'Frame#' and 'Time', got {fields[:2]}; "
            "the marker-label line is missing or malformed."
        )
    rest = fields[2:]
    if any(f for k, f in enumerate(rest) if k % 3):
        labels = [f for f in rest if f]
        if announced != len(labels):
            count = "no NumMarkers" if announced is None else f"NumMarkers {short_number(announced)}"
            raise InputError(
                f"Expected marker labels in columns 3, 6, 9, ... of line 4 of {path} (one per X/Y/Z triplet), "
                f"got labels between them and {count} for {len(labels)} labels; "
                "align the labels with their columns."
            )
        return labels
    labels = rest[0::3]
    while labels and not labels[-1]:
        labels.pop()
    for k, label in enumerate(labels):
        if not label:
            raise InputError(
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


def _not_a_number(path: Path, lineno: int, column: int, what: str, text: str, advice: str) -> InputError:
    return InputError(
        f"Expected a number for {what} at line {lineno}, column {column} of {path}, got {shown(text)}; {advice}."
    )


def _parse_row(path: Path, lineno: int, fields: list[str], labels: list[str]):
    frame_text, time_text = fields[0].strip(), fields[1].strip()
    frame = _to_float(frame_text)
    if frame is None or not math.isfinite(frame) or frame != int(frame):
        raise InputError(
            f"Expected an integer frame number at line {lineno}, column 1 of {path}, "
            f"got {shown(frame_text)}; renumber the frames."
        )
    if not 0 <= frame <= MAX_FRAME_NUMBER:
        raise InputError(
            f"Expected a frame number between 0 and {MAX_FRAME_NUMBER} at line {lineno}, column 1 of {path}, "
            f"got {shown(frame_text)}; renumber the frames."
        )
    time = _to_float(time_text)
    if time is None or math.isnan(time):
        raise _not_a_number(path, lineno, 2, "Time", time_text, "fix the value")
    coords = [f.strip() for f in fields[2 : 2 + 3 * len(labels)]]
    xyz = [_to_float(text) if text else math.nan for text in coords]
    for k, value in enumerate(xyz):
        if value is None:
            what = f"marker {shown(labels[k // 3])} {_AXES[k % 3]}"
            advice = "fix it or leave the field empty for a gap"
            raise _not_a_number(path, lineno, 3 + k, what, coords[k], advice)
    return int(frame), time, xyz


def _unlabelled(path: Path, lineno: int, fields: list[str], first_column: int) -> int:
    """How many unlabelled markers a row holds after its labelled columns (0 if none).

    Fields there must be numbers or empty; trailing empty fields are separators, not data.
    """
    extra = [f.strip() for f in fields]
    while extra and not extra[-1]:
        extra.pop()
    for k, text in enumerate(extra):
        if text and _to_float(text) is None:
            raise _not_a_number(
                path, lineno, first_column + k, "an unlabelled marker's coordinate", text,
                "fix it or remove the columns after the last labelled marker",
            )
    return -(-len(extra) // 3)


def _decimals(text: str) -> int:
    return len(text.split(".")[1]) if "." in text and "e" not in text.lower() else 0


def _check_time(path: Path, times: list[float], time_texts: list[str], frames: np.ndarray, rate: float,
                first_line: int) -> None:
    """The Time column must increase and agree with the frame numbers and DataRate.

    It may be rounded: the tolerance is half a frame plus half its last written decimal.
    """
    t = np.asarray(times)
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(
            f"Expected increasing times in the Time column of {path}, got {shown(time_texts[i])} at line "
            f"{first_line + i} after {shown(time_texts[i - 1])}; correct the Time column."
        )
    derived = (frames - frames[0]) / rate + t[0]
    tolerance = 0.5 / rate + 0.5 * 10.0 ** -max(_decimals(text) for text in time_texts)
    off = np.abs(derived - t)
    worst = int(np.argmax(off))
    if off[worst] > tolerance:
        raise InputError(
            f"Expected the Time column of {path} to advance by 1/DataRate ({1 / rate:.6g} s) per frame, got "
            f"{shown(time_texts[worst])} at line {first_line + worst}, where frame {frames[worst]} at {rate:g} Hz "
            f"gives {derived[worst]:.6g} s; correct DataRate or the Time column."
        )


def read_trc(path: str | os.PathLike) -> MarkerTrial:
    """Read an OpenSim TRC marker file.

    Parameters
    ----------
    path : str or path-like
        A TRC file, as OpenSim writes it.

    Returns
    -------
    MarkerTrial
        Positions in metres, shape (n_frames, n_markers, 3), NaN in all three coordinates
        of a marker in a frame where any of them is missing. Frame numbers as in the file;
        ``time_s = (frame - first_frame) / DataRate + t0`` with t0 the first row's Time.
        ``notes`` say what was taken from the data rather than the header, and how many
        unlabelled markers were ignored.

    Raises
    ------
    InputError
        If the file is missing, not a regular file, empty, not a TRC file, has unsupported
        units, an implausible DataRate, labels that are missing or misaligned, non-numeric
        values, short rows, frame numbers that are negative, huge or not consecutive, a Time
        column that does not increase or disagrees with DataRate, or fewer rows than
        NumFrames (a truncated file).
    """
    path = Path(path)
    lines = _read_lines(path)
    header = _header(path, lines)
    rate = _rate(path, header)
    n_announced = _count(path, header, "NumFrames", 1)
    markers_announced = _count(path, header, "NumMarkers", 0)
    units = _header_value(path, header, "Units")
    spelled = spelled_unit(units)
    per_m = units_per_metre(spelled or units, f"the Units field on line 3 of {path}")
    labels = _labels(path, lines[3], markers_announced)
    n_markers = len(labels)
    if n_markers == 0:
        raise InputError(
            f"Expected marker labels on line 4 of {path}, got none; the file holds only unlabelled markers, "
            "label them in the capture software and export again."
        )
    notes = [] if spelled is None else [f"{path} gives its Units as {shown(units)}; read as {spelled}"]
    if markers_announced is None:
        notes.append(f"{path} has no NumMarkers on line 3; read the {n_markers} markers labelled on line 4")
    elif markers_announced != n_markers:
        notes.append(
            f"{path} announces {short_number(markers_announced)} markers (NumMarkers on line 3) but labels {n_markers} on "
            f"line 4; read the {n_markers} labelled markers"
        )

    n_fields = 2 + 3 * n_markers
    first_data = _N_HEADER_LINES
    while first_data < len(lines) and not lines[first_data].strip():
        first_data += 1
    frames, times, time_texts, rows = [], [], [], []
    most_unlabelled, rows_unlabelled = 0, 0
    for lineno, line in enumerate(lines[first_data:], start=first_data + 1):
        fields = line.split("\t")
        if len(fields) < n_fields:
            while fields and not fields[-1].strip():
                fields.pop()
            raise InputError(
                f"Expected {n_fields} tab-separated fields (frame, time, 3 per marker) at line "
                f"{lineno} of {path}, got {len(fields)}; the row is short (a file cut in mid-row, or a "
                "field lost), fix the row or re-export the file."
            )
        frame, time, xyz = _parse_row(path, lineno, fields, labels)
        if frames and frame != frames[-1] + 1:
            raise InputError(
                f"Expected frame number {frames[-1] + 1} at line {lineno} of {path}, got {frame}; "
                "frames must be consecutive."
            )
        unlabelled = _unlabelled(path, lineno, fields[n_fields:], n_fields + 1)
        most_unlabelled = max(most_unlabelled, unlabelled)
        rows_unlabelled += unlabelled > 0
        frames.append(frame)
        times.append(time)
        time_texts.append(fields[1].strip())
        rows.append(xyz)

    if not rows:
        raise InputError(f"Expected data rows after the header of {path}, got none; re-export the trial.")
    if n_announced is None:
        notes.append(f"{path} has no NumFrames on line 3; read its {len(rows)} data rows")
    elif len(rows) < n_announced:
        raise InputError(
            f"Expected {short_number(n_announced)} data rows in {path} (NumFrames on line 3), got {len(rows)}; "
            "the file looks truncated, re-export it."
        )
    elif len(rows) > n_announced:
        notes.append(
            f"{path} announces {short_number(n_announced)} frames (NumFrames on line 3) but holds {len(rows)} complete rows; "
            f"read all {len(rows)}"
        )
    if most_unlabelled:
        notes.append(
            f"{path}: ignored up to {most_unlabelled} unlabelled marker(s) per row in {rows_unlabelled} of "
            f"{len(rows)} rows (coordinate columns from {n_fields + 1} on, after the {n_markers} labelled "
            "markers; line 4 names none of them); label them in the capture software to use them"
        )
    frame_numbers = np.array(frames, dtype=np.int64)
    _check_time(path, times, time_texts, frame_numbers, rate, first_data + 1)

    positions = np.array(rows, dtype=float).reshape(len(rows), n_markers, 3) / per_m
    positions[np.isnan(positions).any(axis=-1)] = np.nan
    time_s = (frame_numbers - frames[0]) / rate + times[0]
    return MarkerTrial(tuple(labels), rate, positions, time_s, frame_numbers, str(path), tuple(notes))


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
    InputError
        If ``units`` is not one of the accepted units, the trial has no frames, or a label
        has surrounding whitespace, a tab or a line break (it would not read back).

    Examples
    --------
    Twenty frames of a simulated trial written in millimetres and read back.

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import probskin
    >>> from probskin.readers.trc import write_trc
    >>> from probskin.simulate import example_subject
    >>> tmp = tempfile.TemporaryDirectory()
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> short = probskin.read_markers(subject / "flexion_4s.trc").window(41, 60)
    >>> path = Path(tmp.name) / "short.trc"
    >>> write_trc(path, short, units="mm")
    >>> path.read_text().splitlines()[2].split()  # rate, camera rate, frames, markers, units, ...
    ['50', '50', '20', '10', 'mm', '50', '41', '20']
    >>> back = probskin.read_markers(path)
    >>> back.labels == short.labels, back.frame_numbers[[0, -1]].tolist()
    (True, [41, 60])
    >>> bool(np.allclose(back.positions_m, short.positions_m, rtol=0, atol=1e-9))
    True
    >>> tmp.cleanup()
    """
    path = Path(path)
    per_m = units_per_metre(units, "the units argument of write_trc")
    units = units.strip().lower()
    decimals = _DECIMALS[units]
    n = trial.n_frames
    if n == 0:
        raise InputError(f"Expected a trial with at least one frame to write to {path}, got none.")
    for label in trial.labels:
        if not label or label != label.strip() or any(c in label for c in "\t\n\r"):
            raise InputError(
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
