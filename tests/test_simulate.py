"""The STA simulator: reproducibility, exact modes, mirror symmetry, protocol, files."""

import dataclasses
import json

import numpy as np
import pytest

from probskin import conventions as cv
from probskin.calibration import Calibration
from probskin.config.model import load_model
from probskin.kinematics import knee_angles
from probskin.readers.trc import read_trc
from probskin.shapes import ShapeModel
from probskin.simulate import POSTURES, TRIALS, SimOptions, Subject, simulate_study, write_subject
from probskin.simulate.validate import local_angles, shape_error, subject_summary

EXACT = dict(noise_mm=0.0)
LANDMARK_LABELS = {"RGT", "RLE", "RME", "RLM", "RMM"}


def subject(seed=0, **options):
    return Subject.random(np.random.default_rng(seed), SimOptions(**options))


def calibrate(subj, posture, rng, first_frame_only=True):
    trial = subj.static(posture, rng)
    return Calibration.from_static(trial.window(1, 1) if first_frame_only else trial, subj.model("."), posture)


def true_local(rec, labels, segment):
    """Marker coordinates in the true anatomical frame of ``segment``."""
    rel = rec.trial.select(labels) - rec.kjc_lab[:, None]
    return np.einsum("nmi,nij->nmj", rel, getattr(rec, f"R_lab_{segment}"))


def test_same_seed_same_arrays():
    a, b = subject(7), subject(7)
    rec_a = a.record("rotation_2s", np.random.default_rng(1))
    rec_b = b.record("rotation_2s", np.random.default_rng(1))
    np.testing.assert_array_equal(rec_a.trial.positions_m, rec_b.trial.positions_m)
    np.testing.assert_array_equal(rec_a.angles, rec_b.angles)
    assert not np.array_equal(subject(8).record("rotation_2s", np.random.default_rng(1)).angles, rec_a.angles)


def test_subject_k_independent_of_study_size(tmp_path):
    one = simulate_study(tmp_path / "one", 1, seed=11)
    two = simulate_study(tmp_path / "two", 2, seed=11)
    assert [p.name for p in two] == ["subject_01", "subject_02"]
    files = sorted(p.name for p in one[0].iterdir())
    assert files == sorted(p.name for p in two[0].iterdir())
    for name in files:
        assert (one[0] / name).read_bytes() == (two[0] / name).read_bytes(), name
    assert (two[0] / "flexion_6s.trc").read_bytes() != (two[1] / "flexion_6s.trc").read_bytes()


@pytest.mark.parametrize("side", cv.SIDES)
def test_zero_sta_rigid_fits_reproduce_truth(side):
    subj = subject(3, sta="zero", side=side, **EXACT)
    rng = np.random.default_rng(0)
    cal = calibrate(subj, "extended", rng)
    for trial in TRIALS:
        rec = subj.record(trial, rng)
        np.testing.assert_allclose(local_angles(cal, rec), rec.angles, atol=1e-9, err_msg=trial)


@pytest.mark.parametrize("sta", ["zero", "realistic"])
def test_posture_truth_is_the_landmark_recipe(sta):
    subj = subject(4, sta=sta, **EXACT)
    rng = np.random.default_rng(0)
    for posture in POSTURES:
        rec = subj.record(posture, rng)
        lm = {k: rec.trial.marker(label) for k, label in subj.landmark_labels.items()}
        R_th, kjc = cv.thigh_frame(
            lm["greater_trochanter"], lm["lateral_epicondyle"], lm["medial_epicondyle"], "right")
        R_sh, _ = cv.shank_frame(kjc, lm["lateral_malleolus"], lm["medial_malleolus"], "right")
        np.testing.assert_allclose(knee_angles(R_th, R_sh, "right"), rec.angles, atol=1e-12)
        # averaging ~0.5 deg of sway: calibration and mean truth agree to second order
        cal = Calibration.from_static(rec.trial, subj.model("."), posture)
        np.testing.assert_allclose(cal.angles, rec.angles.mean(axis=0), atol=1e-4)
        assert np.ptp(rec.angles, axis=0).max() < np.deg2rad(1.0)


def test_linear_flexion_local_coordinates_are_affine_in_flexion():
    subj = subject(5, sta="linear_flexion", **EXACT)
    rng = np.random.default_rng(0)
    c1, c2, c3 = (calibrate(subj, p, rng) for p in ("extended", "flexed", "internal"))
    t = (c3.angles[0] - c1.angles[0]) / (c2.angles[0] - c1.angles[0])
    for seg in cv.SEGMENTS:
        step = c2.local[seg] - c1.local[seg]
        np.testing.assert_allclose(c3.local[seg], c1.local[seg] + t * step, atol=1e-12)
        # realistic amplitudes: 10-30 mm per marker over the flexion range
        assert np.all((np.linalg.norm(step, axis=-1) > 0.008) & (np.linalg.norm(step, axis=-1) < 0.035))


@pytest.mark.parametrize("sta, postures", [
    ("linear_flexion", ("extended", "flexed")),
    ("linear_internal_rotation", ("external", "internal")),
    ("bilinear", ("extended_external", "extended_internal", "flexed_external", "flexed_internal")),
])
def test_exact_modes_are_recovered_by_their_shape_model(sta, postures):
    subj = subject(6, sta=sta, **EXACT)
    rng = np.random.default_rng(0)
    shape = ShapeModel.from_calibrations([calibrate(subj, p, rng) for p in postures])
    for trial in ("combined_6s", "flexion_2s", "rotation_2s"):
        assert shape_error(shape, subj.record(trial, rng)) < 1e-9
    assert subj.options.knee_translation is False and subj.knee.anterior_translation == 0.0


def test_bilinear_needs_its_interaction_term():
    subj = subject(6, sta="bilinear", **EXACT)
    rng = np.random.default_rng(0)
    linear = ShapeModel.from_calibrations([calibrate(subj, p, rng) for p in ("extended", "flexed")])
    assert shape_error(linear, subj.record("combined_6s", rng)) > 2e-3


def test_left_leg_is_the_mirror_image():
    right = subject(9, landmarks="skin", **EXACT)
    left = subject(9, landmarks="skin", side="left", **EXACT)
    rec_r = right.record("combined_6s", np.random.default_rng(2))
    rec_l = left.record("combined_6s", np.random.default_rng(2))
    np.testing.assert_allclose(rec_l.angles, rec_r.angles, atol=1e-12)
    np.testing.assert_allclose(rec_l.trial.positions_m, rec_r.trial.positions_m * [1, 1, -1], atol=1e-15)
    assert rec_l.trial.labels == tuple("L" + label[1:] for label in rec_r.trial.labels)
    assert np.all(rec_l.trial.marker("LLE")[:, 2] < 0)
    static_r = Calibration.from_static(right.static("flexed", np.random.default_rng(3)), right.model("."), "f")
    static_l = Calibration.from_static(left.static("flexed", np.random.default_rng(3)), left.model("."), "f")
    np.testing.assert_allclose(static_l.angles, static_r.angles, atol=1e-12)


@pytest.mark.parametrize("landmarks", ["palpated", "skin"])
def test_protocol_lengths_and_labels(landmarks):
    subj = subject(1, landmarks=landmarks)
    rng = np.random.default_rng(0)
    clusters = set(subj.cluster_labels("thigh")) | set(subj.cluster_labels("shank"))
    for posture in POSTURES:
        trial = subj.static(posture, rng)
        assert trial.n_frames == 50 and LANDMARK_LABELS <= set(trial.labels) and clusters <= set(trial.labels)
    expected_frames = {"6s": 300, "4s": 200, "2s": 100}
    for name in TRIALS:
        trial, angles = subj.motion(name, rng)
        assert trial.n_frames == expected_frames[name[-2:]] == angles.shape[0] and trial.rate_hz == 50.0
        assert np.all(np.isfinite(trial.positions_m))
        assert set(trial.labels) == clusters
        assert (LANDMARK_LABELS <= clusters) == (landmarks == "skin")


def test_palpated_truth_is_the_bones_seen_through_the_palpated_landmarks():
    subj = subject(13, palpation=True, knee_translation=False, **EXACT)
    rng = np.random.default_rng(0)
    static = subj.record("flexed", rng)  # the digitised landmarks are the palpated ones (no noise here)
    lm = {k: static.trial.marker(label) for k, label in subj.landmark_labels.items()}
    R_th, kjc = cv.thigh_frame(lm["greater_trochanter"], lm["lateral_epicondyle"], lm["medial_epicondyle"], "right")
    R_sh, _ = cv.shank_frame(kjc, lm["lateral_malleolus"], lm["medial_malleolus"], "right")
    np.testing.assert_allclose(knee_angles(R_th, R_sh, "right"), static.angles_palpated, atol=1e-12)
    assert np.abs(static.angles_palpated - static.angles).max() > np.deg2rad(0.5)
    # in a trial the palpated landmarks move with their bones (located in the bony frames at the static), and
    # the recipe builds the frames from them frame by frame, as the bony truth does from the bony landmarks
    segment = {"greater_trochanter": "thigh", "lateral_epicondyle": "thigh", "medial_epicondyle": "thigh",
               "lateral_malleolus": "shank", "medial_malleolus": "shank"}
    local = {k: (lm[k][0] - static.kjc_lab[0]) @ getattr(static, f"R_lab_{seg}")[0] for k, seg in segment.items()}
    rec = subj.record("combined_6s", rng)
    moved = {k: rec.kjc_lab + getattr(rec, f"R_lab_{seg}") @ local[k] for k, seg in segment.items()}
    R_th, kjc = cv.thigh_frame(moved["greater_trochanter"], moved["lateral_epicondyle"], moved["medial_epicondyle"],
                               "right")
    R_sh, _ = cv.shank_frame(kjc, moved["lateral_malleolus"], moved["medial_malleolus"], "right")
    np.testing.assert_allclose(knee_angles(R_th, R_sh, "right"), rec.angles_palpated, atol=1e-9)
    exact = subject(13, knee_translation=False, **EXACT).record("combined_6s", np.random.default_rng(1))
    np.testing.assert_array_equal(exact.angles_palpated, exact.angles)  # no palpation error: one truth


def test_motion_follows_the_seed_protocol():
    subj = subject(2, **EXACT)
    rng = np.random.default_rng(0)
    ext, flex = (np.rad2deg(subj.record(p, rng).angles.mean(axis=0)) for p in ("extended", "flexed"))
    _, flexion = subj.motion("flexion_4s", rng)
    f = np.rad2deg(flexion[:, 0])
    assert f[0] == pytest.approx(flex[0], abs=1.5) and f[100] == pytest.approx(ext[0], abs=1.5)
    assert 0 <= ext[0] <= 10 and 105 <= flex[0] <= 132
    internal, external = (np.rad2deg(subj.record(p, rng).angles.mean(axis=0)) for p in ("internal", "external"))
    _, rotation = subj.motion("rotation_6s", rng)
    ir = np.rad2deg(rotation[:, 2])
    assert ir[0] == pytest.approx(internal[2], abs=1.0) and ir[150] == pytest.approx(external[2], abs=1.0)
    assert np.all(np.abs(np.rad2deg(rotation[:, 0]) - 90) < 2.5)
    # screw-home lock: the rotation range at extension is a fraction of the range at 90 deg
    corners = {p: np.rad2deg(subj.record(p, rng).angles.mean(axis=0)) for p in POSTURES[4:]}
    ext_range = corners["extended_internal"][2] - corners["extended_external"][2]
    assert 0.2 < ext_range / (internal[2] - external[2]) < 0.45


@pytest.mark.parametrize("translation", [True, False])
def test_knee_is_not_a_spherical_joint(translation):
    subj = subject(2, knee_translation=translation, **EXACT)
    rng = np.random.default_rng(0)
    length, angles = [], []
    for posture in ("extended", "flexed"):
        rec = subj.record(posture, rng)
        ajc = 0.5 * (rec.trial.marker("RLM") + rec.trial.marker("RMM"))
        length.append(np.linalg.norm(rec.kjc_lab - ajc, axis=-1))
        angles.append(np.rad2deg(rec.angles.mean(axis=0)))
    # tibio-femoral translation changes the knee centre's distance from the ankle
    assert (abs(length[1].mean() - length[0].mean()) > 5e-4) == translation
    if not translation:
        np.testing.assert_allclose(np.concatenate(length), length[0][0], atol=1e-12)
    assert angles[1][2] - angles[0][2] > 5  # screw-home: the tibia rotates internally with flexion


def test_lag_grows_with_speed():
    subj = subject(10)
    rng = np.random.default_rng(0)

    def lag_share(name):
        rec = subj.record(name, rng)
        idx = [rec.trial.index(lab) for lab in (*subj.cluster_labels("thigh"), *subj.cluster_labels("shank"))]
        return np.sqrt(np.mean(np.sum((rec.sta_m[:, idx] - subj.quasi_static_sta(rec.angles)) ** 2, axis=-1)))

    assert lag_share("flexion_2s") > 2 * lag_share("flexion_6s") > 0
    assert lag_share("rotation_2s") > 2 * lag_share("rotation_6s") > 0
    assert lag_share("extended") < 1e-4  # statics: the slow sway barely lags


def test_realistic_amplitudes_match_the_literature():
    rngs = np.random.default_rng(0).spawn(3)
    summaries = [subject_summary(Subject.random(rng), rng) for rng in rngs]
    thigh = np.median([s["peak_sta_mm"]["thigh"] for s in summaries])
    assert 10 < thigh < 40  # fluoroscopy: ~18 mm rigid + 4-16 mm deformation
    for trial in ("flexion_6s", "rotation_6s"):
        rmse = np.median([s["rmse_deg"][trial] for s in summaries], axis=0)
        assert np.all((rmse > 0.3) & (rmse < 12)), trial


def test_rigid_fits_underestimate_the_rotation_range():
    for seed in range(3):
        subj = subject(seed)
        rng = np.random.default_rng(seed)
        cal = Calibration.from_static(subj.static("extended", rng), subj.model("."), "extended")
        rec = subj.record("rotation_4s", rng)
        ratio = np.ptp(local_angles(cal, rec)[:, 2]) / np.ptp(rec.angles[:, 2])
        assert 0.3 < ratio < 0.85  # skin lags axial rotation by k = 0.3-0.5 times the shank amplitude (median 1.55)


def test_exact_modes_force_fixed_knee_and_palpated_landmarks():
    opts = SimOptions(sta="bilinear", landmarks="skin", knee_translation=True)
    assert (opts.landmarks, opts.knee_translation) == ("palpated", False)
    assert SimOptions(landmarks="skin").knee_translation is True


@pytest.mark.parametrize("field, value, match", [
    ("sta", "sinusoidal", "Expected sta one of"),
    ("side", "up", "Expected side"),
    ("landmarks", "pointer", "Expected landmarks"),
    ("noise_mm", -1.0, "Expected a non-negative noise_mm"),
    ("rate_hz", 0.0, "Expected a positive rate_hz"),
])
def test_bad_options(field, value, match):
    with pytest.raises(ValueError, match=match):
        SimOptions(**{field: value})


def test_unknown_recording_names():
    subj = subject(0)
    with pytest.raises(ValueError, match="Expected a posture among"):
        subj.static("flexion_6s", np.random.default_rng(0))
    with pytest.raises(ValueError, match="Expected a trial among"):
        subj.motion("walking", np.random.default_rng(0))


def test_write_subject_writes_the_folder(tmp_path):
    subj = subject(12, landmarks="skin")
    paths = write_subject(tmp_path / "s", subj, np.random.default_rng(12))
    expected = {"model", "subject", "truth_postures", *(f"static_{p}" for p in POSTURES),
                *TRIALS, *(f"truth_{t}" for t in TRIALS)}
    assert set(paths) == expected and all(p.is_file() for p in paths.values())
    model = load_model(paths["model"])
    assert model == subj.model(tmp_path / "s")
    assert list(model.calibrations) == list(POSTURES)
    assert all(c.file.is_file() for c in model.calibrations.values())
    trial = read_trc(paths["combined_6s"])
    assert trial.n_frames == 300 and set(model.segments["thigh"]) <= set(trial.labels)
    truth = np.genfromtxt(paths["truth_combined_6s"], delimiter=",", names=True)
    assert truth.dtype.names == ("frame", "time", *cv.ANGLE_NAMES) and truth.shape == (300,)
    assert truth["time"][-1] == pytest.approx(299 / 50)
    postures = paths["truth_postures"].read_text().splitlines()
    assert postures[0] == "posture,flexion,adduction,internal_rotation"
    assert [line.split(",")[0] for line in postures[1:]] == list(POSTURES)
    info = json.loads(paths["subject"].read_text())
    assert info["options"] == dataclasses.asdict(subj.options)
    assert info["sta"]["mode"] == "realistic"
    assert info["parameter_ranges"]["axial_lag"]["source"] == "Fiorentino 2017"
    assert info["recording_seed"]["entropy"] == 12
    assert info["sta"]["rigid_amplitude"]["amplitude"] == {seg: subj.sta.amplitude[seg] for seg in cv.SEGMENTS}
    # the calibrated extended posture matches the written truth (skin landmarks: biased, but close)
    cal = Calibration.from_model(model, "extended")
    written = np.array(postures[1].split(",")[1:], float)
    # (internal rotation the most: the skin landmarks ride the shank's axial artefact, up to twice its
    # literature size with the subject's amplitude; this subject 10.7 deg)
    assert np.all(np.abs(np.rad2deg(cal.angles) - written) < (3, 3, 15))


def test_write_subject_writes_the_palpated_truth_with_palpation_error(tmp_path):
    subj = subject(12, palpation=True)
    paths = write_subject(tmp_path / "s", subj, np.random.default_rng(12))
    assert {f"truth_palpated_{t}" for t in TRIALS} <= set(paths)
    bony, palpated = (np.genfromtxt(paths[f"{kind}_flexion_4s"], delimiter=",", names=True)
                      for kind in ("truth", "truth_palpated"))
    assert palpated.dtype.names == bony.dtype.names and np.array_equal(palpated["frame"], bony["frame"])
    rec = subj.record("flexion_4s", np.random.default_rng(0))
    np.testing.assert_allclose(palpated["adduction"] - bony["adduction"],
                               np.rad2deg(rec.angles_palpated - rec.angles)[:, 1], atol=1e-6)
    assert not any(name.startswith("truth_palpated") for name in write_subject(tmp_path / "e", subject(12),
                                                                              np.random.default_rng(12)))
