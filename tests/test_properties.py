"""Properties that hold for every input: file round trips and the invariances of knee angles.

- TRC files: extends ``test_io_trc.test_round_trip_property`` (labels, values, gaps, rates in
  mm and m) with centimetres, ``read_markers``, and writing again what was read: the same
  file but for the Time column's last digit.
- Model files: ``write_model`` then ``load_model`` gives the same model for arbitrary labels
  and posture names.
- Knee angles do not depend on where the lab is (a rigid motion of every marker, statics and
  motion alike), on what the markers are called or in which column they sit, or on the leg
  (left-leg data mirrored from a right leg give the right leg's angles) — for local, lu and
  proposed, on realistic soft-tissue artefact and noise.
"""

import tempfile
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from _helpers import assert_same_trial, marker_trials
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from probskin.calibration import Calibration
from probskin.config.model import CalibrationSource, KneeModel, load_model, write_model
from probskin.estimation import estimate
from probskin.readers.markers import read_markers
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions, Subject

POSTURES = ("extended", "flexed")
SAMPLES = settings(max_examples=25, deadline=None)
#: rad. The solvers stop at 1e-9 steps, which is not 1e-9 from the optimum where the problem is
#: ill-conditioned: hypothesis found a rigid motion that moves a proposed angle by 1.2e-7 rad
#: (7e-6 deg; the @example below), on the code of 2026-12-22 and before it alike.
ANGLE_ATOL = 1e-6


# --------------------------------------------------------------------------- files
@SAMPLES
@given(trial=marker_trials(), units=st.sampled_from(["mm", "cm", "m"]))
def test_trc_read_then_written_again_is_the_same_file(trial, units):
    with tempfile.TemporaryDirectory() as folder:
        first, second = Path(folder) / "a.trc", Path(folder) / "b.trc"
        write_trc(first, trial, units=units)
        read = read_markers(first)
        assert_same_trial(read, trial)
        write_trc(second, read, units=units)
        # the reader derives time from the frame numbers, the rate and the first row's (rounded)
        # Time, so the Time column may move by 1e-9 s; everything else is written again exactly
        a, b = (path.read_text().split("\n") for path in (first, second))
        assert a[0].replace("a.trc", "b.trc") == b[0] and a[1:6] == b[1:6] and len(a) == len(b)
        for row_a, row_b in zip(a[6:-1], b[6:-1]):
            fields_a, fields_b = row_a.split("\t"), row_b.split("\t")
            assert fields_a[0] == fields_b[0] and fields_a[2:] == fields_b[2:]
            assert abs(float(fields_a[1]) - float(fields_b[1])) <= 1.5e-9


_label = (
    st.text(st.characters(exclude_categories=("C", "Zl", "Zp", "Zs")), min_size=1, max_size=8)
    .filter(lambda s: s == s.strip())
)


@SAMPLES
@given(
    labels=st.lists(_label, min_size=11, max_size=11, unique=True),
    postures=st.lists(_label, min_size=1, max_size=3, unique=True),
    frames=st.one_of(st.none(), st.tuples(st.integers(1, 50), st.integers(0, 50)).map(lambda t: (t[0], t[0] + t[1]))),
    side=st.sampled_from(["right", "left"]),
)
def test_model_file_round_trip(labels, postures, frames, side):
    le, me, lm, mm, gt, *cluster = labels
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder).resolve()
        model = KneeModel(
            side=side,
            landmarks={"lateral_epicondyle": le, "medial_epicondyle": me, "lateral_malleolus": lm,
                       "medial_malleolus": mm, "greater_trochanter": gt},
            segments={"thigh": tuple(cluster[:3]), "shank": tuple(cluster[3:])},
            calibrations={p: CalibrationSource(p, folder / f"static {k}.trc", frames) for k, p in enumerate(postures)},
        )
        write_model(folder / "model.toml", model)
        assert load_model(folder / "model.toml") == model


# --------------------------------------------------------------------------- knee angles
@lru_cache(maxsize=None)
def _lab(seed: int):
    """A simulated right leg (realistic STA, noise): model, static postures, 25 motion frames."""
    rng = np.random.default_rng(seed)
    subject = Subject.random(rng, SimOptions())
    model = subject.model(Path("unused"))
    statics = {p: subject.static(p, rng) for p in POSTURES}
    motion, _ = subject.motion("combined_6s", rng)
    motion = MarkerTrial.from_arrays(motion.labels, motion.positions_m[::12], motion.rate_hz, source="motion")
    return model, statics, motion


def _angles(model, statics, motion) -> dict[str, np.ndarray]:
    cals = [Calibration.from_static(statics[p], model, p) for p in POSTURES]
    out = {}
    for method in ("local", "lu", "proposed"):
        result = estimate(motion, cals if method == "proposed" else cals[:1], method=method)
        # every frame solved (a retry from another start is part of the solver's convergence: seed 7287's lu)
        assert np.all(np.isin(result.status, ("converged", "converged_after_retry"))), (method, set(result.status))
        out[method] = result.angles
    return out


@lru_cache(maxsize=None)
def _reference(seed: int):
    return _angles(*_lab(seed))


def _assert_same_angles(a, b):
    for method in a:
        np.testing.assert_allclose(a[method], b[method], rtol=0, atol=ANGLE_ATOL, err_msg=method)


def _moved(trial: MarkerTrial, positions: np.ndarray, labels=None) -> MarkerTrial:
    return MarkerTrial(tuple(labels or trial.labels), trial.rate_hz, positions, trial.time_s, trial.frame_numbers,
                       trial.source)


_seeds = st.sampled_from([1, 2, 3])


@SAMPLES
@given(
    seed=_seeds,
    rotvec=st.tuples(*[st.floats(-np.pi, np.pi)] * 3),
    translation=st.tuples(*[st.floats(-20.0, 20.0)] * 3),
)
@example(seed=1, rotvec=(0.0, 2.772943129393182, -2.0), translation=(1.0, 2.0, 19.255522114050684))
def test_a_rigid_motion_of_the_lab_leaves_knee_angles_unchanged(seed, rotvec, translation):
    model, statics, motion = _lab(seed)
    R = Rotation.from_rotvec(rotvec).as_matrix()
    t = np.array(translation)
    move = lambda trial: _moved(trial, trial.positions_m @ R.T + t)  # noqa: E731
    moved = _angles(model, {p: move(s) for p, s in statics.items()}, move(motion))
    _assert_same_angles(moved, _reference(seed))


@SAMPLES
@given(seed=_seeds, data=st.data())
def test_relabelling_markers_consistently_changes_nothing(seed, data):
    model, statics, motion = _lab(seed)
    old = sorted(set(motion.labels).union(*(s.labels for s in statics.values())))
    new = data.draw(st.lists(_label, min_size=len(old), max_size=len(old), unique=True), label="labels")
    name = dict(zip(old, new))
    order = {seg: data.draw(st.permutations(model.segments[seg]), label=f"{seg} order") for seg in model.segments}
    renamed = KneeModel(
        side=model.side,
        landmarks={k: name[v] for k, v in model.landmarks.items()},
        segments={seg: tuple(name[label] for label in order[seg]) for seg in model.segments},
        calibrations=model.calibrations,
    )

    def relabel(trial):
        columns = data.draw(st.permutations(range(trial.n_markers)), label="columns")
        return _moved(trial, trial.positions_m[:, columns], [name[trial.labels[j]] for j in columns])

    angles = _angles(renamed, {p: relabel(s) for p, s in statics.items()}, relabel(motion))
    _assert_same_angles(angles, _reference(seed))


@SAMPLES
@given(seed=st.integers(0, 2**16))
@example(seed=7287)  # one lu frame converges on its retry
def test_mirrored_left_leg_data_give_the_right_leg_angles(seed):
    model, statics, motion = _lab(seed)
    mirror = np.diag([1.0, 1.0, -1.0])
    swap = lambda label: ("L" + label[1:]) if label.startswith("R") else label  # noqa: E731

    def mirrored(trial):
        return _moved(trial, trial.positions_m @ mirror, [swap(label) for label in trial.labels])

    left = replace(
        model,
        side="left",
        landmarks={k: swap(v) for k, v in model.landmarks.items()},
        segments={seg: tuple(swap(label) for label in labels) for seg, labels in model.segments.items()},
    )
    right = _angles(model, statics, motion)
    _assert_same_angles(_angles(left, {p: mirrored(s) for p, s in statics.items()}, mirrored(motion)), right)
