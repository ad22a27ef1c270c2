"""The layout of a result folder: its files, its version, and the bounded readers of its tables.

Every result kind (estimate, sample, compare, contrast, batch) has one frozen type with
``save(folder)`` and ``load(folder)`` (:mod:`probskin.results`). This module is what they
share: the names of each kind's files (:data:`FILES`, the one place they are spelt), the
record that carries the folder's layout version (:data:`RECORDS`, ``"layout": 2``),
:func:`folder_kind`, and the checked readers of a folder's JSON records and CSV tables, so
that every kind refuses a truncated, edited or crafted folder in the same one sentence.

A folder written before result folders carried a version (layout 1: probskin up to the
redesign of issue 35) is refused by :func:`check_layout` in one sentence that says so and
what to do: run the command that wrote it again.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from probskin.errors import InputError
from probskin.readers.csvfile import MAX_TABLE_BYTES
from probskin.storage.schema import List, Num, Problem, Str, check_file, read_json

#: The layout of the result folders this version writes and reads.
LAYOUT = 2

#: Result kind -> the files its folder may hold (the one place their names are spelt).
FILES = {
    "estimate": ("angles.csv", "residuals.csv", "result.json", "angles.mot"),
    "sample": ("angles.csv", "posterior.nc", "diagnostics.json", "quantities.csv", "cycles_long.csv", "angles.mot",
               "angles_long.csv"),
    "compare": ("compare.csv", "compare_angles.csv", "compare_pointwise.csv", "compare.json", "compare.png"),
    "contrast": ("contrast.csv", "contrast.json"),
    "batch": ("study.json", "summary.csv", "curves.csv", "curves_subjects.csv", "key_values.csv"),
}
#: Result kind -> its JSON record, which carries ``"layout"`` (and, for a sample, the root
#: attribute ``probskin_layout`` of ``posterior.nc``).
RECORDS = {"estimate": "result.json", "sample": "diagnostics.json", "compare": "compare.json",
           "contrast": "contrast.json", "batch": "study.json"}

#: The values of the ``band`` dimension of a posterior's knee angles (``posterior.nc``):
#: ``absolute`` the full band (marker model, shape discrepancy and landmark error), ``markers``
#: the marker model alone (conditional on the shape model and the landmarks), ``session`` the
#: within-session band (the marker model with only what trials calibrated on the same statics
#: do not share, the artefact's floor; equal to the marker model's when the band has no floor).
BAND_KINDS = ("absolute", "markers", "session")

#: Folder kind -> files that must all be present, most specific kind first (``truth``:
#: :mod:`probskin.report.truth`'s folders of errors against a simulated truth).
FOLDER_KINDS = (
    ("batch", ("study.json", "summary.csv", "curves.csv")),
    ("truth", ("truth.json", "truth_errors.csv")),
    ("compare", ("compare.json", "compare.csv", "compare_angles.csv")),
    ("contrast", ("contrast.json", "contrast.csv")),
    ("sample", ("diagnostics.json", "angles.csv")),
    ("estimate", ("result.json", "angles.csv", "residuals.csv")),
)

#: Largest CSV table read back (the bounded reader's limit), and most bytes per row of one
#: whose rows the record counts.
MAX_CSV_BYTES = MAX_TABLE_BYTES
MAX_ROW_BYTES = 16 << 10
#: Most frames a saved trial may have (as :data:`probskin.inference.validate.MAX_FRAMES`).
MAX_FRAMES = 10_000_000
#: Schema parts every kind's record uses: a count of frames, a list of notes.
COUNT = Num(0, MAX_FRAMES, integer=True)
NOTES = List(Str(10_000), max_len=10_000)
#: What a refusal of a damaged folder tells the user to do.
ADVICE = "report refuses truncated or inconsistent result folders, so write it again"


def folder_kind(folder) -> str:
    """The kind of result folder: ``"estimate"``, ``"sample"``, ``"compare"``, ``"contrast"``,
    ``"batch"`` or ``"truth"``, recognised by its files (:data:`FOLDER_KINDS`).

    Raises
    ------
    InputError
        If ``folder`` is not a folder holding one of the kinds' files.
    """
    folder = Path(folder)
    if folder.is_file():
        raise InputError(f"Expected a result folder at {folder}, got a file; give the folder that holds it "
                         f"({folder.parent}), the --out folder of estimate, sample or compare.")
    if not folder.is_dir():
        raise InputError(f"Expected a result folder at {folder}, but there is no such folder.")
    for kind, names in FOLDER_KINDS:
        if all((folder / name).is_file() for name in names):
            return kind
    expected = "; ".join(f"{kind}: {', '.join(names)}" for kind, names in FOLDER_KINDS)
    raise InputError(
        f"Expected a result folder written by probskin ({expected}), got {folder} without them; "
        "point the report at the --out folder of estimate, sample, compare or batch."
    )


def check_layout(folder, record, kind: str) -> None:
    """Refuse a folder whose record (``RECORDS[kind]``, read) is not of :data:`LAYOUT`.

    Raises
    ------
    InputError
        One sentence: the folder's layout (1 when it has none: written before folders carried
        one) and what to do, run the command that wrote it again.
    """
    if not isinstance(record, Mapping):
        return  # its schema refuses it, naming what it holds
    layout = record.get("layout")
    if layout == LAYOUT:
        return
    found = "1, written before result folders carried a version" if layout is None else repr(layout)
    raise InputError(f"Expected a {kind} folder of layout {LAYOUT} at {folder}, got layout {found} "
                     f"({RECORDS[kind]}); run probskin {kind} again to write it with this version.")


class FolderError(InputError):
    """A damaged result folder: one sentence, with the ``problem`` as a phrase and the
    ``folder``, so that a front end (the report) can say it in its own sentence."""

    def __init__(self, message: str, folder, problem: str):
        super().__init__(message)
        self.folder, self.problem = folder, problem


def refuse(folder, problem: str, advice: str = ADVICE) -> FolderError:
    """The one sentence that refuses a damaged folder, naming ``problem`` (a phrase)."""
    return FolderError(f"Expected a complete, consistent result folder at {folder}, got {problem}; {advice}.",
                       folder, problem)


def read_record(folder: Path, name: str, spec, kind: str | None = None) -> Mapping:
    """``folder/name`` read (bounded), of this layout when ``kind`` is given
    (:func:`check_layout`), and checked against ``spec``; else one sentence naming the field."""
    record = read_json(Path(folder) / name, f"{ADVICE} (in {folder})")
    if kind is not None:
        check_layout(folder, record, kind)
    try:
        check_file(record, spec, name)
    except Problem as err:
        raise refuse(folder, err.phrase) from None
    return record


def read_table(folder, name: str, n_rows: int | None = None, numbers=()) -> Mapping:
    """``folder/name`` read as columns by the bounded reader (:func:`probskin.readers.csvfile.read_table`):
    no larger than :data:`MAX_CSV_BYTES` (nor than :data:`MAX_ROW_BYTES` per row it should hold),
    every row complete, ``numbers`` holding finite numbers or nothing, and (if given) ``n_rows`` rows."""
    from probskin.readers.csvfile import TableError
    from probskin.readers.csvfile import read_table as bounded

    cap = MAX_CSV_BYTES if n_rows is None else min(MAX_CSV_BYTES, (n_rows + 1) * MAX_ROW_BYTES)
    rows = {} if n_rows is None else {"max_rows": n_rows, "rows_why": f" (its record says {n_rows} frames)"}
    try:
        table = bounded(Path(folder) / name, f"a result table {name}", ADVICE, max_bytes=cap, complete=True,
                        numbers=numbers, **rows)
    except TableError as err:
        raise refuse(folder, err.problem) from None
    if n_rows is not None and table.n_rows != n_rows:
        raise refuse(folder, f"{name} with {table.n_rows} rows where its record says {n_rows} frames")
    return table.columns


def check_columns(folder, name: str, table: Mapping, columns, numbers=()) -> Mapping:
    """``table`` (read from ``name`` by :func:`read_table` with the same ``numbers``) has every
    column in ``columns``; a ``frame`` column holds increasing whole numbers, a ``time`` column
    finite ones, and no column of ``numbers`` a value beyond 1e12."""
    missing = [c for c in columns if c not in table]
    if missing:
        raise refuse(folder, f"{name} without the column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    if "frame" in numbers:
        frame = np.asarray(table["frame"], float)
        if not (np.isfinite(frame).all() and (frame == np.round(frame)).all() and (np.abs(frame) < 2**31).all()
                and (np.diff(frame) > 0).all()):
            raise refuse(folder, f"{name} whose frame column is not increasing whole numbers")
    if "time" in numbers and not np.isfinite(np.asarray(table["time"], float)).all():
        raise refuse(folder, f"{name} whose time column holds a value that is not a finite number")
    for column in numbers:
        values = np.asarray(table[column], float)
        if (np.abs(values[np.isfinite(values)]) > 1e12).any():
            raise refuse(folder, f"{name} with a value beyond 1e+12 in its column {column}")
    return table


def trial_key(result) -> tuple:
    """What identifies a result's trial: its file's SHA-256 (or path) and the frame window.

    Results of the same trial (an estimate and a posterior, say) have equal keys.
    """
    trial = dict(result.provenance.get("inputs", {})).get("trial", {})
    return (trial.get("sha256") or trial.get("path"), str(trial.get("path", "")).partition("[")[2])


__all__ = ["ADVICE", "BAND_KINDS", "COUNT", "FILES", "FolderError", "MAX_FRAMES", "NOTES", "FOLDER_KINDS", "LAYOUT", "RECORDS", "check_columns", "check_layout", "folder_kind",
           "read_record", "read_table", "refuse", "trial_key"]
