"""Finished result folders read back for reports: what kind each is, and its tables.

A folder written by ``estimate`` (``angles.csv``, ``residuals.csv``, ``result.json``),
``sample`` (``angles.csv``, ``posterior.nc``, ``diagnostics.json``) or ``compare``
(``compare.csv``, ``compare_angles.csv``, ``compare.json`` and one sample folder per
candidate) is recognised by :func:`folder_kind` and read by :func:`load_folder` into a frozen
record whose methods mirror the in-memory result it was saved from (``columns()``,
``residual_columns()``, ``diagnostics``, ``table``, ``angle_columns()``, …), so every figure
accepts either. A new kind of folder (``batch``) is one more entry in :data:`FOLDER_KINDS`
and :data:`LOADERS`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from probskin.frozen import FrozenDict
from probskin.io.tables import read_csv

#: Folder kind -> files that must all be present, most specific kind first.
FOLDER_KINDS = (
    ("batch", ("study.json", "summary.csv", "curves.csv")),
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


def _read_json(path) -> dict:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise ValueError(f"Expected JSON in {path}, got a parse error at line {err.lineno}.") from None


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
    def posterior_path(self) -> Path:
        return self.path / "posterior.nc"

    def datatree(self):
        """The saved ArviZ DataTree (``posterior.nc``).

        Raises
        ------
        ValueError
            If the folder has no ``posterior.nc`` (no frame could be sampled).
        """
        from probskin.inference.result import load_posterior

        if not self.posterior_path.is_file():
            raise ValueError(f"Expected {self.posterior_path}, but there is no such file; no frame was sampled.")
        return load_posterior(self.posterior_path)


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
    kind: str = "batch"

    @property
    def label(self) -> str:
        s = self.study
        return f"{s.get('name') or 'study'} ({s.get('n_units', 0)} units, {s.get('n_failed', 0)} failed)"


def _frozen(mapping) -> Mapping:
    return FrozenDict(mapping)


def _load_estimate(folder: Path) -> EstimateFolder:
    meta = _read_json(folder / "result.json")
    return EstimateFolder(folder, _frozen(meta["summary"]), _frozen(meta.get("provenance", {})),
                          _frozen(read_csv(folder / "angles.csv")), _frozen(read_csv(folder / "residuals.csv")))


def _load_sample(folder: Path) -> SampleFolder:
    meta = _read_json(folder / "diagnostics.json")
    provenance = meta.pop("provenance", {})
    shape, calibrations = "", ()
    if (folder / "posterior.nc").is_file():
        from probskin.inference.result import load_posterior

        dt = load_posterior(folder / "posterior.nc")
        shape = str(dt.attrs.get("probskin_shape", ""))
        calibrations = tuple(str(c) for c in np.atleast_1d(dt.attrs.get("probskin_calibrations", ())))
        dt.close()
    return SampleFolder(folder, _frozen(meta), _frozen(provenance), _frozen(read_csv(folder / "angles.csv")),
                        shape, calibrations)


def _load_compare(folder: Path) -> CompareFolder:
    meta = _read_json(folder / "compare.json")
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
    study = _read_json(folder / "study.json")
    provenance = {"versions": study.get("versions", {}), "inputs": {"study": study.get("study", {})},
                  "seed": study.get("seed"), "options": {"sampler": study.get("sampler", {}),
                                                         "ci": study.get("ci"), "solver": study.get("solver")}}
    subjects = folder / "curves_subjects.csv"
    return BatchFolder(folder, _frozen(study), _frozen(provenance), _frozen(read_csv(folder / "summary.csv")),
                       _frozen(read_csv(folder / "curves.csv")),
                       _frozen(read_csv(subjects) if subjects.is_file() else {}))


#: Folder kind -> reader.
LOADERS = {"estimate": _load_estimate, "sample": _load_sample, "compare": _load_compare, "batch": _load_batch}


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


__all__ = ["FOLDER_KINDS", "LOADERS", "BatchFolder", "CompareFolder", "EstimateFolder", "SampleFolder", "folder_kind",
           "load_folder", "trial_key"]
