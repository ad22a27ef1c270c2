"""The model file: which leg, which markers are landmarks and clusters, which static postures.

A model file is TOML (see ``DESIGN.md``, section "Model file")::

    side = "right"
    [landmarks]
    lateral_epicondyle = "RLE"
    medial_epicondyle  = "RME"
    lateral_malleolus  = "RLM"
    medial_malleolus   = "RMM"
    greater_trochanter = "RGT"           # or hip_centre = "RHJC"
    [segments]
    thigh = ["RGT", "RLE", "RME", "RTH1", "RTH2", "RTH3"]
    shank = ["RFH", "RTT", "RLM", "RMM", "RSH1", "RSH2"]
    [calibrations]
    extended = "static_extended.trc"
    flexed   = { file = "motion.trc", frames = [1, 40] }

:func:`parse_model` validates the parsed table and is where every rule lives;
:func:`load_model` reads a file and :func:`write_model` writes one back. Calibration files
are resolved relative to the model file's folder but not opened here: calibrating checks
that they exist, where the message can name the file.
"""

from __future__ import annotations

import difflib
import os
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from probskin.conventions import (
    DISTAL_THIGH_LANDMARKS,
    PROXIMAL_THIGH_LANDMARKS,
    SEGMENTS,
    SHANK_LANDMARKS,
    SIDES,
)
from probskin.io.atomic import write_text

#: Keys of the top-level table, in the order they are written. A later ``virtual`` table
#: (points such as a regressed hip joint centre) joins here with its own parser.
TOP_LEVEL_KEYS = ("side", "landmarks", "segments", "calibrations")
LANDMARK_KEYS = DISTAL_THIGH_LANDMARKS + SHANK_LANDMARKS + PROXIMAL_THIGH_LANDMARKS
CALIBRATION_KEYS = ("file", "frames")
MIN_SEGMENT_MARKERS = 3


@dataclass(frozen=True)
class CalibrationSource:
    """Where one static posture is recorded.

    Attributes
    ----------
    name : str
        Posture name, the key in ``[calibrations]``.
    file : Path
        Absolute path of the marker file (TRC or C3D).
    frames : tuple of (int, int) or None
        First and last frame used (1-based frame numbers, inclusive); None for the whole file.
    """

    name: str
    file: Path
    frames: tuple[int, int] | None = None


@dataclass(frozen=True)
class KneeModel:
    """A subject's knee model: side, landmark labels, cluster markers and static postures.

    Build one with :func:`load_model` or :func:`parse_model`, which validate it.

    Attributes
    ----------
    side : {"right", "left"}
    landmarks : Mapping[str, str], read-only
        Landmark name (see :mod:`probskin.conventions`) to marker label.
    segments : Mapping[str, tuple of str], read-only
        ``"thigh"`` and ``"shank"`` to their cluster marker labels.
    calibrations : Mapping[str, CalibrationSource], read-only
        Static postures by name, in file order.
    path : Path or None
        The model file, if read from one; not part of equality.
    """

    side: str
    landmarks: Mapping[str, str]
    segments: Mapping[str, tuple[str, ...]]
    calibrations: Mapping[str, CalibrationSource]
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "landmarks", MappingProxyType(dict(self.landmarks)))
        segments = {name: tuple(labels) for name, labels in self.segments.items()}
        object.__setattr__(self, "segments", MappingProxyType(segments))
        object.__setattr__(self, "calibrations", MappingProxyType(dict(self.calibrations)))

    @property
    def proximal_landmark(self) -> str:
        """``"hip_centre"`` if the model gives one, else ``"greater_trochanter"``."""
        return "hip_centre" if "hip_centre" in self.landmarks else "greater_trochanter"

    @property
    def calibration_names(self) -> tuple[str, ...]:
        """Posture names in file order."""
        return tuple(self.calibrations)

    @property
    def landmark_labels(self) -> dict[str, str]:
        """Landmark name to marker label: the epicondyles, the malleoli, then the proximal one."""
        names = DISTAL_THIGH_LANDMARKS + SHANK_LANDMARKS + (self.proximal_landmark,)
        return {name: self.landmarks[name] for name in names}

    def calibration(self, name: str) -> CalibrationSource:
        """The posture called ``name``.

        Raises
        ------
        ValueError
            If there is none; the message lists the known names and the closest one.
        """
        try:
            return self.calibrations[name]
        except KeyError:
            close = difflib.get_close_matches(name, self.calibration_names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else "."
            raise ValueError(
                f"Expected a calibration of {self.path or 'the model'} "
                f"({', '.join(self.calibration_names)}), got {name!r}{hint}"
            ) from None


class _Fields:
    """Error messages naming the model file and the field."""

    def __init__(self, source: str):
        self.source = source

    def error(self, name: str, expected: str, got: Any, advice: str) -> ValueError:
        return ValueError(f"Expected {name} in {self.source} to be {expected}, got {got}; {advice}.")

    def table(self, data: Any, name: str) -> dict:
        if not isinstance(data, dict):
            raise self.error(name, "a table", _describe(data), f"write it as [{name}]")
        return data

    def keys(self, data: dict, table: str, allowed: tuple[str, ...], required: tuple[str, ...]) -> None:
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"allowed keys are {', '.join(allowed)}."
                raise ValueError(
                    f"Expected only known keys in {table} of {self.source}, got unknown key {key!r}; {hint}"
                )
        for key in required:
            if key not in data:
                name = key if table == "the top level" else f"{table}.{key}"
                raise ValueError(f"Expected {name} in {self.source}, got no such key; add it.")

    def label(self, value: Any, name: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(
                name, "a marker label (a non-empty string)", _describe(value), "give the marker's label"
            )
        return value.strip()


def _describe(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def _parse_side(fields: _Fields, value: Any) -> str:
    if value not in SIDES:
        expected = " or ".join(repr(side) for side in SIDES)
        raise fields.error("side", expected, _describe(value), "say which leg is modelled")
    return value


def _parse_landmarks(fields: _Fields, data: Any) -> dict[str, str]:
    data = fields.table(data, "landmarks")
    fields.keys(data, "landmarks", LANDMARK_KEYS, DISTAL_THIGH_LANDMARKS + SHANK_LANDMARKS)
    proximal = [key for key in PROXIMAL_THIGH_LANDMARKS if key in data]
    if len(proximal) != 1:
        got = "both" if proximal else "neither"
        raise ValueError(
            f"Expected exactly one of landmarks.{PROXIMAL_THIGH_LANDMARKS[0]} and "
            f"landmarks.{PROXIMAL_THIGH_LANDMARKS[1]} in {fields.source}, got {got}; "
            "give the hip joint centre if known, else the greater trochanter."
        )
    return {key: fields.label(data[key], f"landmarks.{key}") for key in LANDMARK_KEYS if key in data}


def _parse_segments(fields: _Fields, data: Any) -> dict[str, tuple[str, ...]]:
    data = fields.table(data, "segments")
    fields.keys(data, "segments", SEGMENTS, SEGMENTS)
    segments = {}
    for segment in SEGMENTS:
        name = f"segments.{segment}"
        labels = data[segment]
        if not isinstance(labels, list):
            raise fields.error(
                name, "a list of marker labels", _describe(labels), 'write it as ["A", "B", "C"]'
            )
        labels = tuple(fields.label(label, name) for label in labels)
        if len(labels) < MIN_SEGMENT_MARKERS:
            raise fields.error(
                name, f"{MIN_SEGMENT_MARKERS} or more markers", len(labels), "add cluster markers"
            )
        duplicate = next((label for k, label in enumerate(labels) if label in labels[:k]), None)
        if duplicate is not None:
            raise fields.error(name, "distinct markers", f"{duplicate!r} twice", "list each marker once")
        segments[segment] = labels
    shared = [label for label in segments["thigh"] if label in segments["shank"]]
    if shared:
        raise ValueError(
            f"Expected segments.thigh and segments.shank in {fields.source} to share no marker, "
            f"got {', '.join(map(repr, shared))} in both; assign each marker to one segment."
        )
    return segments


def _parse_frames(fields: _Fields, value: Any, name: str) -> tuple[int, int]:
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)
        and value[0] <= value[1]
    )
    if not ok:
        raise fields.error(
            name, "[first, last], two positive frame numbers with first <= last", _describe(value),
            "give the 1-based window, e.g. [1, 40]",
        )
    return value[0], value[1]


def _parse_calibration(fields: _Fields, key: str, value: Any, base_dir: Path) -> CalibrationSource:
    name = f"calibrations.{key}"
    frames = None
    if isinstance(value, dict):
        fields.keys(value, name, CALIBRATION_KEYS, ("file",))
        if "frames" in value:
            frames = _parse_frames(fields, value["frames"], f"{name}.frames")
        file, file_name = value["file"], f"{name}.file"
    elif isinstance(value, str):
        file, file_name = value, name
    else:
        raise fields.error(
            name, "a file name or a table { file = ..., frames = [first, last] }", _describe(value),
            "give the static trial's file",
        )
    if not isinstance(file, str) or not file.strip():
        raise fields.error(
            file_name, "a file name (a non-empty string)", _describe(file), "give the static trial's file"
        )
    return CalibrationSource(key, (base_dir / file.strip()).resolve(), frames)


def _parse_calibrations(fields: _Fields, data: Any, base_dir: Path) -> dict[str, CalibrationSource]:
    data = fields.table(data, "calibrations")
    if not data:
        raise fields.error(
            "calibrations", "at least one static posture", "none", 'add e.g. extended = "static.trc"'
        )
    return {key: _parse_calibration(fields, key, value, base_dir) for key, value in data.items()}


def parse_model(data: dict, *, base_dir: Path, source: str) -> KneeModel:
    """Validate a parsed model table and build the model.

    Parameters
    ----------
    data : dict
        The model file's content as parsed by ``tomllib``.
    base_dir : Path
        Folder that relative calibration files are resolved against.
    source : str
        What to call the model in messages, usually its path.

    Returns
    -------
    KneeModel
        With ``path`` None; :func:`load_model` sets it.

    Raises
    ------
    ValueError
        Naming the model and the field: unknown or missing keys, wrong types, a side other
        than right/left, not exactly one proximal landmark, a segment with fewer than three
        markers or a duplicate, a marker in both segments, or a bad frame window.
    """
    fields = _Fields(source)
    if not isinstance(data, dict):
        raise ValueError(
            f"Expected the model in {source} to be a table with keys {', '.join(TOP_LEVEL_KEYS)}, "
            f"got {type(data).__name__}; pass the table that tomllib parsed."
        )
    fields.keys(data, "the top level", TOP_LEVEL_KEYS, TOP_LEVEL_KEYS)
    return KneeModel(
        side=_parse_side(fields, data["side"]),
        landmarks=_parse_landmarks(fields, data["landmarks"]),
        segments=_parse_segments(fields, data["segments"]),
        calibrations=_parse_calibrations(fields, data["calibrations"], Path(base_dir)),
    )


def load_model(path: str | os.PathLike) -> KneeModel:
    """Read and validate a model file.

    Parameters
    ----------
    path : str or path-like
        A TOML model file; calibration files in it are relative to its folder.

    Returns
    -------
    KneeModel

    Raises
    ------
    ValueError
        If the file is missing, unreadable, not valid TOML, or not a valid model
        (see :func:`parse_model`).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Expected a model file at {path}, got no such file; check the path.")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"Expected a readable UTF-8 model file at {path}, got an error ({exc}).") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(
            f"Expected valid TOML in {path}, got a syntax error ({exc}); fix the file."
        ) from None
    model = parse_model(data, base_dir=path.resolve().parent, source=str(path))
    return replace(model, path=path.resolve())


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    escaped = "".join(c if c >= " " and c != "\x7f" else f"\\u{ord(c):04x}" for c in escaped)
    return f'"{escaped}"'


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def _relative_file(file: Path, folder: Path) -> str:
    try:
        return Path(os.path.relpath(file, folder)).as_posix()
    except ValueError:  # another drive on Windows: no relative path exists
        return file.as_posix()


def write_model(path: str | os.PathLike, model: KneeModel) -> None:
    """Write a model file, atomically, that :func:`load_model` reads back as an equal model.

    Calibration files are written relative to the destination's folder where possible,
    with forward slashes.

    Parameters
    ----------
    path : str or path-like
    model : KneeModel
    """
    path = Path(path)
    folder = path.resolve().parent
    lines = [f"side = {_toml_string(model.side)}", "", "[landmarks]"]
    lines += [f"{key} = {_toml_string(label)}" for key, label in model.landmarks.items()]
    lines += ["", "[segments]"]
    lines += [
        f"{segment} = [{', '.join(_toml_string(label) for label in labels)}]"
        for segment, labels in model.segments.items()
    ]
    lines += ["", "[calibrations]"]
    for name, source in model.calibrations.items():
        file = _toml_string(_relative_file(source.file, folder))
        if source.frames is None:
            lines.append(f"{_toml_key(name)} = {file}")
        else:
            first, last = source.frames
            lines.append(f"{_toml_key(name)} = {{ file = {file}, frames = [{first}, {last}] }}")
    write_text(path, "\n".join(lines) + "\n")
