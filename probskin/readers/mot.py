"""OpenSim motion and storage files (``.mot``, ``.sto``): read the columns of a table.

The format is a header of free lines and ``key=value`` lines (``nRows``, ``nColumns``,
``inDegrees``, …) closed by a line ``endheader``, then a line of tab-separated column names
whose first is ``time``, then one whitespace-separated row of numbers per time step::

    Coordinates
    version=1
    nRows=73
    nColumns=24
    inDegrees=yes
    endheader
    time	pelvis_tilt	...	knee_angle_r	...
    0.40000000	4.84455933	...	-54.91982332	...

Values are returned as written: angles in degrees when ``inDegrees=yes``, translations in
metres. :func:`probskin.storage.tables.write_mot` writes this format.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, NamedTuple

import numpy as np

from probskin.errors import InputError
from probskin.frozen import FrozenDict, readonly
from probskin.readers.files import check_regular_file

_END = "endheader"


class MotTable(NamedTuple):
    """The columns of a ``.mot`` or ``.sto`` file.

    Attributes
    ----------
    names : tuple of str
        Column names after ``time``, in file order.
    time_s : ndarray, shape (n_rows,), s, read-only
    columns : Mapping[str, ndarray of shape (n_rows,)], read-only
        Each column by name, in the file's units.
    in_degrees : bool
        The header's ``inDegrees`` (True when absent: OpenSim writes degrees by default).
    """

    names: tuple[str, ...]
    time_s: np.ndarray
    columns: Mapping[str, np.ndarray]
    in_degrees: bool


def read_mot(path: str | os.PathLike) -> MotTable:
    """Read an OpenSim motion (``.mot``) or storage (``.sto``) file.

    Parameters
    ----------
    path : str or path-like
        A ``.mot`` or ``.sto`` file.

    Returns
    -------
    MotTable
        Unpacks as ``names, time_s, columns, in_degrees``.

    Raises
    ------
    InputError
        If the file is missing, has no ``endheader`` line, a first column other than
        ``time``, duplicate column names, rows of the wrong length or non-numeric values, a
        row count that disagrees with ``nRows``, or time stamps that do not increase.
    """
    path = Path(path)
    check_regular_file(path, "an OpenSim motion file", "give the .mot or .sto file")
    lines = path.read_text(encoding="utf-8", errors="replace").replace("\r\n", "\n").split("\n")
    try:
        end = next(k for k, line in enumerate(lines) if line.strip().lower() == _END)
    except StopIteration:
        raise InputError(
            f"Expected a header closed by an '{_END}' line in {path}, got none; the file is not an "
            "OpenSim .mot or .sto file."
        ) from None
    header = {}
    for line in lines[:end]:
        key, equals, value = line.partition("=")
        if equals:
            header[key.strip()] = value.strip()
    if end + 1 >= len(lines) or not lines[end + 1].strip():
        raise InputError(f"Expected a line of column names after line {end + 1} of {path}, got none.")
    names = [name.strip() for name in lines[end + 1].split("\t")]
    if len(names) == 1:  # some writers separate the names with spaces
        names = lines[end + 1].split()
    if names[0].lower() != "time":
        raise InputError(
            f"Expected the first column of {path} (line {end + 2}) to be 'time', got {names[0]!r}."
        )
    duplicate = next((name for k, name in enumerate(names) if name in names[:k]), None)
    if duplicate is not None:
        raise InputError(f"Expected unique column names in {path}, got {duplicate!r} twice.")
    rows = []
    for lineno, line in enumerate(lines[end + 2 :], start=end + 3):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != len(names):
            raise InputError(
                f"Expected {len(names)} values at line {lineno} of {path} (one per column), got {len(fields)}."
            )
        try:
            rows.append([float(value) for value in fields])
        except ValueError:
            raise InputError(f"Expected numbers at line {lineno} of {path}, got {line.strip()[:60]!r}.") from None
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    if "nRows" in header and header["nRows"] != str(len(rows)):
        raise InputError(
            f"Expected {header['nRows']} data rows in {path} (nRows in the header), got {len(rows)}; "
            "the file looks truncated or its header is wrong."
        )
    if np.any(np.diff(data[:, 0]) <= 0):
        raise InputError(f"Expected increasing time stamps in {path}, got a time that does not increase.")
    columns = {name: readonly(data[:, k]) for k, name in enumerate(names[1:], start=1)}
    in_degrees = header.get("inDegrees", "yes").lower() != "no"
    return MotTable(tuple(names[1:]), readonly(data[:, 0]), FrozenDict(columns), in_degrees)
