"""The model file's ``[virtual]`` tables: points computed per frame from markers.

Each ``[virtual.NAME]`` table is one point, usable wherever a marker label is (a landmark, a
cluster marker, the input of a later point). Its kind is the one key it has of
:data:`VIRTUAL_KIND_KEYS`::

    [virtual.RHJC]                       # a hip joint centre regression
    method = "harrington2007"            # or "bell1990"
    right_asis = "RASI"
    left_asis  = "LASI"
    sacrum     = "SACR"                  # or right_psis = ..., left_psis = ...
    [virtual.KNEE_MID]
    midpoint = ["RLE", "RME"]            # the mean of two or more markers
    [virtual.ALIAS]
    marker = "RLE"                       # another name for a marker
    [virtual.R_knee_centre]              # Plug-in Gait's chord function
    chord = ["RHJC", "RKNE", "RTHI"]     # proximal centre, lateral marker, wand
    width_mm = 105.0                     # the knee width (calipers)
    marker_diameter_mm = 14.0            # optional: 14 mm
    width_sd_mm = 5.0                    # optional: the caliper width's SD
    wand_sd_mm = 10.0                    # optional: the wand placement's SD per coordinate
    [virtual.R_medial_epicondyle]
    mirror = ["RKNE", "R_knee_centre"]   # 2 × the second − the first
    [virtual.R_kad_apex]                 # a knee alignment device's apex
    kad = ["RKAX", "RKD1", "RKD2"]
    toward = ["RHJC", "RANK"]            # points inside the limb (their mean)

:mod:`probskin.kinematics.virtual` computes them; :func:`parse_virtual` validates the table
and :func:`virtual_lines` writes one back. This module is :mod:`probskin.config.model`'s
``[virtual]`` part, apart so that each stays readable.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from probskin.config.tomlfile import describe, first_repeat, shown, toml_key, toml_string
from probskin.conventions import SIDES
from probskin.errors import InputError

#: Hip joint centre regressions a ``[virtual.NAME]`` table may name in ``method``
#: (computed by :mod:`probskin.kinematics.virtual`).
VIRTUAL_METHODS = ("harrington2007", "bell1990")
#: The key that says what kind of virtual point a table is, by kind.
VIRTUAL_KIND_KEYS = {"regression": "method", "midpoint": "midpoint", "marker": "marker", "chord": "chord",
                     "mirror": "mirror", "kad": "kad"}
#: Keys of a regression table, in the order they are written.
REGRESSION_KEYS = ("method", "right_asis", "left_asis", "sacrum", "right_psis", "left_psis", "side")
#: Keys of a chord table: its three inputs, the width measured, and the numbers that qualify it.
CHORD_KEYS = ("chord", "width_mm", "marker_diameter_mm", "width_sd_mm", "wand_sd_mm")
VIRTUAL_KEYS = {"regression": REGRESSION_KEYS, "midpoint": ("midpoint",), "marker": ("marker",), "chord": CHORD_KEYS,
                "mirror": ("mirror",), "kad": ("kad", "toward")}
MIN_MIDPOINT_MARKERS = 2
#: What each kind's inputs are, for messages.
_INPUTS = {"chord": ("the proximal joint centre", "the lateral marker", "the wand marker"),
           "mirror": ("the point mirrored", "the centre it is mirrored through"),
           "kad": ("the axis marker KAX", "KD1", "KD2")}


@dataclass(frozen=True)
class VirtualPoint:
    """A point computed per frame from markers, usable wherever a marker label is.

    Attributes
    ----------
    name : str
        The point's label, the key in ``[virtual]``.
    kind : {"regression", "midpoint", "marker", "chord", "mirror", "kad"}
        A hip joint centre regression, the mean of two or more markers, an alias, Plug-in
        Gait's chord function, the reflection of one point through another, or a knee
        alignment device's apex (:mod:`probskin.kinematics.virtual`).
    inputs : tuple of str
        Labels read, markers or earlier virtual points. For a regression: right ASIS, left
        ASIS, then either the sacrum (three labels) or the right and left PSIS (four); for a
        chord: the proximal joint centre, the lateral marker and the wand; for a mirror: the
        point and the centre; for a KAD: KAX, KD1, KD2, then the points of ``toward``.
    method : str or None
        For a regression, one of :data:`VIRTUAL_METHODS`.
    side : {"right", "left"} or None
        For a regression, which hip.
    width_mm : float or None
        For a chord, the joint's width measured with calipers, mm.
    marker_diameter_mm : float or None
        For a chord, the markers' diameter, mm (None: 14 mm, Plug-in Gait's default).
    width_sd_mm, wand_sd_mm : float or None
        For a chord, the SD of the width and of the wand's placement per coordinate, mm
        (None: the defaults of :mod:`probskin.landmark_sources`).
    """

    name: str
    kind: str
    inputs: tuple[str, ...]
    method: str | None = None
    side: str | None = None
    width_mm: float | None = None
    marker_diameter_mm: float | None = None
    width_sd_mm: float | None = None
    wand_sd_mm: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "inputs", tuple(self.inputs))

    @property
    def posterior_keys(self) -> tuple[str, ...]:
        """A regression's posterior pelvis keys: ``("sacrum",)`` or ``("right_psis", "left_psis")``."""
        return ("sacrum",) if len(self.inputs) == 3 else ("right_psis", "left_psis")


def _parse_regression(fields, key: str, data: dict, default_side: str) -> VirtualPoint:
    name = f"virtual.{key}"
    method = data["method"]
    if method not in VIRTUAL_METHODS:
        close = difflib.get_close_matches(str(method), VIRTUAL_METHODS, n=1)
        hint = f"did you mean {close[0]!r}" if close else "name one of these"
        raise fields.error(f"{name}.method", " or ".join(map(repr, VIRTUAL_METHODS)), describe(method), hint)
    fields.keys(data, name, REGRESSION_KEYS, ("right_asis", "left_asis"))
    has_sacrum = "sacrum" in data
    psis = [k for k in ("right_psis", "left_psis") if k in data]
    if has_sacrum == bool(psis) or (psis and len(psis) != 2):
        got = "both" if has_sacrum and psis else f"only {name}.{psis[0]}" if len(psis) == 1 else "neither"
        raise InputError(
            f"Expected either {name}.sacrum or both {name}.right_psis and {name}.left_psis in "
            f"{fields.source}, got {got}; give the sacral marker (used as the mid-PSIS point) "
            "or the two PSIS markers."
        )
    posterior = ("sacrum",) if has_sacrum else ("right_psis", "left_psis")
    inputs = tuple(fields.label(data[k], f"{name}.{k}") for k in ("right_asis", "left_asis", *posterior))
    side = data.get("side", default_side)
    if side not in SIDES:
        expected = " or ".join(map(repr, SIDES))
        advice = "say which hip, or leave it out for the model's side"
        raise fields.error(f"{name}.side", expected, describe(side), advice)
    return VirtualPoint(key, "regression", inputs, method, side)


def _parse_label_list(fields, value: Any, name: str, count: int | None = None) -> tuple[str, ...]:
    """Distinct labels: ``count`` of them (their roles in :data:`_INPUTS`), or two or more."""
    kind = name.rpartition(".")[2]
    if not isinstance(value, list):
        example = ", ".join(f'"{c}"' for c in "ABC"[: count or 2])
        raise fields.error(name, "a list of marker labels", describe(value), f"write it as [{example}]")
    labels = tuple(fields.label(label, name) for label in value)
    if count is not None and len(labels) != count:
        raise fields.error(name, f"{count} marker labels ({', '.join(_INPUTS[kind])})", len(labels),
                           "list them in that order")
    if count is None and len(labels) < MIN_MIDPOINT_MARKERS:
        raise fields.error(name, f"{MIN_MIDPOINT_MARKERS} or more markers", len(labels), "list the markers to average")
    duplicate = first_repeat(labels)
    if duplicate is not None:
        raise fields.error(name, "distinct markers", f"{shown(duplicate)} twice", "list each marker once")
    return labels


def _millimetres(fields, data: dict, key: str, name: str, positive: bool = False, default=None) -> float | None:
    """A length in mm from ``data[key]``: a finite number, positive or non-negative."""
    if key not in data:
        return default
    value = data[key]
    ok = (not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
          and (value > 0 if positive else value >= 0))
    if not ok:
        what = "a positive number of mm" if positive else "a non-negative number of mm"
        raise fields.error(f"{name}.{key}", what, describe(value), "give it in millimetres")
    return float(value)


def _parse_chord(fields, key: str, data: dict) -> VirtualPoint:
    name = f"virtual.{key}"
    fields.keys(data, name, CHORD_KEYS, ("chord", "width_mm"))
    inputs = _parse_label_list(fields, data["chord"], f"{name}.chord", 3)
    return VirtualPoint(key, "chord", inputs, width_mm=_millimetres(fields, data, "width_mm", name, positive=True),
                        marker_diameter_mm=_millimetres(fields, data, "marker_diameter_mm", name),
                        width_sd_mm=_millimetres(fields, data, "width_sd_mm", name),
                        wand_sd_mm=_millimetres(fields, data, "wand_sd_mm", name))


def _parse_kad(fields, key: str, data: dict) -> VirtualPoint:
    name = f"virtual.{key}"
    fields.keys(data, name, VIRTUAL_KEYS["kad"], ("kad", "toward"))
    markers = _parse_label_list(fields, data["kad"], f"{name}.kad", 3)
    toward = [data["toward"]] if isinstance(data["toward"], str) else data["toward"]
    if not isinstance(toward, list) or not toward:
        raise fields.error(f"{name}.toward", "a marker label or a list of them", describe(data["toward"]),
                           'name points inside the limb, e.g. ["RHJC", "RANK"]')
    toward = tuple(fields.label(label, f"{name}.toward") for label in toward)
    duplicate = first_repeat(toward)
    if duplicate is not None:
        raise fields.error(f"{name}.toward", "distinct markers", f"{shown(duplicate)} twice", "list each marker once")
    return VirtualPoint(key, "kad", markers + toward)


def _parse_virtual_point(fields, key: str, data: Any, default_side: str) -> VirtualPoint:
    name = f"virtual.{key}"
    if not isinstance(data, dict):
        raise fields.error(name, "a table", describe(data), f"write it as [virtual.{toml_key(key)}]")
    every = tuple(dict.fromkeys(k for keys in VIRTUAL_KEYS.values() for k in keys))
    for sub, value in data.items():
        if sub not in every and isinstance(value, dict):
            raise InputError(
                f"Expected only known keys in {name} of {fields.source}, got the table {shown(sub)}; "
                f'a virtual point whose name has a dot must be quoted, e.g. [virtual."{key}.{sub}"].'
            )
    fields.keys(data, name, every, ())
    kinds = [kind for kind, kind_key in VIRTUAL_KIND_KEYS.items() if kind_key in data]
    if len(kinds) != 1:
        keys = ", ".join(f"{name}.{k}" for k in VIRTUAL_KIND_KEYS.values())
        got = "none" if not kinds else " and ".join(f"{name}.{VIRTUAL_KIND_KEYS[k]}" for k in kinds)
        raise InputError(
            f"Expected exactly one of {keys} in {fields.source}, got {got}; say whether the point is a hip "
            "centre regression, a midpoint, an alias, a chord-function centre, a mirror or a KAD apex."
        )
    kind = kinds[0]
    if kind == "regression":
        return _parse_regression(fields, key, data, default_side)
    if kind == "chord":
        return _parse_chord(fields, key, data)
    if kind == "kad":
        return _parse_kad(fields, key, data)
    fields.keys(data, name, VIRTUAL_KEYS[kind], ())
    if kind == "midpoint":
        return VirtualPoint(key, kind, _parse_label_list(fields, data["midpoint"], f"{name}.midpoint"))
    if kind == "mirror":
        return VirtualPoint(key, kind, _parse_label_list(fields, data["mirror"], f"{name}.mirror", 2))
    return VirtualPoint(key, kind, (fields.label(data["marker"], f"{name}.marker"),))


def parse_virtual(fields, data: Any, default_side: str) -> dict[str, VirtualPoint]:
    """Validate a model file's ``[virtual]`` table.

    Parameters
    ----------
    fields : probskin.config.tomlfile.Fields
        With a ``label(value, name)`` method (the model file's), for messages naming the file.
    data : Any
        The parsed ``virtual`` table.
    default_side : {"right", "left"}
        The model's side, a regression's default.

    Returns
    -------
    dict of str to VirtualPoint
        In file order.

    Raises
    ------
    InputError
        An unknown kind, key or method, missing pelvis markers, a midpoint of fewer than two
        markers, a chord or mirror with the wrong number of inputs, a width that is not a
        positive number of mm, or an input defined later in the file (or the point itself).
    """
    data = fields.table(data, "virtual")
    points = {key: _parse_virtual_point(fields, key, value, default_side) for key, value in data.items()}
    order = {name: k for k, name in enumerate(points)}
    for k, point in enumerate(points.values()):
        later = next((label for label in point.inputs if order.get(label, -1) >= k), None)
        if later == point.name:
            raise InputError(
                f"Expected the inputs of virtual.{point.name} in {fields.source} to be markers or "
                "earlier virtual points, got the point itself; name the markers it is computed from."
            )
        if later is not None:
            raise InputError(
                f"Expected the inputs of virtual.{point.name} in {fields.source} to be markers or "
                f"earlier virtual points, got virtual point {shown(later)}, defined after it; "
                f"move [virtual.{toml_key(later)}] above it."
            )
    return points


def _labels(labels) -> str:
    return f"[{', '.join(toml_string(label) for label in labels)}]"


def virtual_lines(point: VirtualPoint) -> list[str]:
    """The lines of ``point``'s ``[virtual.NAME]`` table (without its header), as TOML."""
    if point.kind == "regression":
        keys = ("right_asis", "left_asis", *point.posterior_keys)
        return [
            f"method = {toml_string(point.method)}",
            *(f"{key} = {toml_string(label)}" for key, label in zip(keys, point.inputs)),
            f"side = {toml_string(point.side)}",
        ]
    if point.kind in ("midpoint", "mirror"):
        return [f"{point.kind} = {_labels(point.inputs)}"]
    if point.kind == "chord":
        numbers = {key: getattr(point, key) for key in CHORD_KEYS[1:]}
        return [f"chord = {_labels(point.inputs)}", *(f"{key} = {value!r}" for key, value in numbers.items()
                                                        if value is not None)]
    if point.kind == "kad":
        return [f"kad = {_labels(point.inputs[:3])}", f"toward = {_labels(point.inputs[3:])}"]
    return [f"marker = {toml_string(point.inputs[0])}"]


__all__ = ["CHORD_KEYS", "REGRESSION_KEYS", "VIRTUAL_KEYS", "VIRTUAL_KIND_KEYS", "VIRTUAL_METHODS", "VirtualPoint",
           "parse_virtual", "virtual_lines"]
