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
    [virtual.RHJC]                       # optional: points computed per frame from markers
    method = "harrington2007"            # or "bell1990"
    right_asis = "RASI"
    left_asis  = "LASI"
    sacrum     = "SACR"                  # or right_psis = ..., left_psis = ...
    [virtual.KNEE_MID]
    midpoint = ["RLE", "RME"]
    [virtual.ALIAS]
    marker = "RLE"                       # Plug-in Gait's chord, mirror and KAD points too
    [events]                             # optional: markers that find foot strikes and offs
    heel   = "RHEE"
    toe    = "RTOE"
    pelvis = "SACR"                      # or ["RPSI", "LPSI"] (their mean)

:func:`parse_model` validates the parsed table and is where every rule lives (the ``[virtual]``
tables' in :mod:`probskin.config.model_virtual`);
:func:`load_model` reads a file and :func:`write_model` writes one back. Calibration files
are resolved relative to the model file's folder but not opened here: calibrating checks
that they exist, where the message can name the file.
"""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from probskin.config.model_virtual import (  # noqa: F401 (re-exported)
    REGRESSION_KEYS,
    VIRTUAL_KEYS,
    VIRTUAL_KIND_KEYS,
    VIRTUAL_METHODS,
    VirtualPoint,
    parse_virtual,
    virtual_lines,
)
from probskin.config.tomlfile import Fields, clip, describe, first_repeat, read_toml, shown
from probskin.config.tomlfile import toml_key as _toml_key
from probskin.config.tomlfile import toml_string as _toml_string
from probskin.conventions import (DISTAL_THIGH_LANDMARKS, FLEXION_AXIS_METHODS, PROXIMAL_THIGH_LANDMARKS, SEGMENTS,
                                  SHANK_LANDMARKS, SIDES)
from probskin.errors import InputError
from probskin.frozen import FrozenDict
from probskin.storage.atomic import write_text

#: Keys of the top-level table, in the order they are written; all but ``virtual`` required.
TOP_LEVEL_KEYS = ("side", "landmarks", "segments", "calibrations", "virtual", "landmark_sd_mm", "flexion_axis",
                  "events", "functional", "lowpass_hz")
REQUIRED_TOP_LEVEL_KEYS = TOP_LEVEL_KEYS[:4]
LANDMARK_KEYS = DISTAL_THIGH_LANDMARKS + SHANK_LANDMARKS + PROXIMAL_THIGH_LANDMARKS
CALIBRATION_KEYS = ("file", "frames")
#: Keys of a ``flexion_axis`` table: a calibration's, and how the correction is found.
FLEXION_AXIS_KEYS = (*CALIBRATION_KEYS, "method")
#: ``flexion_axis`` of a model whose flexion axis is the landmarks' (the default).
ANATOMICAL_AXIS = "anatomical"
#: Keys of the ``[functional]`` table: functional trials recorded with the session's markers.
FUNCTIONAL_KEYS = ("knee", "hip")
MIN_SEGMENT_MARKERS = 3

#: Keys of the ``[events]`` table, all required: the model side's heel and toe markers and the
#: pelvis marker(s) the foot is measured against (:mod:`probskin.quantities.events`).
EVENT_MARKER_KEYS = ("heel", "toe", "pelvis")


@dataclass(frozen=True)
class EventMarkers:
    """The markers that find the model side's gait events (Zeni et al. 2008).

    Attributes
    ----------
    heel, toe : str
        Marker labels on the model side's foot.
    pelvis : tuple of str
        One or more pelvis markers (a sacrum, or both PSIS), averaged per frame.
    """

    heel: str
    toe: str
    pelvis: tuple[str, ...]

    def __post_init__(self):
        object.__setattr__(self, "pelvis", tuple(self.pelvis))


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
class FlexionAxisSource(CalibrationSource):
    """The trial the flexion axis is corrected on, and how.

    Attributes
    ----------
    name, file, frames
        As :class:`CalibrationSource` (``name`` is ``"flexion_axis"``).
    method : {"rivest", "sara"}
        ``"rivest"`` (the default): the tilt fitted to adduction's cross-talk on the trial;
        ``"sara"``: the functional axis of a flexion-extension trial (:mod:`probskin.kinematics.axis`).
    """

    method: str = FLEXION_AXIS_METHODS[0]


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
    virtual : Mapping[str, VirtualPoint], read-only
        Virtual points by name, in file order (each may use the earlier ones); empty if the
        file has no ``[virtual]`` table.
    landmark_sd_mm : Mapping[str, float], read-only
        Palpation error SD per coordinate (mm) of landmarks whose uncertainty differs from the
        literature defaults of :mod:`probskin.inference.discrepancy` (``[landmark_sd_mm]``;
        0 for a landmark known exactly); empty if the file has none.
    flexion_axis : FlexionAxisSource or None
        The trial (file, optionally a window) on which calibrating finds a correction of the
        flexion axis (:mod:`probskin.kinematics.axis`), and its method (a plain
        :class:`CalibrationSource` given here becomes one with the default method); None
        (``flexion_axis = "anatomical"``, the default) for the landmarks' axis.
    events : EventMarkers or None
        The heel, toe and pelvis markers that detect gait events (``[events]``); None if the
        file has none.
    functional : Mapping[str, CalibrationSource], read-only
        Functional trials recorded with the same markers (``[functional]``: ``knee``, a
        flexion-extension; ``hip``, a hip star arc), each a file or a window of one; evidence
        on the landmark offsets when sampling (:mod:`probskin.inference.evidence`). Empty if the
        file has none.
    lowpass_hz : float or None
        The cut-off (Hz) at which :func:`probskin.calibration.read_trial` low-pass filters the
        motion trials' markers (``lowpass_hz``; :mod:`probskin.readers.lowpass`); None (the default)
        for no filter.
    path : Path or None
        The model file, if read from one; not part of equality.
    """

    side: str
    landmarks: Mapping[str, str]
    segments: Mapping[str, tuple[str, ...]]
    calibrations: Mapping[str, CalibrationSource]
    virtual: Mapping[str, VirtualPoint] = field(default_factory=dict)
    landmark_sd_mm: Mapping[str, float] = field(default_factory=dict)
    flexion_axis: FlexionAxisSource | None = None
    events: EventMarkers | None = None
    functional: Mapping[str, CalibrationSource] = field(default_factory=dict)
    lowpass_hz: float | None = None
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "landmarks", FrozenDict(dict(self.landmarks)))
        segments = {name: tuple(labels) for name, labels in self.segments.items()}
        object.__setattr__(self, "segments", FrozenDict(segments))
        object.__setattr__(self, "calibrations", FrozenDict(dict(self.calibrations)))
        object.__setattr__(self, "virtual", FrozenDict(dict(self.virtual)))
        object.__setattr__(self, "landmark_sd_mm", FrozenDict(dict(self.landmark_sd_mm)))
        object.__setattr__(self, "functional", FrozenDict(dict(self.functional)))
        axis = self.flexion_axis
        if axis is not None and not isinstance(axis, FlexionAxisSource):  # a plain trial: the default method
            object.__setattr__(self, "flexion_axis", FlexionAxisSource(axis.name, axis.file, axis.frames))

    @property
    def proximal_landmark(self) -> str:
        """``"hip_centre"`` if the model gives one, else ``"greater_trochanter"``."""
        return "hip_centre" if "hip_centre" in self.landmarks else "greater_trochanter"

    @property
    def calibration_names(self) -> tuple[str, ...]:
        """Posture names in file order."""
        return tuple(self.calibrations)

    @property
    def cluster_labels(self) -> tuple[str, ...]:
        """The cluster markers' labels, thigh then shank."""
        return tuple(label for segment in SEGMENTS for label in self.segments[segment])

    @property
    def landmark_labels(self) -> dict[str, str]:
        """Landmark name to marker label: the epicondyles, the malleoli, then the proximal one."""
        names = DISTAL_THIGH_LANDMARKS + SHANK_LANDMARKS + (self.proximal_landmark,)
        return {name: self.landmarks[name] for name in names}

    def calibration(self, name: str) -> CalibrationSource:
        """The posture called ``name``.

        Raises
        ------
        InputError
            If there is none; the message lists the known names and the closest one.
        """
        try:
            return self.calibrations[name]
        except KeyError:
            close = difflib.get_close_matches(name, self.calibration_names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else "."
            raise InputError(
                f"Expected a calibration of {self.path or 'the model'} "
                f"({_listed(self.calibration_names)}), got {shown(name)}{hint}"
            ) from None


def _listed(items, show=str, most: int = 5) -> str:
    """Up to ``most`` items joined by commas, then how many more: messages stay one short line."""
    items = list(items)
    text = ", ".join(clip(show(item)) for item in items[:most])
    return text + (f" and {len(items) - most} more" if len(items) > most else "")


#: The longest marker label read: C3D labels hold at most 255 characters, real ones under 40.
MAX_LABEL_CHARS = 255


class _Fields(Fields):
    """Error messages naming the model file and the field."""

    def label(self, value: Any, name: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(
                name, "a marker label (a non-empty string)", describe(value), "give the marker's label"
            )
        if len(value.strip()) > MAX_LABEL_CHARS:
            raise self.error(name, f"a marker label of at most {MAX_LABEL_CHARS} characters", describe(value),
                             "give the marker's label as the trial spells it")
        return value.strip()


def _parse_side(fields: _Fields, value: Any) -> str:
    if value not in SIDES:
        expected = " or ".join(repr(side) for side in SIDES)
        raise fields.error("side", expected, describe(value), "say which leg is modelled")
    return value


def _parse_landmark_sd(fields: _Fields, data: Any) -> dict[str, float]:
    data = fields.table(data, "landmark_sd_mm")
    fields.keys(data, "landmark_sd_mm", LANDMARK_KEYS)
    out = {}
    for key, value in data.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise fields.error(f"landmark_sd_mm.{key}", "a non-negative number of mm", describe(value),
                               "give the palpation SD per coordinate in mm")
        out[key] = float(value)
    return out


def _parse_landmarks(fields: _Fields, data: Any) -> dict[str, str]:
    data = fields.table(data, "landmarks")
    fields.keys(data, "landmarks", LANDMARK_KEYS, DISTAL_THIGH_LANDMARKS + SHANK_LANDMARKS)
    proximal = [key for key in PROXIMAL_THIGH_LANDMARKS if key in data]
    if len(proximal) != 1:
        got = "both" if proximal else "neither"
        raise InputError(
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
                name, "a list of marker labels", describe(labels), 'write it as ["A", "B", "C"]'
            )
        labels = tuple(fields.label(label, name) for label in labels)
        if len(labels) < MIN_SEGMENT_MARKERS:
            raise fields.error(
                name, f"{MIN_SEGMENT_MARKERS} or more markers", len(labels), "add cluster markers"
            )
        duplicate = first_repeat(labels)
        if duplicate is not None:
            raise fields.error(name, "distinct markers", f"{shown(duplicate)} twice", "list each marker once")
        segments[segment] = labels
    shank = set(segments["shank"])
    shared = [label for label in segments["thigh"] if label in shank]
    if shared:
        raise InputError(
            f"Expected segments.thigh and segments.shank in {fields.source} to share no marker, "
            f"got {_listed(shared, repr)} in both; assign each marker to one segment."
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
            name, "[first, last], two positive frame numbers with first <= last", describe(value),
            "give the 1-based window, e.g. [1, 40]",
        )
    return value[0], value[1]


def _parse_calibration(
    fields: _Fields, key: str, value: Any, base_dir: Path, name: str = "", keys: tuple[str, ...] = CALIBRATION_KEYS
) -> CalibrationSource:
    name = name or f"calibrations.{key}"
    frames = None
    if isinstance(value, dict):
        fields.keys(value, name, keys, ("file",))
        if "frames" in value:
            frames = _parse_frames(fields, value["frames"], f"{name}.frames")
        file, file_name = value["file"], f"{name}.file"
    elif isinstance(value, str):
        file, file_name = value, name
    else:
        raise fields.error(
            name, "a file name or a table { file = ..., frames = [first, last] }", describe(value),
            "give the static trial's file",
        )
    if not isinstance(file, str) or not file.strip():
        raise fields.error(
            file_name, "a file name (a non-empty string)", describe(file), "give the static trial's file"
        )
    # realpath, not Path.resolve: a symlink loop then fails when the file is read, with a message
    return CalibrationSource(key, Path(os.path.realpath(base_dir / file.strip())), frames)


def _parse_calibrations(fields: _Fields, data: Any, base_dir: Path) -> dict[str, CalibrationSource]:
    data = fields.table(data, "calibrations")
    if not data:
        raise fields.error(
            "calibrations", "at least one static posture", "none", 'add e.g. extended = "static.trc"'
        )
    return {key: _parse_calibration(fields, key, value, base_dir) for key, value in data.items()}


def _check_hip_side(fields: _Fields, landmarks: Mapping[str, str], virtual: Mapping[str, VirtualPoint],
                    side: str) -> None:
    """Refuse a proximal landmark that is a hip centre regressed for the other hip (through aliases).

    Its thigh axis would run from the knee to the opposite hip, some 25 deg off in the frontal
    plane, and every angle would carry it without an error.
    """
    for key, label in landmarks.items():
        point = virtual.get(label)
        while point is not None and point.kind == "marker":
            point = virtual.get(point.inputs[0])
        if point is not None and point.kind == "regression" and point.side != side:
            raise InputError(
                f"Expected the hip centre of landmarks.{key} in {fields.source} to be the {side} hip's, as the "
                f"model's side, got virtual.{point.name}.side = {point.side!r}; set virtual.{point.name}.side "
                f'to "{side}" or leave it out (it defaults to the model\'s side).'
            )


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
    InputError
        Naming the model and the field: unknown or missing keys, wrong types, a side other
        than right/left, not exactly one proximal landmark, a segment with fewer than three
        markers or a duplicate, a marker in both segments, a bad frame window, or a bad
        ``[virtual]`` table (an unknown method or key, missing pelvis markers, a midpoint of
        fewer than two markers, an input defined later in the file), or a landmark that is a hip
        centre regressed for the other hip.
    """
    fields = _Fields(source)
    if not isinstance(data, dict):
        raise InputError(
            f"Expected the model in {source} to be a table with keys {', '.join(TOP_LEVEL_KEYS)}, "
            f"got {type(data).__name__}; pass the table that tomllib parsed."
        )
    fields.keys(data, "the top level", TOP_LEVEL_KEYS, REQUIRED_TOP_LEVEL_KEYS)
    side = _parse_side(fields, data["side"])
    model = KneeModel(
        side=side,
        landmarks=_parse_landmarks(fields, data["landmarks"]),
        segments=_parse_segments(fields, data["segments"]),
        calibrations=_parse_calibrations(fields, data["calibrations"], Path(base_dir)),
        virtual=parse_virtual(fields, data["virtual"], side) if "virtual" in data else {},
        landmark_sd_mm=_parse_landmark_sd(fields, data["landmark_sd_mm"]) if "landmark_sd_mm" in data else {},
        flexion_axis=_parse_flexion_axis(fields, data.get("flexion_axis", ANATOMICAL_AXIS), Path(base_dir)),
        events=_parse_events(fields, data["events"]) if "events" in data else None,
        functional=_parse_functional(fields, data["functional"], Path(base_dir)) if "functional" in data else {},
        lowpass_hz=_parse_lowpass(fields, data["lowpass_hz"]) if "lowpass_hz" in data else None,
    )
    _check_hip_side(fields, model.landmarks, model.virtual, side)
    return model


def _parse_lowpass(fields: _Fields, value: Any) -> float:
    """``lowpass_hz``: a positive cut-off in Hz (checked against each trial's rate when it is read)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise fields.error("lowpass_hz", "a positive number of Hz", describe(value),
                           "give the cut-off of the markers' low-pass filter, e.g. 6.0 for walking, or leave the key out")
    return float(value)


def _parse_events(fields: _Fields, data: Any) -> EventMarkers:
    data = fields.table(data, "events")
    fields.keys(data, "events", EVENT_MARKER_KEYS, EVENT_MARKER_KEYS)
    pelvis = data["pelvis"]
    if isinstance(pelvis, list):
        pelvis = tuple(fields.label(label, "events.pelvis") for label in pelvis)
        if not pelvis:
            raise fields.error("events.pelvis", "a marker label or a list of them", "an empty list",
                               'name the sacrum marker, e.g. "SACR"')
    else:
        pelvis = (fields.label(pelvis, "events.pelvis"),)
    return EventMarkers(fields.label(data["heel"], "events.heel"), fields.label(data["toe"], "events.toe"), pelvis)


def _parse_functional(fields: _Fields, data: Any, base_dir: Path) -> dict[str, CalibrationSource]:
    """``[functional]``: ``knee`` and ``hip`` trials, each a file or ``{ file, frames }``."""
    data = fields.table(data, "functional")
    fields.keys(data, "functional", FUNCTIONAL_KEYS, ())
    return {key: _parse_calibration(fields, key, value, base_dir, name=f"functional.{key}")
            for key, value in data.items()}


def _parse_flexion_axis(fields: _Fields, value: Any, base_dir: Path) -> FlexionAxisSource | None:
    """``"anatomical"``, or a trial (a file or ``{ file, frames, method }``) to correct the flexion axis on."""
    if value == ANATOMICAL_AXIS:
        return None
    src = _parse_calibration(fields, "flexion_axis", value, base_dir, name="flexion_axis", keys=FLEXION_AXIS_KEYS)
    method = value.get("method", FLEXION_AXIS_METHODS[0]) if isinstance(value, dict) else FLEXION_AXIS_METHODS[0]
    if method not in FLEXION_AXIS_METHODS:
        close = difflib.get_close_matches(str(method), FLEXION_AXIS_METHODS, n=1)
        hint = (f"did you mean {close[0]!r}" if close else
                "use 'rivest' (the tilt fitted to the trial's cross-talk) or 'sara' (the functional axis of a "
                "flexion-extension trial)")
        raise fields.error("flexion_axis.method", " or ".join(map(repr, FLEXION_AXIS_METHODS)), describe(method), hint)
    return FlexionAxisSource(src.name, src.file, src.frames, method)


def load_model(path: str | os.PathLike, *, data_dir: str | os.PathLike | None = None) -> KneeModel:
    """Read and validate a model file.

    Parameters
    ----------
    path : str or path-like
        A TOML model file; calibration files in it are relative to its folder.
    data_dir : str or path-like, optional
        The folder its relative calibration (and flexion-axis) files are relative to instead,
        e.g. where ``probskin fetch-example`` put an example's recordings.

    Returns
    -------
    KneeModel

    Raises
    ------
    InputError
        If the file is missing, unreadable, not valid TOML, or not a valid model
        (see :func:`parse_model`).

    Examples
    --------
    A simulated subject's model: its side, its segments' cluster markers, its postures' files.
    >>> import probskin
    >>> from probskin.simulate import example_subject
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> model = probskin.load_model(subject / "model.toml")
    >>> model.side, model.segments["thigh"]
    ('right', ('RTH1', 'RTH2', 'RTH3', 'RTH4'))
    >>> model.calibrations["flexed"].file.name
    'static_flexed.trc'
    """
    path = Path(path)
    data = read_toml(path, "model file")
    base_dir = path.resolve().parent if data_dir is None else Path(data_dir).resolve()
    model = parse_model(data, base_dir=base_dir, source=str(path))
    return replace(model, path=path.resolve())


def _relative_file(file: Path, folder: Path) -> str:
    try:
        return Path(os.path.relpath(file, folder)).as_posix()
    except ValueError:  # another drive on Windows: no relative path exists
        return file.as_posix()


def _source_value(source: CalibrationSource, folder: Path, extra: Mapping[str, str] | None = None) -> str:
    """A trial as TOML: its file relative to ``folder``, in a table with its frames if windowed
    and with the ``extra`` keys (values already TOML) if any."""
    file = _toml_string(_relative_file(source.file, folder))
    fields = [] if source.frames is None else [f"frames = [{source.frames[0]}, {source.frames[1]}]"]
    fields += [f"{key} = {value}" for key, value in (extra or {}).items()]
    return f"{{ file = {file}, {', '.join(fields)} }}" if fields else file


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
    lines = [f"side = {_toml_string(model.side)}"]
    if model.lowpass_hz is not None:
        lines.append(f"lowpass_hz = {model.lowpass_hz!r}")
    if model.flexion_axis is not None:
        axis = model.flexion_axis  # its method only where not the default
        method = {} if axis.method == FLEXION_AXIS_METHODS[0] else {"method": _toml_string(axis.method)}
        lines.append(f"flexion_axis = {_source_value(axis, folder, method)}")
    lines += ["", "[landmarks]"]
    lines += [f"{key} = {_toml_string(label)}" for key, label in model.landmarks.items()]
    lines += ["", "[segments]"]
    lines += [
        f"{segment} = [{', '.join(_toml_string(label) for label in labels)}]"
        for segment, labels in model.segments.items()
    ]
    lines += ["", "[calibrations]"]
    lines += [f"{_toml_key(name)} = {_source_value(source, folder)}" for name, source in model.calibrations.items()]
    for point in model.virtual.values():
        lines += ["", f"[virtual.{_toml_key(point.name)}]", *virtual_lines(point)]
    if model.landmark_sd_mm:
        lines += ["", "[landmark_sd_mm]", *(f"{key} = {value!r}" for key, value in model.landmark_sd_mm.items())]
    if model.functional:
        lines += ["", "[functional]"]
        lines += [f"{key} = {_source_value(source, folder)}" for key, source in model.functional.items()]
    if model.events is not None:
        pelvis = ", ".join(_toml_string(label) for label in model.events.pelvis)
        lines += ["", "[events]", f"heel = {_toml_string(model.events.heel)}", f"toe = {_toml_string(model.events.toe)}",
                  f"pelvis = [{pelvis}]"]
    write_text(path, "\n".join(lines) + "\n")
