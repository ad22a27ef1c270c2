"""Units of work: one method on one trial of one subject, run and written atomically.

A :class:`Unit` is a small picklable record; :func:`run_unit`, a plain module-level function
(so a process pool or a Dask worker can run it), reads the unit's inputs, runs the library
and writes the unit's folder into a temporary sibling, which is renamed into place only when
complete, with ``unit.json``: the inputs and their SHA-256, the settings, the seed, timing,
warnings, the unit's summary rows and the SHA-256 of every file it wrote. :func:`is_finished`
checks all of that before a unit is reused.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import time
import traceback
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.provenance import file_sha256, versions
from probskin.storage.atomic import replace_folder, write_text
from probskin.storage.manifest import (MANIFEST, TEMPORARY_RECORD, check_own_files, journal, mark_temporary,
                                       write_manifest)
from probskin.storage.schema import Bool, List, Num, OneOf, Problem, Str, Table, check_file, read_json
from probskin.storage.tables import json_text, write_json

UNIT_FILE = "unit.json"
#: Keys every finished unit's ``unit.json`` holds; a record without one of them is not reused.
RECORD_KEYS = ("unit", "status", "key", "seed", "inputs", "settings", "seconds", "warnings", "rows", "outputs")
#: What each field of a ``unit.json`` holds (:func:`probskin.storage.schema.check`): a record that
#: lacks a field is run again, one whose field holds something else is refused.
_TEXT = Str(10_000)
UNIT_RECORD = Table({
    "unit": Str(4096), "subject": Str(4096), "trial": Str(4096), "model": Str(4096), "method": Str(100),
    "status": Str(100), "key": Str(128), "seed": Num(0, 2**64, integer=True),
    "inputs": Table(values=Table({"path": Str(4096), "sha256": Str(128, null=True)}), max_keys=1000),
    "settings": Table(), "seconds": Num(0, null=True), "warnings": List(_TEXT, max_len=100_000),
    "notes": List(_TEXT, max_len=100_000),
    "rows": List(Table(values=OneOf((Num(null=True, finite=False), _TEXT, Bool())), max_keys=1000), max_len=10_000),
    "versions": Table(values=Str(200)), "files": List(Str(4096), max_len=1_000_000),
    "outputs": Table(values=Str(128), max_keys=1_000_000),
})
#: Name of the file whose presence in the output folder tells running units to stop: it holds
#: the run's id, and a unit of that run neither starts nor publishes its folder once it exists.
STOP_FILE = ".batch-stop"


@dataclass(frozen=True)
class Unit:
    """One piece of work: a method on one trial of one subject, with one model (or all, for compare).

    A unit runs on its own (a local worker or a Dask worker) and publishes its folder whole,
    so a study stopped half-way resumes at the units not yet done.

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
    run_id : str
        The run that started the unit (set by :func:`probskin.batch.run_study`); a unit
        whose run has been stopped (:data:`STOP_FILE`) does not start or publish.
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
    run_id: str = ""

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


def unit_key(hashes: Mapping[str, str | None], settings: Mapping) -> str:
    """SHA-256 of a unit's input hashes and settings."""
    text = json.dumps({"inputs": dict(hashes), "settings": dict(settings)}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def input_files(model_file: str, trial_file: str, postures: Sequence[str], model,
                session: Sequence[str] = ()) -> dict[str, str]:
    """Role -> path of a unit's input files: the model, each posture's static, the trial, the
    model's functional trials and the other trials of the session a sample unit is given."""
    files = {"model": model_file}
    files.update({f"calibration:{p}": str(model.calibration(p).file) for p in postures})
    files["trial"] = trial_file
    files.update({f"functional:{k}": str(src.file) for k, src in model.functional.items()})
    files.update({f"session:{Path(path).name}": str(path) for path in session})
    return files


def hash_file(path: str) -> str | None:
    """SHA-256 of a file, None if it does not exist (the unit then fails, naming it)."""
    return file_sha256(path) if os.path.isfile(path) else None


def sentence(err: BaseException) -> str:
    """An exception's message as one sentence (its first line)."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return text or f"{type(err).__name__} with no message."


# --------------------------------------------------------------------------- summary rows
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


def _save_quantities(unit: Unit, model, trial, post, tmp: Path) -> None:
    """What ``probskin sample`` writes beside a posterior (:func:`probskin.quantities.export.write_exports`)."""
    from probskin.quantities import trial_cycles, trial_events
    from probskin.quantities.export import write_exports

    cycles, method, _ = trial_cycles(trial_events(unit.trial_file, trial, model), model.side, trial.time_s)
    write_exports(tmp, post, cycles, method)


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
        from probskin.calibration import read_session
        from probskin.inference import sample

        (name, _, delta), = unit.candidates
        session, _ = read_session(model, s.get("session", ()))
        post = sample(trial, cals[name], settings, ci=s["ci"], delta=delta, session=session)
        post.save(tmp)
        _save_quantities(unit, model, trial, post, tmp)
        return [_posterior_row(post)]
    from probskin.comparison import compare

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


# --------------------------------------------------------------------------- running
class UnitStopped(Exception):
    """The unit's run was stopped (:data:`STOP_FILE`) before the unit could start or publish."""


def stop_requested(unit: Unit) -> bool:
    """Whether the run that started ``unit`` has been told to stop."""
    try:
        return Path(unit.out, STOP_FILE).read_text(encoding="utf-8").strip() == unit.run_id != ""
    except OSError:
        return False


def output_hashes(folder: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file below ``folder`` except ``unit.json`` and the
    folder's manifest (:data:`probskin.storage.manifest.MANIFEST`)."""
    return {p.relative_to(folder).as_posix(): file_sha256(p) for p in sorted(folder.rglob("*"))
            if p.is_file() and p.relative_to(folder).as_posix() not in (UNIT_FILE, MANIFEST, TEMPORARY_RECORD)}


def run_unit(unit: Unit) -> dict:
    """Run one unit and write its folder, log, and (if it fails) its failure record.

    The result is written into a temporary sibling of the unit's folder and renamed into
    place only when complete, with ``unit.json`` (inputs and their hashes, settings, seed,
    key, timing, warnings, the unit's summary rows, and the SHA-256 of every file written).
    Warnings are recorded, not shown (deprecation warnings, meant for library developers,
    are ignored). An exception becomes ``DIR/failed/<unit>.json`` (its message as one
    sentence, the traceback in the log) and the outcome ``"failed"``. If the run was stopped
    (:data:`STOP_FILE`) the unit does not start, or does not publish, and its outcome is
    ``"stopped"``, also when the stop made it fail; ``KeyboardInterrupt`` and ``SystemExit``
    propagate after the temporary folder is removed, also when cleanup code turned them into
    another error. A stopped unit leaves no failure record.

    Parameters
    ----------
    unit : Unit

    Returns
    -------
    dict
        ``{"unit", "status" ("ok", "failed" or "stopped"), "seconds", "error", "n_warnings"}``.
    """
    from probskin.config.model import load_model

    outcome = {"unit": unit.id, "status": "failed", "seconds": None, "error": "", "n_warnings": 0}
    if stop_requested(unit):
        return {**outcome, "status": "stopped"}
    start = time.perf_counter()
    final = unit.folder
    final.parent.mkdir(parents=True, exist_ok=True)
    nonce = uuid.uuid4().hex[:16]
    tmp = final.with_name(f".{final.name}.tmp-{nonce}")
    log = [f"unit {unit.id}", f"method {unit.method}; seed {unit.seed}",
           *(f"model {name}: postures {', '.join(p)}" + (f"; delta {d}" if d else "") for name, p, d in unit.candidates),
           f"host {socket.gethostname()}, process {os.getpid()}",
           f"started {time.strftime('%Y-%m-%d %H:%M:%S %z')}"]
    notes: list[str] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")  # every user-facing warning, each time, into the log
            for category in (DeprecationWarning, PendingDeprecationWarning):
                warnings.simplefilter("ignore", category)  # for developers of the libraries, not users
            try:
                model = load_model(unit.model_file)
                files = input_files(unit.model_file, unit.trial_file, unit.postures, model,
                                    unit.settings.get("session", ()))
                inputs = {role: {"path": p, "sha256": hash_file(p)} for role, p in files.items()}
                log += ["inputs:", *(f"  {role}: {v['path']} (sha256 {v['sha256']})" for role, v in inputs.items())]
                key = unit_key({role: v["sha256"] for role, v in inputs.items()}, unit.settings)
                if key != unit.key:
                    notes.append("an input file changed between planning and running; this result uses the new one")
                tmp.mkdir()
                mark_temporary(tmp, nonce)  # a killed run's temporary is then the next run's to remove
                rows = _compute(unit, model, tmp)
                seconds = time.perf_counter() - start
                messages = warning_lines(caught)
                outputs = output_hashes(tmp)
                record = {
                    "unit": unit.id, "subject": unit.subject, "trial": unit.trial, "model": unit.model,
                    "method": unit.method, "status": "ok", "key": key, "seed": unit.seed,
                    "inputs": inputs, "settings": unit.settings, "seconds": round(seconds, 3),
                    "warnings": messages, "notes": notes, "rows": rows, "versions": versions(),
                    "files": sorted(outputs), "outputs": outputs,
                }
                text = json_text(record) + "\n"
                # the folder's own manifest, then the record (a folder with its unit.json is complete):
                # its files are probskin's whatever happens to the run
                write_manifest(tmp, {**{name: {digest} for name, digest in outputs.items()},
                                     UNIT_FILE: {hashlib.sha256(text.encode("utf-8")).hexdigest()}})
                write_text(tmp / UNIT_FILE, text)
                if stop_requested(unit):
                    raise UnitStopped()
                (tmp / TEMPORARY_RECORD).unlink()  # no longer a temporary: published next
                replace_folder(tmp, final)
                unit.failed_path.unlink(missing_ok=True)
                outcome.update(status="ok", seconds=round(seconds, 3), n_warnings=len(messages))
                log += [f"warnings ({len(messages)}):", *(f"  {m}" for m in messages), *(f"note: {n}" for n in notes),
                        f"finished in {seconds:.2f} s: ok ({', '.join(record['files'])})"]
            except UnitStopped:
                outcome.update(status="stopped", seconds=round(time.perf_counter() - start, 3))
                log.append("stopped: the run was interrupted; the result was discarded")
            except Exception as err:  # noqa: BLE001 - any failure is recorded and the study goes on
                stop = _stop_behind(err)
                if stop is not None:  # cleanup code turned the stop into another error: it is still a stop
                    raise stop from err
                seconds = time.perf_counter() - start
                if stop_requested(unit):  # an error the stop caused (a child process hit by Ctrl-C, ...)
                    outcome.update(status="stopped", seconds=round(seconds, 3))
                    log.append(f"stopped: the run was interrupted ({sentence(err)}); the result was discarded")
                else:
                    messages = warning_lines(caught)
                    # the unit's folder, not its temporary one, in the message (a write that failed)
                    error = sentence(err).replace(str(tmp), str(final))
                    outcome.update(seconds=round(seconds, 3), error=error, n_warnings=len(messages))
                    log += [f"warnings ({len(messages)}):", *(f"  {m}" for m in messages),
                            f"failed after {seconds:.2f} s: {outcome['error']}", "",
                            "".join(traceback.format_exception(err)).rstrip()]
                    shutil.rmtree(tmp, ignore_errors=True)  # first: on a full disk, its space is the record's
                    write_failure(unit, outcome, type(err).__name__)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    unit.log_path.parent.mkdir(parents=True, exist_ok=True)
    write_text(unit.log_path, "\n".join(log) + "\n")
    journal(unit.out, [unit.log_path, unit.failed_path])  # probskin's, even if the run is killed before it seals them
    return outcome


def _stop_behind(err: BaseException) -> BaseException | None:
    """The ``SystemExit`` or ``KeyboardInterrupt`` that ``err`` was raised while handling, if any."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, (SystemExit, KeyboardInterrupt)):
            return err
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None


def warning_lines(caught) -> list[str]:
    """Caught warnings as ``Category: message`` lines, repeats counted."""
    counts: dict[str, int] = {}
    for w in caught:
        line = f"{w.category.__name__}: {str(w.message).strip().splitlines()[0] if str(w.message).strip() else ''}"
        counts[line] = counts.get(line, 0) + 1
    return [line if n == 1 else f"{line} (×{n})" for line, n in counts.items()]


def write_failure(unit: Unit, outcome: dict, kind: str) -> None:
    unit.failed_path.parent.mkdir(parents=True, exist_ok=True)
    write_json(unit.failed_path, {"unit": unit.id, "error": outcome["error"], "type": kind,
                                  "seconds": outcome["seconds"], "log": os.path.relpath(unit.log_path, unit.out)})


def crash_outcome(unit: Unit, err: BaseException) -> dict:
    """The outcome of a unit whose worker raised outside :func:`run_unit` (it died, was killed)."""
    outcome = {"unit": unit.id, "status": "failed", "seconds": None, "n_warnings": 0,
               "error": f"The worker running this unit stopped ({type(err).__name__}: {sentence(err)}); re-run to retry."}
    try:
        write_failure(unit, outcome, type(err).__name__)
        unit.log_path.parent.mkdir(parents=True, exist_ok=True)
        write_text(unit.log_path, f"unit {unit.id}\n{outcome['error']}\n")
    except (OSError, ValueError):
        pass  # the failure is still reported in the summary and study.json
    return outcome


# --------------------------------------------------------------------------- reuse
def _advice(unit: Unit) -> str:
    return f"delete the unit's folder {unit.folder} to run the unit again"


def read_record(unit: Unit) -> dict | None:
    """The unit's ``unit.json`` if it holds every key of :data:`RECORD_KEYS`, else None.

    Raises
    ------
    InputError
        If it is not a JSON object probskin could have written (larger than 64 MB, nested
        deeper than 32 levels, not JSON), or a field holds what :data:`UNIT_RECORD` does not
        allow (``rows`` as a string, say): one sentence naming the file and the field. The
        record lists the files probskin wrote in the folder, so a record that cannot be
        trusted is not run again over them.
    """
    path = unit.folder / UNIT_FILE
    if not path.is_file():
        return None
    record = read_json(path, _advice(unit))
    if isinstance(record, dict) and any(k not in record for k in RECORD_KEYS):
        return None
    try:
        check_file(record, UNIT_RECORD, UNIT_FILE)
    except Problem as err:
        raise InputError(f"Expected a batch unit record at {path}, got {err.phrase}; {_advice(unit)}.") from None
    return record


def check_finished(unit: Unit) -> tuple[bool, str]:
    """Whether a unit can be reused, and if not, why (empty when it never finished).

    Reusable: ``unit.json`` holds every key of :data:`RECORD_KEYS`, status ``ok`` and the
    planned key, and every output file it lists exists with its recorded SHA-256 and no other
    file was added (a tampered or damaged result is run again).
    """
    if not (unit.folder / UNIT_FILE).exists():
        return False, ""
    record = read_record(unit)
    if record is None:
        return False, "its unit.json is unreadable or incomplete"
    if record["status"] != "ok" or record["key"] != unit.key:
        return False, ""
    outputs = record["outputs"]
    if not isinstance(outputs, dict) or not outputs:
        return False, "its unit.json lists no output hashes"
    found = output_hashes(unit.folder)
    changed = sorted(set(outputs) ^ set(found) | {k for k in outputs if found.get(k) not in (None, outputs[k])})
    if changed:
        return False, f"its outputs changed since it finished ({', '.join(changed[:3])})"
    return True, ""


def check_own_outputs(unit: Unit) -> None:
    """Refuse to run a unit again whose folder holds a file its ``unit.json`` does not list:
    the new result replaces the whole folder, and that file is not probskin's to delete.

    Raises
    ------
    InputError
        Naming the file (:func:`probskin.storage.atomic.check_own_files`).
    """
    # the folder's manifest lists its files by hash; a folder written before units had one is
    # read by its unit.json, whose outputs are hashes too (the record itself is probskin's)
    record = read_record(unit) if not (unit.folder / MANIFEST).exists() and (unit.folder / UNIT_FILE).exists() else None
    listed = None
    if record is not None and isinstance(record.get("outputs"), dict):
        listed = {name: {digest} for name, digest in record["outputs"].items() if isinstance(digest, str)}
        listed[UNIT_FILE] = {file_sha256(unit.folder / UNIT_FILE)}
    check_own_files(unit.folder, ["."], "batch unit folder", listed=listed, changed=True)


def is_finished(unit: Unit) -> bool:
    """Whether a unit finished with its planned inputs and settings and its outputs are intact."""
    return check_finished(unit)[0]
