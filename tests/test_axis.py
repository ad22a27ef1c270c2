"""Tests of probskin.kinematics.axis and the model file's flexion_axis: the correction on the simulator.

The simulator's knee has coupled adduction a0 + A (1 − cos f), |A| ≤ 4°, and its landmark frames
are the bones' (zero soft-tissue artefact in most tests here, so the estimate is exact and only
the axis is in question). Acceptance (issue 13): with the right axis the correction worsens no
angle's RMSE by more than 0.2°; it removes at least half of an injected 10° axis error in
adduction. With the realistic artefact a tilt fitted with the right axis can add cross-talk; the
variance check keeps it out (one subject below).

``python tests/test_axis.py`` prints the survey of docs/real-data.md ("Correcting the flexion
axis"): the simulator (in-sample) and the modal simulator (out-of-sample), ten subjects each.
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
EXACT = SimOptions(sta="zero", noise_mm=0.0)


def _case(seed, trial="flexion_2s", options=EXACT):
    rng = np.random.default_rng(seed)
    subject = Subject.random(rng, options)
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
    """Realistic artefact, the axis right (subject 8): the fit splits artefact between the sine and
    1 − cos shapes and finds +3.6°, which would raise adduction's SD on the trial and its RMSE
    against the truth by 2.1° (rotation 2.6°); the check keeps the frames as calibrated."""
    cal, motion, truth = _case(8, "flexion_6s", SimOptions())
    result = estimate(motion, [cal], method="local")
    correction = AxisCorrection.from_trial(result.R_lab_thigh, result.R_lab_shank, result.side, "flexion.trc")
    assert not correction.applied and correction.tilt_deg == 0.0
    assert np.rad2deg(correction.fitted_tilt_rad) == pytest.approx(3.56, abs=0.01)
    fitted = AxisCorrection([0.0, correction.fitted_tilt_rad])
    worse = _rmse_deg(fitted.angles(result.R_lab_thigh, result.R_lab_shank, result.side), truth) - _rmse_deg(result.angles, truth)
    np.testing.assert_allclose(worse, [0.00, 2.14, 2.58], atol=0.01)
    np.testing.assert_array_equal(correction.angles(result.R_lab_thigh, result.R_lab_shank, result.side), result.angles)
    assert correction.after == correction.before and correction.before.adduction_sd_deg == pytest.approx(0.66, abs=0.01)
    sentence = correction.sentence()
    assert sentence.startswith("flexion axis kept as calibrated after a check on flexion.trc: the tilt that fits "
                               "adduction's sine cross-talk there (+3.6 deg about the proximal axis) would raise")
    assert "SD 0.7" in sentence
    summary = correction.summary()
    assert summary["applied"] is False and summary["fitted_tilt_deg"] == pytest.approx(3.56, abs=0.01)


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
    # the right axis: a fitted tilt of a few hundredths of a degree, applied or kept out by the check
    assert any(note.startswith(("flexion axis corrected on", "flexion axis kept as calibrated")) for note in result.notes)
    assert result.provenance["inputs"]["flexion_axis"]["path"] == str((tmp_path / "flexion.trc").resolve())
    assert len(result.provenance["options"]["flexion_axis_tilt_deg"]) == 2
    (tmp_path / "model.toml").write_text(text.replace('side = "right"', 'side = "right"\nflexion_axis = "gone.trc"', 1))
    with pytest.raises(ValueError, match=r"Expected the trial of flexion_axis in .*model\.toml at .*gone\.trc, got no such"):
        calibrate(load_model(tmp_path / "model.toml"))



# --- the survey of docs/real-data.md: python tests/test_axis.py ------------------------------


def _survey_rows(make, trials, method):
    """Per case: the right-axis RMSE change (3 angles) unchecked and checked, the injected error's
    adduction RMSE against the truth and its axis part, before and after (unchecked, checked)."""
    rows = []
    for seed in range(10):
        for trial in trials:
            cal, motion, truth, extra = make(seed, trial)
            right, right_fit = (estimate(motion, [cal], method=m) for m in (method, "local"))
            wrong, wrong_fit = (estimate(motion, [_thigh_turned(cal, TEN)], method=m) for m in (method, "local"))
            row = {"extra": extra}
            for name, res, fit in (("right", right, right_fit), ("wrong", wrong, wrong_fit)):
                checked = AxisCorrection.from_trial(fit.R_lab_thigh, fit.R_lab_shank, fit.side)
                unchecked = AxisCorrection([0.0, checked.fitted_tilt_rad])
                row[name] = {"fitted_deg": np.rad2deg(checked.fitted_tilt_rad), "applied": checked.applied}
                for label, c in (("unchecked", unchecked), ("checked", checked)):
                    angles = c.angles(res.R_lab_thigh, res.R_lab_shank, res.side)
                    row[name][label] = {"rmse": _rmse_deg(angles, truth), "axis_part": _rmse_deg(angles, right.angles)[1],
                                        "range": np.ptp(np.rad2deg(angles[res.ok, 1]))}
                row[name]["none"] = {"rmse": _rmse_deg(res.angles, truth), "axis_part": _rmse_deg(res.angles, right.angles)[1],
                                     "range": np.ptp(np.rad2deg(res.angles[res.ok, 1]))}
            rows.append(row)
    return rows


def _print_survey(title, rows):
    print(title)
    for label in ("unchecked", "checked"):
        d = np.array([r["right"][label]["rmse"] - r["right"]["none"]["rmse"] for r in rows])
        truth = np.array([[r["wrong"]["none"]["rmse"][1], r["wrong"][label]["rmse"][1]] for r in rows])
        part = np.array([[r["wrong"]["none"]["axis_part"], r["wrong"][label]["axis_part"]] for r in rows])
        applied = np.mean([r["right"]["applied"] for r in rows]) if label == "checked" else 1.0
        print(f"  {label:9s} right axis: RMSE change worst {d.max(0)[0]:+.2f} {d.max(0)[1]:+.2f} {d.max(0)[2]:+.2f}, median "
              f"{np.median(d, 0)[0]:+.2f} {np.median(d, 0)[1]:+.2f} {np.median(d, 0)[2]:+.2f} deg (applied {applied:.0%}) | "
              f"10 deg error: adduction RMSE {np.median(truth[:, 0]):.2f} -> {np.median(truth[:, 1]):.2f} (median), "
              f"axis part {np.median(part[:, 0]):.2f} -> {np.median(part[:, 1]):.2f}, worst ratio {np.max(part[:, 1] / part[:, 0]):.2f}, "
              f"half or more removed in {np.mean(part[:, 1] <= 0.5 * part[:, 0]):.0%} (against the truth "
              f"{np.mean(truth[:, 1] <= 0.5 * truth[:, 0]):.0%})")


def survey():
    """The simulator (in-sample: the method and its check were chosen on it) and the modal
    simulator (out-of-sample), ten subjects, with and without the variance check."""
    from probskin.simulate.modal import ModalOptions, ModalSubject

    for sta in ("zero", "realistic"):
        def family1(seed, trial, sta=sta):
            return (*_case(seed, trial, SimOptions(sta=sta)), None)
        for method in ("local", "lu"):
            rows = _survey_rows(family1, ("flexion_6s", "combined_6s"), method)
            _print_survey(f"simulator (in-sample), {sta} artefact, {method}, flexion_6s and combined_6s:", rows)

    exact = ModalOptions(sta=False, palpation=False, noise_mm=0.0, knee_translation=False)
    for options, method in ((exact, "local"), (ModalOptions(), "local"), (ModalOptions(), "lu")):
        def modal(seed, trial, options=options):
            rng = np.random.default_rng(seed)
            subject = ModalSubject.random(rng, options)
            cal = Calibration.from_static(subject.static("extended", rng), subject.model(Path("unused")), "extended")
            return (cal, *subject.motion(trial, rng), np.rad2deg(subject.params["axis_tilt"][1]))
        rows = _survey_rows(modal, ("flexion_4s", "combined_4s", "gait"), method)
        _print_survey(f"modal simulator (out-of-sample), {'no artefact' if options is exact else 'its artefact'}, {method}, "
                      "flexion_4s, combined_4s and gait (its truth is the epicondylar frames; its knee flexes about an "
                      "axis tilted up to 4 deg):", rows)
        fitted = np.array([[r["right"]["fitted_deg"], r["extra"]] for r in rows])
        ranges = np.array([[r["right"][k]["range"] for k in ("none", "unchecked", "checked")] for r in rows])
        rise = ranges[:, 1:] - ranges[:, :1]
        print(f"  fitted tilt against the true transverse axis tilt: r = {np.corrcoef(fitted.T)[0, 1]:+.2f}; adduction range "
              f"change unchecked median {np.median(rise[:, 0]):+.2f} worst {rise[:, 0].max():+.2f}, checked median "
              f"{np.median(rise[:, 1]):+.2f} worst {rise[:, 1].max():+.2f} deg")


if __name__ == "__main__":
    survey()
