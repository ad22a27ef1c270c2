"""Reading and validating the project's TOML files (model and study files) in one way.

:func:`read_toml` turns every way a file can fail to load into one sentence;
:class:`Fields` builds the "Expected …, got …" messages that name the file and the field,
with did-you-mean suggestions for unknown keys.
"""

from __future__ import annotations

import difflib
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from probskin.errors import InputError
from probskin.messages import clip, shown  # noqa: F401  (re-exported: the TOML readers' messages use them)
from probskin.readers.files import check_regular_file

#: The largest TOML file read, 1 MiB: a model or study file is a few kB.
MAX_TOML_BYTES = 1 << 20
#: The deepest nesting read: arrays and inline tables inside each other, and parts of one dotted
#: key or table header (``a.b.c``). Real files nest 3 deep.
MAX_TOML_DEPTH = 32

#: What the depth scan looks at: strings and comments (skipped whole), and the characters that
#: open or close a level or separate the parts of a key.
_TOKENS = re.compile(
    r'"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}=,.\n]',
    re.S,
)


def first_repeat(items) -> Any:
    """The first item seen a second time, or None; linear (a set), for lists of any length."""
    seen = set()
    for item in items:
        if item in seen:
            return item
        seen.add(item)
    return None


def describe(value: Any) -> str:
    """A value and its TOML-level type, for messages: ``'x' (str)``; long values are cut."""
    return f"{shown(value)} ({type(value).__name__})"


def _depth(text: str) -> tuple[int, int, int, int]:
    """The deepest bracket nesting and its line, the most parts of one key and its line.

    A pre-scan, linear in the text: strings and comments are skipped, ``[``/``{`` open a level
    and ``]``/``}`` close one, and dots between two separators count a key's parts. A float's
    dot counts too, which keeps the count an upper bound.
    """
    depth = deepest = dots = parts = 0
    line = deepest_line = parts_line = 1
    for match in _TOKENS.finditer(text):
        token = match.group()
        if token == "\n":
            line += 1
            dots = 0
        elif token == ".":
            dots += 1
            if dots + 1 > parts:
                parts, parts_line = dots + 1, line
        elif token in "[{":
            depth, dots = depth + 1, 0
            if depth > deepest:
                deepest, deepest_line = depth, line
        elif token in "]}":
            depth, dots = max(depth - 1, 0), 0
        elif token in "=,":
            dots = 0
        else:
            line += token.count("\n")  # a multi-line string or a comment
    return deepest, deepest_line, parts, parts_line


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Parse a TOML file, within bounds checked before tomllib sees it.

    Every TOML file probskin reads (model and study files) comes through here. The file must
    be a regular file of at most :data:`MAX_TOML_BYTES`, and nest arrays, inline tables and
    dotted keys at most :data:`MAX_TOML_DEPTH` deep: a 100 kB file with one 50,000-part dotted
    key made tomllib take 14.7 GB, and arrays nested 100,000 deep a RecursionError.

    Parameters
    ----------
    path : str or path-like
    what : str
        What the file is, for messages ("model file", "study file").

    Raises
    ------
    InputError
        If the path is a folder, missing, a broken link or a link loop, a device, pipe or
        socket, unreadable, larger than 1 MB, not UTF-8, nested too deep, or not valid TOML.
    """
    path = Path(path)
    noun = what.split()[0]
    check_regular_file(path, f"a {what}", f"give the {noun}'s .toml file", copy=f"the {noun}")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_TOML_BYTES + 1)
        if len(raw) > MAX_TOML_BYTES:
            raise InputError(
                f"Expected a {what} of at most 1 MiB ({MAX_TOML_BYTES} bytes) at {path}, got "
                f"{path.stat().st_size / (1 << 20):.1f} MiB; a {what} is a few kB, so check that this is the right file."
            )
        text = raw.decode("utf-8-sig")  # a byte-order mark (Windows Notepad) is not TOML
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else exc
        raise InputError(
            f"Expected a readable UTF-8 {what} at {path}, got an error ({reason}); "
            "check the file's permissions and save it as UTF-8."
        ) from None
    deepest, deepest_line, parts, parts_line = _depth(text)
    if deepest > MAX_TOML_DEPTH or parts > MAX_TOML_DEPTH:
        got, line = ((f"arrays or tables nested {deepest} deep", deepest_line) if deepest > MAX_TOML_DEPTH
                     else (f"a key of {parts} dotted parts", parts_line))
        raise InputError(
            f"Expected a {what} nested at most {MAX_TOML_DEPTH} levels deep at {path}, got {got} "
            f"(from line {line}); a {what} nests 3 levels, so check that this is the right file."
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"Expected valid TOML in {path}, got a syntax error ({exc}); fix the file.") from None
    except RecursionError:  # not reached within the depth limit; kept so no traceback can escape
        raise InputError(f"Expected a {what} nested at most {MAX_TOML_DEPTH} levels deep at {path}, got one "
                         "nested deeper; check that this is the right file.") from None


class Fields:
    """Error messages naming a TOML file (``source``) and the field."""

    def __init__(self, source: str):
        self.source = source

    def error(self, name: str, expected: str, got: Any, advice: str) -> InputError:
        return InputError(f"Expected {name} in {self.source} to be {expected}, got {got}; {advice}.")

    def table(self, data: Any, name: str) -> dict:
        if not isinstance(data, dict):
            raise self.error(name, "a table", describe(data), f"write it as [{name}]")
        return data

    def keys(self, data: dict, table: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> None:
        """Refuse unknown keys (with a did-you-mean) and missing required ones."""
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"allowed keys are {', '.join(allowed)}."
                raise InputError(
                    f"Expected only known keys in {table} of {self.source}, got unknown key {shown(key)}; {hint}"
                )
        for key in required:
            if key not in data:
                name = key if table == "the top level" else f"{table}.{key}"
                raise InputError(f"Expected {name} in {self.source}, got no such key; add it.")


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string, quotes and control characters escaped."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    escaped = "".join(c if c >= " " and c != "\x7f" else f"\\u{ord(c):04x}" for c in escaped)
    return f'"{escaped}"'


def toml_key(key: str) -> str:
    """``key`` as a TOML key: bare where it can be, else quoted."""
    return key if _BARE_KEY.fullmatch(key) else toml_string(key)
