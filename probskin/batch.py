"""Studies at scale: many subjects × trials × candidate models, on local processes or Dask.

A study file (:mod:`probskin.io.study`) becomes a plan of *units*, one per (subject, trial,
model, method) and one per (subject, trial) for ``compare``. A unit is a small picklable
record (:class:`Unit`); :func:`run_unit`, a plain module-level function, reads the unit's
inputs, runs the library and writes the unit's result folder. :func:`run_study` runs the
plan in this process (``jobs=1``), on a local process pool (``jobs > 1``), or on a Dask
cluster (``scheduler="tcp://HOST:PORT"`` or a ``distributed.Client``), then writes the study
summary.

Guarantees:

- *Reproducible*: a unit's seed comes from the study seed and the unit's identity
  (:func:`unit_seed`), never from scheduling order, so results are byte-identical whatever
  the scheduler or the number of workers.
- *Atomic*: a unit is written into a temporary sibling folder and renamed into place, so a
  unit folder exists only when complete; its ``unit.json`` holds the SHA-256 of every input
  file (model, calibration files, trial) and the settings, hashed together as its ``key``.
- *Resumable*: a re-run skips finished units whose key is unchanged and redoes the others;
  an interrupted run (Ctrl-C, a killed process) leaves only temporary folders, removed by
  the next run.
- *Failure-tolerant*: a unit that raises is recorded in ``failed/<unit>.json`` (its error in
  one sentence) and does not stop the others; a re-run retries it.

Output folder::

    DIR/study.json                 what ran: study, models, units and their status (kind "probskin-batch")
    DIR/summary.csv                one row per unit (per candidate for compare): residuals, ranges, bands
    DIR/curves.csv                 normalised curves across subjects: mean ± SD per model and method
    DIR/curves_subjects.csv        the same curves per subject
    DIR/batch.log                  one line per run: units run, reused, failed; time
    DIR/units/<subject>/<trial>/<method>-<model>/   angles.csv, ... and unit.json
    DIR/units/<subject>/<trial>/compare/            compare.csv, ... and unit.json
    DIR/logs/<unit>.log            each unit's inputs, warnings, timing and any traceback
    DIR/failed/<unit>.json         each failed unit's error

The normalised curves follow the seed paper's Fig. 2 and 3: time runs 0 at the first frame,
0.5 at the turn (the first target posture) and 1 at the last frame; the angle is 0 at one
calibrated posture's value and 1 at the other's (:func:`probskin.curves.normalise_curve`).

References
----------
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and knee
internal/external rotation (Fig. 2 and 3).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import os
import re
import shutil
import socket
import sys
import time
import traceback
import uuid
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.curves import mean_sd, normalise_curve
from probskin.io.atomic import write_text
from probskin.io.study import METHOD_POSTURES, Study, load_study
from probskin.io.tables import read_csv, write_csv, write_json
from probskin.provenance import file_sha256, versions

__all__ = [
    "Unit", "Plan", "BatchResult", "plan_study", "run_study", "run_unit", "unit_seed",
    "summarise", "SUMMARY_COLUMNS", "CURVE_COLUMNS", "SUBJECT_CURVE_COLUMNS",
]

#: Points of the normalised time axis 0, 0.01, ..., 1 on which curves are averaged.
CURVE_POINTS = 101
#: Thread-count variables set to 1 in worker processes (unless already set), so that
#: numpy's BLAS and OpenMP do not oversubscribe the cores the workers share.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
                    "NUMEXPR_NUM_THREADS")
#: Modules imported once by the process pool's fork server, so workers start warm.
PRELOAD = ("probskin.batch", "probskin.estimation", "probskin.inference", "probskin.compare")
#: Rough relative cost of a unit: the longest are started first, which shortens the run.
COST = {"compare": 3, "sample": 2, "proposed": 1, "lu": 1, "local": 0}
UNIT_FILE = "unit.json"
FORMAT = 1

SUMMARY_COLUMNS = (
    "unit", "subject", "trial", "model", "method", "postures", "status",
    "n_frames", "n_frames_estimated", "thigh_rms_mm", "shank_rms_mm", "knee_mismatch_max_mm",
    *(f"{a}_{end}" for a in cv.ANGLE_NAMES for end in ("min", "max")),
    *(f"{a}_band" for a in cv.ANGLE_NAMES),
    "n_frames_failed_diagnostics", "rank", "elpd", "se", "elpd_diff", "dse", "p_loo", "compare_warning",
    "n_warnings", "seconds", "error",
)
CURVE_COLUMNS = ("curve", "trial", "model", "method", "angle", "time", "mean", "sd", "n")
SUBJECT_CURVE_COLUMNS = ("curve", "trial", "model", "method", "angle", "subject", "time", "value")


# --------------------------------------------------------------------------- units
@dataclass(frozen=True)
class Unit:
    """One piece of work: a method on one trial of one subject, with one model (or all, for compare).

    Attributes
    ----------
    id : str
        ``<subject>/<trial>/<method>-<model>``, or ``<subject>/<trial>/compare``; also the
        unit's folder below ``DIR/units``.
    subject, trial, model, method : str
        ``model`` is empty for compare.
    model_file, trial_file : str
        Absolute paths (on a cluster, the same on every worker).
    candidates : tuple of (name, postures, delta)
        The model (one entry), or every model of the trial for compare.
    settings : dict
        What shapes the result besides the input files (method, postures, solver, sampler
        settings, ci, seed); hashed into the key.
    seed : int
        From :func:`unit_seed`.
    key : str
        SHA-256 of the input hashes and settings when planned.
    out : str
        Absolute path of the study's output folder.
    """

    id: str
    subject: str
    trial: str
    model: str
    method: str
    model_file: str
    trial_file: str
    candidates: tuple
    settings: dict = field(hash=False)
    seed: int
    key: str
    out: str

    @property
    def folder(self) -> Path:
        return Path(self.out, "units", self.id)

    @property
    def log_path(self) -> Path:
        return Path(self.out, "logs", self.id + ".log")

    @property
    def failed_path(self) -> Path:
        return Path(self.out, "failed", self.id + ".json")

    @property
    def postures(self) -> tuple[str, ...]:
        """Every posture the unit calibrates, in first-use order."""
        return tuple(dict.fromkeys(p for _, postures, _ in self.candidates for p in postures))


def unit_seed(study_seed: int, unit_id: str) -> int:
    """The seed of a unit: from the study seed and the unit's identity, not from run order.

    Parameters
    ----------
    study_seed : int
        Non-negative.
    unit_id : str

    Returns
    -------
    int
        In [0, 2**32).
    """
    words = np.frombuffer(hashlib.sha256(unit_id.encode("utf-8")).digest()[:16], dtype="<u4")
    return int(np.random.SeedSequence([int(study_seed), *map(int, words)]).generate_state(1)[0])


def _key(hashes: Mapping[str, str | None], settings: Mapping) -> str:
    text = json.dumps({"inputs": dict(hashes), "settings": dict(settings)}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _input_files(model_file: str, trial_file: str, postures: Sequence[str], model) -> dict[str, str]:
    files = {"model": model_file}
    files.update({f"calibration:{p}": str(model.calibration(p).file) for p in postures})
    files["trial"] = trial_file
    return files


def _hash(path: str) -> str | None:
    """SHA-256 of a file, None if it does not exist (the unit then fails, naming it)."""
    return file_sha256(path) if os.path.isfile(path) else None


# --------------------------------------------------------------------------- plan
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def _safe(text: str) -> str:
    return _UNSAFE.sub("_", text).strip(".") or "_"


def subject_ids(files: Sequence[Path]) -> list[str]:
    """Short, distinct names of the subjects' model files.

    The path without its extension, less the folders every subject shares at its start and
    a file name every subject shares at its end: ``subjects/subject_01/model.toml`` and
    ``subjects/subject_02/model.toml`` give ``subject_01`` and ``subject_02``;
    ``models/a.toml`` and ``models/b.toml`` give ``a`` and ``b``.
    """
    parts = [list(Path(f).with_suffix("").parts) for f in files]
    if len({p[-1] for p in parts}) == 1 and all(len(p) > 1 for p in parts):
        parts = [p[:-1] for p in parts]
    while all(len(p) > 1 for p in parts) and len({p[0] for p in parts}) == 1:
        parts = [p[1:] for p in parts]
    return [_safe("-".join(p)) for p in parts]


def _trial_id(model_dir: Path, path: Path) -> tuple[str, str]:
    """(id, file name relative to the subject folder) of a trial."""
    rel = Path(os.path.relpath(path, model_dir)).as_posix()
    if rel.startswith("../"):
        rel = path.name
    stem = rel.rsplit(".", 1)[0] if "." in Path(rel).name else rel
    return _safe(stem.replace("/", "-")), rel


@dataclass(frozen=True)
class Plan:
    """The units of a study, and what the summary needs about its subjects.

    Attributes
    ----------
    study : Study
    out : Path
    units : tuple of Unit
        In study order: subject, trial, model, method.
    subjects : Mapping[str, str]
        Subject id -> model file.
    trials : Mapping[str, tuple of (trial id, relative file name)]
        Per subject, its trials.
    """

    study: Study
    out: Path
    units: tuple
    subjects: Mapping[str, str]
    trials: Mapping[str, tuple]


def _check_posture(model, posture: str, field_name: str, source: str) -> None:
    if posture not in model.calibrations:
        close = difflib.get_close_matches(posture, model.calibration_names, n=1)
        hint = f"did you mean {close[0]!r}?" if close else "add it to the model or change the study."
        raise ValueError(
            f"Expected posture {posture!r} of {field_name} in {source} to be a calibration of {model.path} "
            f"({', '.join(model.calibration_names)}), got no such posture; {hint}"
        )


def _work(study: Study, specs) -> list[tuple]:
    """(model or None, method) pairs to run on a trial whose models are ``specs``."""
    work = [(spec, method) for spec in specs for method in study.methods
            if method != "compare" and len(spec.postures) in METHOD_POSTURES[method]]
    if "compare" in study.methods and len(specs) >= 2:
        work.append((None, "compare"))
    return work


def _unit(study, sid, tid, spec, specs, method, model_file, trial_file, model, sampler_settings, out,
          hashes: dict) -> Unit:
    """One unit, with its seed and the key of its inputs and settings (``hashes``: path -> SHA-256 cache)."""
    candidates = tuple((s.name, s.postures, s.delta) for s in ([spec] if spec else specs))
    uid = f"{sid}/{tid}/{method}-{spec.name}" if spec else f"{sid}/{tid}/compare"
    seed = unit_seed(study.seed, uid)
    settings: dict = {"method": method, "candidates": [[name, list(p), d] for name, p, d in candidates]}
    if method in ("sample", "compare"):
        settings.update(sampler=sampler_settings, ci=study.ci, seed=seed)
        if method == "compare":
            # the leave-one-out method is part of the result: a folder scored before exact
            # refits existed is not reused
            settings.update(loo="psis with exact refits where k > 0.7")
    else:
        settings.update(solver=study.solver)
    postures = tuple(dict.fromkeys(p for c in candidates for p in c[1]))
    inputs = _input_files(str(model_file), str(trial_file), postures, model)
    for path in inputs.values():
        if path not in hashes:
            hashes[path] = _hash(path)
    key = _key({role: hashes[path] for role, path in inputs.items()}, settings)
    return Unit(uid, sid, tid, spec.name if spec else "", method, str(model_file), str(trial_file), candidates,
                settings, seed, key, str(out))


def plan_study(study: Study, out: str | os.PathLike) -> Plan:
    """Every unit of a study, with its seed and input key.

    Reads each subject's model file and hashes the input files; runs nothing.

    Parameters
    ----------
    study : Study
    out : path-like
        The output folder (its absolute path goes into every unit).

    Returns
    -------
    Plan

    Raises
    ------
    ValueError
        If a subject pattern matches nothing, a model file is invalid, a posture of a model
        or curve is not a calibration of some subject, a plain trial name is missing from a
        subject, a trial pattern (of the study, a model or a curve) matches no trial, two
        trials of a subject get the same name, or no unit results.
    """
    from probskin.inference import SamplerSettings
    from probskin.io.model import load_model

    out = Path(out).resolve()
    source = study.source
    files = study.subject_files()
    ids = subject_ids(files)
    if len(set(ids)) != len(ids):
        twice = next(i for k, i in enumerate(ids) if i in ids[:k])
        raise ValueError(
            f"Expected distinct subject names in {source}, got {twice!r} for two model files; "
            "rename one of the folders."
        )
    sampler = SamplerSettings(**study.sampler)
    sampler_settings = {k: getattr(sampler, k) for k in sampler.__dataclass_fields__
                        if k not in ("seed", "jobs", "discrepancy")}
    hashes: dict[str, str | None] = {}
    units, subjects, trials_of = [], {}, {}
    pattern_hits = {p: False for p in study.trials}
    model_hits = {name: False for name in study.models}
    curve_hits = {name: False for name in study.curves}
    for sid, file in zip(ids, files):
        model = load_model(file)
        for spec in study.models.values():
            for posture in spec.postures:
                _check_posture(model, posture, f"models.{spec.name}", source)
        for curve in study.curves.values():
            for key in ("zero", "one"):
                _check_posture(model, getattr(curve, key), f"curves.{curve.name}.{key}", source)
        subjects[sid] = str(file)
        model_dir = file.parent
        matches = study.trial_matches(file)
        for pattern, found in matches.items():
            pattern_hits[pattern] = pattern_hits[pattern] or bool(found)
        trial_files = list(dict.fromkeys(path for found in matches.values() for path in found))
        seen: dict[str, str] = {}
        trials = []
        for path in trial_files:
            tid, rel = _trial_id(model_dir, path)
            if tid in seen:
                raise ValueError(
                    f"Expected distinct trial names for subject {sid} of {source}, got {seen[tid]!r} and "
                    f"{rel!r}, both named {tid!r}; keep one of them in trials."
                )
            seen[tid] = rel
            trials.append((tid, rel))
            specs = [spec for spec in study.models.values() if spec.applies_to(rel)]
            for spec in specs:
                model_hits[spec.name] = True
            for curve in study.curves.values():
                curve_hits[curve.name] = curve_hits[curve.name] or curve.applies_to(rel)
            for spec, method in _work(study, specs):
                unit = _unit(study, sid, tid, spec, specs, method, file, path, model, sampler_settings, out, hashes)
                units.append(unit)
        trials_of[sid] = tuple(trials)
    for what, hits in (("trials", pattern_hits), ("models.{}.trials", model_hits), ("curves.{}.trials", curve_hits)):
        missing = next((k for k, hit in hits.items() if not hit), None)
        if missing is not None:
            name = f"trials entry {missing!r}" if what == "trials" else what.format(missing)
            raise ValueError(
                f"Expected {name} in {source} to match a trial of at least one subject, got none; "
                "check the pattern against the subjects' folders."
            )
    if not units:
        raise ValueError(f"Expected at least one unit of work in {source}, got none; check trials, models and methods.")
    return Plan(study, out, tuple(units), subjects, trials_of)


# --------------------------------------------------------------------------- the worker
def _sentence(err: BaseException) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return text or f"{type(err).__name__} with no message."


def _publish(tmp: Path, final: Path) -> None:
    """Rename the finished ``tmp`` onto ``final``, replacing an older result."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
        os.rename(final, old)
    os.rename(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _finite(a) -> np.ndarray:
    a = np.asarray(a, float)
    return a[np.isfinite(a)]


def _stat(values, how) -> float | None:
    v = _finite(values)
    return float(how(v)) if v.size else None


def _angle_stats(angles_deg: np.ndarray) -> dict:
    out = {}
    for i, name in enumerate(cv.ANGLE_NAMES):
        out[f"{name}_min"] = _stat(angles_deg[:, i], np.min)
        out[f"{name}_max"] = _stat(angles_deg[:, i], np.max)
    return out


def _estimate_row(result) -> dict:
    ok = result.ok
    rms = np.asarray(result.rms_mm)[ok]
    return {
        "n_frames": int(result.n_frames),
        "n_frames_estimated": int(ok.sum()),
        "thigh_rms_mm": _stat(rms[:, 0], lambda v: np.sqrt(np.mean(v**2))),
        "shank_rms_mm": _stat(rms[:, 1], lambda v: np.sqrt(np.mean(v**2))),
        "knee_mismatch_max_mm": _stat(np.asarray(result.knee_mismatch_mm)[ok], np.max),
        **_angle_stats(result.angles_deg[ok]),
    }


def _posterior_row(post) -> dict:
    ok = np.asarray(post.frame_ok)
    median = np.rad2deg(post.median)[ok]
    width = np.rad2deg(post.upper - post.lower)[ok]
    return {
        "n_frames": len(post.frame_numbers),
        "n_frames_estimated": int(ok.sum()),
        **_angle_stats(median),
        **{f"{a}_band": _stat(width[:, i], np.median) for i, a in enumerate(cv.ANGLE_NAMES)},
        "n_frames_failed_diagnostics": int(post.diagnostics.get("n_failed", 0)),
    }


def _compute(unit: Unit, model, tmp: Path) -> list[dict]:
    """Run the unit's method on ``model`` and save its result into ``tmp``; return its summary rows."""
    from probskin.calibration import calibrate, read_trial

    trial = read_trial(unit.trial_file, model)
    calibrated = calibrate(model, unit.postures)
    cals = {name: [calibrated[p] for p in postures] for name, postures, _ in unit.candidates}
    s = unit.settings
    if unit.method in ("local", "lu", "proposed"):
        from probskin.estimation import estimate

        (name, _, delta), = unit.candidates
        result = estimate(trial, cals[name], method=unit.method, delta=delta, solver=s["solver"])
        result.save(tmp)
        return [_estimate_row(result)]
    from probskin.inference import SamplerSettings

    settings = SamplerSettings(**s["sampler"], seed=unit.seed, jobs=1)
    if unit.method == "sample":
        from probskin.inference import sample

        (name, _, delta), = unit.candidates
        post = sample(trial, cals[name], settings, ci=s["ci"], delta=delta)
        post.save(tmp)
        return [_posterior_row(post)]
    from probskin.compare import compare

    result = compare(trial, cals, settings, ci=s["ci"], deltas={name: delta for name, _, delta in unit.candidates})
    result.save(tmp)
    rows = []
    for rank, row in enumerate(result.table):
        rows.append({
            "model": row["candidate"], "postures": ";".join(row["postures"]),
            **_posterior_row(result.posteriors[row["candidate"]]),
            "rank": rank, **{k: row[k] for k in ("elpd", "se", "elpd_diff", "dse", "p_loo")},
            "compare_warning": row["warning"],
        })
    return rows


def run_unit(unit: Unit) -> dict:
    """Run one unit and write its folder, log, and (if it fails) its failure record.

    The result is written into a temporary sibling of the unit's folder and renamed into
    place only when complete, with ``unit.json`` (inputs and their hashes, settings, seed,
    key, timing, warnings and the unit's summary rows). Warnings are recorded, not shown
    (deprecation warnings, meant for library developers, are ignored). An exception becomes ``DIR/failed/<unit>.json`` (its message as one sentence, the
    traceback in the log) and the outcome ``"failed"``; KeyboardInterrupt propagates after
    the temporary folder is removed.

    Parameters
    ----------
    unit : Unit

    Returns
    -------
    dict
        ``{"unit", "status" ("ok" or "failed"), "seconds", "error", "n_warnings"}``.
    """
    from probskin.io.model import load_model

    start = time.perf_counter()
    final = unit.folder
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.name}.tmp-{uuid.uuid4().hex[:8]}")
    log = [f"unit {unit.id}", f"method {unit.method}; seed {unit.seed}",
           *(f"model {name}: postures {', '.join(p)}" + (f"; delta {d}" if d else "") for name, p, d in unit.candidates),
           f"host {socket.gethostname()}, process {os.getpid()}",
           f"started {time.strftime('%Y-%m-%d %H:%M:%S %z')}"]
    notes: list[str] = []
    outcome = {"unit": unit.id, "status": "failed", "seconds": None, "error": "", "n_warnings": 0}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")  # every user-facing warning, each time, into the log
            for category in (DeprecationWarning, PendingDeprecationWarning):
                warnings.simplefilter("ignore", category)  # for developers of the libraries, not users
            try:
                model = load_model(unit.model_file)
                files = _input_files(unit.model_file, unit.trial_file, unit.postures, model)
                inputs = {role: {"path": p, "sha256": _hash(p)} for role, p in files.items()}
                log += ["inputs:", *(f"  {role}: {v['path']} (sha256 {v['sha256']})" for role, v in inputs.items())]
                key = _key({role: v["sha256"] for role, v in inputs.items()}, unit.settings)
                if key != unit.key:
                    notes.append("an input file changed between planning and running; this result uses the new one")
                tmp.mkdir()
                rows = _compute(unit, model, tmp)
                seconds = time.perf_counter() - start
                messages = _warning_lines(caught)
                record = {
                    "unit": unit.id, "subject": unit.subject, "trial": unit.trial, "model": unit.model,
                    "method": unit.method, "status": "ok", "key": key, "seed": unit.seed,
                    "inputs": inputs, "settings": unit.settings, "seconds": round(seconds, 3),
                    "warnings": messages, "notes": notes, "rows": rows, "versions": versions(),
                    "files": sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file()),
                }
                write_json(tmp / UNIT_FILE, record)
                _publish(tmp, final)
                unit.failed_path.unlink(missing_ok=True)
                outcome.update(status="ok", seconds=round(seconds, 3), n_warnings=len(messages))
                log += [f"warnings ({len(messages)}):", *(f"  {m}" for m in messages), *(f"note: {n}" for n in notes),
                        f"finished in {seconds:.2f} s: ok ({', '.join(record['files'])})"]
            except Exception as err:  # noqa: BLE001 - any failure is recorded and the study goes on
                seconds = time.perf_counter() - start
                messages = _warning_lines(caught)
                outcome.update(seconds=round(seconds, 3), error=_sentence(err), n_warnings=len(messages))
                log += [f"warnings ({len(messages)}):", *(f"  {m}" for m in messages),
                        f"failed after {seconds:.2f} s: {outcome['error']}", "",
                        "".join(traceback.format_exception(err)).rstrip()]
                _write_failure(unit, outcome, type(err).__name__)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    unit.log_path.parent.mkdir(parents=True, exist_ok=True)
    write_text(unit.log_path, "\n".join(log) + "\n")
    return outcome


def _warning_lines(caught) -> list[str]:
    counts: dict[str, int] = {}
    for w in caught:
        line = f"{w.category.__name__}: {str(w.message).strip().splitlines()[0] if str(w.message).strip() else ''}"
        counts[line] = counts.get(line, 0) + 1
    return [line if n == 1 else f"{line} (×{n})" for line, n in counts.items()]


def _write_failure(unit: Unit, outcome: dict, kind: str) -> None:
    unit.failed_path.parent.mkdir(parents=True, exist_ok=True)
    write_json(unit.failed_path, {"unit": unit.id, "error": outcome["error"], "type": kind,
                                  "seconds": outcome["seconds"], "log": os.path.relpath(unit.log_path, unit.out)})


def _init_worker() -> None:
    """Pool initializer: one BLAS/OpenMP thread per worker process."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


# --------------------------------------------------------------------------- running
@dataclass(frozen=True)
class BatchResult:
    """What a batch run did.

    Attributes
    ----------
    out : Path
    n_units : int
    n_ran, n_reused, n_failed : int
        Units run now, finished before with the same inputs and settings, and failed.
    failed : tuple of (unit id, error)
    paths : Mapping[str, str]
        ``study``, ``summary``, ``curves``, ``curves_subjects``.
    seconds : float
    """

    out: Path
    n_units: int
    n_ran: int
    n_reused: int
    n_failed: int
    failed: tuple
    paths: Mapping[str, str]
    seconds: float


def _finished(unit: Unit) -> bool:
    path = unit.folder / UNIT_FILE
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return record.get("status") == "ok" and record.get("key") == unit.key


def _clean_temporaries(out: Path) -> None:
    units = out / "units"
    if not units.is_dir():
        return
    for path in sorted(units.rglob(".*"), reverse=True):
        if path.is_dir() and re.fullmatch(r"\..+\.(tmp|old)-[0-9a-f]{8}", path.name):
            shutil.rmtree(path, ignore_errors=True)


@contextmanager
def _lock(out: Path):
    try:
        import fcntl
    except ImportError:  # not on POSIX: no protection against two runs on one folder
        yield
        return
    with open(out / ".batch.lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ValueError(
                f"Expected no other batch writing to {out}, got a lock held by another run; wait for it or stop it."
            ) from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@contextmanager
def _single_threaded_children():
    """Set the :data:`THREAD_VARIABLES` left unset to 1 while worker processes start."""
    unset = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update({name: "1" for name in unset})
    try:
        yield
    finally:
        for name in unset:
            os.environ.pop(name, None)


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="study", unit="unit", file=sys.stderr, dynamic_ncols=True)


def _crash(unit: Unit, err: BaseException) -> dict:
    """The outcome of a unit whose worker raised outside :func:`run_unit` (it died, was killed)."""
    outcome = {"unit": unit.id, "status": "failed", "seconds": None, "n_warnings": 0,
               "error": f"The worker running this unit stopped ({type(err).__name__}: {_sentence(err)}); re-run to retry."}
    try:
        _write_failure(unit, outcome, type(err).__name__)
        unit.log_path.parent.mkdir(parents=True, exist_ok=True)
        write_text(unit.log_path, f"unit {unit.id}\n{outcome['error']}\n")
    except OSError:
        pass  # the failure is still reported in the summary and study.json
    return outcome


def _stop_workers(pool) -> None:
    """End a process pool's workers now (a second Ctrl-C); their temporary folders stay for the next run."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _run_local(units, jobs, bar, outcomes):
    if jobs == 1:
        for unit in units:
            outcomes[unit.id] = run_unit(unit)
            _tick(bar, outcomes[unit.id])
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                                      else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    with _single_threaded_children():
        pool = ProcessPoolExecutor(min(jobs, len(units)), mp_context=ctx, initializer=_init_worker)
        try:
            futures = {pool.submit(run_unit, unit): unit for unit in units}
            for future in as_completed(futures):
                unit = futures[future]
                try:
                    outcomes[unit.id] = future.result()
                except Exception as err:  # noqa: BLE001 - a dead worker fails its unit, not the study
                    outcomes[unit.id] = _crash(unit, err)
                _tick(bar, outcomes[unit.id])
        except KeyboardInterrupt:
            for future in futures:
                future.cancel()
            if bar is not None:
                bar.write("Interrupted: the units running now finish and are kept; press Ctrl-C again to "
                          "abandon them.", file=sys.stderr)
            try:
                pool.shutdown(wait=True, cancel_futures=True)
            except KeyboardInterrupt:
                _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _client(scheduler):
    try:
        from dask.distributed import Client
    except ImportError:
        raise ValueError(
            'Expected dask.distributed for --scheduler, got no such module; install it with pip install "probskin[dask]".'
        ) from None
    if isinstance(scheduler, Client):
        return scheduler, False
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise ValueError(f"Expected a scheduler address such as tcp://HOST:8786, got {scheduler!r}.")
    try:
        return Client(scheduler, timeout="10s"), True
    except (OSError, TimeoutError) as err:
        raise ValueError(
            f"Expected a Dask scheduler at {scheduler}, got no answer ({_sentence(err).rstrip('.')}); "
            "start one with dask scheduler, or check the address."
        ) from None


def _run_dask(units, client, bar, outcomes):
    from dask.distributed import as_completed

    futures = [client.submit(run_unit, unit, pure=False, key=f"probskin-unit-{uuid.uuid4().hex}") for unit in units]
    by_key = {f.key: unit for f, unit in zip(futures, units)}
    try:
        for future in as_completed(futures):
            unit = by_key[future.key]
            try:
                outcomes[unit.id] = future.result()
            except Exception as err:  # noqa: BLE001 - a lost worker fails its unit, not the study
                outcomes[unit.id] = _crash(unit, err)
            _tick(bar, outcomes[unit.id])
    finally:
        client.cancel([f for f in futures if not f.done()])


def _cost(unit: Unit) -> tuple:
    """Sort key of a unit's expected run time: method, number of models, trial file size."""
    try:
        size = os.path.getsize(unit.trial_file)
    except OSError:
        size = 0
    return COST[unit.method], len(unit.candidates), size


def _tick(bar, outcome) -> None:
    if bar is None:
        return
    bar.update(1)
    if outcome["status"] != "ok":
        bar.failed = getattr(bar, "failed", 0) + 1
        bar.set_postfix_str(f"{bar.failed} failed")


def run_study(
    study: Study | str | os.PathLike,
    out: str | os.PathLike,
    *,
    jobs: int = 1,
    scheduler=None,
    progress: bool = False,
) -> BatchResult:
    """Run every unfinished unit of a study and write the study summary.

    Parameters
    ----------
    study : Study or path-like
        A study, or a study file to load.
    out : path-like
        Output folder (created); an existing one is resumed.
    jobs : int
        Local worker processes; 1 runs the units in this process. Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (``tcp://HOST:PORT``) or a connected client; the workers
        must see the inputs and ``out`` at the same absolute paths.
    progress : bool
        A progress bar over units (done / total, ETA) on stderr.

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        On an invalid study (see :func:`probskin.io.study.parse_study`, :func:`plan_study`),
        ``jobs < 1``, an unwritable or locked output folder, a missing dask or an unreachable
        scheduler.
    KeyboardInterrupt
        On Ctrl-C, after cancelling the units not started; finished units stay, and a re-run
        resumes.
    """
    started = time.perf_counter()
    if not isinstance(study, Study):
        study = load_study(study)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"Expected --jobs of at least 1, got {jobs!r}.")
    out = Path(out).resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"Expected a writable output folder at {out}, got an error: {err.strerror}.") from None
    client, owned = _client(scheduler) if scheduler is not None else (None, False)
    try:
        with _lock(out):
            plan = plan_study(study, out)
            _clean_temporaries(out)
            todo = []
            for unit in plan.units:
                if _finished(unit):
                    unit.failed_path.unlink(missing_ok=True)  # left by a run interrupted after it finished
                else:
                    todo.append(unit)
            n_reused = len(plan.units) - len(todo)
            todo.sort(key=_cost, reverse=True)  # longest first: the last units to finish are short
            outcomes: dict[str, dict] = {}
            bar = _progress(len(plan.units), n_reused, progress)
            state = "interrupted"
            try:
                if todo and client is not None:
                    _run_dask(todo, client, bar, outcomes)
                elif todo:
                    _run_local(todo, jobs, bar, outcomes)
                state = "finished"
            finally:
                if bar is not None:
                    bar.close()
                n_failed = sum(o["status"] != "ok" for o in outcomes.values())
                where = f"dask {getattr(client.scheduler, 'address', '')}" if client is not None else f"jobs {jobs}"
                _log_run(out, state, len(plan.units), len(outcomes), n_reused, n_failed,
                         time.perf_counter() - started, where)
            paths = summarise(plan)
    finally:
        if owned:
            client.close()
    failed = tuple((o["unit"], o["error"]) for o in outcomes.values() if o["status"] != "ok")
    return BatchResult(out, len(plan.units), len(outcomes), n_reused, len(failed), failed, paths,
                       time.perf_counter() - started)


def _log_run(out: Path, state, n_units, n_ran, n_reused, n_failed, seconds, where) -> None:
    line = (f"{time.strftime('%Y-%m-%d %H:%M:%S %z')} {state} ({where}): {n_units} units, {n_ran} run, "
            f"{n_reused} reused, {n_failed} failed, {seconds:.1f} s\n")
    with open(out / "batch.log", "a", encoding="utf-8") as fh:
        fh.write(line)


# --------------------------------------------------------------------------- summary
def _write_rows(path: Path, columns: Sequence[str], rows: Sequence[Mapping]) -> None:
    """Rows of dicts as CSV with the given columns (missing cells empty), atomically."""
    write_csv(path, {c: np.array([row.get(c) for row in rows], dtype=object) for c in columns})


def _calibrated(plan: Plan, notes: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Per subject, the calibrated angles (deg) of the postures the curves normalise by."""
    if not plan.study.curves:
        return {}
    from probskin.calibration import calibrate
    from probskin.io.model import load_model

    postures = tuple(dict.fromkeys(p for c in plan.study.curves.values() for p in (c.zero, c.one)))
    out = {}
    for sid, file in plan.subjects.items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                cals = calibrate(load_model(file), postures)
            except (ValueError, OSError) as err:
                notes.append(f"no normalised curves for subject {sid}: {_sentence(err)}")
                continue
        notes += [f"subject {sid}: {line}" for line in _warning_lines(caught)]
        out[sid] = {name: np.rad2deg(cal.angles) for name, cal in cals.items()}
    return out


def _unit_rows(plan: Plan) -> tuple[list, list, dict]:
    """``summary.csv`` rows, ``study.json`` unit entries, and the finished units' records."""
    rows, entries, records = [], [], {}
    for unit in plan.units:
        base = {"unit": unit.id, "subject": unit.subject, "trial": unit.trial, "model": unit.model,
                "method": unit.method, "postures": ";".join(unit.postures)}
        entry = {"id": unit.id, "subject": unit.subject, "trial": unit.trial, "model": unit.model,
                 "method": unit.method, "candidates": [c[0] for c in unit.candidates], "seed": unit.seed,
                 "folder": f"units/{unit.id}", "log": f"logs/{unit.id}.log"}
        if _finished(unit):
            record = records[unit.id] = json.loads((unit.folder / UNIT_FILE).read_text(encoding="utf-8"))
            n_warnings = len(record["warnings"])
            entry.update(status="ok", seconds=record["seconds"], n_warnings=n_warnings)
            rows += [{**base, "status": "ok", "n_warnings": n_warnings, "seconds": record["seconds"], **r}
                     for r in record["rows"]]
        elif unit.failed_path.is_file():
            try:
                error = json.loads(unit.failed_path.read_text(encoding="utf-8"))["error"]
            except (OSError, ValueError, KeyError):
                error = "The unit failed; its failure record is unreadable."
            entry.update(status="failed", error=error, failed=f"failed/{unit.id}.json")
            rows.append({**base, "status": "failed", "error": error})
        else:
            entry.update(status="not run")
            rows.append({**base, "status": "not run"})
        entries.append(entry)
    return rows, entries, records


def _curve_members(plan: Plan, curve, records: dict, calibrated: dict, notes: list) -> dict[tuple, list]:
    """(trial, model, method) -> [(subject, normalised curve)] for one curve."""
    groups: dict[tuple, list] = {}
    index = cv.ANGLE_NAMES.index(curve.angle)
    for unit in plan.units:
        if unit.method == "compare" or unit.id not in records or unit.subject not in calibrated:
            continue
        if not curve.applies_to(dict(plan.trials[unit.subject])[unit.trial]):
            continue
        extremes = calibrated[unit.subject]
        zero, one = extremes[curve.zero][index], extremes[curve.one][index]
        if not abs(one - zero) > 1e-6:
            notes.append(f"no {curve.name} curve for subject {unit.subject}: postures {curve.zero} and "
                         f"{curve.one} have the same calibrated {curve.angle}")
            continue
        cols = read_csv(unit.folder / "angles.csv")
        try:
            _, values = normalise_curve(cols["time"], cols[curve.angle], zero, one, CURVE_POINTS, curve.turn)
        except ValueError as err:
            notes.append(f"no {curve.name} curve for unit {unit.id}: {_sentence(err)}")
            continue
        groups.setdefault((unit.trial, unit.model, unit.method), []).append((unit.subject, values))
    return groups


def _curve_rows(plan: Plan, records: dict, calibrated: dict, notes: list) -> tuple[list, list]:
    """``curves.csv`` rows (mean ± SD across subjects) and ``curves_subjects.csv`` rows."""
    grid = np.linspace(0.0, 1.0, CURVE_POINTS)
    curve_rows, subject_rows = [], []
    for curve in plan.study.curves.values():
        for (trial, model, method), members in sorted(_curve_members(plan, curve, records, calibrated, notes).items()):
            stack = np.array([values for _, values in members])
            n = np.isfinite(stack).sum(axis=0)
            mean, sd = mean_sd(stack)
            head = {"curve": curve.name, "trial": trial, "model": model, "method": method, "angle": curve.angle}
            curve_rows += [{**head, "time": t, "mean": m, "sd": d, "n": int(k)} for t, m, d, k in zip(grid, mean, sd, n)]
            for subject, values in members:
                subject_rows += [{**head, "subject": subject, "time": t, "value": v} for t, v in zip(grid, values)]
    return curve_rows, subject_rows


def summarise(plan: Plan) -> dict[str, str]:
    """Write ``summary.csv``, ``curves.csv``, ``curves_subjects.csv`` and ``study.json``.

    Reads only the unit folders and failure records (and calibrates the curves' postures).
    A planned unit is ``ok`` (finished), ``failed`` (a failure record) or ``not run``.

    Parameters
    ----------
    plan : Plan

    Returns
    -------
    dict
        ``{"study", "summary", "curves", "curves_subjects"}`` -> written path.
    """
    study, out = plan.study, plan.out
    paths = {"study": out / "study.json", "summary": out / "summary.csv", "curves": out / "curves.csv",
             "curves_subjects": out / "curves_subjects.csv"}
    rows, entries, records = _unit_rows(plan)
    _write_rows(paths["summary"], SUMMARY_COLUMNS, rows)
    notes: list[str] = []
    calibrated = _calibrated(plan, notes)
    curve_rows, subject_rows = _curve_rows(plan, records, calibrated, notes)
    _write_rows(paths["curves"], CURVE_COLUMNS, curve_rows)
    _write_rows(paths["curves_subjects"], SUBJECT_CURVE_COLUMNS, subject_rows)

    n_ok = sum(e["status"] == "ok" for e in entries)
    study_file = str(study.path) if study.path else None
    write_json(paths["study"], {
        "kind": "probskin-batch",
        "format": FORMAT,
        "name": study.name,
        "study": {"path": study_file, "sha256": file_sha256(study_file) if study_file else None},
        "versions": versions(),
        "methods": list(study.methods),
        "models": {m.name: {"postures": list(m.postures), "delta": m.delta, "trials": list(m.trials)}
                   for m in study.models.values()},
        "curves": {c.name: {"trials": list(c.trials), "angle": c.angle, "zero": c.zero, "one": c.one,
                            "turn": c.turn} for c in study.curves.values()},
        "sampler": dict(study.sampler), "ci": study.ci, "solver": study.solver, "seed": study.seed,
        "subjects": dict(plan.subjects),
        "calibrated_deg": {sid: {p: dict(zip(cv.ANGLE_NAMES, map(float, a))) for p, a in cals.items()}
                           for sid, cals in calibrated.items()},
        "n_units": len(entries), "n_ok": n_ok, "n_failed": sum(e["status"] == "failed" for e in entries),
        "files": {k: v.name for k, v in paths.items() if k != "study"},
        "columns": {"summary": list(SUMMARY_COLUMNS), "curves": list(CURVE_COLUMNS),
                    "curves_subjects": list(SUBJECT_CURVE_COLUMNS)},
        "notes": notes,
        "units": entries,
    })
    return {k: str(v) for k, v in paths.items()}
