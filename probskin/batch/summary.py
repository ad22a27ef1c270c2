"""The study summary: ``summary.csv``, the normalised curves, the key values across subjects
(``key_values.csv``) and ``study.json``, from the unit folders alone (:func:`summarise`).

``key_values.csv`` holds, for each sample unit with a ``quantities.csv``, its ``mean`` rows:
each key value's posterior median and credible interval of the mean over the unit's cycles
(:mod:`probskin.quantities`), which the report draws as a forest plot.

The normalised curves follow the seed paper's Fig. 2 and 3: time runs 0 at the first frame,
0.5 at the turn (the first target posture) and 1 at the last frame; the angle is 0 at one
calibrated posture's value and 1 at the other's (:func:`probskin.normalised.normalise_curve`).

References
----------
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and knee
internal/external rotation (Fig. 2 and 3).
"""

from __future__ import annotations

import warnings
from functools import cache
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.batch.planning import Plan
from probskin.batch.units import is_finished, read_record, sentence, warning_lines
from probskin.normalised import mean_sd, normalise_curve
from probskin.provenance import file_sha256, versions
from probskin.results.batch import BatchResult
from probskin.results.layout import FILES
from probskin.storage.schema import read_json

#: Points of the normalised time axis 0, 0.01, ..., 1 on which curves are averaged.
CURVE_POINTS = 101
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
KEY_VALUE_COLUMNS = ("unit", "subject", "trial", "model", "quantity", "median", "lower", "upper", "quantity_unit",
                     "between_cycle_sd", "n_cycles", "events")


def _columns(columns: Sequence[str], rows: Sequence[Mapping]) -> dict[str, np.ndarray]:
    """Rows of dicts as a table's columns (missing cells None: empty in the CSV)."""
    return {c: np.array([row.get(c) for row in rows], dtype=object) for c in columns}


def _unit_loader():
    """``load(unit)``: a finished unit's result, read through its type
    (:func:`probskin.results.read.load_result`) once per summary, however many curves and key
    values take it; the summary takes bands and key values, so a sample's draws stay unopened."""
    from probskin.results.read import load_result

    read = cache(lambda folder: load_result(folder, draws=False))
    return lambda unit: read(Path(unit.folder))


def _calibrated(plan: Plan, notes: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Per subject, the calibrated angles (deg) of the postures the curves normalise by."""
    if not plan.study.curves:
        return {}
    from probskin.calibration import calibrate
    from probskin.config.model import load_model

    postures = tuple(dict.fromkeys(p for c in plan.study.curves.values() for p in (c.zero, c.one)))
    out = {}
    for sid, file in plan.subjects.items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                cals = calibrate(load_model(file), postures)
            except (ValueError, OSError) as err:
                notes.append(f"no normalised curves for subject {sid}: {sentence(err)}")
                continue
        notes += [f"subject {sid}: {line}" for line in warning_lines(caught)]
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
        record = read_record(unit) if is_finished(unit) else None
        if record is not None:
            records[unit.id] = record
            n_warnings = len(record["warnings"])
            entry.update(status="ok", seconds=record["seconds"], n_warnings=n_warnings)
            rows += [{**base, "status": "ok", "n_warnings": n_warnings, "seconds": record["seconds"], **r}
                     for r in record["rows"]]
        elif unit.failed_path.is_file():
            try:
                error = read_json(unit.failed_path, "run the study again").get("error")
            except (ValueError, AttributeError):
                error = None
            if not isinstance(error, str):
                error = "The unit failed; its failure record is unreadable."
            error = error if len(error) <= 1000 else error[:1000] + "…"
            entry.update(status="failed", error=error, failed=f"failed/{unit.id}.json")
            rows.append({**base, "status": "failed", "error": error})
        else:
            entry.update(status="not run")
            rows.append({**base, "status": "not run"})
        entries.append(entry)
    return rows, entries, records


def _curve_members(plan: Plan, curve, records: dict, calibrated: dict, notes: list, load) -> dict[tuple, list]:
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
        try:
            cols = load(unit).columns()
            _, values = normalise_curve(cols["time"], cols[curve.angle], zero, one, CURVE_POINTS, curve.turn)
        except ValueError as err:
            notes.append(f"no {curve.name} curve for unit {unit.id}: {sentence(err)}")
            continue
        groups.setdefault((unit.trial, unit.model, unit.method), []).append((unit.subject, values))
    return groups


def _curve_rows(plan: Plan, records: dict, calibrated: dict, notes: list, load) -> tuple[list, list]:
    """``curves.csv`` rows (mean ± SD across subjects) and ``curves_subjects.csv`` rows."""
    grid = np.linspace(0.0, 1.0, CURVE_POINTS)
    curve_rows, subject_rows = [], []
    for curve in plan.study.curves.values():
        members_of = _curve_members(plan, curve, records, calibrated, notes, load)
        for (trial, model, method), members in sorted(members_of.items()):
            stack = np.array([values for _, values in members])
            n = np.isfinite(stack).sum(axis=0)
            mean, sd = mean_sd(stack)
            head = {"curve": curve.name, "trial": trial, "model": model, "method": method, "angle": curve.angle}
            curve_rows += [{**head, "time": t, "mean": m, "sd": d, "n": int(k)} for t, m, d, k in zip(grid, mean, sd, n)]
            for subject, values in members:
                subject_rows += [{**head, "subject": subject, "time": t, "value": v} for t, v in zip(grid, values)]
    return curve_rows, subject_rows


def _key_value_rows(plan: Plan, records: dict, notes: list, load) -> list[dict]:
    """``key_values.csv`` rows: the ``mean`` rows of each finished sample unit's ``quantities.csv``."""
    rows = []
    for unit in plan.units:
        if unit.method != "sample" or unit.id not in records:
            continue
        try:
            q = load(unit).quantities
            if not q:
                continue
            cycle = np.asarray(q["cycle"], dtype=str)
            n_cycles = len({c for c in cycle if c != "mean"})
            head = {"unit": unit.id, "subject": unit.subject, "trial": unit.trial, "model": unit.model}
            rows += [{**head, "quantity": str(q["quantity"][i]), "median": q["median"][i], "lower": q["lower"][i],
                      "upper": q["upper"][i], "quantity_unit": str(q["unit"][i]),
                      "between_cycle_sd": q["between_cycle_sd"][i], "n_cycles": n_cycles,
                      "events": str(q["events"][i])} for i in np.flatnonzero(cycle == "mean")]
        except (OSError, ValueError, KeyError) as err:
            notes.append(f"no key values of unit {unit.id}: its quantities.csv is unreadable ({sentence(err)})")
    return rows


def summarise(plan: Plan, last_run: Mapping | None = None) -> dict[str, str]:
    """Write ``summary.csv``, ``curves.csv``, ``curves_subjects.csv``, ``key_values.csv`` and ``study.json``.

    Reads only the unit folders and failure records (and calibrates the curves' postures).
    A planned unit is ``ok`` (finished), ``failed`` (a failure record) or ``not run``.

    Parameters
    ----------
    plan : Plan
    last_run : Mapping, optional
        What the latest run did (its state, ``finished`` or ``interrupted``, and counts of
        units run, reused, failed, stopped and not started), recorded as ``last_run``.

    Returns
    -------
    dict
        ``{"study", "summary", "curves", "curves_subjects", "key_values"}`` -> written path.
    """
    study, out = plan.study, plan.out
    rows, entries, records = _unit_rows(plan)
    notes: list[str] = []
    calibrated = _calibrated(plan, notes)
    load = _unit_loader()
    curve_rows, subject_rows = _curve_rows(plan, records, calibrated, notes, load)
    key_value_rows = _key_value_rows(plan, records, notes, load)
    n_ok = sum(e["status"] == "ok" for e in entries)
    study_file = str(study.path) if study.path else None
    files = dict(zip(("summary", "curves", "curves_subjects", "key_values"), FILES["batch"][1:]))
    record = {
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
        "files": files,
        "columns": {"summary": list(SUMMARY_COLUMNS), "curves": list(CURVE_COLUMNS),
                    "curves_subjects": list(SUBJECT_CURVE_COLUMNS), "key_values": list(KEY_VALUE_COLUMNS)},
        "notes": notes,
        "last_run": dict(last_run or {}),
        "units": entries,
    }
    result = BatchResult(record, _columns(SUMMARY_COLUMNS, rows), _columns(CURVE_COLUMNS, curve_rows),
                         _columns(SUBJECT_CURVE_COLUMNS, subject_rows), _columns(KEY_VALUE_COLUMNS, key_value_rows))
    return result.save(out)
