"""The study file: which subjects, trials, candidate shape models and methods a batch runs.

A study file is TOML; subjects are model files relative to the study file's folder, trials
are files relative to each subject's model folder, and both may be glob patterns::

    name = "three simulated subjects"          # optional title
    subjects = ["subjects/subject_*/model.toml"]
    trials = ["flexion_4s.trc", "rotation_*.trc"]
    methods = ["lu", "proposed", "sample", "compare"]

    [models]                                   # candidate shape models: name = postures
    extended = ["extended"]                    # one posture: rigid (local, lu, sample)
    flexion = { postures = ["extended", "flexed"], delta = "flexion", trials = ["flexion_*"] }
    four = ["flexed_internal", "flexed_external", "extended_internal", "extended_external"]

    [sampler]                                  # optional: sample and compare settings
    tau = 0.1
    ci = 0.9
    seed = 0
    session = true                             # a subject's other trials are evidence on its landmarks

    [estimate]                                 # optional
    solver = "lm"

    [curves.flexion]                           # optional: the seed's Fig. 2 normalised curves
    trials = ["flexion_*"]
    angle = "flexion"
    zero = "extended"                          # posture whose calibrated angle maps to 0
    one = "flexed"                             # ... and to 1
    turn = "midpoint"                          # or "extremum"

:func:`parse_study` validates the parsed table and is where every rule lives; :func:`load_study`
reads a file. :meth:`Study.subject_files` and :meth:`Study.trial_files` resolve the patterns.
Whether the postures exist in each subject's model is checked by :mod:`probskin.batch`, which
reads the models. See ``docs/batch.md``.
"""

from __future__ import annotations

import difflib
import fnmatch
import glob
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from probskin.config.tomlfile import Fields, describe, first_repeat, read_toml, shown
from probskin.conventions import ANGLE_NAMES, check_level
from probskin.errors import InputError
from probskin.storage.names import is_safe_name

#: Keys of the top-level table; the first four are required.
TOP_LEVEL_KEYS = ("subjects", "trials", "methods", "models", "name", "sampler", "estimate", "curves")
REQUIRED_TOP_LEVEL_KEYS = TOP_LEVEL_KEYS[:4]
#: What a batch can run per trial: the three estimators, the posterior, the PSIS-LOO comparison.
METHODS = ("local", "lu", "proposed", "sample", "compare")
#: Number of postures each method accepts in a model (compare takes every model of a trial).
METHOD_POSTURES = {"local": (1,), "lu": (1,), "proposed": (2, 4), "sample": (1, 2, 4)}
MODEL_KEYS = ("postures", "delta", "trials")
#: Keys of ``[sampler]``: :class:`probskin.inference.SamplerSettings` fields (not ``jobs``) and ``ci``.
SAMPLER_KEYS = ("tau", "likelihood", "nu", "n_walkers", "draws", "target_ess_bulk", "target_ess_tail", "max_steps",
                "seed", "ci", "session")
LIKELIHOODS = ("gaussian", "student_t")
ESTIMATE_KEYS = ("solver",)
SOLVERS = ("lm", "ipopt")
CURVE_KEYS = ("trials", "angle", "zero", "one", "turn")
TURNS = ("midpoint", "extremum")
DEFAULT_CI = 0.9
DEFAULT_SOLVER = "lm"
#: Folder of a trial's comparison unit, so no model may take this name.
RESERVED_NAMES = ("compare",)


@dataclass(frozen=True)
class ModelSpec:
    """A candidate shape model of the study.

    Attributes
    ----------
    name : str
    postures : tuple of str
        One (rigid), two (linear) or four (bilinear) calibration postures, in order.
    delta : str or None
        Driving angle of a two-posture model; None for the default (the angle that differs most).
    trials : tuple of str
        Patterns of the trials the model applies to (matched against the trial's file name
        relative to the subject folder, with or without its extension); empty for every trial.
    """

    name: str
    postures: tuple[str, ...]
    delta: str | None = None
    trials: tuple[str, ...] = ()

    def applies_to(self, trial: str) -> bool:
        """Whether the trial (a relative file name such as ``"flexion_4s.trc"``) is one of the model's."""
        return not self.trials or any(_matches(trial, pattern) for pattern in self.trials)


@dataclass(frozen=True)
class CurveSpec:
    """A normalised curve across subjects, as in the seed's Fig. 2 and 3.

    Time runs 0 (first frame) → 0.5 (the turn) → 1 (last frame); the angle is 0 at the
    ``zero`` posture's calibrated value and 1 at the ``one`` posture's.

    Attributes
    ----------
    name : str
    trials : tuple of str
        Patterns of the trials normalised (as :attr:`ModelSpec.trials`).
    angle : {"flexion", "adduction", "internal_rotation"}
    zero, one : str
        Postures whose calibrated angles map to 0 and 1.
    turn : {"midpoint", "extremum"}
        The instant mapped to 0.5: the trial's mid-time, or the frame where the normalised
        angle is farthest from its starting value (the first target reached).
    """

    name: str
    trials: tuple[str, ...]
    angle: str
    zero: str
    one: str
    turn: str = "midpoint"

    def applies_to(self, trial: str) -> bool:
        return any(_matches(trial, pattern) for pattern in self.trials)


@dataclass(frozen=True)
class Study:
    """A validated study file.

    Attributes
    ----------
    subjects : tuple of str
        Model file patterns, relative to :attr:`base_dir`.
    trials : tuple of str
        Trial file patterns, relative to each subject's model folder.
    methods : tuple of str
        Among :data:`METHODS`, in file order.
    models : Mapping[str, ModelSpec], read-only
    sampler : Mapping[str, object], read-only
        The ``[sampler]`` keys given, except ``ci`` and ``session`` (the others take
        :class:`probskin.inference.SamplerSettings` defaults).
    ci : float
        Credible mass of the bands.
    session : bool
        ``[sampler].session``: a sample unit takes the subject's other trials of the study
        (recorded with the same markers, calibrated on the same statics) as evidence on its
        landmark offsets (:mod:`probskin.inference.evidence`).
    solver : {"lm", "ipopt"}
    curves : Mapping[str, CurveSpec], read-only
    name : str
    base_dir : Path
        Folder the subject patterns are relative to.
    path : Path or None
        The study file, if read from one.
    """

    subjects: tuple[str, ...]
    trials: tuple[str, ...]
    methods: tuple[str, ...]
    models: Mapping[str, ModelSpec]
    sampler: Mapping[str, Any] = field(default_factory=dict)
    ci: float = DEFAULT_CI
    session: bool = False
    solver: str = DEFAULT_SOLVER
    curves: Mapping[str, CurveSpec] = field(default_factory=dict)
    name: str = ""
    base_dir: Path = Path(".")
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self):
        for name in ("models", "sampler", "curves"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))

    @property
    def source(self) -> str:
        return str(self.path) if self.path is not None else "the study"

    @property
    def seed(self) -> int:
        return int(self.sampler.get("seed", 0))

    def subject_files(self) -> list[Path]:
        """The subjects' model files, resolved, in pattern order then name order, without repeats.

        Raises
        ------
        InputError
            If a file name does not exist or a pattern matches no file.
        """
        files: dict[Path, None] = {}
        for k, pattern in enumerate(self.subjects, start=1):
            found = _expand(self.base_dir, pattern)
            if not found:
                what = "match at least one model file" if _is_pattern(pattern) else "name an existing model file"
                raise InputError(
                    f"Expected subjects[{k}] ({shown(pattern)}) in {self.source} to {what} relative to "
                    f"{self.base_dir}, got none; check the path."
                )
            files.update(dict.fromkeys(found))
        return list(files)

    def trial_matches(self, model_file: str | os.PathLike) -> dict[str, list[Path]]:
        """Per trial pattern, the files it matches in one subject's folder (sorted).

        A trial keeps the name it has in the subject's folder: a symbolic link there (to a
        recording kept elsewhere) is named, and matched by models' and curves' ``trials``, by
        the link's name, not its target's.

        Raises
        ------
        InputError
            If a plain file name (not a glob pattern) is missing from the subject's folder;
            a glob pattern may match nothing for some subjects.
        """
        folder = Path(model_file).resolve().parent
        matches = {}
        for k, pattern in enumerate(self.trials, start=1):
            found = _expand(folder, pattern, resolve=False)
            if not found and not _is_pattern(pattern):
                raise InputError(
                    f"Expected trials[{k}] ({shown(pattern)}) in {self.source} to name a file in {folder}, "
                    "got no such file; check the subject's folder or use a glob pattern."
                )
            matches[pattern] = found
        return matches

    def trial_files(self, model_file: str | os.PathLike) -> list[Path]:
        """One subject's trial files, in pattern order then name order, without repeats.

        Raises
        ------
        InputError
            As :meth:`trial_matches`.
        """
        files: dict[Path, None] = {}
        for found in self.trial_matches(model_file).values():
            files.update(dict.fromkeys(found))
        return list(files)


def _is_pattern(text: str) -> bool:
    return any(c in text for c in "*?[")


def _outside(pattern: str) -> str:
    """Why a glob pattern would scan folders above the one it is relative to ("" if it does not)."""
    if not _is_pattern(pattern):
        return ""  # a plain path opens one file: it scans nothing
    if pattern.startswith("~"):
        return "starts with ~"
    if Path(pattern).is_absolute():
        return "is absolute"
    if ".." in Path(pattern).parts:
        return "climbs with .."
    return ""


def _check_inside(patterns: tuple[str, ...], field: str, folder: str, source: str) -> None:
    """Refuse a glob of ``patterns`` that would scan above ``folder`` (a study glob such as
    ``/**/model.toml`` would scan the whole file system, in silence)."""
    for k, pattern in enumerate(patterns, start=1):
        why = _outside(pattern)
        if why:
            shown = pattern if len(pattern) <= 80 else pattern[:79] + "…"
            raise InputError(
                f"Expected {field}[{k}] in {source} to be a glob pattern inside {folder}, got {shown!r}, which "
                f"{why} and would scan the folders above it; give a pattern relative to {folder}, or pass "
                "`allow_outside` to let it look there."
            )


def _expand(folder: Path, pattern: str, resolve: bool = True) -> list[Path]:
    """The files ``pattern`` names in ``folder``, absolute; symbolic links followed to their
    targets if ``resolve``, else kept (with ``..`` and ``.`` removed)."""
    path = Path(pattern).expanduser()
    absolute = (lambda p: Path(p).resolve()) if resolve else (lambda p: Path(os.path.abspath(p)))  # noqa: E731
    if _is_pattern(pattern):
        # an absolute pattern discards the escaped folder in the join
        hits = glob.glob(os.path.join(glob.escape(str(folder)), str(path)), recursive=True)
        return sorted(absolute(h) for h in hits if Path(h).is_file())
    path = path if path.is_absolute() else folder / path
    return [absolute(path)] if path.is_file() else []


def _matches(trial: str, pattern: str) -> bool:
    stem = trial.rsplit(".", 1)[0] if "." in Path(trial).name else trial
    return fnmatch.fnmatchcase(trial, pattern) or fnmatch.fnmatchcase(stem, pattern)


class _Fields(Fields):
    """Error messages naming the study file and the field."""

    def strings(self, value: Any, name: str, advice: str) -> tuple[str, ...]:
        """A non-empty string or list of non-empty strings, as a tuple."""
        items = [value] if isinstance(value, str) else value
        ok = isinstance(items, list) and items and all(isinstance(v, str) and v.strip() for v in items)
        if not ok:
            raise self.error(name, "a list of non-empty strings", describe(value), advice)
        return tuple(v.strip() for v in items)

    def choice(self, value: Any, name: str, choices: tuple[str, ...]) -> str:
        if value not in choices:
            close = difflib.get_close_matches(str(value), choices, n=1)
            hint = f"did you mean {close[0]!r}" if close else "name one of these"
            raise self.error(name, "one of " + ", ".join(map(repr, choices)), describe(value), hint)
        return value

    def name(self, value: str, table: str) -> str:
        if not is_safe_name(value) or value in RESERVED_NAMES:
            why = "is reserved" if value in RESERVED_NAMES else "becomes a folder name"
            raise InputError(
                f"Expected names in [{table}] of {self.source} made of ASCII letters, digits, '_' and '-', "
                f"other than {', '.join(map(repr, RESERVED_NAMES))}, got {shown(value)}, which {why}; rename it."
            )
        return value


def _parse_methods(fields: _Fields, value: Any) -> tuple[str, ...]:
    methods = fields.strings(value, "methods", f"list some of {', '.join(map(repr, METHODS))}")
    for method in methods:
        fields.choice(method, "every entry of methods", METHODS)
    duplicate = first_repeat(methods)
    if duplicate is not None:
        raise fields.error("methods", "distinct methods", f"{shown(duplicate)} twice", "list each method once")
    return methods


def _parse_postures(fields: _Fields, value: Any, name: str) -> tuple[str, ...]:
    postures = fields.strings(value, name, 'list calibration postures of the model files, e.g. ["extended", "flexed"]')
    if len(postures) not in (1, 2, 4):
        raise fields.error(
            name, "one (rigid), two (linear) or four (bilinear) postures", len(postures), "list 1, 2 or 4 postures"
        )
    duplicate = next((p for k, p in enumerate(postures) if p in postures[:k]), None)
    if duplicate is not None:
        raise fields.error(name, "distinct postures", f"{shown(duplicate)} twice", "list each posture once")
    return postures


def _parse_model(fields: _Fields, key: str, value: Any) -> ModelSpec:
    name = f"models.{fields.name(key, 'models')}"
    if isinstance(value, dict):
        fields.keys(value, name, MODEL_KEYS, ("postures",))
        postures = _parse_postures(fields, value["postures"], f"{name}.postures")
        delta = None
        if "delta" in value:
            delta = fields.choice(value["delta"], f"{name}.delta", ANGLE_NAMES)
            if len(postures) != 2:
                raise fields.error(
                    f"{name}.delta", "given only for a model of two postures", f"{len(postures)} postures",
                    "leave it out (one posture is rigid; four are flexion × internal rotation)",
                )
        trials = ()
        if "trials" in value:
            trials = fields.strings(value["trials"], f"{name}.trials", 'list trial patterns, e.g. ["flexion_*"]')
        return ModelSpec(key, postures, delta, trials)
    if isinstance(value, (list, str)):
        return ModelSpec(key, _parse_postures(fields, value, name))
    raise fields.error(
        name, "a list of postures or a table { postures = [...], delta = ..., trials = [...] }",
        describe(value), 'write e.g. two = ["extended", "flexed"]',
    )


def _parse_models(fields: _Fields, data: Any, methods: tuple[str, ...]) -> dict[str, ModelSpec]:
    data = fields.table(data, "models")
    if not data:
        raise fields.error("models", "at least one candidate model", "none", 'add e.g. two = ["extended", "flexed"]')
    models = {key: _parse_model(fields, key, value) for key, value in data.items()}
    for method in methods:
        counts = METHOD_POSTURES.get(method)
        if counts and not any(len(m.postures) in counts for m in models.values()):
            need = " or ".join(map(str, counts))
            raise InputError(
                f"Expected a model of {need} posture{'s' if counts != (1,) else ''} in [models] of {fields.source} "
                f"for method {shown(method)}, got none; add one (e.g. extended = [\"extended\"] for local and lu) "
                "or drop the method."
            )
    if "compare" in methods and len(models) < 2:
        raise InputError(
            f"Expected at least two models in [models] of {fields.source} for method 'compare', got "
            f"{len(models)}; add a candidate or drop the method."
        )
    return models


def _number(fields: _Fields, value: Any, name: str, integer: bool, low: float, low_open: bool, advice: str):
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value) or (value <= low if low_open else value < low):
        kind = "an integer" if integer else "a finite number"
        bound = f"> {low:g}" if low_open else f">= {low:g}"
        raise fields.error(name, f"{kind} {bound}", describe(value), advice)
    return int(value) if integer else float(value)


def _parse_sampler(fields: _Fields, data: Any) -> tuple[dict, float]:
    data = fields.table(data, "sampler")
    fields.keys(data, "sampler", SAMPLER_KEYS)
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"sampler.{key}"
        if key == "likelihood":
            out[key] = fields.choice(value, name, LIKELIHOODS)
        elif key in ("n_walkers", "draws", "max_steps"):
            out[key] = _number(fields, value, name, True, 1, False, "give a positive whole number")
        elif key == "seed":
            out[key] = _number(fields, value, name, True, 0, False, "give a non-negative whole number")
        elif key == "ci":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise fields.error(name, "a number", describe(value), "give the credible mass as a fraction, e.g. 0.9")
            out[key] = float(check_level(value, name, fields.source))
        elif key == "session":
            if not isinstance(value, bool):
                raise fields.error(name, "true or false", describe(value),
                                   "say whether a subject's other trials are evidence on its landmarks")
            out[key] = value
        else:  # tau, nu, target_ess_bulk, target_ess_tail
            out[key] = _number(fields, value, name, False, 0, True, "give a positive number")
    ci = out.pop("ci", DEFAULT_CI)
    return out, ci, out.pop("session", False)


def _parse_estimate(fields: _Fields, data: Any) -> str:
    data = fields.table(data, "estimate")
    fields.keys(data, "estimate", ESTIMATE_KEYS)
    return fields.choice(data.get("solver", DEFAULT_SOLVER), "estimate.solver", SOLVERS)


def _posture(fields: _Fields, value: Any, name: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise fields.error(name, "a posture name (a non-empty string)", describe(value), "name a calibration posture")
    return value.strip()


def _parse_curve(fields: _Fields, key: str, data: Any) -> CurveSpec:
    name = f"curves.{fields.name(key, 'curves')}"
    data = fields.table(data, name)
    fields.keys(data, name, CURVE_KEYS, ("trials", "angle", "zero", "one"))
    trials = fields.strings(data["trials"], f"{name}.trials", 'list trial patterns, e.g. ["flexion_*"]')
    angle = fields.choice(data["angle"], f"{name}.angle", ANGLE_NAMES)
    zero, one = (_posture(fields, data[k], f"{name}.{k}") for k in ("zero", "one"))
    if zero == one:
        raise fields.error(f"{name}.one", f"a posture other than {name}.zero", repr(one), "name the other extreme")
    turn = fields.choice(data.get("turn", "midpoint"), f"{name}.turn", TURNS)
    return CurveSpec(key, trials, angle, zero, one, turn)


def parse_study(data: dict, *, base_dir: Path, source: str, allow_outside: bool = False) -> Study:
    """Validate a parsed study table and build the study.

    Parameters
    ----------
    data : dict
        The study file's content as parsed by ``tomllib``.
    base_dir : Path
        Folder that the subject patterns are relative to.
    source : str
        What to call the study in messages, usually its path.
    allow_outside : bool
        Let glob patterns climb above the folder they are relative to (absolute, ``~`` or
        ``..``): subjects above the study file's folder, trials above a subject's folder. By
        default such a pattern is refused, as it would scan those folders (``/**/model.toml``
        scans the whole file system). Plain paths are never refused: they open one file.

    Returns
    -------
    Study
        With ``path`` None; :func:`load_study` sets it.

    Raises
    ------
    InputError
        Naming the study file and the field: unknown or missing keys (with a did-you-mean),
        wrong types, an unknown method, a model of other than 1, 2 or 4 postures, a ``delta``
        on a model of other than two postures, a method no model suits, ``compare`` with
        fewer than two models, bad sampler values, a bad ``[curves]`` table, or (without
        ``allow_outside``) a glob pattern that climbs above its folder.
    """
    fields = _Fields(source)
    if not isinstance(data, dict):
        raise InputError(
            f"Expected the study in {source} to be a table with keys {', '.join(TOP_LEVEL_KEYS)}, "
            f"got {type(data).__name__}; pass the table that tomllib parsed."
        )
    fields.keys(data, "the top level", TOP_LEVEL_KEYS, REQUIRED_TOP_LEVEL_KEYS)
    methods = _parse_methods(fields, data["methods"])
    name = data.get("name", "")
    if not isinstance(name, str):
        raise fields.error("name", "a string", describe(name), "give the study a title or leave it out")
    sampler, ci, session = _parse_sampler(fields, data["sampler"]) if "sampler" in data else ({}, DEFAULT_CI, False)
    curves = {}
    if "curves" in data:
        table = fields.table(data["curves"], "curves")
        curves = {key: _parse_curve(fields, key, value) for key, value in table.items()}
    subjects = fields.strings(data["subjects"], "subjects", 'list model files, e.g. ["subjects/*/model.toml"]')
    trials = fields.strings(data["trials"], "trials", 'list trial files, e.g. ["flexion_*.trc"]')
    if not allow_outside:
        _check_inside(subjects, "subjects", "the study file's folder", source)
        _check_inside(trials, "trials", "each subject's folder", source)
    return Study(
        subjects=subjects,
        trials=trials,
        methods=methods,
        models=_parse_models(fields, data["models"], methods),
        sampler=sampler,
        session=session,
        ci=ci,
        solver=_parse_estimate(fields, data["estimate"]) if "estimate" in data else DEFAULT_SOLVER,
        curves=curves,
        name=name.strip(),
        base_dir=Path(base_dir),
    )


def load_study(path: str | os.PathLike, *, allow_outside: bool = False) -> Study:
    """Read and validate a study file.

    Parameters
    ----------
    path : str or path-like
        A TOML study file; subject patterns in it are relative to its folder.
    allow_outside : bool
        Let glob patterns climb above their folders (:func:`parse_study`).

    Returns
    -------
    Study

    Raises
    ------
    InputError
        If the file is missing, unreadable, not valid TOML, or not a valid study
        (see :func:`parse_study`).
    """
    path = Path(path)
    data = read_toml(path, "study file")
    study = parse_study(data, base_dir=path.resolve().parent, source=str(path), allow_outside=allow_outside)
    return replace(study, path=path.resolve())


__all__ = ["Study", "ModelSpec", "CurveSpec", "load_study", "parse_study", "METHODS"]
