"""The ``batch`` result: a study's tables across its units, and its folder.

:class:`BatchResult` is what :func:`probskin.batch.summary.summarise` writes into a study's
output folder (layout 2): ``study.json`` (``"layout": 2``, the study, its units and their
status, versions, notes), ``summary.csv`` (a row per unit and method), ``curves.csv`` and
``curves_subjects.csv`` (the normalised curves, mean ± SD across subjects and each
subject's), ``key_values.csv`` (each sample unit's key values). The unit folders under
``units/`` are estimate, sample or compare folders of their own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Mapping

from probskin.frozen import freeze_mappings
from probskin.results.layout import COUNT, FILES, LAYOUT, MAX_FRAMES, NOTES, check_columns, read_record, read_table
from probskin.storage.names import MAX_NAME
from probskin.storage.schema import Anything, List, Num, Str, Table

_STUDY, _SUMMARY, _CURVES, _SUBJECTS, _KEY_VALUES = FILES["batch"]
#: Columns of the curve tables and of the key values that the report reads.
CURVES_COLUMNS = ("curve", "trial", "model", "method", "angle", "time", "mean", "sd", "n")
CURVES_SUBJECTS_COLUMNS = ("curve", "trial", "model", "method", "angle", "subject", "time", "value")
KEY_VALUES_COLUMNS = ("unit", "quantity", "median", "lower", "upper", "quantity_unit")
_NAMES = List(Str(MAX_NAME), max_len=100)
#: ``study.json`` of a batch folder.
STUDY = Table({
    "layout": Num(0, 2**31, integer=True),
    "units": List(Table({"id": Str(4096), "status": Str(50), "error": Str(10_000)}, required=("id",)),
                  max_len=MAX_FRAMES),
    "n_units": COUNT, "n_ok": COUNT, "n_failed": COUNT,
    "name": Str(1000, null=True), "subjects": Table(values=Str(4096)), "methods": _NAMES,
    "models": Table(values=Anything(), max_keys=1000), "notes": NOTES,
    "versions": Table(values=Str(200)), "study": Table({"path": Str(4096, null=True), "sha256": Str(128, null=True)},
                                                       null=True),
    "seed": Num(0, 2**64, integer=True, null=True), "sampler": Table(null=True), "ci": Num(0, 1, null=True),
    "solver": Str(100, null=True),
}, required=("units", "n_units"))


@dataclass(frozen=True)
class BatchResult:
    """A study's tables (not its units' results).

    Attributes
    ----------
    study : Mapping
        ``study.json`` (without ``layout``).
    summary, curves, curves_subjects, key_values : Mapping[str, ndarray]
        The columns of ``summary.csv``, ``curves.csv``, ``curves_subjects.csv`` and
        ``key_values.csv``.
    path : Path or None
        The folder the result was read from (:meth:`load`).
    """

    study: Mapping
    summary: Mapping = field(repr=False)
    curves: Mapping = field(repr=False)
    curves_subjects: Mapping = field(repr=False)
    key_values: Mapping = field(default_factory=dict, repr=False)
    path: Path | None = field(default=None, compare=False)

    #: The result kind (:mod:`probskin.results`).
    kind: ClassVar[str] = "batch"

    def __post_init__(self):
        freeze_mappings(self, "study", "summary", "curves", "curves_subjects", "key_values")

    @property
    def label(self) -> str:
        s = self.study
        return f"{s.get('name') or 'study'} ({s.get('n_units', 0)} units, {s.get('n_failed', 0)} failed)"

    @property
    def provenance(self) -> dict:
        """The study's record in the form of the other results' provenance."""
        s = self.study
        return {"versions": s.get("versions") or {}, "inputs": {"study": s.get("study") or {}}, "seed": s.get("seed"),
                "options": {"sampler": s.get("sampler") or {}, "ci": s.get("ci"), "solver": s.get("solver")}}

    def save(self, folder) -> dict[str, str]:
        """Write the four tables and ``study.json`` (last) into ``folder``, atomically each.

        Returns
        -------
        dict
            ``study``, ``summary``, ``curves``, ``curves_subjects``, ``key_values`` -> path.
        """
        from probskin.storage.tables import write_csv, write_json

        folder = Path(folder)
        paths = {"study": folder / _STUDY, "summary": folder / _SUMMARY, "curves": folder / _CURVES,
                 "curves_subjects": folder / _SUBJECTS, "key_values": folder / _KEY_VALUES}
        for key in ("summary", "curves", "curves_subjects", "key_values"):
            write_csv(paths[key], dict(getattr(self, key)))
        write_json(paths["study"], {"layout": LAYOUT, **self.study})
        return {k: str(v) for k, v in paths.items()}

    @classmethod
    def load(cls, folder, draws: bool = True) -> "BatchResult":
        """Read back a folder :meth:`save` wrote.

        ``draws`` is every result type's keyword (:func:`~probskin.results.read.load_result` passes it
        to any kind); a study folder holds no draws, so it changes nothing here.

        Raises
        ------
        InputError
            If the folder is of an earlier layout (run ``probskin batch`` again: its units are
            reused), or a file is missing, truncated or inconsistent.
        """
        folder = Path(folder)
        study = dict(read_record(folder, _STUDY, STUDY, "batch"))
        study.pop("layout")
        summary = check_columns(folder, _SUMMARY, read_table(folder, _SUMMARY), ())
        numbers = ("time", "mean", "sd", "n")
        curves = read_table(folder, _CURVES, numbers=numbers)
        if len(next(iter(curves.values()), ())):
            check_columns(folder, _CURVES, curves, CURVES_COLUMNS, numbers)
        subjects = {}
        if (folder / _SUBJECTS).is_file():
            subjects = read_table(folder, _SUBJECTS, numbers=("time", "value"))
            if len(next(iter(subjects.values()), ())):
                check_columns(folder, _SUBJECTS, subjects, CURVES_SUBJECTS_COLUMNS, ("time", "value"))
        key_values = {}
        if (folder / _KEY_VALUES).is_file():
            numbers = ("median", "lower", "upper")
            key_values = check_columns(folder, _KEY_VALUES, read_table(folder, _KEY_VALUES, numbers=numbers),
                                       KEY_VALUES_COLUMNS, numbers)
        return cls(study, summary, curves, subjects, key_values, path=folder)


__all__ = ["BatchResult", "STUDY"]
