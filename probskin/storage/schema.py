"""Files probskin reads back, checked before use: bounded JSON and a small declarative schema.

A result folder (``result.json``, ``diagnostics.json``, ``compare.json``, ``study.json``,
``truth.json``) or a batch unit's ``unit.json`` is read back by ``report``, by
:func:`probskin.inference.load_posterior` and by a resumed ``batch``. Each may have been
edited, damaged or crafted, so nothing is used before it is checked:

- :func:`read_json` refuses a file larger than :data:`MAX_JSON_BYTES` or nested deeper than
  :data:`MAX_JSON_DEPTH` *before* parsing it (a scan of its brackets outside strings, in
  numpy: Python's parser recurses once per level and would raise ``RecursionError``), and
  reads integers of more than 18 digits as floats (Python refuses to convert one of over
  4,300 digits, and nothing probskin writes has such a number);
- :func:`check` holds the parsed value against a schema built from :class:`Num`,
  :class:`Str`, :class:`Bool`, :class:`List`, :class:`Table`, :class:`Anything` and
  :class:`OneOf`: required keys, types, numeric ranges (finite unless said otherwise),
  string and list lengths. It descends only as deep as the schema, so its own recursion is
  bounded by the schema, not by the file;
- :func:`probskin.messages.short` echoes a value in a message: numbers in short form (``1e+300``, not 301
  digits), strings cut at 80 characters with "…", containers by their type.

A problem is a :class:`SchemaError` naming the field (``summary.calibrations[2]``), what was
expected and what was found; the callers put it in their own one-sentence ``ValueError``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from probskin.errors import InputError
from probskin.messages import short, short_number

#: Largest JSON file read back (bytes): a diagnostics.json of a 30,000-frame trial is about 16 MB.
MAX_JSON_BYTES = 64 << 20
#: Deepest nesting of arrays and objects read back; probskin writes at most 7 levels.
MAX_JSON_DEPTH = 32
#: Integers with more digits than this are read as floats (int64 holds 18 digits).
_MAX_INT_DIGITS = 18


class Problem(InputError):
    """What is wrong with a file read back, as a phrase (``phrase``: ``diagnostics.json with
    n_frames = inf (expected …)``) for the caller's one-sentence message."""

    def __init__(self, phrase: str):
        self.phrase = phrase
        super().__init__(phrase)


def check_file(value, spec, name: str) -> None:
    """:func:`check` ``value``, read from the file ``name``; a misfit is a :class:`Problem`
    naming the file and the field."""
    try:
        check(value, spec)
    except SchemaError as err:
        raise Problem(err.problem(name)) from None


class SchemaError(InputError):
    """A value that does not fit its schema: ``field`` (a path such as ``table[1].elpd``, ""
    for the whole file), ``expected`` and ``got`` (already shortened by :func:`short`)."""

    def __init__(self, field: str, expected: str, got: str, missing: tuple = (), kind: str = ""):
        self.field, self.expected, self.got, self.missing, self.kind = field, expected, got, missing, kind
        super().__init__(f"{field or 'the file'}: expected {expected}, got {got}")

    def problem(self, name: str) -> str:
        """The problem as a phrase for a message about file ``name``: ``diagnostics.json with
        n_frames = inf (expected a whole number from 0 to 10000000)``, ``result.json's summary
        without 'method'``, ``result.json holding list instead of a table``."""
        where = f"{name}'s {self.field}" if self.field else name
        if self.missing:
            return f"{where} without {', '.join(map(repr, self.missing))}"
        if not self.field and self.kind:
            return f"{name} holding {self.kind} instead of a table"
        return f"{name} with {self.field or 'its value'} = {self.got} (expected {self.expected})"


# --------------------------------------------------------------------------- bounded JSON
def json_depth(data: bytes, chunk: int = 1 << 20) -> int:
    """The deepest nesting of ``[``/``{`` outside strings in JSON text ``data``.

    Linear in the size, in numpy chunks (no Python loop over characters): escaped
    backslashes and escaped quotes are dropped first, so every quote left opens or closes
    a string. Text that is not JSON gets some number; the parser then refuses it.
    """
    data = data.replace(b"\\\\", b"").replace(b'\\"', b"")
    depth = deepest = 0
    inside = 0  # 1 inside a string at the chunk's start
    for start in range(0, len(data), chunk):
        b = np.frombuffer(data, np.uint8, count=min(chunk, len(data) - start), offset=start)
        quotes = np.cumsum(b == 34, dtype=np.int64)
        in_string = ((quotes + inside) & 1).astype(bool)
        step = (np.isin(b, (91, 123)).astype(np.int64) - np.isin(b, (93, 125))) * ~in_string
        if step.any():
            level = depth + np.cumsum(step)
            deepest = max(deepest, int(level.max()))
            depth = int(level[-1])
        inside = int((quotes[-1] + inside) & 1)
    return deepest


def _number(text: str):
    """A JSON integer: an ``int`` up to 18 digits, else a float (``inf`` beyond a float's range)."""
    digits = text.lstrip("-")
    return int(text) if len(digits) <= _MAX_INT_DIGITS else float(text)


def read_json(path, advice: str, max_bytes: int = MAX_JSON_BYTES, max_depth: int = MAX_JSON_DEPTH) -> object:
    """A JSON file read back, or one sentence saying why it cannot be.

    Parameters
    ----------
    path : path-like
    advice : str
        What to do, ending the message (e.g. ``"write the result folder again"``).
    max_bytes, max_depth : int
        The largest file, and the deepest nesting of arrays and objects, read; both checked
        before the file is parsed.

    Returns
    -------
    object
        NaN and infinities (``NaN``, ``Infinity``, or a number too large for a float) are
        floats; a schema's :class:`Num` refuses them where a finite number goes.

    Raises
    ------
    InputError
        ``Expected JSON in PATH …, got …; <advice>.``: not a regular file, larger than
        ``max_bytes``, nested deeper than ``max_depth``, not UTF-8, or not JSON (with the line).
    """
    from probskin.readers.files import check_regular_file

    path = Path(path)
    check_regular_file(path, "a JSON file written by probskin", "give the result folder, not a folder inside it")
    size = path.stat().st_size
    if size > max_bytes:
        raise InputError(f"Expected JSON in {path} of at most {max_bytes >> 20} MB, got {size / 2**20:.3g} MB; "
                         f"{advice}.")
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise InputError(f"Expected a readable JSON file at {path}, got an error ({err.strerror}); {advice}.") from None
    if len(data) > max_bytes:  # it grew since stat
        raise InputError(f"Expected JSON in {path} of at most {max_bytes >> 20} MB, got more; {advice}.")
    deepest = json_depth(data)
    if deepest > max_depth:
        raise InputError(f"Expected JSON in {path} nested at most {max_depth} levels deep, got {deepest} levels; "
                         f"{advice}.")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(f"Expected UTF-8 JSON in {path}, got a byte that is not UTF-8 at byte {err.start}; "
                         f"{advice}.") from None
    try:
        return json.loads(text, parse_int=_number)
    except json.JSONDecodeError as err:
        raise InputError(f"Expected JSON in {path}, got a parse error at line {err.lineno}; {advice}.") from None
    except (ValueError, RecursionError) as err:  # belt and braces: the checks above should leave none
        raise InputError(f"Expected JSON in {path}, got a value it cannot hold ({type(err).__name__}); "
                         f"{advice}.") from None


# --------------------------------------------------------------------------- schemas
@dataclass(frozen=True)
class Num:
    """A JSON number in ``[low, high]``; finite unless ``finite=False``; whole with ``integer``;
    ``null`` allowed with ``null`` (probskin writes NaN as null)."""

    low: float = -math.inf
    high: float = math.inf
    integer: bool = False
    null: bool = False
    finite: bool = True
    exclusive: bool = False

    def describe(self) -> str:
        kind = "a whole number" if self.integer else ("a finite number" if self.finite else "a number")
        if self.exclusive:
            kind += f" strictly between {short_number(self.low)} and {short_number(self.high)}"
        elif math.isfinite(self.low) and math.isfinite(self.high):
            kind += f" from {short_number(self.low)} to {short_number(self.high)}"
        elif math.isfinite(self.low):
            kind += f" of at least {short_number(self.low)}"
        elif math.isfinite(self.high):
            kind += f" of at most {short_number(self.high)}"
        return kind + (" or null" if self.null else "")


@dataclass(frozen=True)
class Str:
    """A JSON string of at most ``max_len`` characters, one of ``choices`` if given."""

    max_len: int = 10_000
    null: bool = False
    choices: tuple = ()

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(map(repr, self.choices))
        return f"a string of at most {self.max_len} characters" + (" or null" if self.null else "")


@dataclass(frozen=True)
class Bool:
    """``true`` or ``false``."""

    null: bool = False

    def describe(self) -> str:
        return "true or false" + (" or null" if self.null else "")


@dataclass(frozen=True)
class Anything:
    """Any JSON value (its size and depth are bounded by :func:`read_json`)."""

    null: bool = True

    def describe(self) -> str:
        return "any value"


@dataclass(frozen=True)
class List:
    """A JSON array of ``min_len`` to ``max_len`` items, each ``item``."""

    item: object = Anything()
    max_len: int = 10_000_000
    min_len: int = 0
    null: bool = False

    def describe(self) -> str:
        size = (f"at least {self.min_len} and at most {short_number(self.max_len)}" if self.min_len
                else f"at most {short_number(self.max_len)}")
        items = "" if isinstance(self.item, Anything) else f", each {self.item.describe()}"
        return f"a list of {size} items{items}" + (" or null" if self.null else "")


@dataclass(frozen=True)
class Table:
    """A JSON object: ``fields`` (key -> schema) of which ``required`` must be present; any
    other key's value must be ``values`` (default: anything), at most ``max_keys`` keys."""

    fields: Mapping = field(default_factory=dict)
    required: tuple = ()
    values: object = Anything()
    max_keys: int = 100_000
    null: bool = False

    def describe(self) -> str:
        return "an object" + (" or null" if self.null else "")


@dataclass(frozen=True)
class OneOf:
    """Any one of ``options``."""

    options: tuple = ()

    @property
    def null(self) -> bool:
        return any(getattr(o, "null", False) for o in self.options)

    def describe(self) -> str:
        return " or ".join(o.describe() for o in self.options)


def _json_type(value) -> str:
    return {list: "list", str: "str", bool: "bool", int: "int", float: "float"}.get(type(value), type(value).__name__)


def _join(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_num(value, spec: Num, path: str) -> None:
    if value is None and spec.null:
        return
    if not _is_number(value):
        raise SchemaError(path, spec.describe(), short(value))
    if isinstance(value, int):  # exact, however large
        if not spec.low <= value <= spec.high or (spec.exclusive and value in (spec.low, spec.high)):
            raise SchemaError(path, spec.describe(), short(value))
        return
    if spec.finite and not math.isfinite(value):
        raise SchemaError(path, spec.describe(), short(value))
    if spec.integer and (not math.isfinite(value) or value != int(value)):
        raise SchemaError(path, spec.describe(), short(value))
    if not spec.low <= value <= spec.high and not (math.isnan(value) and not spec.finite):
        raise SchemaError(path, spec.describe(), short(value))
    if spec.exclusive and value in (spec.low, spec.high):
        raise SchemaError(path, spec.describe(), short(value))


def _check_numbers(values: list, spec: Num, path: str) -> bool:
    """Every item of ``values`` against ``spec`` at once; False if they are not all numbers
    (or nulls) and must be checked one by one, to name the first wrong one."""
    if not all(v is None or (type(v) in (int, float)) for v in values):
        return False
    if not spec.null and any(v is None for v in values):
        return False
    try:
        x = np.array([np.nan if v is None else v for v in values], float)
    except OverflowError:
        return False
    nulls = np.array([v is None for v in values], bool)
    bad = np.zeros(x.shape, bool)
    if spec.finite:
        bad |= ~np.isfinite(x) & ~nulls
    if spec.integer:
        with np.errstate(invalid="ignore"):
            bad |= (x != np.round(x)) & ~nulls
    with np.errstate(invalid="ignore"):
        bad |= ((x < spec.low) | (x > spec.high)) & ~nulls
        if spec.exclusive:
            bad |= ((x == spec.low) | (x == spec.high)) & ~nulls
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SchemaError(_join(path, i), spec.describe(), short(values[i]))
    return True


def check(value, spec, path: str = "") -> None:
    """Hold ``value`` (parsed JSON) against ``spec``.

    Raises
    ------
    SchemaError
        At the first field that does not fit, naming it.
    """
    if value is None:
        if getattr(spec, "null", False) or isinstance(spec, Anything):
            return
        raise SchemaError(path, spec.describe(), "null")
    if isinstance(spec, Anything):
        return
    if isinstance(spec, OneOf):
        for option in spec.options:
            try:
                check(value, option, path)
                return
            except SchemaError:
                continue
        raise SchemaError(path, spec.describe(), short(value))
    if isinstance(spec, Num):
        _check_num(value, spec, path)
    elif isinstance(spec, Str):
        if not isinstance(value, str):
            raise SchemaError(path, spec.describe(), short(value))
        if len(value) > spec.max_len or (spec.choices and value not in spec.choices):
            raise SchemaError(path, spec.describe(), short(value) if len(value) <= spec.max_len
                              else f"a string of {len(value)} characters")
    elif isinstance(spec, Bool):
        if not isinstance(value, bool):
            raise SchemaError(path, spec.describe(), short(value))
    elif isinstance(spec, List):
        if not isinstance(value, list):
            raise SchemaError(path, spec.describe(), short(value))
        if not spec.min_len <= len(value) <= spec.max_len:
            raise SchemaError(path, spec.describe(), f"a list of {short_number(len(value))}")
        if isinstance(spec.item, Num) and _check_numbers(value, spec.item, path):
            return
        if not isinstance(spec.item, Anything):
            for i, item in enumerate(value):
                check(item, spec.item, _join(path, i))
    elif isinstance(spec, Table):
        if not isinstance(value, dict):
            raise SchemaError(path, spec.describe(), short(value), kind=_json_type(value))
        missing = [k for k in spec.required if k not in value]
        if missing:
            raise SchemaError(path, f"an object with {', '.join(map(repr, missing))}",
                              f"one without {', '.join(map(repr, missing))}", missing=tuple(missing))
        if len(value) > spec.max_keys:
            raise SchemaError(path, f"an object of at most {spec.max_keys} keys", f"{len(value)} keys")
        for key, item in value.items():
            check(item, spec.fields.get(key, spec.values), _join(path, key))
    else:  # pragma: no cover - a schema written wrong
        raise TypeError(f"not a schema: {spec!r}")




#: The provenance record every result carries (:func:`probskin.provenance.provenance`).
PROVENANCE = Table({
    "versions": Table(values=Str(200)),
    "inputs": Table(values=OneOf((Table({"path": Str(4096, null=True), "sha256": Str(128, null=True)}, null=True),))),
    "seed": Num(0, 2**64, integer=True, null=True),
    "options": Table(values=Anything()),
}, null=True)


__all__ = ["MAX_JSON_BYTES", "MAX_JSON_DEPTH", "PROVENANCE", "Anything", "Bool", "List", "Num", "OneOf", "Problem", "SchemaError",
           "Str", "Table", "check", "check_file", "json_depth", "read_json", "short", "short_number"]
