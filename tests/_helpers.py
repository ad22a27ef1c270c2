"""Helpers shared by several test modules (plain functions and hypothesis strategies, not fixtures).

Fixtures shared by several modules are in ``conftest.py``; the crafted bad files of the corpus
are in ``crafted.py`` and the real data's paths in ``_paths.py``.

- :func:`csv_rows`: a CSV file's rows as dictionaries.
- :func:`assert_same_trial` and the :func:`marker_trials` strategy: marker trials compared as a
  reader must give them back, and arbitrary small trials to write and read.
- :func:`calibrate_postures` and :func:`simulated_case`: a simulated subject calibrated in
  memory at some postures, and one of its motion trials with the true angles.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import NamedTuple

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from probskin.calibration import Calibration
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions, Subject


def csv_rows(path) -> list[dict[str, str]]:
    """The rows of the CSV file ``path`` as dictionaries keyed by its header (values as text)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- marker trials
def assert_same_trial(read: MarkerTrial, trial: MarkerTrial, atol: float = 1e-9) -> None:
    """``read`` has ``trial``'s labels, rate, frame numbers, times and gaps, and its positions to ``atol`` m."""
    assert read.labels == trial.labels
    assert read.rate_hz == trial.rate_hz
    np.testing.assert_array_equal(read.frame_numbers, trial.frame_numbers)
    np.testing.assert_allclose(read.time_s, trial.time_s, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(read.positions_m), np.isnan(trial.positions_m))
    np.testing.assert_allclose(read.positions_m, trial.positions_m, rtol=0, atol=atol, equal_nan=True)


#: Marker labels as a file may hold them: printable, stripped, unique, one to five of them.
marker_labels = st.lists(
    st.text(st.characters(exclude_categories=("C", "Zl", "Zp")), min_size=1, max_size=10)
    .map(str.strip)
    .filter(lambda s: s and s.isprintable()),
    min_size=1,
    max_size=5,
    unique=True,
)


@st.composite
def marker_trials(draw):
    """A hypothesis strategy: a trial of 1 to 6 frames with arbitrary labels, values within
    ±100 m, gaps anywhere, a common capture rate and a first frame number from 0 to 10 000."""
    labels = draw(marker_labels)
    n_frames = draw(st.integers(1, 6))
    values = draw(hnp.arrays(float, (n_frames, len(labels), 3), elements=st.floats(-100.0, 100.0, width=64)))
    gaps = draw(hnp.arrays(bool, (n_frames, len(labels))))
    values[gaps] = np.nan
    rate = draw(st.sampled_from([1.0, 50.0, 59.94, 60.0, 100.0, 120.0, 250.0, 1000.0]))
    first = draw(st.integers(0, 10_000))
    return MarkerTrial.from_arrays(labels, values, rate, first_frame=first)


# --------------------------------------------------------------------------- simulated subjects in memory
def calibrate_postures(subject: Subject, rng: np.random.Generator, postures=("extended", "flexed"),
                       model_folder: str = "memory") -> list[Calibration]:
    """The calibrations of a simulated ``subject`` at ``postures``, in that order, each from a
    static trial drawn from ``rng`` (so the draws, and every later one, follow the postures' order)."""
    model = subject.model(Path(model_folder))
    return [Calibration.from_static(subject.static(p, rng), model, p) for p in postures]


class SimulatedCase(NamedTuple):
    """What :func:`simulated_case` draws."""

    subject: Subject
    cals: list[Calibration]
    motion: MarkerTrial
    #: (n_frames, 3) rad: the true knee angles of ``motion``.
    truth: np.ndarray
    #: The generator after the draws, for anything a test draws next.
    rng: np.random.Generator


def simulated_case(seed: int, postures=("extended", "flexed"), trial: str = "flexion_2s",
                   options: SimOptions = SimOptions(), model_folder: str = "unused") -> SimulatedCase:
    """A subject drawn with ``np.random.default_rng(seed)``, calibrated at ``postures``
    (:func:`calibrate_postures`), then its motion ``trial`` and its true angles, all from that one
    generator in this order."""
    rng = np.random.default_rng(seed)
    subject = Subject.random(rng, options)
    cals = calibrate_postures(subject, rng, postures, model_folder)
    motion, truth = subject.motion(trial, rng)
    return SimulatedCase(subject, cals, motion, truth, rng)


# --------------------------------------------------------------------------- model files
def model_from_text(folder: Path, text: str, trials: dict[str, MarkerTrial] | None = None):
    """Write ``text`` (dedented) as ``folder/model.toml`` and each of ``trials`` as the TRC file it is
    keyed by in ``folder``, then load the model (so the trials the model names are there)."""
    import textwrap

    from probskin.config.model import load_model

    folder = Path(folder)
    (folder / "model.toml").write_text(textwrap.dedent(text), encoding="utf-8")
    for name, trial in (trials or {}).items():
        write_trc(folder / name, trial)
    return load_model(folder / "model.toml")
