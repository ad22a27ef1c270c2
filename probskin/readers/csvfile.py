"""Reading a CSV table, bounded before anything of its size exists: the one reader of every table.

Every CSV table probskin reads comes through :func:`read_table`: an events CSV a user gives
(:func:`probskin.readers.event_files.read_events_csv`), and the tables of a result folder read back by
``report``, ``contrast`` and a batch's summary (``angles.csv``, ``quantities.csv``,
``cycles_long.csv``, …, through :func:`probskin.storage.tables.read_csv`). Each may be damaged,
edited by hand or crafted, so the reader

- checks the file's size against ``max_bytes`` before it reads a byte (and reads no more);
- decodes it as UTF-8, refusing a NUL byte or a byte that is not UTF-8 with its byte offset;
- bounds every line (:data:`MAX_LINE_CHARS`), field (:data:`MAX_FIELD_CHARS`), the columns
  (:data:`MAX_COLUMNS`) and the rows (``max_rows``: a caller passes a bound relative to its
  trial, and reading stops at the first row beyond it, so a refusal is linear in the rows
  read);
- parses numbers with the line and the column named, and refuses a value that is not a finite
  number (``inf``, ``nan``, ``1e999``) in a column of numbers: probskin writes a missing value
  as an empty field, read as NaN.

A refusal is a :class:`TableError`: a ``ValueError`` whose message is one sentence naming the
file, the line and the column and ending with the caller's advice, and whose ``problem`` says the
same as a phrase (``quantities.csv with 'abc' in its column start_s (line 3), which holds
numbers``) for a caller that words its own sentence (``report`` names the result folder).
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin.errors import InputError
from probskin.frozen import FrozenDict
from probskin.messages import beyond, clip, shown
from probskin.readers.files import check_regular_file

__all__ = ["MAX_COLUMNS", "MAX_FIELD_CHARS", "MAX_LINE_CHARS", "MAX_ROWS", "MAX_TABLE_BYTES", "Table", "TableError",
           "read_table"]

#: Largest table read (bytes). Read whole, a table takes about eight times its size in Python's
#: strings and lists (measured: a 64 MB table of short numbers peaks below 1 GB), so the limit is
#: what fits in 1 GB. A result table of a 30,000-frame trial is under 40 MB.
MAX_TABLE_BYTES = 64 << 20
#: Longest line (characters): the widest table probskin writes, compare_angles.csv with 100
#: candidates, has lines of about 14,000.
MAX_LINE_CHARS = 1 << 16
#: Longest field (characters): a batch unit's error message is at most 10,000.
MAX_FIELD_CHARS = 1 << 14
#: Most columns of a table.
MAX_COLUMNS = 10_000
#: Most rows of a table, unless the caller gives its own bound (the most frames of a trial).
MAX_ROWS = 10_000_000
_BOM = b"\xef\xbb\xbf"


class TableError(InputError):
    """A table that cannot be read. ``str(err)`` is one sentence naming the file; ``problem`` the
    same as a phrase naming the file by its name (``angles.csv with …``), for a caller's sentence."""

    def __init__(self, message: str, problem: str):
        super().__init__(message)
        self.problem = problem


@dataclass(frozen=True)
class Table:
    """A CSV table, column by column.

    Attributes
    ----------
    path : Path
    columns : Mapping[str, ndarray of shape (n_rows,)], read-only
        By the header's names: floats (NaN for an empty field) where every field of the column
        is a number or empty, else ``str`` objects.
    lines : ndarray of int, shape (n_rows,)
        The line of the file each row starts on (1-based; blank lines are skipped), for messages.

    Text columns are object arrays of ``str`` (each distinct label once), so that one long
    field does not make every field of its column as long, as a fixed-width string array would.
    """

    path: Path
    columns: Mapping[str, np.ndarray]
    lines: np.ndarray

    @property
    def n_rows(self) -> int:
        return int(self.lines.size)


def _size(n: int, limit: int | None = None) -> str:
    """``n`` bytes for a message (MB from 1 MiB), with the digits that keep it apart from ``limit``."""
    if n < 1 << 20:
        return f"{n} bytes"
    if limit is None or limit < 1 << 20:
        return f"{n / (1 << 20):.3g} MB"
    return f"{beyond(n / (1 << 20), limit / (1 << 20), digits=3, significant=True)} MB"


def _decode(path: Path, raw: bytes, advice: str) -> str:
    """``raw`` as text: UTF-8 (a byte-order mark is dropped), or one sentence naming the byte."""
    start = len(_BOM) if raw.startswith(_BOM) else 0
    nul = raw.find(b"\x00", start)
    if nul >= 0:
        line = raw.count(b"\n", 0, nul) + 1
        raise TableError(f"Expected text in {path}, got a NUL byte at byte offset {nul} (line {line}), so the file is "
                         "binary or UTF-16; save it as UTF-8.",
                         f"{path.name} with a NUL byte at byte offset {nul} (line {line})")
    try:
        return raw[start:].decode("utf-8")
    except UnicodeDecodeError as err:
        offset = start + err.start
        line = raw.count(b"\n", 0, offset) + 1
        raise TableError(f"Expected UTF-8 text in {path}, got the byte 0x{raw[offset]:02x} at byte offset {offset} "
                         f"(line {line}), which is not UTF-8; save the file as UTF-8.",
                         f"{path.name} with the byte 0x{raw[offset]:02x} at byte offset {offset} (line {line}), "
                         "which is not UTF-8") from None


#: Characters Python's ``str.splitlines`` breaks lines at besides ``\n`` and ``\r``, which CSV does not.
_ODD_BREAKS = "\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"


def _lines(path: Path, text: str, advice: str) -> list[str]:
    """The lines of ``text`` with their line ends, each checked against :data:`MAX_LINE_CHARS`."""
    if any(ch in text for ch in _ODD_BREAKS):  # str.splitlines would break there too; CSV does not
        lines = re.split("(?<=\n)", text)
        if lines and not lines[-1]:
            lines.pop()
    else:  # the common case, in C
        lines = text.splitlines(keepends=True)
    if max(map(len, lines), default=0) > MAX_LINE_CHARS:
        for i, line in enumerate(lines, 1):
            length = len(line.rstrip("\r\n"))
            if length > MAX_LINE_CHARS:
                raise TableError(f"Expected lines of at most {MAX_LINE_CHARS} characters in {path}, got {length} "
                                 f"characters on line {i}; {advice}.",
                                 f"{path.name} with a line of {length} characters (line {i}), more than the "
                                 f"{MAX_LINE_CHARS} a line may have")
    return lines


def _check_row(path: Path, advice: str, row: list[str], line: int) -> None:
    """Refuse a row with a field longer than :data:`MAX_FIELD_CHARS` or more than :data:`MAX_COLUMNS` fields."""
    longest = max(map(len, row), default=0)
    if longest > MAX_FIELD_CHARS:
        column = next(j for j, cell in enumerate(row, 1) if len(cell) == longest)
        raise TableError(f"Expected fields of at most {MAX_FIELD_CHARS} characters in {path}, got one of {longest} "
                         f"characters at line {line}, column {column}; {advice}.",
                         f"{path.name} with a field of {longest} characters (line {line}, column {column}), more "
                         f"than the {MAX_FIELD_CHARS} a field may have")
    if len(row) > MAX_COLUMNS:
        raise TableError(f"Expected at most {MAX_COLUMNS} columns in {path}, got {len(row)} on line {line}; {advice}.",
                         f"{path.name} with {len(row)} columns (line {line}), more than the {MAX_COLUMNS} a table "
                         "may have")


#: Rows parsed before their fields are turned into columns (floats, or interned text).
_CHUNK_ROWS = 4096
#: Distinct values of a text column kept once each (a column's repeated labels cost a pointer).
_MAX_INTERNED = 10_000


class _Columns:
    """The columns of a table, built a chunk of rows at a time: a column stays numbers (float
    arrays) while every field is one, else its fields are kept as text, each distinct value
    once; so a table takes about 8 bytes a field, not a Python string each."""

    def __init__(self, path: Path, header: list[str], advice: str, numbers, text, reread):
        self.path, self.header, self.advice, self.reread = path, header, advice, reread
        self.text = [text is True or name in text for name in header]
        self.strict = [name in numbers and not self.text[j] for j, name in enumerate(header)]
        self.parts = [[] for _ in header]
        self.interned = [{} for _ in header]
        self.lines: list[np.ndarray] = []
        self.end_line = 0

    def add(self, rows: list[list[str]], lines: list[int], end_line: int) -> None:
        """Turn ``rows`` (starting on ``lines``; the last ends on line ``end_line``) into columns."""
        width = len(self.header)
        rows = [row if len(row) == width else (row + [""] * (width - len(row)))[:width] for row in rows]
        line_numbers = np.array(lines, dtype=np.int64)
        for j, cells in enumerate(zip(*rows)):
            if not self.text[j]:
                values = _numbers(self.path, self.header[j], cells, line_numbers, self.advice, self.strict[j])
                if values is not None:
                    self.parts[j].append(values)
                    continue
                self.text[j] = True  # a field that is no number: the column is text, its earlier rows too
                self.parts[j] = self._intern(j, self.reread(j))
            self.parts[j].extend(self._intern(j, cells))
        self.lines.append(line_numbers)
        self.end_line = end_line

    def _intern(self, j: int, cells) -> list[str]:
        seen = self.interned[j]
        if len(seen) > _MAX_INTERNED:
            return list(cells)
        return [seen.setdefault(c, c) for c in cells]

    def columns(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        out = {}
        for j, name in enumerate(self.header):
            parts, self.parts[j] = self.parts[j], None
            if self.text[j]:
                values = np.empty(len(parts), dtype=object)  # as long as the text, not n × its longest field
                values[:] = parts
            else:
                values = np.concatenate(parts) if parts else np.array([], float)
            values.flags.writeable = False
            out[name] = values  # a repeated name: the last column, as csv.DictReader
        lines = np.concatenate(self.lines) if self.lines else np.array([], np.int64)
        lines.flags.writeable = False
        return out, lines


def _parse(path: Path, text: str, advice: str, max_rows: int, rows_why: str, complete: bool, numbers, text_columns,
           required):
    """The header and the columns of a CSV text, within the bounds, a chunk of rows at a time."""
    lines_ = _lines(path, text, advice)
    ends = text.endswith("\n")
    del text
    # a field can be longer than MAX_FIELD_CHARS only on a longer line or in a record of several lines
    every = max(map(len, lines_), default=0) > MAX_FIELD_CHARS
    header, columns, chunk, chunk_lines, line, n_rows, first = None, None, [], [], 1, 0, 0

    def reread(j: int) -> list[str]:
        """Column ``j`` of the rows already turned into columns, parsed again from their lines."""
        rows = csv.reader(lines_[first:columns.end_line])
        return [row[j] if j < len(row) else "" for row in rows if row]

    reader = csv.reader(lines_)
    try:
        for row in reader:
            end = reader.line_num
            if header is None or every or end != line or len(row) != len(header):
                if not row:  # a blank line
                    line = end + 1
                    continue
                _check_row(path, advice, row, line)
                if header is None:
                    header, line, first = row, end + 1, end
                    _check_required(path, advice, header, required)
                    columns = _Columns(path, header, advice, numbers, text_columns, reread)
                    continue
                if complete and len(row) != len(header):
                    raise _cut_short(path, advice, line)
            if n_rows == max_rows:
                raise TableError(f"Expected at most {max_rows} rows{rows_why} in {path}, got more (line {line} is "
                                 f"row {max_rows + 1}); {advice}.",
                                 f"{path.name} with more than {max_rows} rows{rows_why}")
            chunk.append(row)
            chunk_lines.append(line)
            n_rows += 1
            line = end + 1
            if len(chunk) == _CHUNK_ROWS:
                columns.add(chunk, chunk_lines, end)
                chunk, chunk_lines = [], []
    except csv.Error as err:
        raise TableError(f"Expected a CSV table in {path}, got a row the CSV format cannot hold at line {line} "
                         f"({clip(str(err))}); {advice}.",
                         f"{path.name} that is not a CSV table (line {line}: {clip(str(err))})") from None
    if header is None:
        return None, None, None
    if complete and not ends:
        raise _cut_short(path, advice, line - 1)
    if chunk:
        columns.add(chunk, chunk_lines, len(lines_))
    return header, *columns.columns()


def _check_required(path: Path, advice: str, header: list[str], required) -> None:
    missing = [c for c in required if c not in header]
    if missing:
        many = "s" if len(missing) > 1 else ""
        raise TableError(f"Expected the column{many} {', '.join(missing)} in {path}, got a table without "
                         f"{'them' if many else 'it'} (columns {clip(', '.join(header))}); {advice}.",
                         f"{path.name} without the column{many} {', '.join(missing)}")


def _cut_short(path: Path, advice: str, line: int) -> TableError:
    return TableError(f"Expected every row of {path} to have the header's fields and the file to end with a line end, "
                      f"got a row cut short at line {line}; {advice}.",
                      f"{path.name} cut short (a row with missing fields or no final line end)")


def _numbers(path: Path, name: str, cells, lines, advice: str, strict: bool) -> np.ndarray | None:
    """A column's fields as floats (empty: NaN); None if one is not a number and not ``strict``."""
    try:
        values = np.array([float(c) if c else math.nan for c in cells], float)
    except ValueError:
        if not strict:
            return None
        i = next(i for i, c in enumerate(cells) if c and not is_number(c))
        raise TableError(f"Expected a number in column {clip(name)} of {path}, got {shown(cells[i])} at line "
                         f"{lines[i]}; {advice}.",
                         f"{path.name} with {shown(cells[i])} in its column {clip(name)} (line {lines[i]}), which "
                         "holds numbers") from None
    for i in np.flatnonzero(~np.isfinite(values)):
        if cells[i]:
            raise TableError(f"Expected a finite number (or an empty field for none) in column {clip(name)} of {path}, "
                             f"got {shown(cells[i])} at line {lines[i]}; {advice}.",
                             f"{path.name} with {shown(cells[i])} in its column {clip(name)} (line {lines[i]}), which "
                             "holds finite numbers")
    return values


def is_number(text: str) -> bool:
    """Whether ``text`` reads as a number (``float`` takes it: ``nan`` and ``inf`` too)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_table(path: str | os.PathLike, what: str = "a CSV table", advice: str = "correct the file", *,
               max_bytes: int = MAX_TABLE_BYTES, max_rows: int | None = None, rows_why: str = "",
               complete: bool = False, required=(), numbers=(), text=()) -> Table:
    """Read a CSV table within bounds checked before anything of its size is made.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is, with its article (``"an events CSV"``), for messages.
    advice : str
        What to do, ending every message but the encoding's (which says to save it as UTF-8).
    max_bytes : int
        The largest file read, checked against its size before it is opened.
    max_rows : int, optional
        The most rows below the header (default :data:`MAX_ROWS`); ``rows_why`` says why, in
        the message (``" (one per frame of the trial)"``).
    complete : bool
        Refuse a row with fewer or more fields than the header, and a file that does not end
        with a line end: a table probskin wrote and something cut short.
    required : sequence of str
        Columns the table must have.
    numbers : sequence of str
        Columns that must hold finite numbers or empty fields (those present; with
        ``required`` to demand them).
    text : sequence of str, or True
        Columns kept as strings even if every field is a number (names, labels); True for all.

    Returns
    -------
    Table

    Raises
    ------
    TableError
        A ``ValueError`` naming the file, and the line and column where one is at fault: the
        file is missing or not a regular file, larger than ``max_bytes``, not UTF-8 (or holds a
        NUL byte), has a line, a field, more columns or rows than allowed, a row the CSV
        format cannot hold, no header, lacks a required column, or holds a value that is not a
        finite number where numbers go.
    """
    path = Path(path)
    try:
        check_regular_file(path, what, "give the file, not its folder", copy="the table")
    except ValueError as err:
        raise TableError(str(err), f"no readable {path.name}") from None
    size = path.stat().st_size
    if size > max_bytes:
        raise TableError(f"Expected {what} of at most {_size(max_bytes)} at {path}, got {_size(size, max_bytes)}; "
                         f"{advice}.", f"{path.name} of {_size(size, max_bytes)}, more than the {_size(max_bytes)} it "
                         "may have")
    try:
        with open(path, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as err:
        raise TableError(f"Expected a readable file at {path}, got an error ({err.strerror}); check the file's "
                         "permissions.", f"an unreadable {path.name} ({err.strerror})") from None
    if len(raw) > max_bytes:  # it grew since stat
        raise TableError(f"Expected {what} of at most {_size(max_bytes)} at {path}, got more; {advice}.",
                         f"{path.name} of more than the {_size(max_bytes)} it may have")
    decoded = [_decode(path, raw, advice)]
    del raw
    header, columns, lines = _parse(path, decoded.pop(), advice, MAX_ROWS if max_rows is None else max_rows, rows_why,
                                    complete, numbers, text, required)
    if header is None:
        raise TableError(f"Expected a header line in {path}, got an empty file; {advice}.", f"an empty {path.name}")
    return Table(path, FrozenDict(columns), lines)
