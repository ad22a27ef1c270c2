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
from probskin.inference.validate import MAX_FRAMES, check_diagnostics, check_posterior_file
from probskin.readers.csvfile import MAX_TABLE_BYTES
from probskin.storage.names import MAX_NAME, is_safe_name
from probskin.storage.schema import PROVENANCE, Anything, List, Num, Problem, Str, Table, check_file, read_json
from probskin.static_picture import StaticPicture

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


#: Largest CSV table read back (the bounded reader's limit: what fits in 1 GB), and most bytes
#: per row of one whose rows the record counts.
MAX_CSV_BYTES = MAX_TABLE_BYTES
MAX_ROW_BYTES = 16 << 10
#: Most candidates of a comparison.
MAX_CANDIDATES = 100

_COUNT = Num(0, MAX_FRAMES, integer=True)
_NAMES = List(Str(MAX_NAME), max_len=100)
_NOTES = List(Str(10_000), max_len=10_000)
_STATS = Table(values=Num(0, 1e9, null=True), max_keys=100)

#: ``result.json`` of an estimate folder (:meth:`EstimateResult.save`).
RESULT = Table({
    "summary": Table({
        "method": Str(100), "shape": Str(100), "calibrations": List(Str(MAX_NAME), min_len=1, max_len=4),
        "side": Str(100), "n_frames": _COUNT, "n_frames_estimated": _COUNT,
        "status_counts": Table(values=_COUNT, max_keys=100), "median_rms_mm": _STATS,
        "delta": List(Str(100), max_len=4), "max_knee_mismatch_mm": Num(0, 1e9, null=True), "notes": _NOTES,
    }, required=SUMMARY_KEYS),
    "provenance": PROVENANCE,
}, required=REQUIRED_KEYS["estimate"][1])

#: A row of ``compare.json``'s table (:meth:`CompareResult.save`).
COMPARE_ROW = Table({
    "candidate": Str(MAX_NAME), "elpd": Num(), "se": Num(0), "elpd_diff": Num(), "dse": Num(0), "p_loo": Num(),
    "warning": Str(10_000), "n_high_khat": Num(0, 2**53, integer=True, null=True),
    "n_refit": Num(0, 2**53, integer=True, null=True), "dse_blocks": Num(0, null=True), "postures": _NAMES,
}, required=TABLE_KEYS)
#: ``compare.json`` of a compare folder.
COMPARE = Table({
    "table": List(COMPARE_ROW, min_len=1, max_len=MAX_CANDIDATES), "n_observations": Num(0, 2**53, integer=True),
    "frames": List(Num(-2**31, 2**31, integer=True), max_len=MAX_FRAMES), "best": Str(MAX_NAME),
    "provenance": PROVENANCE,
}, required=REQUIRED_KEYS["compare"][1])

#: ``study.json`` of a batch folder (:func:`probskin.batch.summary.summarise`).
STUDY = Table({
    "units": List(Table({"id": Str(4096), "status": Str(50), "error": Str(10_000)}, required=("id",)),
                  max_len=MAX_FRAMES),
    "n_units": _COUNT, "n_ok": _COUNT, "n_failed": _COUNT,
    "name": Str(1000, null=True), "subjects": Table(values=Str(4096)), "methods": _NAMES,
    "models": Table(values=Anything(), max_keys=1000), "notes": _NOTES,
    "versions": Table(values=Str(200)), "study": Table({"path": Str(4096, null=True), "sha256": Str(128, null=True)},
                                                       null=True),
    "seed": Num(0, 2**64, integer=True, null=True), "sampler": Table(null=True), "ci": Num(0, 1, null=True),
    "solver": Str(100, null=True),
}, required=REQUIRED_KEYS["batch"][1])

#: ``truth.json`` of a truth folder (:func:`probskin.report.truth.save_truth`).
TRUTH = Table({"kind": Str(100), "trial": Str(4096, null=True), "ci": Num(0, 1, exclusive=True, null=True),
               "provenance": PROVENANCE})

#: CSV columns that must hold numbers (NaN allowed) wherever the report reads them.
_ANGLE_VALUES = (*ANGLES_COLUMNS[1:], *(c for c in SAMPLE_ANGLES_COLUMNS if c.endswith(("_lower", "_upper", "_map"))))
RESIDUAL_VALUES = ("time", "thigh_rms_mm", "shank_rms_mm", "knee_mismatch_mm")
TRUTH_ERROR_COLUMNS = ("method", "n_frames", *(f"{k}_{a}" for k in ("rmse", "coverage", "band_width")
                                               for a in ANGLES_COLUMNS[2:]))
#: Columns a truth table has when its trial's landmarks were palpated off their bony points.
TRUTH_PALPATED_COLUMNS = tuple(f"rmse_palpated_{a}" for a in ANGLES_COLUMNS[2:])
CURVES_COLUMNS = ("curve", "trial", "model", "method", "angle", "time", "mean", "sd", "n")
CURVES_SUBJECTS_COLUMNS = ("curve", "trial", "model", "method", "angle", "subject", "time", "value")

_ADVICE = "report refuses truncated or inconsistent result folders, so write it again"


def _refuse(folder, problem: str) -> ValueError:
    return ValueError(f"Expected a complete, consistent result folder at {folder}, got {problem}; {_ADVICE}.")


def _record(folder: Path, name: str, spec) -> Mapping:
    """``folder/name`` read (bounded) and checked against ``spec``, or one sentence naming the field."""
    record = read_json(folder / name, f"{_ADVICE} (in {folder})")
    try:
        check_file(record, spec, name)
    except Problem as err:
        raise _refuse(folder, err.phrase) from None
    return record


def _require(folder, name: str, record, keys) -> None:
    if not isinstance(record, Mapping):
        raise _refuse(folder, f"{name} holding {type(record).__name__} instead of a table")
    missing = [k for k in keys if k not in record]
    if missing:
        raise _refuse(folder, f"{name} without {', '.join(map(repr, missing))}")


def _table(folder, name: str, n_rows: int | None = None, numbers=()) -> Mapping:
    """``folder/name`` read as columns by the bounded reader (:func:`probskin.readers.csvfile.read_table`):
    no larger than :data:`MAX_CSV_BYTES` (nor than :data:`MAX_ROW_BYTES` per row it should hold),
    every row complete, ``numbers`` holding finite numbers or nothing, and (if given) ``n_rows`` rows."""
    from probskin.readers.csvfile import TableError, read_table

    cap = MAX_CSV_BYTES if n_rows is None else min(MAX_CSV_BYTES, (n_rows + 1) * MAX_ROW_BYTES)
    rows = {} if n_rows is None else {"max_rows": n_rows, "rows_why": f" (its record says {n_rows} frames)"}
    try:
        table = read_table(Path(folder) / name, f"a result table {name}", _ADVICE, max_bytes=cap, complete=True,
                           numbers=numbers, **rows)
    except TableError as err:
        raise _refuse(folder, err.problem) from None
    if n_rows is not None and table.n_rows != n_rows:
        raise _refuse(folder, f"{name} with {table.n_rows} rows where its record says {n_rows} frames")
    return table.columns


def _check_columns(folder, name: str, table: Mapping, columns, numbers=()) -> Mapping:
    """``table`` (read from ``name`` by :func:`_table` with the same ``numbers``) has every column
    in ``columns``, those the report reads; a ``frame`` column holds increasing whole numbers, a
    ``time`` column finite ones, and no column of ``numbers`` a value beyond 1e12."""
    missing = [c for c in columns if c not in table]
    if missing:
        raise _refuse(folder, f"{name} without the column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    if "frame" in numbers:
        frame = np.asarray(table["frame"], float)
        if not (np.isfinite(frame).all() and (frame == np.round(frame)).all() and (np.abs(frame) < 2**31).all()
                and (np.diff(frame) > 0).all()):
            raise _refuse(folder, f"{name} whose frame column is not increasing whole numbers")
    if "time" in numbers and not np.isfinite(np.asarray(table["time"], float)).all():
        raise _refuse(folder, f"{name} whose time column holds a value that is not a finite number")
    for column in numbers:
        values = np.asarray(table[column], float)
        if (np.abs(values[np.isfinite(values)]) > 1e12).any():
            raise _refuse(folder, f"{name} with a value beyond 1e+12 in its column {column}")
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
    static: StaticPicture | None = field(default=None, repr=False)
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
    static: StaticPicture | None = field(default=None, repr=False)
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
        try:  # its structure was checked when the folder was loaded (check_posterior_file)
            tree = open_datatree(self.posterior_path)
            try:
                return tree.load()
            finally:
                tree.close()
        except Exception as err:  # noqa: BLE001 - h5py and xarray raise many kinds on a damaged file
            raise _refuse(self.path, f"a posterior.nc whose data cannot be read ({type(err).__name__})") from None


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
    meta = _record(folder, "result.json", RESULT)
    n = meta["summary"]["n_frames"]
    angles = _check_columns(folder, "angles.csv", _table(folder, "angles.csv", n, ANGLES_COLUMNS), ANGLES_COLUMNS,
                            ANGLES_COLUMNS)
    residual_values = ("frame", *RESIDUAL_VALUES)
    residuals = _check_columns(folder, "residuals.csv", _table(folder, "residuals.csv", n, residual_values),
                               RESIDUALS_COLUMNS, residual_values)
    return EstimateFolder(folder, _frozen(meta["summary"]), _frozen(meta.get("provenance") or {}),
                          _frozen(angles), _frozen(residuals), StaticPicture.load(folder))


def _load_sample(folder: Path) -> SampleFolder:
    meta = read_json(folder / "diagnostics.json", f"{_ADVICE} (in {folder})")
    try:
        check_diagnostics(meta)
    except Problem as err:
        raise _refuse(folder, err.phrase) from None
    meta = dict(meta)
    angles = _table(folder, "angles.csv", meta["n_frames"], ("frame", *_ANGLE_VALUES))
    provenance = meta.pop("provenance", None) or {}
    shape, calibrations = "", ()
    if (folder / "posterior.nc").is_file():
        per = meta.get("per_frame") or {}
        try:
            check_posterior_file(folder / "posterior.nc", meta.get("n_sampled", len(per.get("frame", ()))),
                                 per.get("frame"))
        except Problem as err:
            raise _refuse(folder, err.phrase) from None
        dt = _open_posterior(folder)
        try:
            shape = _attribute(dt.attrs.get("probskin_shape", ""))
            calibrations = tuple(_attribute(c) for c in np.atleast_1d(dt.attrs.get("probskin_calibrations", ()))[:4])
        finally:
            dt.close()
    angles = _check_columns(folder, "angles.csv", angles, SAMPLE_ANGLES_COLUMNS, ("frame", *_ANGLE_VALUES))
    quantities, cycles = FrozenDict(), FrozenDict()
    if (folder / "quantities.csv").is_file():  # older folders have neither
        quantities = _quantities(folder, meta["n_frames"])
    if (folder / "cycles_long.csv").is_file():
        numbers = ("percent", "value")
        cycles = _check_columns(folder, "cycles_long.csv", _table(folder, "cycles_long.csv", numbers=numbers),
                                CYCLES_COLUMNS, numbers)
    return SampleFolder(folder, _frozen(meta), _frozen(provenance), _frozen(angles), shape, calibrations,
                        quantities, cycles, StaticPicture.load(folder))


def _quantities(folder: Path, n_frames: int) -> Mapping:
    """``quantities.csv`` read as ``contrast`` reads it (:func:`probskin.quantities.values.read_quantities`)."""
    from probskin.readers.csvfile import TableError
    from probskin.quantities.values import QUANTITIES_NUMBERS, read_quantities

    try:
        table = read_quantities(folder / "quantities.csv", n_frames, _ADVICE)[0]
    except TableError as err:
        raise _refuse(folder, err.problem) from None
    return _check_columns(folder, "quantities.csv", table.columns, QUANTITIES_COLUMNS,
                          [c for c in QUANTITIES_NUMBERS if c in table.columns])


def _attribute(value) -> str:
    """A text attribute of ``posterior.nc`` as a label shows it (cut at :data:`MAX_NAME` characters)."""
    text = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
    return text if len(text) <= MAX_NAME else text[:MAX_NAME] + "…"


def _candidate_folder(folder: Path, name) -> Path:
    """The sample folder of candidate ``name``: a plain name, whose folder lies inside ``folder``."""
    from probskin.storage.schema import short

    if not is_safe_name(name):
        raise _refuse(folder, f"compare.json naming the candidate {short(name)}, which is not a plain folder name "
                              "inside the compare folder")
    inside = folder / name
    try:
        resolved, root = inside.resolve(strict=True), folder.resolve(strict=True)
    except (OSError, RuntimeError):
        raise ValueError(f"Expected the sample folder of candidate {name!r} at {inside}, but there is no such "
                         "folder.") from None
    if not resolved.is_relative_to(root) or resolved == root:
        raise _refuse(folder, f"a candidate folder {inside} that leads outside the compare folder (to {resolved})")
    return inside


def _load_compare(folder: Path) -> CompareFolder:
    meta = _record(folder, "compare.json", COMPARE)
    names = [row["candidate"] for row in meta["table"]]
    if len(set(names)) != len(names):
        raise _refuse(folder, "compare.json naming a candidate twice")
    _table(folder, "compare.csv", len(meta["table"]))
    posteriors = {}
    for name in names:
        path = _candidate_folder(folder, name)
        if folder_kind(path) != "sample":
            raise ValueError(f"Expected the sample folder of candidate {name!r} at {path}, got another kind.")
        posteriors[name] = _load_sample(path)
    columns = ("frame", "time", *(f"{name}_{a}" for name in names for a in ANGLES_COLUMNS[2:]))
    compare_angles = _check_columns(folder, "compare_angles.csv", _table(folder, "compare_angles.csv", numbers=columns),
                                    columns, columns)
    return CompareFolder(folder, list(meta["table"]), int(meta["n_observations"]),
                         _frozen(meta.get("provenance") or {}), _frozen(posteriors), _frozen(compare_angles))


def _load_batch(folder: Path) -> BatchFolder:
    study = _record(folder, "study.json", STUDY)
    summary = _check_columns(folder, "summary.csv", _table(folder, "summary.csv"), ())
    numbers = ("time", "mean", "sd", "n")
    curves = _table(folder, "curves.csv", numbers=numbers)
    if len(next(iter(curves.values()), ())):
        _check_columns(folder, "curves.csv", curves, CURVES_COLUMNS, numbers)
    subjects = {}
    if (folder / "curves_subjects.csv").is_file():
        subjects = _table(folder, "curves_subjects.csv", numbers=("time", "value"))
        if len(next(iter(subjects.values()), ())):
            _check_columns(folder, "curves_subjects.csv", subjects, CURVES_SUBJECTS_COLUMNS, ("time", "value"))
    provenance = {"versions": study.get("versions") or {}, "inputs": {"study": study.get("study") or {}},
                  "seed": study.get("seed"), "options": {"sampler": study.get("sampler") or {},
                                                         "ci": study.get("ci"), "solver": study.get("solver")}}
    key_values = {}
    if (folder / "key_values.csv").is_file():  # studies summarised before issue 24 have none
        numbers = ("median", "lower", "upper")
        key_values = _check_columns(folder, "key_values.csv", _table(folder, "key_values.csv", numbers=numbers),
                                    KEY_VALUES_COLUMNS, numbers)
    return BatchFolder(folder, _frozen(study), _frozen(provenance), _frozen(summary), _frozen(curves),
                       _frozen(subjects), _frozen(key_values))


def _load_truth(folder: Path) -> TruthFolder:
    meta = dict(_record(folder, "truth.json", TRUTH))
    provenance = meta.pop("provenance", None) or {}
    truth = {}
    if (folder / "truth_angles.csv").is_file():
        truth = _check_columns(folder, "truth_angles.csv", _table(folder, "truth_angles.csv", numbers=ANGLES_COLUMNS),
                               ANGLES_COLUMNS, ANGLES_COLUMNS)
    numbers = TRUTH_ERROR_COLUMNS[1:] + TRUTH_PALPATED_COLUMNS
    table = _table(folder, "truth_errors.csv", numbers=numbers)
    optional = tuple(c for c in TRUTH_PALPATED_COLUMNS if c in table)
    table = _check_columns(folder, "truth_errors.csv", table, TRUTH_ERROR_COLUMNS, TRUTH_ERROR_COLUMNS[1:] + optional)
    return TruthFolder(folder, _frozen(meta), _frozen(provenance), _frozen(table), _frozen(truth))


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
