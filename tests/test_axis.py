"""Tests of probskin.kinematics.axis and the model file's flexion_axis: the correction on the simulator.

The simulator's knee has coupled adduction a0 + A (1 − cos f), |A| ≤ 4°, and its landmark frames
are the bones' (zero soft-tissue artefact here, so the estimate is exact and only the axis is
in question). Acceptance (issue 13): with the right axis the correction worsens no angle's RMSE by
more than 0.2°; it removes at least half of an injected 10° axis error in adduction.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probskin.calibration import Calibration, calibrate
from probskin.estimation import estimate
from probskin.frozen import FrozenDict
from probskin.io.model import load_model, write_model
from probskin.kinematics import knee_angles
from probskin.kinematics.axis import AxisCorrection
from probskin.simulate import SimOptions, Subject

SEEDS = (0, 1, 2)
TEN = np.deg2rad(10.0)


def _case(seed, trial="flexion_2s"):
    rng = np.random.default_rng(seed)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    model = subject.model(Path("unused"))
    cal = Calibration.from_static(subject.static("extended", rng), model, "extended")
    motion, truth = subject.motion(trial, rng)
    return cal, motion, truth


def _rmse_deg(angles, truth):
    return np.rad2deg(np.sqrt(np.nanmean((angles - truth) ** 2, axis=0)))


def _thigh_turned(cal: Calibration, angle: float) -> Calibration:
    """The calibration with the thigh's frame alone turned about its long axis: an epicondyle error."""
    E = Rotation.from_rotvec([0.0, angle, 0.0]).as_matrix()
    local = {**cal.local, "thigh": cal.local["thigh"] @ E}
    centre = {**cal.knee_centre, "thigh": cal.knee_centre["thigh"] @ E}
    R = cal.R_lab_thigh @ E
    return replace(cal, R_lab_thigh=R, local=FrozenDict(local), knee_centre=FrozenDict(centre),
                   angles=knee_angles(R, cal.R_lab_shank, cal.side))


@pytest.mark.parametrize("seed", SEEDS)
def test_with_the_right_axis_no_angle_worsens_by_more_than_0_2_deg(seed):
    cal, motion, truth = _case(seed)
    result = estimate(motion, [cal], method="local")
    correction = AxisCorrection.from_trial(result.R_lab_thigh, result.R_lab_shank, result.side)
    before = _rmse_deg(result.angles, truth)
    after = _rmse_deg(correction.angles(result.R_lab_thigh, result.R_lab_shank, result.side), truth)
    assert np.all(after - before <= 0.2), (before, after)
    assert correction.tilt_deg < 1.0


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("injected", ["thigh", "both"])
def test_it_removes_at_least_half_of_an_injected_10_deg_axis_error(seed, injected):
    cal, motion, truth = _case(seed)
    wrong = _thigh_turned(cal, TEN) if injected == "thigh" else cal.with_axis_correction(AxisCorrection([0.0, TEN]))
    result = estimate(motion, [wrong], method="local")
    error = _rmse_deg(result.angles, truth)[1]
    assert error > 3.0  # the injected error shows in adduction
    correction = AxisCorrection.from_trial(result.R_lab_thigh, result.R_lab_shank, result.side)
    corrected = _rmse_deg(correction.angles(result.R_lab_thigh, result.R_lab_shank, result.side), truth)[1]
    assert corrected <= 0.5 * error, (error, corrected)
    assert np.rad2deg(correction.tilt_rad[1]) == pytest.approx(-10.0, abs=2.0)
    assert correction.after.adduction_range_deg < correction.before.adduction_range_deg


def test_a_turned_calibration_keeps_the_lab_geometry_and_a_zero_rotation_posture():
    cal, motion, _ = _case(0)
    correction = AxisCorrection([0.0, TEN])
    turned = cal.with_axis_correction(correction)
    for seg in ("thigh", "shank"):
        R0, R1 = getattr(cal, f"R_lab_{seg}"), getattr(turned, f"R_lab_{seg}")
        np.testing.assert_allclose(R1 @ turned.local[seg].T, R0 @ cal.local[seg].T, atol=1e-12)
        np.testing.assert_allclose(R1 @ turned.knee_centre[seg], R0 @ cal.knee_centre[seg], atol=1e-12)
    # a posture without knee rotation keeps zero angles; the static's own angles move little
    eye = np.eye(3)[None]
    np.testing.assert_allclose(correction.angles(eye, eye, "right"), 0.0, atol=1e-12)
    assert turned.axis_correction is correction
    a = estimate(motion, [turned], method="local")
    np.testing.assert_allclose(a.angles, correction.angles(*[estimate(motion, [cal], method="local").R_lab_thigh,
                                                              estimate(motion, [cal], method="local").R_lab_shank],
                                                            "right"), atol=1e-9)


def test_too_few_frames_are_refused():
    with pytest.raises(ValueError, match=r"Expected at least 10 frames with both clusters in w\.trc to correct the flexion"):
        AxisCorrection.from_trial(np.tile(np.eye(3), (5, 1, 1)), np.tile(np.eye(3), (5, 1, 1)), "right", "w.trc")


def test_model_file_flexion_axis_reaches_every_calibration_and_estimate(tmp_path):
    rng = np.random.default_rng(1)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    model = subject.model(tmp_path / "model.toml")
    subject.static("extended", rng).to_trc(tmp_path / "static_extended.trc")
    motion, _ = subject.motion("flexion_2s", rng)
    motion.to_trc(tmp_path / "flexion.trc")
    model = replace(model, calibrations={"extended": replace(model.calibrations["extended"],
                                                             file=tmp_path / "static_extended.trc")})
    write_model(tmp_path / "model.toml", model)
    text = (tmp_path / "model.toml").read_text()
    (tmp_path / "model.toml").write_text(text.replace('side = "right"', 'side = "right"\nflexion_axis = "flexion.trc"', 1))
    loaded = load_model(tmp_path / "model.toml")
    assert loaded.flexion_axis.file == (tmp_path / "flexion.trc").resolve()
    write_model(tmp_path / "again.toml", loaded)
    assert load_model(tmp_path / "again.toml") == loaded  # written back and read alike
    (cal,) = calibrate(loaded).values()
    assert cal.axis_correction is not None and cal.axis_correction.tilt_deg < 1.0
    result = estimate(motion, [cal], method="local")
    assert any(note.startswith("flexion axis corrected on") for note in result.notes)
    assert result.provenance["inputs"]["flexion_axis"]["path"] == str((tmp_path / "flexion.trc").resolve())
    assert len(result.provenance["options"]["flexion_axis_tilt_deg"]) == 2
    (tmp_path / "model.toml").write_text(text.replace('side = "right"', 'side = "right"\nflexion_axis = "gone.trc"', 1))
    with pytest.raises(ValueError, match=r"Expected the trial of flexion_axis in .*model\.toml at .*gone\.trc, got no such"):
        calibrate(load_model(tmp_path / "model.toml"))

