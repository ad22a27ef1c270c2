"""Tests of probskin.kinematics.axis and the model file's flexion_axis: the correction on the simulator.

The simulator's knee has coupled adduction a0 + A (1 − cos f), |A| ≤ 4°, and its landmark frames
are the bones' (zero soft-tissue artefact in most tests here, so the estimate is exact and only
the axis is in question). Acceptance (issue 13): with the right axis the correction worsens no
angle's RMSE by more than 0.2°; it removes at least half of an injected 10° axis error in
adduction. With the realistic artefact a tilt fitted with the right axis can add cross-talk; the
variance check keeps it out (one subject below).

The functional axis (SARA, ``method = "sara"``) is tested on an exact hinge, where it must find
the axis, and on the simulator, whose knee is no hinge: its screw-home rotation puts the
functional axis degrees off the epicondylar one, so with the axis right SARA worsens adduction
(one subject below, pinned; issue 13's first simulator criterion is not met by SARA).

``python tests/test_axis.py`` prints the survey of docs/real-data.md ("Correcting the flexion
axis"), for both methods: the simulator (in-sample), the modal simulator and the Gait2354 walk
(out-of-sample), ten subjects each.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _helpers import simulated_case
from scipy.spatial.transform import Rotation

from probskin.calibration import Calibration, calibrate
from probskin.config.model import load_model, write_model
from probskin.estimation import estimate
from probskin.frozen import FrozenDict
from probskin.kinematics import knee_angles
from probskin.kinematics.axis import AxisCorrection, FunctionalAxis
from probskin.normalised import agreement
from probskin.readers.trc import write_trc
from probskin.simulate import SimOptions, Subject

SEEDS = (0, 1, 2)
TEN = np.deg2rad(10.0)
EXACT = SimOptions(sta="zero", noise_mm=0.0)

# Regression values, deg (holding since the simulators' amplitude constants of RIGID_AMPLITUDE_SCALE were last
# refitted, checked with ``pytest tests/test_axis.py``): what the simulator's
# draws for the seeds below give. There is no closed form for a simulated subject's fitted tilt or
# for the RMSEs it leads to; a change means the simulator's draws, the estimator or the axis fit
# changed, and the docstrings' (and docs/real-data.md's) figures need the new values.
#: Subject 8, realistic artefact, flexion_6s: the tilt the fit finds, what applying it would add
#: to each angle's RMSE against the truth, and adduction's SD on the trial.
CROSS_TALK_FITTED_TILT_DEG = 3.19
CROSS_TALK_RMSE_RISE_DEG = (0.00, 1.87, 2.44)
CROSS_TALK_ADDUCTION_SD_DEG = 0.57
#: Subject 0, no artefact nor screw-home, the thigh's frame turned 10 deg: adduction's RMSE before
#: and after SARA's correction.
SARA_HINGE_RMSE_DEG = (7.63, 0.28)
#: Subject 0, no artefact, with screw-home, flexion_6s: what turning onto SARA's axis would add to
#: each angle's RMSE.
SARA_SCREW_HOME_RMSE_RISE_DEG = (0.01, 2.49, 2.46)


def _case(seed, trial="flexion_2s", options=EXACT):
    _, (cal,), motion, truth, _ = simulated_case(seed, ("extended",), trial, options)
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
    assert correction.tilt_deg < 1.0 and abs(np.rad2deg(correction.fitted_tilt_rad)) < 1.0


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
    assert correction.applied and np.rad2deg(correction.tilt_rad[1]) == pytest.approx(-10.0, abs=2.0)
    assert correction.after.adduction_range_deg < correction.before.adduction_range_deg
    assert correction.after.adduction_sd_deg < correction.before.adduction_sd_deg


def test_a_tilt_that_would_add_cross_talk_is_not_applied():
    """Realistic artefact, the axis right (subject 8, its artefact amplitude 0.91 thigh, 2.03 shank): the
    fit splits artefact between the sine and 1 − cos shapes and finds +3.2°, which would raise adduction's
    SD on the trial and its RMSE against the truth by 1.9° (rotation 2.4°); the check keeps the frames as
    calibrated. (Before the simulator drew amplitudes, the same subject gave +3.6°, 2.1° and 2.6°, SD 0.66.)"""
    cal, motion, truth = _case(8, "flexion_6s", SimOptions())
    result = estimate(motion, [cal], method="local")
    correction = AxisCorrection.from_trial(result.R_lab_thigh, result.R_lab_shank, result.side, "flexion.trc")
    assert not correction.applied and correction.tilt_deg == 0.0
    assert np.rad2deg(correction.fitted_tilt_rad) == pytest.approx(CROSS_TALK_FITTED_TILT_DEG, abs=0.01)
    fitted = AxisCorrection([0.0, correction.fitted_tilt_rad])
    after = _rmse_deg(fitted.angles(result.R_lab_thigh, result.R_lab_shank, result.side), truth)
    worse = after - _rmse_deg(result.angles, truth)
    np.testing.assert_allclose(worse, CROSS_TALK_RMSE_RISE_DEG, atol=0.01)
    np.testing.assert_array_equal(correction.angles(result.R_lab_thigh, result.R_lab_shank, result.side), result.angles)
    assert correction.after == correction.before and correction.before.adduction_sd_deg == pytest.approx(
        CROSS_TALK_ADDUCTION_SD_DEG, abs=0.01)
    sentence = correction.sentence()
    assert sentence.startswith("flexion axis kept as calibrated after a check on flexion.trc: the tilt that fits "
                               "adduction's sine cross-talk there (+3.2 deg about the proximal axis) would raise")
    assert "SD 0.6" in sentence
    summary = correction.summary()
    assert summary["applied"] is False and summary["fitted_tilt_deg"] == np.rad2deg(correction.fitted_tilt_rad)


def test_a_trial_without_flexion_is_refused():
    """A rotation trial at 90° flexion cannot tell the tilt (unchecked, the fit ran to its 30° bound)."""
    cal, motion, _ = _case(0, "rotation_6s")
    result = estimate(motion, [cal], method="local")
    with pytest.raises(ValueError, match=r"Expected a flexion range of at least 20 deg in rot\.trc to correct the "
                                         r"flexion axis, got 0\.0 deg; choose a flexion-extension trial"):
        AxisCorrection.from_trial(result.R_lab_thigh, result.R_lab_shank, result.side, "rot.trc")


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
    with pytest.raises(ValueError,
                       match=r"Expected at least 10 frames with both clusters in w\.trc to correct the flexion"):
        AxisCorrection.from_trial(np.tile(np.eye(3), (5, 1, 1)), np.tile(np.eye(3), (5, 1, 1)), "right", "w.trc")


def _model_with_axis(tmp_path, options):
    """A subject's model file beside its extended static and a flexion_2s trial (``flexion.trc``);
    returns the trial and ``with_axis(value)``, which writes the file with ``flexion_axis = value``
    and loads it."""
    rng = np.random.default_rng(1)
    subject = Subject.random(rng, options)
    model = subject.model(tmp_path / "model.toml")
    write_trc(tmp_path / "static_extended.trc", subject.static("extended", rng))
    motion, _ = subject.motion("flexion_2s", rng)
    write_trc(tmp_path / "flexion.trc", motion)
    model = replace(model, calibrations={"extended": replace(model.calibrations["extended"],
                                                             file=tmp_path / "static_extended.trc")})
    write_model(tmp_path / "model.toml", model)
    text = (tmp_path / "model.toml").read_text()

    def with_axis(value):
        axis_line = f'side = "right"\nflexion_axis = {value}'
        (tmp_path / "model.toml").write_text(text.replace('side = "right"', axis_line, 1))
        return load_model(tmp_path / "model.toml")

    return motion, with_axis


def test_model_file_flexion_axis_reaches_every_calibration_and_estimate(tmp_path):
    motion, with_axis = _model_with_axis(tmp_path, SimOptions(sta="zero", noise_mm=0.0))
    loaded = with_axis('"flexion.trc"')
    assert loaded.flexion_axis.file == (tmp_path / "flexion.trc").resolve()
    write_model(tmp_path / "again.toml", loaded)
    assert load_model(tmp_path / "again.toml") == loaded  # written back and read alike
    (cal,) = calibrate(loaded).values()
    assert cal.axis_correction is not None and cal.axis_correction.tilt_deg < 1.0
    result = estimate(motion, [cal], method="local")
    # the right axis: a fitted tilt of a few hundredths of a degree, applied or kept out by the check
    assert any(note.startswith(("flexion axis corrected on", "flexion axis kept as calibrated"))
               for note in result.notes)
    assert result.provenance["inputs"]["flexion_axis"]["path"] == str((tmp_path / "flexion.trc").resolve())
    assert len(result.provenance["options"]["flexion_axis_tilt_deg"]) == 2
    with pytest.raises(ValueError,
                       match=r"Expected the trial of flexion_axis in .*model\.toml at .*gone\.trc, got no such"):
        calibrate(with_axis('"gone.trc"'))



# --- the functional axis (SARA) ------------------------------------------------------------


def _hinge(direction_thigh, point_thigh_m, n=200, seed=0):
    """An exact hinge: the thigh wanders, the shank turns 0-90 deg about ``direction_thigh`` (fixed
    in the thigh) through ``point_thigh_m``; returns the poses and the shank's axis and point."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    d = np.asarray(direction_thigh, float) / np.linalg.norm(direction_thigh)
    wander = np.column_stack([0.3 * np.sin(2 * np.pi * (k + 1) * t + rng.uniform(0, 6)) for k in range(3)])
    R_thigh = (Rotation.from_rotvec(wander) * Rotation.from_rotvec([0.0, 0.0, 1.0])).as_matrix()
    R0 = Rotation.from_rotvec([0.05, -0.1, 0.08])
    Q = (Rotation.from_rotvec(-np.outer(np.deg2rad(45.0) * (1 - np.cos(2 * np.pi * t)), d)) * R0).as_matrix()
    R_shank = R_thigh @ Q
    p_thigh = rng.normal(0.0, 0.1, 3) + 0.2 * np.column_stack([np.sin(3 * t), np.cos(2 * t), t])
    c_thigh, c_shank = np.asarray(point_thigh_m, float), np.array([0.01, 0.35, -0.02])
    p_shank = p_thigh + np.einsum("nij,j->ni", R_thigh, c_thigh) - np.einsum("nij,j->ni", R_shank, c_shank)
    return R_thigh, R_shank, p_thigh, p_shank, R0.inv().apply(d), c_shank


def _off_line(point, through, direction):
    """Distance (m) of ``point`` from the line through ``through`` along ``direction``."""
    v = np.asarray(point) - through
    return float(np.linalg.norm(v - (v @ direction) * direction / (direction @ direction)))


def test_sara_recovers_an_exact_hinge_axis_and_a_point_on_it():
    d = Rotation.from_rotvec([np.deg2rad(4.0), np.deg2rad(-7.0), 0.0]).apply([0.0, 0.0, 1.0])
    R_th, R_sh, p_th, p_sh, d_shank, c_shank = _hinge(d, [0.003, -0.004, 0.02])
    axis = FunctionalAxis.from_poses(R_th, R_sh, p_th, p_sh)
    np.testing.assert_allclose(axis.direction_thigh, d, atol=1e-9)
    np.testing.assert_allclose(axis.direction_shank, d_shank, atol=1e-9)
    assert _off_line(axis.point_thigh, [0.003, -0.004, 0.02], d) < 1e-9
    assert _off_line(axis.point_shank, c_shank, d_shank) < 1e-9
    # the two points are one point of the lab at every frame
    lab = [np.einsum("nij,j->ni", R, c) + p
           for R, c, p in ((R_th, axis.point_thigh, p_th), (R_sh, axis.point_shank, p_sh))]
    np.testing.assert_allclose(lab[0], lab[1], atol=1e-9)
    assert axis.hinge_ratio < 1e-9 and axis.n_frames == 200
    frontal, transverse = np.rad2deg(axis.tilts_rad)
    assert transverse == pytest.approx(np.rad2deg(np.arctan2(d[0], d[2])), abs=1e-9)
    assert frontal == pytest.approx(np.rad2deg(np.arctan2(-d[1], d[2])), abs=1e-9)
    assert not axis.direction_thigh.flags.writeable
    assert FunctionalAxis.from_poses(R_th, R_sh).point_thigh is None  # no positions, no point


def test_sara_finds_an_injected_10_deg_epicondyle_error_on_the_simulator_without_screw_home():
    """Zero artefact and no screw-home rotation: the knee is a hinge but for its coupled adduction
    (|A| <= 4 deg), SARA's transverse tilt is within 1 deg of the epicondylar axis, and a 10 deg
    error of the thigh's frame moves it by exactly 10 deg; adduction's RMSE 7.6 -> 0.3 deg."""
    cal, motion, truth = _case(0, options=SimOptions(sta="zero", noise_mm=0.0, screw_home=False))
    tilts = []
    for c in (cal, _thigh_turned(cal, TEN)):
        result = estimate(motion, [c], method="local")
        correction = AxisCorrection.from_functional_trial(result.R_lab_thigh, result.R_lab_shank, result.side)
        assert correction.method == "sara" and correction.applied
        tilts.append(np.rad2deg(correction.fitted_tilt_rad))
    assert abs(tilts[0]) < 1.0 and tilts[1] - tilts[0] == pytest.approx(-10.0, abs=0.01)
    error = _rmse_deg(result.angles, truth)[1]
    corrected = _rmse_deg(correction.angles(result.R_lab_thigh, result.R_lab_shank, result.side), truth)[1]
    assert (error, corrected) == pytest.approx(SARA_HINGE_RMSE_DEG, abs=0.01)


def test_sara_finds_the_knees_axis_not_the_epicondyles_with_screw_home():
    """The simulator's knee gains 8-15 deg of internal rotation as it flexes, so no axis is fixed in
    both bones and the functional axis leans off the (right) epicondylar one: subject 0 without
    artefact, -3.6 deg about the proximal axis; turning onto it would worsen adduction's RMSE by
    2.5 deg and rotation's by 2.5 deg. The variance check keeps it out here (not in every trial:
    docs/real-data.md)."""
    cal, motion, truth = _case(0, "flexion_6s", SimOptions(sta="zero"))
    result = estimate(motion, [cal], method="local")
    correction = AxisCorrection.from_functional_trial(result.R_lab_thigh, result.R_lab_shank, result.side, "f.trc")
    frontal, transverse = np.rad2deg(correction.functional_axis.tilts_rad)
    # the axis against one found here: the smallest eigenvector of the normal matrix of
    # R_thigh d_thigh = R_shank d_shank over the frames (SARA's least squares, not probskin's SVD)
    A = np.concatenate([result.R_lab_thigh, -result.R_lab_shank], axis=2).reshape(-1, 6)
    v = np.linalg.eigh(A.T @ A)[1][:, 0]
    d = v[:3] / np.linalg.norm(v[:3]) * np.sign(v[2])
    assert transverse == pytest.approx(np.rad2deg(np.arctan2(d[0], d[2])), abs=1e-6)
    assert frontal == pytest.approx(np.rad2deg(np.arctan2(-d[1], d[2])), abs=1e-6)
    assert transverse < -2.0  # degrees off the epicondylar axis, as the docstring says
    unchecked = AxisCorrection([0.0, correction.fitted_tilt_rad])
    worse = _rmse_deg(unchecked.angles(result.R_lab_thigh, result.R_lab_shank, result.side), truth) - _rmse_deg(
        result.angles, truth)
    np.testing.assert_allclose(worse, SARA_SCREW_HOME_RMSE_RISE_DEG, atol=0.01)
    assert not correction.applied and correction.tilt_deg == 0.0
    assert correction.sentence().startswith(
        "flexion axis kept as calibrated after a check on f.trc: turning it onto the functional axis found there "
        "(SARA: -3.6 deg about the proximal axis, +1.6 deg about the anterior axis, not applied) would raise")
    summary = correction.summary()
    assert summary["method"] == "sara"
    assert summary["functional_axis"]["transverse_tilt_deg"] == pytest.approx(transverse, abs=1e-9)


def test_sara_refuses_a_trial_without_flexion_and_an_axis_far_from_the_anatomical_one():
    cal, motion, _ = _case(0, "rotation_6s")
    result = estimate(motion, [cal], method="local")
    with pytest.raises(ValueError, match=r"Expected a flexion range of at least 20 deg in rot\.trc to correct the "
                                         r"flexion axis, got 0\.0 deg; choose a flexion-extension trial"):
        AxisCorrection.from_functional_trial(result.R_lab_thigh, result.R_lab_shank, result.side, "rot.trc")
    d = Rotation.from_rotvec([0.0, np.deg2rad(-45.0), 0.0]).apply([0.0, 0.0, 1.0])
    R_th, R_sh, *_ = _hinge(d, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"Expected the functional axis of w\.trc within 30 deg of the thigh's "
                                         r"anatomical flexion axis, got 45\.0 deg; choose a flexion-extension trial"):
        AxisCorrection.from_functional_trial(R_th, R_sh, "right", "w.trc")


def test_model_file_flexion_axis_method_sara(tmp_path):
    _, with_axis = _model_with_axis(tmp_path, SimOptions(sta="zero", noise_mm=0.0, screw_home=False))
    loaded = with_axis('{ file = "flexion.trc", frames = [1, 100], method = "sara" }')
    assert loaded.flexion_axis.method == "sara" and loaded.flexion_axis.frames == (1, 100)
    write_model(tmp_path / "again.toml", loaded)
    assert 'method = "sara"' in (tmp_path / "again.toml").read_text()
    assert load_model(tmp_path / "again.toml") == loaded  # written back and read alike
    (cal,) = calibrate(loaded).values()
    correction = cal.axis_correction
    assert correction.method == "sara" and correction.functional_axis.point_thigh is not None
    # the knee centre's distance from the functional axis: a few mm (the knee is a hinge but for adduction)
    axis = correction.functional_axis
    assert np.linalg.norm(np.cross(axis.point_thigh, axis.direction_thigh)) < 0.01
    assert with_axis('{ file = "flexion.trc" }').flexion_axis.method == "rivest"
    assert with_axis('"flexion.trc"').flexion_axis.method == "rivest"
    with pytest.raises(ValueError, match=r"Expected flexion_axis\.method in .*model\.toml to be 'rivest' or 'sara', "
                                         r"got 'saar' \(str\); did you mean 'sara'"):
        with_axis('{ file = "flexion.trc", method = "saar" }')
    with pytest.raises(ValueError, match=r"Expected flexion_axis\.method in .*model\.toml to be 'rivest' or 'sara', "
                                         r"got 'helical' \(str\); use 'rivest' \(the tilt fitted"):
        with_axis('{ file = "flexion.trc", method = "helical" }')
    with pytest.raises(ValueError, match=r"unknown key 'methods'; did you mean 'method'"):
        with_axis('{ file = "flexion.trc", methods = "sara" }')


# --- the survey of docs/real-data.md: python tests/test_axis.py ------------------------------


def _measures(angles, truth, right_angles, ok):
    """RMSE against the truth (3 angles), adduction's RMSE against the right-axis estimate (the
    axis error's own part) and adduction's range over the estimated frames, degrees."""
    return {"rmse": _rmse_deg(angles, truth), "axis_part": _rmse_deg(angles, right_angles)[1],
            "range": np.ptp(np.rad2deg(angles[ok, 1]))}


def _survey_rows(make, trials, method, axis_method="rivest"):
    """Per case: the right-axis RMSE change (3 angles) unchecked and checked, the injected error's
    adduction RMSE against the truth and its axis part, before and after (unchecked, checked; and
    for SARA, both its tilts applied unchecked: "frontal too")."""
    rows = []
    for seed in range(10):
        for trial in trials:
            cal, motion, truth, extra = make(seed, trial)
            right, right_fit = (estimate(motion, [cal], method=m) for m in (method, "local"))
            wrong, wrong_fit = (estimate(motion, [_thigh_turned(cal, TEN)], method=m) for m in (method, "local"))
            row = {"extra": extra}
            for name, res, fit in (("right", right, right_fit), ("wrong", wrong, wrong_fit)):
                if axis_method == "sara":
                    checked = AxisCorrection.from_functional_trial(fit.R_lab_thigh, fit.R_lab_shank, fit.side)
                else:
                    checked = AxisCorrection.from_trial(fit.R_lab_thigh, fit.R_lab_shank, fit.side)
                corrections = {"unchecked": AxisCorrection([0.0, checked.fitted_tilt_rad]), "checked": checked}
                if axis_method == "sara":
                    corrections["frontal too"] = AxisCorrection(checked.functional_axis.tilts_rad)
                row[name] = {"fitted_deg": np.rad2deg(checked.fitted_tilt_rad), "applied": checked.applied,
                             "labels": tuple(corrections)}
                if checked.functional_axis is not None:
                    row[name]["frontal_deg"] = np.rad2deg(checked.functional_axis.tilts_rad[0])
                for label, c in corrections.items():
                    angles = c.angles(res.R_lab_thigh, res.R_lab_shank, res.side)
                    row[name][label] = _measures(angles, truth, right.angles, res.ok)
                row[name]["none"] = _measures(res.angles, truth, right.angles, res.ok)
            rows.append(row)
    return rows


def _print_survey(title, rows):
    print(title)
    for label in rows[0]["right"]["labels"]:
        d = np.array([r["right"][label]["rmse"] - r["right"]["none"]["rmse"] for r in rows])
        truth = np.array([[r["wrong"]["none"]["rmse"][1], r["wrong"][label]["rmse"][1]] for r in rows])
        part = np.array([[r["wrong"]["none"]["axis_part"], r["wrong"][label]["axis_part"]] for r in rows])
        applied = np.mean([r["right"]["applied"] for r in rows]) if label == "checked" else 1.0
        worst, median = (" ".join(f"{v:+.2f}" for v in x) for x in (d.max(0), np.median(d, 0)))
        pooled = lambda case, k: np.sqrt(np.mean([r[case][k]["rmse"] ** 2 for r in rows], axis=0))  # noqa: E731
        change = " ".join(f"{v:+.2f}" for v in pooled("right", label) - pooled("right", "none"))
        print(f"  {label:11s} pooled over the trials: right-axis RMSE change {change} deg; 10 deg error: adduction "
              f"RMSE {pooled('wrong', 'none')[1]:.2f} -> {pooled('wrong', label)[1]:.2f}")
        print(f"  {label:11s} right axis: RMSE change worst {worst}, median {median} deg (applied {applied:.0%}) | "
              f"10 deg error: adduction RMSE {np.median(truth[:, 0]):.2f} -> {np.median(truth[:, 1]):.2f} (median), "
              f"axis part {np.median(part[:, 0]):.2f} -> {np.median(part[:, 1]):.2f}, "
              f"worst ratio {np.max(part[:, 1] / part[:, 0]):.2f}, "
              f"half or more removed in {np.mean(part[:, 1] <= 0.5 * part[:, 0]):.0%} (against the truth "
              f"{np.mean(truth[:, 1] <= 0.5 * truth[:, 0]):.0%})")
    fitted = np.array([r["right"]["fitted_deg"] for r in rows])
    text = f"  right axis: tilt found about the proximal axis {fitted.min():+.1f} to {fitted.max():+.1f} deg"
    if "frontal_deg" in rows[0]["right"]:
        frontal = np.array([r["right"]["frontal_deg"] for r in rows])
        text += f", about the anterior axis {frontal.min():+.1f} to {frontal.max():+.1f} deg"
    print(text)


def _print_modal_extra(rows):
    fitted = np.array([[r["right"]["fitted_deg"], r["extra"]] for r in rows])
    ranges = np.array([[r["right"][k]["range"] for k in ("none", "unchecked", "checked")] for r in rows])
    rise = ranges[:, 1:] - ranges[:, :1]
    print(f"  fitted tilt against the true transverse axis tilt: r = {np.corrcoef(fitted.T)[0, 1]:+.2f}; "
          f"adduction range change unchecked median {np.median(rise[:, 0]):+.2f} worst {rise[:, 0].max():+.2f}, "
          "checked median "
          f"{np.median(rise[:, 1]):+.2f} worst {rise[:, 1].max():+.2f} deg")


def _walk_survey():
    """The Gait2354 walk (out-of-sample), the walk itself as the flexion_axis trial: adduction's
    range and SD before and after, and flexion against OpenSim's IK (r, RMSE once the mean offset
    is removed, the offset), by each method of finding the axis and each estimation method."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples" / "gait2354"))
    import run as gait
    from _paths import real_path

    from probskin.calibration import read_trial
    from probskin.config.model import FlexionAxisSource
    from probskin.kinematics.axis import CrossTalk
    from probskin.readers.mot import read_mot

    data = real_path("gait2354_subject01")
    if not (data / gait.WALK).is_file():
        print(f"Gait2354 walk: not in {data} (run 'probskin fetch-example gait2354'); skipped")
        return
    model = load_model(gait.HERE / "model.toml", data_dir=data)
    (plain,) = calibrate(model).values()
    trial = read_trial(data / gait.WALK, model)
    mot = read_mot(data / gait.REFERENCE)
    reference = -mot.columns["knee_angle_r"]
    print("Gait2354 walk (out-of-sample), the walk as the flexion_axis trial:")
    for axis_method in ("rivest", "sara"):
        axis_model = replace(model, flexion_axis=FlexionAxisSource("flexion_axis", (data / gait.WALK).resolve(),
                                                                   method=axis_method))
        (cal,) = calibrate(axis_model).values()
        c = cal.axis_correction
        found = f"tilt found {np.rad2deg(c.fitted_tilt_rad):+.2f} deg about the proximal axis"
        if c.functional_axis is not None:
            found += (f", {np.rad2deg(c.functional_axis.tilts_rad[0]):+.2f} deg about the anterior axis (not applied), "
                      f"hinge ratio {c.functional_axis.hinge_ratio:.3f}")
        print(f"  {axis_method}: {found}; {'applied' if c.applied else 'not applied (the check)'}")
        fitted = plain.with_axis_correction(AxisCorrection([0.0, c.fitted_tilt_rad]))
        for method in ("local", "lu"):
            line = f"    {method:5s}"
            for label, k in (("none", plain), ("unchecked", fitted), ("checked", cal)):
                result = estimate(trial, [k], method=method)
                ok = result.ok
                ct = CrossTalk.from_angles(result.angles[ok])
                fit = agreement(result.time_s, result.angles_deg[:, 0], mot.time_s, reference)
                line += (f" | {label}: adduction range {ct.adduction_range_deg:.2f} SD {ct.adduction_sd_deg:.2f} "
                         f"r(add, flex) {ct.correlation:+.2f}; flexion vs IK r {fit.r:.4f} RMSE "
                         f"{fit.centred_rmse_deg:.2f} (offset {fit.offset_deg:+.2f})")
            print(line)


def survey():
    """The simulator (in-sample: the methods and their check were chosen on it), the modal
    simulator and the Gait2354 walk (out-of-sample), ten subjects each, with and without the
    variance check, for the tilt fitted to adduction ("rivest") and the functional axis ("sara")."""
    from probskin.simulate.modal import ModalOptions, ModalSubject

    for axis_method in ("rivest", "sara"):
        for sta in ("zero", "realistic"):
            def family1(seed, trial, sta=sta):
                return (*_case(seed, trial, SimOptions(sta=sta)), None)
            for method in ("local", "lu"):
                rows = _survey_rows(family1, ("flexion_6s", "combined_6s"), method, axis_method)
                _print_survey(f"[{axis_method}] simulator (in-sample), {sta} artefact, {method}, flexion_6s and "
                              "combined_6s:", rows)

    exact = ModalOptions(sta=False, palpation=False, noise_mm=0.0, knee_translation=False)
    for axis_method in ("rivest", "sara"):
        for options, method in ((exact, "local"), (ModalOptions(), "local"), (ModalOptions(), "lu")):
            def modal(seed, trial, options=options):
                rng = np.random.default_rng(seed)
                subject = ModalSubject.random(rng, options)
                static = subject.static("extended", rng)
                cal = Calibration.from_static(static, subject.model(Path("unused")), "extended")
                return (cal, *subject.motion(trial, rng), np.rad2deg(subject.params["axis_tilt"][1]))
            rows = _survey_rows(modal, ("flexion_4s", "combined_4s", "gait"), method, axis_method)
            _print_survey(f"[{axis_method}] modal simulator (out-of-sample), "
                          f"{'no artefact' if options is exact else 'its artefact'}, {method}, flexion_4s, combined_4s "
                          "and gait (its truth is the epicondylar frames; its knee flexes about an axis tilted up to "
                          "4 deg):", rows)
            _print_modal_extra(rows)

    _walk_survey()


if __name__ == "__main__":
    survey()
