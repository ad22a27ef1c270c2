"""Known-answer tests of the modal STA simulator family (probskin.simulate.modal)."""

from pathlib import Path

import numpy as np
import pytest

from probskin import conventions as cv
from probskin.calibration import Calibration
from probskin.kinematics import fit_rigid, knee_angles, transform_points
from probskin.simulate.modal import (DEG, FLEXION_REF, MM, MODAL_POSTURES, MODAL_TRIALS, PALPATION_NORMAL_RATIO,
                                     PALPATION_SD, ModalOptions, ModalSubject)

EXACT = dict(palpation=False, noise_mm=0.0, sta=False)


def subject(seed, **opts):
    return ModalSubject.random(np.random.default_rng(seed), ModalOptions(**opts))


def local_angles(cal, trial):
    R = {seg: fit_rigid(cal.local[seg], trial.select(cal.labels[seg])).R for seg in cv.SEGMENTS}
    return knee_angles(R["thigh"], R["shank"], cal.side)


@pytest.mark.parametrize("side", ["right", "left"])
def test_rigid_fit_reproduces_truth_without_sta(side):
    subj = subject(3, side=side, knee_translation=False, **EXACT)
    # one frame: averaging a static with tremor is not a rigid copy of any frame
    static = subj.static("extended", np.random.default_rng(1)).window(1, 1)
    cal = Calibration.from_static(static, subj.model(Path("x")), "extended")
    for trial in MODAL_TRIALS:
        data, truth = subj.motion(trial, np.random.default_rng(2))
        np.testing.assert_allclose(local_angles(cal, data), truth, atol=1e-8, err_msg=trial)


def test_landmark_reconstruction_reproduces_truth_with_knee_translation():
    """With tibio-femoral translation, rebuild the recipe frames from cluster-fixed landmarks."""
    subj = subject(4, **EXACT)
    static = subj.static("flexed", np.random.default_rng(1)).window(1, 1)
    model = subj.model(Path("x"))
    cal = Calibration.from_static(static, model, "flexed")
    lab = {key: static.marker(label)[0] for key, label in model.landmarks.items()}
    in_shank = {k: cal.R_lab_shank.T @ (lab[k] - cal.kjc_lab) for k in ("lateral_malleolus", "medial_malleolus")}
    for trial in MODAL_TRIALS:
        data, truth = subj.motion(trial, np.random.default_rng(2))
        th = fit_rigid(cal.local["thigh"], data.select(cal.labels["thigh"]))
        sh = fit_rigid(cal.local["shank"], data.select(cal.labels["shank"]))
        kjc = th.t  # thigh local origin = KJC
        lm, mm = (transform_points(sh.R, sh.t, in_shank[k][None])[:, 0] for k in in_shank)
        R_sh, _ = cv.shank_frame(kjc, lm, mm, subj.options.side)
        np.testing.assert_allclose(knee_angles(th.R, R_sh, "right"), truth, atol=1e-8, err_msg=trial)
        # the naive local fit is not exact once the tibia translates
        assert np.abs(local_angles(cal, data) - truth).max() > 1e-5


def test_static_truth_matches_commanded_postures():
    for seed in range(5):
        subj = subject(seed)
        mean = {p: subj.static_record(p, np.random.default_rng(9))["truth"].mean(axis=0) / DEG for p in MODAL_POSTURES}
        assert mean["flexed"][0] > 100 and mean["extended"][0] < 10
        assert 80 < mean["internal"][0] < 100 and 80 < mean["external"][0] < 100
        assert mean["internal"][2] > mean["external"][2] + 20
        assert mean["flexed_internal"][2] > mean["flexed_external"][2] + 20
        assert mean["extended_internal"][2] > mean["extended_external"][2]
        # the rotation range is locked towards extension
        ext_range = mean["extended_internal"][2] - mean["extended_external"][2]
        assert ext_range < mean["internal"][2] - mean["external"][2]
        for p in ("flexed_internal", "flexed_external"):
            assert mean[p][0] > 100
        for p in ("extended_internal", "extended_external"):
            assert mean[p][0] < 10
        # the tilted flexion axis gives cross-talk but adduction stays small
        assert all(abs(m[1]) < 10 for m in mean.values())


def test_left_leg_is_the_mirror_image():
    right, left = subject(5, side="right"), subject(5, side="left")
    for trial in MODAL_TRIALS:
        r, tr = right.motion(trial, np.random.default_rng(6))
        lt, tl = left.motion(trial, np.random.default_rng(6))
        np.testing.assert_allclose(tl, tr, atol=1e-12)
        np.testing.assert_allclose(lt.positions_m, r.positions_m * [1, 1, -1], atol=1e-15)
        assert lt.labels[0].startswith("L_") and r.labels[0].startswith("R_")
    sr = right.static("flexed_internal", np.random.default_rng(7))
    sl = left.static("flexed_internal", np.random.default_rng(7))
    cr = Calibration.from_static(sr, right.model(Path("x")), "fi")
    cl = Calibration.from_static(sl, left.model(Path("x")), "fi")
    np.testing.assert_allclose(cl.angles, cr.angles, atol=1e-12)


def test_same_seed_same_arrays():
    a, b = subject(11), subject(11)
    for name in ("combined_4s", "gait"):
        ta, xa = a.motion(name, np.random.default_rng(1))
        tb, xb = b.motion(name, np.random.default_rng(1))
        assert np.array_equal(ta.positions_m, tb.positions_m) and np.array_equal(xa, xb)
    assert np.array_equal(a.static("internal", np.random.default_rng(2)).positions_m,
                          b.static("internal", np.random.default_rng(2)).positions_m)
    assert a.describe() == b.describe()
    assert not np.array_equal(subject(12).static("internal", np.random.default_rng(2)).positions_m,
                              a.static("internal", np.random.default_rng(2)).positions_m)


def test_palpation_offsets_have_the_stated_sds():
    n = 400
    rng = np.random.default_rng(0)
    sys_off = {stem: [] for stem in PALPATION_SD}
    for _ in range(n):
        subj = ModalSubject.random(rng)
        for stem in PALPATION_SD:
            sys_off[stem].append(subj.params["palpation_systematic"][stem])
    for stem, (sd_sys, _) in PALPATION_SD.items():
        sd = np.std(np.array(sys_off[stem]), axis=0)
        np.testing.assert_allclose(sd, [sd_sys, sd_sys, sd_sys * PALPATION_NORMAL_RATIO], rtol=0.15)
    # per-static part, measured in the bone frame from the static's own points (noise off)
    subj = subject(1, noise_mm=0.0)
    model = subj.model(Path("x"))
    offsets = {stem: [] for stem in PALPATION_SD}
    for k in range(300):
        rec = subj.static_record("internal", np.random.default_rng(100 + k))
        frames = {"thigh": rec["R_lab_thigh"][0], "shank": rec["R_lab_shank"][0]}
        for key, label in model.landmarks.items():
            stem = label[2:]
            seg = "thigh" if stem in ("GT", "LE", "ME") else "shank"
            d = rec["trial"].marker(label)[0] - rec["landmarks_true"][stem][0]
            offsets[stem].append(frames[seg].T @ d - subj.params["palpation_systematic"][stem])
    for stem, (_, sd_st) in PALPATION_SD.items():
        sd = np.std(np.array(offsets[stem]), axis=0)
        np.testing.assert_allclose(sd, [sd_st, sd_st, sd_st * PALPATION_NORMAL_RATIO], rtol=0.15)


def test_landmarks_only_in_statics_and_plates_of_four():
    subj = subject(2)
    static = subj.static("extended", np.random.default_rng(0))
    trial, _ = subj.motion("flexion_4s", np.random.default_rng(0))
    assert static.labels[:5] == ("R_GT", "R_LE", "R_ME", "R_LM", "R_MM")
    assert trial.labels == subj.cluster_labels["thigh"] + subj.cluster_labels["shank"]
    assert static.n_frames == 60 and trial.n_frames == 240
    for seg in cv.SEGMENTS:
        m = subj.params[f"plate_{seg}"]["markers"]
        diag = max(np.linalg.norm(a - b) for a in m for b in m)
        assert 0.06 < diag < 0.13


def test_sta_amplitudes_within_literature_ranges():
    rng = np.random.default_rng(20)
    for _ in range(20):
        subj = ModalSubject.random(rng)
        for seg, (rot_lo, rot_hi, tr_lo, tr_hi) in {"thigh": (4, 16, 10, 26), "shank": (3, 12, 8, 26)}.items():
            m = subj._mode_amplitudes(seg, np.array([0.0]), np.array([FLEXION_REF]), np.array([0.0]))[0]
            assert rot_lo < np.linalg.norm(m[:3]) / DEG < rot_hi
            assert tr_lo < np.linalg.norm(m[3:6]) / MM < tr_hi
            assert np.abs(m[6:]).max() < 0.02  # plate deformation small
        # shank skin follows 65-85 % of the tibia's axial rotation (lag 15-35 %)
        follow = subj.params["plate_shank"]["axial_follow"]
        assert 0.55 <= follow <= 0.9
        # peak marker STA in the trials within the fluoroscopy envelope (rigid + deformation), the rigid part
        # times the subject's amplitude (drawn from the fitted prior's spread between trials)
        for trial in ("flexion_4s", "gait"):
            rec = subj.motion_record(trial, rng)
            for seg in cv.SEGMENTS:
                a = subj.params["rigid_amplitude"][seg]
                peak = np.linalg.norm(rec["sta_m"][seg], axis=-1).max() / MM
                assert peak < 45 * max(a, 1.0), (trial, seg, peak, a)
                if trial == "flexion_4s":
                    assert peak > 5 * min(a, 1.0)


def test_hysteresis_and_lag_make_the_artefact_path_dependent():
    subj = subject(8, noise_mm=0.0)
    rec = subj.motion_record("flexion_4s", np.random.default_rng(0))
    f = rec["inputs"]["flexion"]
    sta = rec["sta_m"]["thigh"][:, 0]
    n = f.shape[0]
    down, up = slice(0, n // 2), slice(n // 2, n)
    # same flexion (about 60 deg) on the way down and up: different artefact
    target = 0.5 * (f.max() + f.min())
    i = np.argmin(np.abs(f[down] - target))
    j = n // 2 + np.argmin(np.abs(f[up] - target))
    assert np.linalg.norm(sta[i] - sta[j]) > 2e-4
    # statics carry the quasi-static value: constant over the frames
    st = subj.static_record("flexed", np.random.default_rng(0))
    assert np.ptp(st["sta_m"]["thigh"], axis=0).max() < 1e-12


def test_describe_is_json_ready():
    import json

    from probskin.simulate.modal import SOURCES

    text = json.dumps(subject(0).describe())
    assert "palpation_systematic" in text and len(SOURCES) > 20
