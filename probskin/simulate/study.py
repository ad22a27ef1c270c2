"""Write simulated subjects to disk: TRC trials, the model file, truth tables and provenance.

A subject folder holds ``model.toml``, ``static_<posture>.trc`` for each posture,
``<trial>.trc`` for each trial, ``truth_<trial>.csv`` (``frame,time,flexion,adduction,
internal_rotation``; s and degrees), with palpation error also ``truth_palpated_<trial>.csv``
(the same columns: the truth as the palpated landmarks define it, :class:`Recording`'s
``angles_palpated``), ``truth_postures.csv`` (``posture,flexion,adduction,
internal_rotation``; degrees, the mean over the posture's frames) and ``subject.json``
(options, seed and every parameter).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from probskin.config.model import write_model
from probskin.conventions import ANGLE_NAMES
from probskin.errors import InputError
from probskin.readers.trc import write_trc
from probskin.simulate.protocol import POSTURES, TRIALS
from probskin.simulate.subject import Recording, SimOptions, Subject
from probskin.storage.atomic import write_text


def _csv(header: list[str], rows) -> str:
    return "\n".join([",".join(header), *(",".join(row) for row in rows)]) + "\n"


def _degrees(angles: np.ndarray) -> list[str]:
    return [f"{v:.9f}" for v in np.rad2deg(angles)]


def _truth_csv(rec: Recording, angles: np.ndarray) -> str:
    rows = ([str(frame), f"{time:.9f}", *_degrees(a)]
            for frame, time, a in zip(rec.trial.frame_numbers, rec.trial.time_s, angles, strict=True))
    return _csv(["frame", "time", *ANGLE_NAMES], rows)


def write_subject(folder: str | os.PathLike, subject: Subject, rng: np.random.Generator) -> dict[str, Path]:
    """Simulate every posture and trial of a subject and write its folder.

    Parameters
    ----------
    folder : path-like
        Created if missing; files in it are overwritten.
    subject : Subject
    rng : numpy Generator
        Draws the sway, drift and noise: postures in :data:`POSTURES` order, then trials in
        :data:`TRIALS` order.

    Returns
    -------
    dict of str to Path
        Keyed by file stem: ``"model"``, ``"subject"``, ``"truth_postures"``,
        ``"static_<posture>"``, ``"<trial>"`` and ``"truth_<trial>"``; with palpation error
        also ``"truth_palpated_<trial>"``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    posture_rows = []
    for posture in POSTURES:
        rec = subject.record(posture, rng)
        paths[f"static_{posture}"] = path = folder / f"static_{posture}.trc"
        write_trc(path, rec.trial)
        posture_rows.append([posture, *_degrees(rec.angles.mean(axis=0))])
    for trial in TRIALS:
        rec = subject.record(trial, rng)
        paths[trial] = path = folder / f"{trial}.trc"
        write_trc(path, rec.trial)
        paths[f"truth_{trial}"] = path = folder / f"truth_{trial}.csv"
        write_text(path, _truth_csv(rec, rec.angles))
        if subject.palpation_m:
            paths[f"truth_palpated_{trial}"] = path = folder / f"truth_palpated_{trial}.csv"
            write_text(path, _truth_csv(rec, rec.angles_palpated))
    paths["truth_postures"] = path = folder / "truth_postures.csv"
    write_text(path, _csv(["posture", *ANGLE_NAMES], posture_rows))
    paths["model"] = path = folder / "model.toml"
    write_model(path, subject.model(folder))
    seq = rng.bit_generator.seed_seq
    provenance = {**subject.to_dict(), "recording_seed": {
        "entropy": getattr(seq, "entropy", None), "spawn_key": list(getattr(seq, "spawn_key", ())),
        "order": "postures in POSTURES order, then trials in TRIALS order"}}
    paths["subject"] = path = folder / "subject.json"
    write_text(path, json.dumps(provenance, indent=1) + "\n")
    return paths


def simulate_study(out: str | os.PathLike, n_subjects: int, seed: int,
                   options: SimOptions = SimOptions()) -> list[Path]:
    """Simulate ``n_subjects`` subjects into ``out/subject_01``, ``out/subject_02``, ...

    Subject k draws its parameters (:meth:`Subject.random`) and then its recordings
    (:func:`write_subject`) from ``np.random.default_rng(seed).spawn(n_subjects)[k - 1]``, so it
    is the same whatever ``n_subjects`` is.

    Parameters
    ----------
    out : str or path-like
        The study folder; the subject folders are created in it.
    n_subjects : int
        At least one.
    seed : int
        Seed of every subject's parameters and recordings.
    options : SimOptions
        What to simulate: the side, the landmarks, the soft-tissue artefact, the noise, ...

    Returns
    -------
    list of Path
        The subject folders.

    Examples
    --------
    One simulated subject in a temporary folder: its model file, its static postures, its
    trials (TRC) and their truth (CSV, degrees).

    >>> import tempfile
    >>> from probskin.simulate import simulate_study
    >>> tmp = tempfile.TemporaryDirectory()
    >>> (subject,) = simulate_study(tmp.name, 1, seed=0)
    >>> subject.name
    'subject_01'
    >>> (subject / "model.toml").is_file()
    True
    >>> sorted(p.name for p in subject.glob("*s.trc"))  # doctest: +NORMALIZE_WHITESPACE
    ['combined_6s.trc', 'flexion_2s.trc', 'flexion_4s.trc', 'flexion_6s.trc',
     'rotation_2s.trc', 'rotation_4s.trc', 'rotation_6s.trc', 'swing_4s.trc']
    >>> (subject / "truth_flexion_4s.csv").read_text().splitlines()[0]
    'frame,time,flexion,adduction,internal_rotation'
    >>> tmp.cleanup()
    """
    if n_subjects < 1:
        raise InputError(f"Expected at least one subject, got {n_subjects}.")
    out = Path(out)
    folders = []
    for name, rng in zip(subject_names(n_subjects), np.random.default_rng(seed).spawn(n_subjects)):
        folder = out / name
        write_subject(folder, Subject.random(rng, options), rng)
        folders.append(folder)
    return folders


def subject_names(n_subjects: int) -> list[str]:
    """The folders :func:`simulate_study` writes: ``subject_01``, ``subject_02``, …"""
    return [f"subject_{k:02d}" for k in range(1, n_subjects + 1)]


#: The example subjects of this process: seed -> the temporary folder holding it.
_EXAMPLES: dict = {}


def example_subject(seed: int = 0) -> Path:
    """The folder of one simulated subject, for examples and notebooks: made once per process.

    The subject (:func:`simulate_study` with ``seed``, default options) is written into a
    temporary folder the first time it is asked for; later calls return the same folder. The
    folder is removed when the interpreter exits, or by :func:`remove_example_subjects`.

    Parameters
    ----------
    seed : int
        The subject's random seed.

    Returns
    -------
    Path
        The subject's folder: ``model.toml``, the statics, the trials and their truth.

    Examples
    --------
    >>> from probskin.simulate import example_subject, remove_example_subjects
    >>> subject = example_subject()
    >>> subject.name, (subject / "model.toml").is_file()
    ('subject_01', True)
    >>> example_subject() == subject
    True
    >>> remove_example_subjects()
    >>> subject.exists()
    False
    """
    import tempfile

    if seed not in _EXAMPLES:
        folder = tempfile.TemporaryDirectory(prefix="probskin-example-")
        (subject,) = simulate_study(folder.name, 1, seed)
        _EXAMPLES[seed] = (folder, subject)
    return _EXAMPLES[seed][1]


def remove_example_subjects() -> None:
    """Remove the folders :func:`example_subject` made (they are removed at exit anyway)."""
    while _EXAMPLES:
        folder, _ = _EXAMPLES.popitem()[1]
        folder.cleanup()
