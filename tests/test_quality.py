"""Tests of probskin.estimation.quality: the residual, mismatch and cross-talk notes of estimate."""


import numpy as np
import pytest
from _helpers import simulated_case

from probskin.estimation import estimate
from probskin.estimation.quality import MAX_MEDIAN_MISMATCH_MM, MAX_MEDIAN_RMS_MM, CrossTalk
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions


@pytest.fixture(scope="module")
def case():
    _, (cal,), motion, truth, _ = simulated_case(3, ("extended",), options=SimOptions(sta="zero", noise_mm=0.0))
    return cal, motion, truth


def _moved(trial: MarkerTrial, labels, offset_m) -> MarkerTrial:
    positions = np.array(trial.positions_m)
    positions[:, [trial.index(label) for label in labels]] += offset_m
    return MarkerTrial(trial.labels, trial.rate_hz, positions, trial.time_s, trial.frame_numbers, "moved.trc")


def _quality(result):
    return [note for note in result.notes if note.startswith("quality:")]


@pytest.mark.parametrize("method", ["local", "lu"])
def test_a_clean_trial_has_no_note_at_all(case, method):
    # the cross-talk line was a note on every correct estimate of a simulated trial, with
    # nothing to act on (the simulator's axis is the knee's)
    cal, motion, _ = case
    result = estimate(motion, [cal], method=method)
    assert result.notes == ()


def test_a_misaligned_flexion_axis_raises_the_cross_talk_note(case):
    # the thigh's frame turned 25 deg about its long axis (an epicondyle error): adduction
    # follows flexion, and the note says what to check
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from probskin.frozen import FrozenDict
    from probskin.kinematics import knee_angles

    cal, motion, _ = case
    turn = Rotation.from_rotvec([0.0, np.deg2rad(25.0), 0.0]).as_matrix()
    R = cal.R_lab_thigh @ turn
    wrong = replace(cal, R_lab_thigh=R, local=FrozenDict({**cal.local, "thigh": cal.local["thigh"] @ turn}),
                    knee_centre=FrozenDict({**cal.knee_centre, "thigh": cal.knee_centre["thigh"] @ turn}),
                    angles=knee_angles(R, cal.R_lab_shank, cal.side))
    result = estimate(motion, [wrong], method="local")
    (line,) = [note for note in result.notes if note.startswith("cross-talk:")]
    assert "adduction follows flexion" in line and "see flexion_axis in docs/model-file.md" in line


@pytest.mark.parametrize("method", ["local", "lu"])
def test_a_slid_marker_raises_the_residual_note(case, method):
    cal, motion, _ = case
    label = cal.labels["thigh"][1]
    result = estimate(_moved(motion, [label], [0.0, 0.04, 0.0]), [cal], method=method)
    median = np.median(result.rms_mm[:, 0])
    assert median > MAX_MEDIAN_RMS_MM
    (note,) = [n for n in _quality(result) if "thigh cluster" in n]
    assert f"median RMS residual of {median:.1f} mm" in note and "swapped labels" in note and "Akbarshahi" in note


def test_a_shifted_shank_cluster_raises_the_mismatch_note_not_the_residual_note(case):
    cal, motion, _ = case
    result = estimate(_moved(motion, cal.labels["shank"], [0.05, 0.0, 0.03]), [cal], method="local")
    assert np.median(result.knee_mismatch_mm) == pytest.approx(np.hypot(50, 30), abs=0.5)
    (note,) = _quality(result)
    assert note.startswith("quality: the knee centres carried by the thigh and the shank clusters lie a median 58 mm")
    assert f"about {MAX_MEDIAN_MISMATCH_MM:.0f} mm" in note and "epicondyle and malleolus landmarks" in note
    # lu joins the knee centres, but its rigid fits part as much: the same note
    assert any("lie a median 58 mm" in n for n in _quality(estimate(_moved(motion, cal.labels["shank"], [0.05, 0.0, 0.03]),
                                                                   [cal], method="lu")))


def test_cross_talk_recovers_a_known_slope_and_warns_past_its_thresholds():
    flexion = np.deg2rad(np.linspace(0, 70, 50))
    angles = np.column_stack([flexion, 0.25 * flexion + np.deg2rad(1.0), np.zeros(50)])
    angles[7] = np.nan  # a frame without an estimate is left out
    ct = CrossTalk.from_angles(angles)
    assert ct.slope == pytest.approx(0.25) and ct.correlation == pytest.approx(1.0)
    assert ct.adduction_range_deg == pytest.approx(17.5) and ct.flexion_range_deg == pytest.approx(70.0)
    assert ct.n_frames == 49 and ct.follows_flexion
    assert "slope +0.25 deg/deg (r = +1.00)" in ct.sentence() and "see flexion_axis in docs/model-file.md" in ct.sentence()
    small = CrossTalk.from_angles(np.column_stack([flexion, 0.2 * flexion, np.zeros(50)]))
    assert not small.follows_flexion  # 14 deg of adduction: below the range warned about
    assert CrossTalk.from_angles(np.full((2, 3), 0.1)) is None
