"""Planning a study: its subjects, trials and candidate models become units, each with a seed
and the key of its inputs (:func:`plan_study`). Nothing runs here; model files are read and
input files hashed."""

from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from probskin.batch.units import Unit, hash_file, input_files, unit_key, unit_seed
from probskin.config.study import METHOD_POSTURES, Study
from probskin.errors import InputError
from probskin.storage.names import check_name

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
        The study file, parsed.
    out : Path
        The study's output folder.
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
        raise InputError(
            f"Expected posture {posture!r} of {field_name} in {source} to be a calibration of {model.path} "
            f"({', '.join(model.calibration_names)}), got no such posture; {hint}"
        )
    check_name(posture, f"posture names of {field_name} in {source}", f"rename the calibration in {model.path}")


def _work(study: Study, specs) -> list[tuple]:
    """(model or None, method) pairs to run on a trial whose models are ``specs``."""
    work = [(spec, method) for spec in specs for method in study.methods
            if method != "compare" and len(spec.postures) in METHOD_POSTURES[method]]
    if "compare" in study.methods and len(specs) >= 2:
        work.append((None, "compare"))
    return work


def _unit(study, sid, tid, spec, specs, method, model_file, trial_file, model, sampler_settings, out,
          hashes: dict, others: Sequence[Path] = ()) -> Unit:
    """One unit, with its seed and the key of its inputs and settings (``hashes``: path -> SHA-256 cache).
    ``others``: the subject's other trials, evidence on its landmarks for a sample unit of a study
    with ``[sampler].session``."""
    candidates = tuple((s.name, s.postures, s.delta) for s in ([spec] if spec else specs))
    uid = f"{sid}/{tid}/{method}-{spec.name}" if spec else f"{sid}/{tid}/compare"
    seed = unit_seed(study.seed, uid)
    settings: dict = {"method": method, "candidates": [[name, list(p), d] for name, p, d in candidates]}
    if method in ("sample", "compare"):
        settings.update(sampler=sampler_settings, ci=study.ci, seed=seed)
        if method == "sample" and study.session:
            settings.update(session=[str(path) for path in others])
        if method == "compare":
            # the leave-one-out method is part of the result: a folder scored before exact
            # refits existed is not reused
            settings.update(loo="psis with exact refits where k > 0.7")
    else:
        settings.update(solver=study.solver)
    postures = tuple(dict.fromkeys(p for c in candidates for p in c[1]))
    inputs = input_files(str(model_file), str(trial_file), postures, model, settings.get("session", ()))
    for path in inputs.values():
        if path not in hashes:
            hashes[path] = hash_file(path)
    key = unit_key({role: hashes[path] for role, path in inputs.items()}, settings)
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
    InputError
        If a subject pattern matches nothing, a model file is invalid, a posture of a model
        or curve is not a calibration of some subject, a plain trial name is missing from a
        subject, a trial pattern (of the study, a model or a curve) matches no trial, two
        trials of a subject get the same name, or no unit results.
    """
    from probskin.config.model import load_model
    from probskin.inference import SamplerSettings

    out = Path(out).resolve()
    source = study.source
    files = study.subject_files()
    ids = subject_ids(files)
    if len(set(ids)) != len(ids):
        twice = next(i for k, i in enumerate(ids) if i in ids[:k])
        raise InputError(
            f"Expected distinct subject names in {source}, got {twice!r} for two model files; "
            "rename one of the folders."
        )
    try:
        sampler = SamplerSettings(**study.sampler)
    except InputError as err:  # the settings' names as the study file spells them
        text = err.naming({name: f"sampler.{name}" for name in SamplerSettings.__dataclass_fields__})
        raise InputError(f"In [sampler] of {source}: {text[:1].lower()}{text[1:]}") from None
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
                raise InputError(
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
                unit = _unit(study, sid, tid, spec, specs, method, file, path, model, sampler_settings, out, hashes,
                             [other for other in trial_files if other != path])
                units.append(unit)
        trials_of[sid] = tuple(trials)
    for what, hits in (("trials", pattern_hits), ("models.{}.trials", model_hits), ("curves.{}.trials", curve_hits)):
        missing = next((k for k, hit in hits.items() if not hit), None)
        if missing is not None:
            name = f"trials entry {missing!r}" if what == "trials" else what.format(missing)
            raise InputError(
                f"Expected {name} in {source} to match a trial of at least one subject, got none; "
                "check the pattern against the subjects' folders."
            )
    if not units:
        raise InputError(f"Expected at least one unit of work in {source}, got none; check trials, models and methods.")
    return Plan(study, out, tuple(units), subjects, trials_of)
