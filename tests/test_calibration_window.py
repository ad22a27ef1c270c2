"""Calibration from a window of a trial, and the quasi-static check on the frames it averages."""

import textwrap

import numpy as np
import pytest
from _helpers import calibrate_postures, model_from_text

from probskin.calibration import (QUASI_STATIC_SPEED_MM_S, SPEED_BASELINE_S, Calibration, QuasiStaticWarning,
                                  marker_speed, quasi_static_speed_mm_s, stillest_window)
from probskin.config.model import load_model
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial

RATE_HZ = 100.0
STILL, MOVING = (1, 60), (61, 120)  # frame windows of the trial below
WALK_SPEED_M_S = np.array([1.2, 0.0, 0.0])

MODEL = """\
side = "right"
[landmarks]
lateral_epicondyle = "RLE"
medial_epicondyle  = "RME"
lateral_malleolus  = "RLM"
medial_malleolus   = "RMM"
greater_trochanter = "RGT"
[segments]
thigh = ["T1", "T2", "T3"]
shank = ["S1", "S2", "S3"]
[calibrations]
still  = { file = "trial.trc", frames = [1, 60] }
moving = { file = "trial.trc", frames = [61, 120] }
"""


def _trial(noise_mm=0.0, seed=0) -> MarkerTrial:
    """A leg standing still for 0.6 s, then carried forward at 1.2 m/s for 0.6 s (knee straight)."""
    kjc, ajc, gt = np.array([0, 0.5, 0]), np.array([0, 0.1, 0]), np.array([0, 0.92, 0])
    points = {
        "RGT": gt, "RLE": kjc + [0, 0, 0.05], "RME": kjc - [0, 0, 0.05],
        "RLM": ajc + [0, 0, 0.035], "RMM": ajc - [0, 0, 0.035],
        "T1": kjc + [0.06, 0.20, 0.03], "T2": kjc + [0.07, 0.12, -0.02], "T3": kjc + [0.02, 0.15, 0.07],
        "S1": kjc + [0.05, -0.10, 0.03], "S2": kjc + [0.06, -0.20, -0.01], "S3": kjc + [0.01, -0.15, 0.06],
    }
    labels = list(points)
    n = MOVING[1]
    time = np.arange(n) / RATE_HZ
    shift = np.clip(time - time[MOVING[0] - 1], 0, None)[:, None] * WALK_SPEED_M_S
    positions = np.stack([points[k] for k in labels])[None] + shift[:, None, :]
    rng = np.random.default_rng(seed)
    positions = positions + rng.normal(0, noise_mm / 1000, positions.shape)
    return MarkerTrial.from_arrays(labels, positions, RATE_HZ, source="trial.trc")


def _model(tmp_path, **trial_options):
    return model_from_text(tmp_path, MODEL, {"trial.trc": _trial(**trial_options)})


def test_marker_speed_of_a_uniform_motion_is_exact():
    trial = _trial().window(*MOVING)
    speed = marker_speed(trial, ["T1", "S3"])
    half = round(0.5 * SPEED_BASELINE_S * RATE_HZ)
    assert np.isnan(speed[:half]).all() and np.isnan(speed[-half:]).all()
    np.testing.assert_allclose(speed[half:-half], np.linalg.norm(WALK_SPEED_M_S), rtol=1e-9)
    assert quasi_static_speed_mm_s(trial, ["T1"]) == pytest.approx(1200.0)


def test_marker_speed_shortens_its_baseline_on_short_windows_and_skips_gaps():
    trial = _trial().window(MOVING[0], MOVING[0] + 2)  # three frames: a one-frame half baseline
    np.testing.assert_allclose(marker_speed(trial, ["T1"])[1], 1.2, rtol=1e-9)
    assert np.isnan(marker_speed(_trial().window(70, 71), ["T1"])).all()
    assert np.isnan(quasi_static_speed_mm_s(_trial().window(70, 70), ["T1"]))
    gappy = _trial().window(*MOVING)
    positions = np.array(gappy.positions_m)
    positions[:, gappy.index("T1")] = np.nan
    gappy = MarkerTrial.from_arrays(gappy.labels, positions, RATE_HZ)
    assert np.isnan(marker_speed(gappy, ["T1"])).all()
    assert quasi_static_speed_mm_s(gappy, ["T1", "T2"]) == pytest.approx(1200.0)


def test_a_still_window_calibrates_quietly(tmp_path):
    model = _model(tmp_path, noise_mm=0.3)
    cal = Calibration.from_model(model, "still")  # filterwarnings=error: any warning fails
    assert cal.n_frames == 60 and cal.source.endswith("trial.trc[1:60]")
    assert cal.speed_mm_s < 0.25 * QUASI_STATIC_SPEED_MM_S
    np.testing.assert_allclose(cal.angles, 0.0, atol=np.deg2rad(0.5))


def test_a_moving_window_warns_in_one_sentence(tmp_path):
    model = _model(tmp_path)
    with pytest.warns(QuasiStaticWarning) as record:
        cal = Calibration.from_model(model, "moving")
    (warning,) = record
    message = str(warning.message)
    assert message == (
        f"Calibration 'moving' ({tmp_path / 'trial.trc'}[61:120]) is not quasi-static: its cluster markers "
        "move at 1200 mm/s (95th percentile), above 50 mm/s, so choose frames where the subject holds still. "
        f"In {tmp_path / 'trial.trc'}, its stillest 0.6 s is frames 1-60 (0 mm/s): frames = [1, 60] in "
        "calibrations.moving."
    )
    assert issubclass(QuasiStaticWarning, UserWarning)
    assert cal.speed_mm_s == pytest.approx(1200.0)
    # a translating rigid leg still calibrates to the same shape and angles
    still = Calibration.from_model(model, "still")
    np.testing.assert_allclose(cal.angles, still.angles, atol=1e-9)
    for segment in ("thigh", "shank"):
        np.testing.assert_allclose(cal.local[segment], still.local[segment], atol=1e-9)


def test_a_window_across_the_start_of_motion_warns(tmp_path):
    (tmp_path / "model.toml").write_text(
        textwrap.dedent(MODEL).replace("frames = [61, 120]", "frames = [31, 90]"), encoding="utf-8"
    )
    write_trc(tmp_path / "trial.trc", _trial())
    with pytest.warns(QuasiStaticWarning, match=r"Calibration 'moving' .* is not quasi-static"):
        Calibration.from_model(load_model(tmp_path / "model.toml"), "moving")


def test_the_stillest_window_is_found_and_a_recording_without_one_is_said_so(tmp_path):
    model = _model(tmp_path)
    trial = _trial()
    assert stillest_window(trial, model, 0.6) == (1, 60, 0.0)
    # a window reaching into the motion picks up its speed as a calibration there would
    first, last, speed = stillest_window(trial, model, 0.8)
    clusters = ["T1", "T2", "T3", "S1", "S2", "S3"]
    assert (first, last) == (1, 80) and speed == pytest.approx(quasi_static_speed_mm_s(trial.window(1, 80), clusters))
    assert 0.5 * QUASI_STATIC_SPEED_MM_S < speed < 1200.0
    # a needed marker unseen in the still part: the stillest window it is seen in moves
    positions = np.array(trial.positions_m)
    positions[:50, trial.index("RGT")] = np.nan
    gappy = MarkerTrial.from_arrays(trial.labels, positions, RATE_HZ, source="trial.trc")
    assert stillest_window(gappy, model, 0.6)[0] > 50
    positions[:, trial.index("RGT")] = np.nan
    assert stillest_window(MarkerTrial.from_arrays(trial.labels, positions, RATE_HZ), model) is None
    # the whole trial is the window: no still second in it, and the warning says so
    (tmp_path / "model.toml").write_text(
        textwrap.dedent(MODEL).replace('moving = { file = "trial.trc", frames = [61, 120] }',
                                       'moving = { file = "trial.trc" }'), encoding="utf-8")
    with pytest.warns(QuasiStaticWarning, match=r"No 1 s of .*trial.trc holds still: its stillest 1 s is frames "
                                                r"1-100 \(\d+ mm/s\)\.$"):
        Calibration.from_model(load_model(tmp_path / "model.toml"), "moving")


def test_a_window_outside_the_trial_is_refused(tmp_path):
    (tmp_path / "model.toml").write_text(
        textwrap.dedent(MODEL).replace("frames = [61, 120]", "frames = [61, 121]"), encoding="utf-8"
    )
    write_trc(tmp_path / "trial.trc", _trial())
    with pytest.raises(ValueError, match=r"In calibrations\.moving\.frames of the model file: Expected a frame window within 1\.\.120 .*got \[61, 121\]"):
        Calibration.from_model(load_model(tmp_path / "model.toml"), "moving")


# --------------------------------------------------------------------------- marker noise of a posture
@pytest.mark.parametrize("noise_mm", [0.3, 1.0])
def test_posture_noise_is_the_measurement_noise_whatever_the_sway(noise_mm):

    from probskin.inference.posterior import noise_sigma
    from probskin.simulate import SimOptions, Subject

    rng = np.random.default_rng(3)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=noise_mm))
    cals = calibrate_postures(subject, rng, ("extended", "flexed", "internal"))
    for cal in cals:
        for seg in ("thigh", "shank"):
            assert cal.noise_mm[seg] == pytest.approx(noise_mm, rel=0.15)
        # the lab scatter also holds the posture's rigid sway
        assert cal.residual_mm / np.sqrt(3) > 0.95 * max(cal.noise_mm.values())
    # a still trial is scored with the calibrations' noise as its floor
    from probskin.estimation import estimate

    motion, _ = subject.motion("flexion_2s", rng)
    sigma = noise_sigma(estimate(motion, cals[:2]), cals[:2]) * 1000
    np.testing.assert_allclose(sigma, noise_mm, rtol=0.15)


def test_a_rigidly_moving_noise_free_cluster_has_no_noise():
    from scipy.spatial.transform import Rotation

    from probskin.calibration.static import _rigid_noise_mm

    rng = np.random.default_rng(0)
    shape = rng.normal(0, 0.05, (4, 3))
    # sway of about 0.3 degrees and 3 mm: the mean of the swaying cluster is a rigid copy
    # to within microns
    R = Rotation.from_rotvec(rng.normal(0, 0.005, (40, 3))).as_matrix()
    cluster = np.einsum("fij,mj->fmi", R, shape) + rng.normal(0, 0.003, (40, 1, 3))
    assert _rigid_noise_mm(cluster) < 0.005
    noisy = cluster + rng.normal(0, 0.5e-3, cluster.shape)
    noisy[3, 1] = np.nan  # a gap
    assert _rigid_noise_mm(noisy) == pytest.approx(0.5, rel=0.15)


def test_a_static_whose_segments_turn_is_refused_in_one_sentence():
    # the extended and the flexed statics averaged as one: the shank turns by about 100° under
    # its cluster, so the averaged shape and landmarks describe no posture (a translating leg,
    # above, keeps its shape and calibrates)
    from pathlib import Path

    from probskin.simulate import SimOptions, Subject

    rng = np.random.default_rng(3)
    subject = Subject.random(rng, SimOptions(sta="zero"))
    model = subject.model(Path("memory"))
    extended, flexed = subject.static("extended", rng), subject.static("flexed", rng)
    both = MarkerTrial.from_arrays(extended.labels, np.concatenate([extended.positions_m, flexed.positions_m]),
                                   extended.rate_hz, source="both.trc")
    with pytest.raises(ValueError) as err:
        Calibration.from_static(both, model, "extended")
    message = str(err.value)
    assert message.startswith("Expected the shank cluster in calibration 'extended' (both.trc) to keep its shape "
                              "over the frames it averages"), message
    assert "choose frames where the subject holds still" in message and "\n" not in message
    # each half alone calibrates
    assert Calibration.from_static(both.window(1, extended.n_frames), model, "extended").noise_mm["shank"] < 1.0


def test_calibrate_refuses_one_posture_name_written_as_a_string(tmp_path):
    from probskin.calibration import calibrate

    model = _model(tmp_path)
    message = r"^Expected a list of posture names, got the string 'still'; write \['still'\]\.$"
    with pytest.raises(ValueError, match=message):
        calibrate(model, "still")
    assert list(calibrate(model, ["still"])) == ["still"]
