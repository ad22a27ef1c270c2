"""Finished result folders read back for reports: what kind each is, and its tables.

A folder written by ``estimate`` (``angles.csv``, ``residuals.csv``, ``result.json``),
``sample`` (``angles.csv``, ``posterior.nc``, ``diagnostics.json``, and since issue 24
``quantities.csv`` and ``cycles_long.csv``) or ``compare``
(``compare.csv``, ``compare_angles.csv``, ``compare.json`` and one sample folder per
candidate) is recognised by :func:`folder_kind` and read by :func:`load_folder` into a frozen
record whose methods mirror the in-memory result it was saved from (``columns()``,
``residual_columns()``, ``diagnostics``, ``table``, ``angle_columns()``, …), so every figure
accepts either. A new kind of folder (``batch``) is one more entry in :data:`FOLDER_KINDS`
and :data:`LOADERS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from probskin.frozen import FrozenDict
from probskin.io.tables import read_csv, read_json

#: Folder kind -> files that must all be present, most specific kind first.
FOLDER_KINDS = (
    ("batch", ("study.json", "summary.csv", "curves.csv")),
    ("truth", ("truth.json", "truth_errors.csv")),
    ("compare", ("compare.json", "compare.csv", "compare_angles.csv")),
    ("sample", ("diagnostics.json", "angles.csv")),
    ("estimate", ("result.json", "angles.csv", "residuals.csv")),
)


def folder_kind(folder) -> str:
    """The kind of result folder: ``"estimate"``, ``"sample"`` or ``"compare"``.

    Raises
    ------
    ValueError
        If ``folder`` is not a folder holding one of the kinds' files.
    """
    folder = Path(folder)
    if folder.is_file():
        raise ValueError(f"Expected a result folder at {folder}, got a file; give the folder that holds it "
                         f"({folder.parent}), the --out folder of estimate, sample or compare.")
    if not folder.is_dir():
        raise ValueError(f"Expected a result folder at {folder}, but there is no such folder.")
    for kind, names in FOLDER_KINDS:
        if all((folder / name).is_file() for name in names):
            return kind
    expected = "; ".join(f"{kind}: {', '.join(names)}" for kind, names in FOLDER_KINDS)
    raise ValueError(
        f"Expected a result folder written by probskin ({expected}), got {folder} without them; "
        "point the report at the --out folder of estimate, sample, compare or batch."
    )


#: Folder kind -> (JSON file, keys its writer always writes): a folder without them is refused
#: when loaded, so no report fails half-way (or silently) on it.
REQUIRED_KEYS = {
    "estimate": ("result.json", ("summary",)),
    "sample": ("diagnostics.json", ("n_frames", "ci", "n_failed", "settings")),
    "compare": ("compare.json", ("table", "n_observations")),
    "batch": ("study.json", ("units", "n_units")),
}
#: Keys of ``result.json``'s summary, and of each row of ``compare.json``'s table.
SUMMARY_KEYS = ("method", "shape", "calibrations", "side", "n_frames", "n_frames_estimated", "status_counts",
                "median_rms_mm")
TABLE_KEYS = ("candidate", "elpd", "se", "elpd_diff", "dse", "p_loo", "warning")
#: Columns of the tables the report reads: an estimate's angles and residuals, a posterior's angles.
ANGLES_COLUMNS = ("frame", "time", "flexion", "adduction", "internal_rotation")
RESIDUALS_COLUMNS = ("frame", "time", "thigh_rms_mm", "shank_rms_mm", "knee_mismatch_mm", "status")
#: Columns of a posterior's key values and cycle curves that the report reads.
QUANTITIES_COLUMNS = ("quantity", "cycle", "median", "lower", "upper", "unit", "between_cycle_sd")
CYCLES_COLUMNS = ("cycle", "percent", "angle", "band", "statistic", "value", "foot_off_percent")
KEY_VALUES_COLUMNS = ("unit", "quantity", "median", "lower", "upper", "quantity_unit")
SAMPLE_ANGLES_COLUMNS = (*ANGLES_COLUMNS, *(f"{a}_{b}" for a in ANGLES_COLUMNS[2:] for b in ("lower", "upper", "map")),
                         "status")


def _refuse(folder, problem: str) -> ValueError:
    return ValueError(f"Expected a complete, consistent result folder at {folder}, got {problem}; "
                      "report refuses truncated or inconsistent result folders, so write it again.")


def _require(folder, name: str, record, keys) -> None:
    if not isinstance(record, Mapping):
        raise _refuse(folder, f"{name} holding {type(record).__name__} instead of a table")
    missing = [k for k in keys if k not in record]
    if missing:
        raise _refuse(folder, f"{name} without {', '.join(map(repr, missing))}")


def _check_rows(folder, name: str, n_rows: int | None) -> None:
    """Every row of a CSV has the header's number of fields, the file ends with a line end, and
    (if given) it holds ``n_rows`` rows."""
    import csv

    path = Path(folder) / name
    text = path.read_text(encoding="utf-8")
    rows = list(csv.reader(text.splitlines()))
    if not text.endswith("\n") or any(len(row) != len(rows[0]) for row in rows[1:]):
        raise _refuse(folder, f"{name} cut short (a row with missing fields or no final line end)")
    if n_rows is not None and len(rows) - 1 != n_rows:
        raise _refuse(folder, f"{name} with {len(rows) - 1} rows where its record says {n_rows} frames")


def _check_columns(folder, name: str, table: Mapping, columns) -> Mapping:
    """``table`` (read from ``name``) has every column in ``columns``, those the report reads."""
    missing = [c for c in columns if c not in table]
    if missing:
        raise _refuse(folder, f"{name} without the column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    return table


def _open_posterior(folder: Path):
    from probskin.inference.store import open_datatree

    try:
        return open_datatree(folder / "posterior.nc")
    except Exception as err:  # noqa: BLE001 - h5py and xarray raise many kinds on a damaged file
        raise _refuse(folder, f"a posterior.nc that cannot be read ({type(err).__name__})") from None


@dataclass(frozen=True)
class EstimateFolder:
    """A folder written by ``estimate`` (:meth:`EstimateResult.save`)."""

    path: Path
    summary: Mapping
    provenance: Mapping
    angles: Mapping = field(repr=False)
    residuals: Mapping = field(repr=False)
    kind: str = "estimate"

    @property
    def label(self) -> str:
        return f"{self.summary['method']} ({self.summary['shape']}: {', '.join(self.summary['calibrations'])})"

    def columns(self) -> Mapping:
        """``angles.csv``: frame, time, flexion, adduction, internal_rotation (deg)."""
        return self.angles

    def residual_columns(self) -> Mapping:
        """``residuals.csv``: per-segment RMS (mm), knee mismatch (mm), markers seen, λ, status."""
        return self.residuals


@dataclass(frozen=True)
class SampleFolder:
    """A folder written by ``sample`` (:meth:`PosteriorResult.save`)."""

    path: Path
    diagnostics: Mapping
    provenance: Mapping
    angles: Mapping = field(repr=False)
    shape: str = ""
    calibrations: tuple = ()
    quantities: Mapping = field(default_factory=FrozenDict, repr=False)
    cycles: Mapping = field(default_factory=FrozenDict, repr=False)
    kind: str = "sample"

    @property
    def ci(self) -> float:
        return float(self.diagnostics["ci"])

    @property
    def label(self) -> str:
        return f"{self.shape} ({', '.join(self.calibrations)})" if self.shape else "shape not recorded"

    def columns(self) -> Mapping:
        """``angles.csv``: medians, ``_lower/_upper``, ``_hdi_lower/_hdi_upper``, ``_map`` (deg), status."""
        return self.angles

    @property
    def has_cycles(self) -> bool:
        """Whether the folder has its key values (``quantities.csv``) and cycle curves
        (``cycles_long.csv``); folders written before them have neither."""
        return bool(self.quantities) and bool(self.cycles)

    @cached_property
    def cycle_curves(self):
        """``cycles_long.csv`` as a :class:`~probskin.quantities.curves.CycleCurves` (None without it)."""
        from probskin.quantities.curves import CycleCurves

        if not self.cycles:
            return None
        try:
            return CycleCurves.from_columns(self.cycles, self.ci)
        except ValueError as err:
            raise _refuse(self.path, f"a cycles_long.csv that is not probskin's ({err})") from None

    @property
    def posterior_path(self) -> Path:
        return self.path / "posterior.nc"

    @cached_property
    def datatree(self):
        """The saved ArviZ DataTree (``posterior.nc``), read into memory on first use.

        An attribute, as :attr:`PosteriorResult.datatree` is: the file is read once and
        closed, so nothing is left open.

        Raises
        ------
        ValueError
            If the folder has no ``posterior.nc`` (no frame could be sampled).
        """
        from probskin.inference.store import open_datatree

        if not self.posterior_path.is_file():
            raise ValueError(f"Expected {self.posterior_path}, but there is no such file; no frame was sampled.")
        tree = open_datatree(self.posterior_path)
        try:
            return tree.load()
        finally:
            tree.close()


@dataclass(frozen=True)
class CompareFolder:
    """A folder written by ``compare`` (:meth:`CompareResult.save`)."""

    path: Path
    table: list
    n_observations: int
    provenance: Mapping
    posteriors: Mapping
    compare_angles: Mapping = field(repr=False)
    kind: str = "compare"

    @property
    def best(self) -> str:
        return self.table[0]["candidate"]

    @property
    def label(self) -> str:
        return " vs ".join(row["candidate"] for row in self.table)

    def angle_columns(self) -> Mapping:
        """``compare_angles.csv``: each candidate's median angles and their difference to the best."""
        return self.compare_angles


@dataclass(frozen=True)
class BatchFolder:
    """A folder written by ``batch`` (:mod:`probskin.batch`): the study's tables, not its units."""

    path: Path
    study: Mapping
    provenance: Mapping
    summary: Mapping = field(repr=False)
    curves: Mapping = field(repr=False)
    curves_subjects: Mapping = field(repr=False)
    key_values: Mapping = field(default_factory=FrozenDict, repr=False)
    kind: str = "batch"

    @property
    def label(self) -> str:
        s = self.study
        return f"{s.get('name') or 'study'} ({s.get('n_units', 0)} units, {s.get('n_failed', 0)} failed)"


@dataclass(frozen=True)
class TruthFolder:
    """A folder of results scored against a simulated trial's truth (:func:`probskin.report.truth.save_truth`).

    ``truth`` is its copy of the truth (``truth_angles.csv``: frame, time and the angles, deg),
    empty for a folder written before the copy was kept; ``trial_key(folder)`` names the trial
    it belongs to when ``save_truth`` was given it.
    """

    path: Path
    meta: Mapping
    provenance: Mapping
    table: Mapping = field(repr=False)
    truth: Mapping = field(default_factory=FrozenDict, repr=False)
    kind: str = "truth"

    @property
    def label(self) -> str:
        return f"{self.meta.get('trial') or 'a simulated trial'} against the simulated bone truth"


def _frozen(mapping) -> Mapping:
    return FrozenDict(mapping)


def _load_estimate(folder: Path) -> EstimateFolder:
    meta = read_json(folder / "result.json")
    _require(folder, "result.json", meta, REQUIRED_KEYS["estimate"][1])
    _require(folder, "result.json's summary", meta["summary"], SUMMARY_KEYS)
    for name in ("angles.csv", "residuals.csv"):
        _check_rows(folder, name, int(meta["summary"]["n_frames"]))
    angles = _check_columns(folder, "angles.csv", read_csv(folder / "angles.csv"), ANGLES_COLUMNS)
    residuals = _check_columns(folder, "residuals.csv", read_csv(folder / "residuals.csv"), RESIDUALS_COLUMNS)
    return EstimateFolder(folder, _frozen(meta["summary"]), _frozen(meta.get("provenance", {})),
                          _frozen(angles), _frozen(residuals))


def _load_sample(folder: Path) -> SampleFolder:
    meta = read_json(folder / "diagnostics.json")
    _require(folder, "diagnostics.json", meta, REQUIRED_KEYS["sample"][1])
    _check_rows(folder, "angles.csv", int(meta["n_frames"]))
    provenance = meta.pop("provenance", {})
    shape, calibrations = "", ()
    if (folder / "posterior.nc").is_file():
        dt = _open_posterior(folder)
        shape = str(dt.attrs.get("probskin_shape", ""))
        calibrations = tuple(str(c) for c in np.atleast_1d(dt.attrs.get("probskin_calibrations", ())))
        dt.close()
    angles = _check_columns(folder, "angles.csv", read_csv(folder / "angles.csv"), SAMPLE_ANGLES_COLUMNS)
    tables = {}
    for name, columns in (("quantities.csv", QUANTITIES_COLUMNS), ("cycles_long.csv", CYCLES_COLUMNS)):
        if (folder / name).is_file():  # older folders have neither
            _check_rows(folder, name, None)
            tables[name] = _frozen(_check_columns(folder, name, read_csv(folder / name), columns))
    return SampleFolder(folder, _frozen(meta), _frozen(provenance), _frozen(angles), shape, calibrations,
                        tables.get("quantities.csv", FrozenDict()), tables.get("cycles_long.csv", FrozenDict()))


def _load_compare(folder: Path) -> CompareFolder:
    meta = read_json(folder / "compare.json")
    _require(folder, "compare.json", meta, REQUIRED_KEYS["compare"][1])
    for row in meta["table"]:
        _require(folder, "a row of compare.json's table", row, TABLE_KEYS)
    _check_rows(folder, "compare.csv", len(meta["table"]))
    _check_rows(folder, "compare_angles.csv", None)
    posteriors = {}
    for row in meta["table"]:
        name = row["candidate"]
        if folder_kind(folder / name) != "sample":
            raise ValueError(f"Expected the sample folder of candidate {name!r} at {folder / name}, got another kind.")
        posteriors[name] = _load_sample(folder / name)
    return CompareFolder(folder, list(meta["table"]), int(meta["n_observations"]),
                         _frozen(meta.get("provenance", {})), _frozen(posteriors),
                         _frozen(read_csv(folder / "compare_angles.csv")))


def _load_batch(folder: Path) -> BatchFolder:
    study = read_json(folder / "study.json")
    _require(folder, "study.json", study, REQUIRED_KEYS["batch"][1])
    _check_rows(folder, "summary.csv", None)
    provenance = {"versions": study.get("versions", {}), "inputs": {"study": study.get("study", {})},
                  "seed": study.get("seed"), "options": {"sampler": study.get("sampler", {}),
                                                         "ci": study.get("ci"), "solver": study.get("solver")}}
    subjects, key_values = folder / "curves_subjects.csv", folder / "key_values.csv"
    if key_values.is_file():  # studies summarised before issue 24 have none
        _check_rows(folder, "key_values.csv", None)
    return BatchFolder(folder, _frozen(study), _frozen(provenance), _frozen(read_csv(folder / "summary.csv")),
                       _frozen(read_csv(folder / "curves.csv")),
                       _frozen(read_csv(subjects) if subjects.is_file() else {}),
                       _frozen(_check_columns(folder, "key_values.csv", read_csv(key_values), KEY_VALUES_COLUMNS)
                               if key_values.is_file() else {}))


def _load_truth(folder: Path) -> TruthFolder:
    meta = read_json(folder / "truth.json")
    provenance = meta.pop("provenance", {})
    truth = {}
    if (folder / "truth_angles.csv").is_file():
        _check_rows(folder, "truth_angles.csv", None)
        truth = _check_columns(folder, "truth_angles.csv", read_csv(folder / "truth_angles.csv"), ANGLES_COLUMNS)
    return TruthFolder(folder, _frozen(meta), _frozen(provenance), _frozen(read_csv(folder / "truth_errors.csv")),
                       _frozen(truth))


#: Folder kind -> reader.
LOADERS = {"estimate": _load_estimate, "sample": _load_sample, "compare": _load_compare, "batch": _load_batch,
           "truth": _load_truth}


def load_folder(folder):
    """Read a finished result folder.

    Parameters
    ----------
    folder : path

    Returns
    -------
    EstimateFolder, SampleFolder or CompareFolder

    Raises
    ------
    ValueError
        If the folder is not a probskin result folder or one of its files is malformed.
    """
    folder = Path(folder)
    kind = folder_kind(folder)
    try:
        return LOADERS[kind](folder)
    except KeyError as err:
        raise ValueError(f"Expected the field {err.args[0]!r} in the {kind} files of {folder}, got none.") from None


def trial_key(result) -> tuple:
    """What identifies a result's trial: its file's SHA-256 (or path) and the frame window.

    Results of the same trial (an estimate and a posterior, say) have equal keys.
    """
    trial = dict(result.provenance.get("inputs", {})).get("trial", {})
    return (trial.get("sha256") or trial.get("path"), str(trial.get("path", "")).partition("[")[2])


__all__ = ["FOLDER_KINDS", "LOADERS", "BatchFolder", "CompareFolder", "EstimateFolder", "SampleFolder", "TruthFolder",
           "folder_kind", "load_folder", "trial_key"]
