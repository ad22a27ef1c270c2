"""Result tables: CSV with fixed leading columns, OpenSim MOT, and JSON, all written atomically.

Tables are read back by :func:`read_csv`, through the one bounded reader of every CSV table
(:mod:`probskin.readers.csvfile`).
"""

from __future__ import annotations

import csv
import io
import json
import os
from typing import Mapping

import numpy as np

from probskin.errors import InputError
from probskin.storage.atomic import write_text


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (str, np.str_)):
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    return "" if not np.isfinite(v) else f"{v:.6f}"


def write_csv(path: str | os.PathLike, columns: Mapping[str, np.ndarray]) -> None:
    """Write equal-length columns as CSV (header line, NaN as an empty field), atomically.

    Floats are written with 6 decimals, so the same values give byte-identical files; text
    containing a comma, quote or line break is quoted (RFC 4180).
    """
    names = list(columns)
    data = [np.asarray(columns[k]) for k in names]
    n = {len(d) for d in data}
    if len(n) > 1:
        raise InputError(f"Expected columns of equal length, got lengths {sorted(n)}.")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    writer.writerows([_cell(d[i]) for d in data] for i in range(n.pop() if n else 0))
    write_text(path, buffer.getvalue())


def read_csv(path, **bounds) -> dict[str, np.ndarray]:
    """A CSV written by :func:`write_csv`, column by column, read within the bounds of
    :func:`probskin.readers.csvfile.read_table` (``bounds`` are its keywords).

    Columns whose every field is a number (or empty, read as NaN) become float arrays; the
    others stay strings.

    Raises
    ------
    probskin.readers.csvfile.TableError
        A ``ValueError`` naming the file, and the line and column at fault.
    """
    from probskin.readers.csvfile import read_table

    return dict(read_table(path, **bounds).columns)


def write_mot(path: str | os.PathLike, time_s: np.ndarray, columns: Mapping[str, np.ndarray], name: str) -> None:
    """Write an OpenSim motion file (``.mot``, degrees), atomically.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,), s
    columns : Mapping[str, ndarray of shape (n_frames,)]
        Coordinates in degrees; NaN is written as ``nan`` (OpenSim reads it).
    name : str
        The motion's name in the header.
    """
    names = ["time", *columns]
    data = [np.asarray(time_s, float), *[np.asarray(c, float) for c in columns.values()]]
    header = [
        name, "version=1", f"nRows={len(data[0])}", f"nColumns={len(names)}", "inDegrees=yes", "endheader",
        "\t".join(names),
    ]
    rows = ["\t".join(f"{v:.8f}" if np.isfinite(v) else "nan" for v in row) for row in zip(*data)]
    write_text(path, "\n".join(header + rows) + "\n")


def write_json(path: str | os.PathLike, obj) -> None:
    """Write ``obj`` as indented JSON (keys in insertion order), atomically."""
    write_text(path, json_text(obj) + "\n")


def read_json(path) -> object:
    """A JSON file, or a ``ValueError`` naming it and the line where it stops being JSON."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except json.JSONDecodeError as err:
        raise InputError(f"Expected JSON in {path}, got a parse error at line {err.lineno}.") from None


def json_text(obj) -> str:
    """``obj`` as indented, standard JSON: NaN and infinities (not a value JSON has) become
    ``null``, numpy arrays and scalars plain lists and numbers, mappings objects."""
    return json.dumps(_jsonable(obj), indent=2, allow_nan=False)


def _jsonable(o):
    if isinstance(o, Mapping):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not np.isfinite(o):
        return None
    if o is None or isinstance(o, (str, int, float, bool)):
        return o
    raise TypeError(f"Object of type {type(o).__name__} is not JSON serialisable")
