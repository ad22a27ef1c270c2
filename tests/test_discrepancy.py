"""What the markers cannot see: the discrepancy's size, and its propagation against re-estimation."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probskin import conventions as cv
from probskin.calibration import Calibration
from probskin.estimation import estimate
from probskin.inference import DEFAULT_TAU, SamplerSettings, sample
from probskin.inference.discrepancy import (DiscrepancyPrior, Perturbations, band_statement, draw_perturbations,
                                            effective_distance, perturbed_angles)
from probskin.inference.posterior import build_posterior, knee_centre_sensitivity, noise_sigma
from probskin.readers.trial import MarkerTrial
from probskin.shapes import ShapeModel
from probskin.simulate import SimOptions, Subject


@pytest.fixture(scope="module")
def rigid_subject():
    """A subject without artefact or noise: estimates are exact, so any change is the perturbation's."""
    rng = np.random.default_rng(11)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    model = subject.model(Path("memory"))
    statics = {p: subject.static(p, rng) for p in ("extended", "flexed")}
    motion, truth = subject.motion("flexion_2s", rng)
    return subject, model, statics, motion.window(30, 50), truth[29:50]


def _cals(model, statics, names, moved=None):
    """Calibrate, optionally with landmark markers moved by ``moved[label]`` (m, in the
    landmark's segment frame of that posture)."""
    out = []
    for name in names:
        trial = statics[name]
        if moved:
            cal = Calibration.from_static(trial, model, name)
            pos = np.array(trial.positions_m)
            for key, offset in moved.items():
                seg_R = cal.R_lab_shank if key in cv.SHANK_LANDMARKS else cal.R_lab_thigh
                j = trial.labels.index(model.landmarks[key])
                pos[:, j] += seg_R @ offset
            trial = MarkerTrial.from_arrays(trial.labels, pos, trial.rate_hz, source=trial.source)
        out.append(Calibration.from_static(trial, model, name))
    return out


def test_effective_distance_is_zero_at_the_postures_and_grows_away_from_them(rigid_subject):
    _, model, statics, _, _ = rigid_subject
    cals = _cals(model, statics, ("extended", "flexed"))
    prior = DiscrepancyPrior(lag_s=0.0)
    for shape in (ShapeModel.rigid(cals[0]), ShapeModel.linear(*cals)):
        at = np.stack([c.angles for c in cals[: 1 if shape.kind == "rigid" else 2]])
        np.testing.assert_allclose(effective_distance(shape, at, np.zeros_like(at), prior), 0.0, atol=1e-7)
    # one posture: D = ℓ √(2 (1 − exp(−Δ²/2ℓ²))), which is |Δ| near the posture
    shape = ShapeModel.rigid(cals[0])
    angles = cals[0].angles + np.array([[0.01, 0, 0], [1.0, 0, 0], [0, 0, 0.3]])
    d = effective_distance(shape, angles, np.zeros_like(angles), prior)
    ell_f, ell_r = prior.length_scale
    np.testing.assert_allclose(d[0, 0], 0.01, rtol=1e-4)
    np.testing.assert_allclose(d[1, 0], ell_f * np.sqrt(2 * (1 - np.exp(-0.5 / ell_f**2))), rtol=1e-12)
    np.testing.assert_allclose(d[2, 1], ell_r * np.sqrt(2 * (1 - np.exp(-0.045 / ell_r**2))), rtol=1e-12)
    # two postures: the interpolation error's analytic variance at the midpoint, more beyond the range
    shape = ShapeModel.linear(*cals)
    f1, f2 = cals[0].angles[0], cals[1].angles[0]
    mid = (cals[0].angles + cals[1].angles) / 2
    beyond = cals[1].angles + (cals[1].angles - cals[0].angles) / 2
    d = effective_distance(shape, np.stack([mid, beyond]), np.zeros((2, 3)), prior)
    r2 = ((f2 - f1) / ell_f) ** 2
    np.testing.assert_allclose(d[0, 0], ell_f * np.sqrt(1.5 - 2 * np.exp(-r2 / 8) + 0.5 * np.exp(-r2 / 2)), rtol=1e-6)
    assert d[1, 0] > 1.5 * d[0, 0]  # beyond the range: the interpolation error grows
    # the lag term: speed × lag, in quadrature
    lagged = effective_distance(shape, mid[None], np.array([[2.0, 0, 0]]), DiscrepancyPrior(lag_s=0.1))
    np.testing.assert_allclose(lagged[0, 0], np.hypot(d[0, 0], 0.2), rtol=1e-6)


def _posterior_parts(trial, cals):
    shape = ShapeModel.from_calibrations(cals)
    est = estimate(trial, cals, method="proposed" if len(cals) > 1 else "lu")
    observed = trial.select([*shape.labels["thigh"], *shape.labels["shank"]])
    post = build_posterior(est, observed, shape, noise_sigma(est, cals), DEFAULT_TAU)
    angles = post.evaluate(post.center[None], outputs=("angles",))["angles"][0]
    return shape, angles, knee_centre_sensitivity(post, shape, DEFAULT_TAU)


def _none(n, landmarks=None):
    zero = np.zeros((1, n, 2, 3))
    return Perturbations(zero, zero, landmarks or {})


@pytest.mark.parametrize("names", [("extended",), ("extended", "flexed")])
@pytest.mark.parametrize("landmark, offset_mm", [("lateral_epicondyle", (0, 6, 0)), ("medial_epicondyle", (5, 0, 0)),
                                                 ("lateral_malleolus", (4, 0, 0)), ("greater_trochanter", (0, 0, 10))])
def test_landmark_error_propagates_as_re_estimation_with_the_offset_landmark(rigid_subject, names, landmark, offset_mm):
    # estimate with a mislocated landmark; the perturbation of that offset must map the
    # biased estimate back onto the estimate with the correct landmark (first order in mm)
    _, model, statics, trial, truth = rigid_subject
    offset = np.array(offset_mm) / 1000.0
    good = _cals(model, statics, names)
    bad = _cals(model, statics, names, moved={landmark: offset})
    _, exact, _ = _posterior_parts(trial, good)
    shape, biased, S = _posterior_parts(trial, bad)
    np.testing.assert_allclose(exact, truth, atol=1e-6)
    assert np.rad2deg(np.abs(biased - exact).max()) > 0.3  # the offset matters
    keys = bad[0].landmarks_local
    draws = _none(trial.n_frames, {k: (offset if k == landmark else np.zeros(3))[None] for k in keys})
    corrected = perturbed_angles(biased[None], biased, S, shape, bad, draws)[0]
    err_before = np.rad2deg(np.abs(biased - exact).max())
    err_after = np.rad2deg(np.abs(corrected - exact).max())
    assert err_after < 0.1 * err_before + 0.02, (err_before, err_after)


def test_cluster_motion_on_the_bone_propagates_as_re_estimation(rigid_subject):
    # rotate the shank cluster about its centroid and translate the thigh cluster, in every
    # frame of the motion (a rigid artefact the shape model does not know): the perturbation
    # of that motion maps the estimate back onto the truth
    subject, model, statics, trial, truth = rigid_subject
    cals = _cals(model, statics, ("extended", "flexed"))
    shape, exact, _ = _posterior_parts(trial, cals)
    omega_sh = np.deg2rad([1.5, -2.0, 1.0])
    v_th = np.array([3.0, -2.0, 4.0]) / 1000
    lam = shape.lambda_from_angles(exact)
    pos = np.array(trial.positions_m)
    for seg, R_lab, move in (("shank", "R_lab_shank", "rot"), ("thigh", "R_lab_thigh", "tr")):
        labels = shape.labels[seg]
        idx = [trial.labels.index(lab) for lab in labels]
        local = shape.local_points(seg, [lam[:, 0]])  # (n, m, 3), estimated = true bone frames
        rec = subject.record("flexion_2s", np.random.default_rng(0))
        R = getattr(rec, R_lab)[29:50]
        o = rec.kjc_lab[29:50]
        c = local.mean(axis=1, keepdims=True)
        moved = (local - c) @ Rotation.from_rotvec(omega_sh).as_matrix().T + c if move == "rot" else local + v_th
        pos[:, idx] = np.einsum("nij,nmj->nmi", R, moved) + o[:, None]
    shifted = MarkerTrial.from_arrays(trial.labels, pos, trial.rate_hz, source="moved clusters")
    _, biased, S = _posterior_parts(shifted, cals)
    omega = np.zeros((1, trial.n_frames, 2, 3))
    omega[:, :, 1] = omega_sh
    tr = np.zeros((1, trial.n_frames, 2, 3))
    tr[:, :, 0] = v_th
    corrected = perturbed_angles(biased[None], biased, S, shape, cals, Perturbations(omega, tr, {}))[0]
    err_before = np.rad2deg(np.abs(biased - exact).max())
    err_after = np.rad2deg(np.abs(corrected - exact).max())
    assert err_before > 1.0
    assert err_after < 0.1 * err_before, (err_before, err_after)


def test_no_perturbation_leaves_the_draws_unchanged(rigid_subject):
    _, model, statics, trial, _ = rigid_subject
    cals = _cals(model, statics, ("extended", "flexed"))
    shape, angles, S = _posterior_parts(trial, cals)
    draws = angles[None] + np.random.default_rng(0).normal(0, 0.01, (5,) + angles.shape)
    zero = {k: np.zeros((5, 3)) for k in cals[0].landmarks_local}
    out = perturbed_angles(draws, angles, S, shape, cals, Perturbations(np.zeros((5, angles.shape[0], 2, 3)),
                                                                         np.zeros((5, angles.shape[0], 2, 3)), zero))
    np.testing.assert_allclose(out, draws, atol=1e-12)


def test_drawn_perturbations_have_the_prior_sd_and_model_file_overrides(rigid_subject):
    _, model, statics, trial, _ = rigid_subject
    cals = _cals(model, statics, ("extended",))
    shape = ShapeModel.rigid(cals[0])
    angles = np.tile(cals[0].angles + [0.8, 0, 0], (3, 1))
    prior = DiscrepancyPrior(lag_s=0.0, floor_rotation=((0.0,) * 3,) * 2, floor_translation=(0.0, 0.0))
    d = draw_perturbations(prior, shape, cals, angles, np.zeros_like(angles), 20000, np.random.default_rng(1))
    dist = effective_distance(shape, angles[:1], np.zeros((1, 3)), prior)[0]
    expected = np.sqrt(np.einsum("kia,i->ka", np.square(prior.rotation_rate), dist**2))  # (2, 3)
    np.testing.assert_allclose(d.omega[:, 0].std(axis=0), expected, rtol=0.03)
    np.testing.assert_allclose(d.omega[:, 0], d.omega[:, 2])  # one function of the pose per draw
    np.testing.assert_allclose(d.landmarks["lateral_epicondyle"].std(axis=0), 6e-3, rtol=0.03)
    override = dataclasses.replace(cals[0], landmark_sd_mm={"lateral_epicondyle": 1.0})
    d = draw_perturbations(prior, shape, [override], angles, np.zeros_like(angles), 20000, np.random.default_rng(1))
    np.testing.assert_allclose(d.landmarks["lateral_epicondyle"].std(axis=0), 1e-3, rtol=0.03)
    none = draw_perturbations(DiscrepancyPrior(shape=False, landmarks=False), shape, cals, angles,
                              np.zeros_like(angles), 10, np.random.default_rng(1))
    assert not none.landmarks and not none.omega.any()


def test_prior_validates_its_fields():
    with pytest.raises(ValueError, match="Expected landmark SDs for"):
        DiscrepancyPrior(landmark_sd_mm={"knee": 3.0})
    with pytest.raises(ValueError, match="non-negative landmark SD"):
        DiscrepancyPrior(landmark_sd_mm={"lateral_epicondyle": -1.0})
    with pytest.raises(ValueError, match="non-negative tissue lag"):
        DiscrepancyPrior(lag_s=float("nan"))
    with pytest.raises(ValueError, match="floor_rotation as non-negative SDs of shape"):
        DiscrepancyPrior(floor_rotation=((0.1, 0.1), (0.1, 0.1)))
    with pytest.raises(ValueError, match="positive floor time scale"):
        DiscrepancyPrior(floor_time_s=0.0)
    with pytest.raises(ValueError, match="coupling prior"):
        DiscrepancyPrior(coupling_prior={"adduction": (0.0, 0.0), "internal_rotation": (0.0, 0.1)})


def test_the_full_band_contains_the_marker_band_and_says_what_it_holds(rigid_subject):
    subject, model, statics, trial, truth = rigid_subject
    cals = _cals(model, statics, ("extended", "flexed"))
    full = sample(trial, cals, SamplerSettings(seed=2, max_steps=2000))
    markers = sample(trial, cals, SamplerSettings(seed=2, max_steps=2000, discrepancy=None))
    ok = full.frame_ok & markers.frame_ok
    assert ok.mean() > 0.9
    assert np.all((full.upper - full.lower)[ok] > 3 * (markers.upper - markers.lower)[ok])
    assert np.all((full.lower <= truth)[ok] & (truth <= full.upper)[ok])
    # the marker model's chains are stored beside the full draws (band "markers") and keep the same median
    post = full.datatree["posterior"]
    assert list(post["band"].values) == ["absolute", "markers", "session"]
    np.testing.assert_allclose(np.median(post["flexion"].sel(band="markers").values, axis=(0, 1)),
                               np.rad2deg(markers.median[ok, 0]), atol=0.05)
    assert full.diagnostics["band_includes"].startswith("Bands include marker noise")
    assert "landmark palpation error" in full.diagnostics["band_includes"]
    assert "rigid soft-tissue artefact" in markers.diagnostics["band_includes"]
    assert band_statement(None) == markers.diagnostics["band_includes"]
    # the band's parts: independent, so their variances add to the full band's; the marker
    # part is the marker band's, and a prior without landmarks has no landmark part
    parts = np.deg2rad([full.diagnostics["band_parts_sd_deg"][p] for p in ("markers", "landmarks", "shape")])
    total_sd = [np.median(post[name].sel(band="absolute").values.std(axis=(0, 1))) for name in cv.ANGLE_NAMES]
    np.testing.assert_allclose(np.sqrt(np.sum(parts**2, axis=0)), np.deg2rad(total_sd), rtol=0.05)
    assert np.all(parts[1] > 2 * parts[0]) and np.all(parts[2] > 0)
    assert list(markers.diagnostics["band_parts_sd_deg"]) == ["markers"]
    np.testing.assert_allclose(markers.diagnostics["band_parts_sd_deg"]["markers"], parts[0] * 180 / np.pi, rtol=0.2)
    no_landmarks = sample(trial, cals, SamplerSettings(seed=2, max_steps=2000,
                                                       discrepancy=DiscrepancyPrior(landmarks=False)))
    sd = no_landmarks.diagnostics["band_parts_sd_deg"]
    assert max(sd["landmarks"]) < 1e-9 and sd["shape"] == pytest.approx(np.rad2deg(parts[2]).tolist(), rel=1e-6)


def test_simultaneous_band_is_pointwise_for_one_shared_error_and_wider_for_independent_ones():
    from probskin.inference.result import simultaneous_band

    rng = np.random.default_rng(3)
    sd = np.linspace(0.01, 0.05, 50)[:, None] * np.ones(3)
    shared = rng.standard_normal((4, 5000, 1, 3)) * sd  # one error per draw, every frame
    lo, hi = simultaneous_band(shared, 0.9)
    np.testing.assert_allclose((hi - lo) / (2 * sd), 1.645, rtol=0.03)
    independent = rng.standard_normal((4, 5000, 50, 3)) * sd
    lo, hi = simultaneous_band(independent, 0.9)
    q = (hi - lo) / (2 * sd)
    # the 90 % quantile of the largest of 50 |N(0, 1)|: P(max < q) = (2Φ(q) − 1)^50 = 0.9
    from scipy.stats import norm

    np.testing.assert_allclose(q, norm.ppf((1 + 0.9 ** (1 / 50)) / 2), rtol=0.03)
    inside = np.all((independent >= lo) & (independent <= hi), axis=2).mean(axis=(0, 1))
    np.testing.assert_allclose(inside, 0.9, atol=0.01)


def test_rodrigues_rotations_match_scipy_including_tiny_angles():
    from scipy.spatial.transform import Rotation

    from probskin.inference.discrepancy.propagation import _rotations

    rng = np.random.default_rng(9)
    v = rng.normal(size=(200, 3)) * np.repeat([1.0, 1e-3, 1e-9, 0.0], 50)[:, None]
    np.testing.assert_allclose(_rotations(v.reshape(4, 50, 3)).reshape(200, 3, 3),
                               Rotation.from_rotvec(v).as_matrix(), atol=1e-14)


def test_floor_draws_are_unit_gaussian_processes_in_time_and_the_same_function_in_every_block():
    from probskin.inference.discrepancy import floor_draws

    t = np.linspace(0.0, 2.0, 101)
    draws = floor_draws(t, 4000, 3, 0.3, np.random.default_rng(5))
    assert draws.shape == (4000, 101, 3)
    np.testing.assert_allclose(draws.std(axis=0), 1.0, atol=0.06)
    np.testing.assert_allclose(draws.mean(axis=0), 0.0, atol=0.06)
    # the correlation of two frames is the squared-exponential kernel's
    for lag in (5, 10, 20):  # 0.1, 0.2, 0.4 s
        r = np.mean(draws[:, 0] * draws[:, lag]) / np.mean(draws[:, 0] ** 2)
        assert r == pytest.approx(np.exp(-0.5 * (t[lag] / 0.3) ** 2), abs=0.04)
    # frames drawn in two blocks with the same stream give the whole trial's draw
    a = floor_draws(t[:50], 7, 3, 0.3, np.random.default_rng(8))
    b = floor_draws(t[50:], 7, 3, 0.3, np.random.default_rng(8))
    whole = floor_draws(t, 7, 3, 0.3, np.random.default_rng(8))
    np.testing.assert_allclose(np.concatenate([a, b], axis=1), whole, atol=1e-12)


def test_the_floor_does_not_vanish_at_the_postures_and_needs_the_frames_times(rigid_subject):
    _, model, statics, _, _ = rigid_subject
    cals = _cals(model, statics, ("extended", "flexed"))
    shape = ShapeModel.linear(*cals)
    at = np.stack([c.angles for c in cals])  # the postures themselves: the knee-driven part is zero
    prior = DiscrepancyPrior(lag_s=0.0, floor_rotation=((0.01, 0.02, 0.0), (0.0, 0.0, 0.03)),
                             floor_translation=(0.002, 0.0))
    d = draw_perturbations(prior, shape, cals, at, np.zeros_like(at), 8000, np.random.default_rng(2),
                           time_s=np.array([0.0, 5.0]))
    np.testing.assert_allclose(d.omega.std(axis=0), [[[0.01, 0.02, 0.0], [0.0, 0.0, 0.03]]] * 2, atol=1.5e-3)
    np.testing.assert_allclose(d.translation.std(axis=0), [[[0.002] * 3, [0.0] * 3]] * 2, atol=1e-4)
    with pytest.raises(ValueError, match="frames' times"):
        draw_perturbations(prior, shape, cals, at, np.zeros_like(at), 10, np.random.default_rng(2))


@pytest.fixture(scope="module")
def palpated_flexion():
    """A subject without artefact (0.3 mm noise) whose statics have the lateral epicondyle 8 mm
    anterior: the flexion axis is turned about the thigh's long axis, so its flexion trial shows
    cross-talk."""
    rng = np.random.default_rng(21)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.3))
    model = subject.model(Path("memory"))
    statics = {p: subject.static(p, rng) for p in ("extended", "flexed", "internal", "external")}
    out = {}
    for trial_name, names in (("flexion_2s", ("extended", "flexed")), ("rotation_2s", ("internal", "external"))):
        motion, truth = subject.motion(trial_name, rng)
        out[trial_name] = (motion, truth, _cals(model, statics, names,
                                                moved={"lateral_epicondyle": np.array([0.008, 0, 0])}))
    return out


def test_the_landmark_posterior_narrows_where_flexion_reveals_the_axis_and_not_where_it_cannot(palpated_flexion):
    from probskin.inference.discrepancy import prior_landmark_offsets
    from probskin.inference.landmarks import landmark_weights

    prior = DiscrepancyPrior()
    slopes = {}
    for trial_name, (trial, truth, cals) in palpated_flexion.items():
        shape, angles, S = _posterior_parts(trial, cals)
        pool = prior_landmark_offsets(prior, cals, 4000, np.random.default_rng(4))
        w, summary = landmark_weights(prior, shape, cals, angles, S, pool)
        slopes[trial_name] = summary
        ess = 1 / np.sum(w**2)
        x = pool["lateral_epicondyle"][:, 0]  # the offset's anterior component, m
        if trial_name == "flexion_2s":
            # a wide flexion range: the cross-talk informs the axis, so the weights favour offsets
            # that undo the 8 mm the statics carry, and the induced slope's spread shrinks; the
            # knee's own coupling (SD 0.097 rad/rad) keeps it from pinning it
            assert ess < 0.85 * len(w)
            assert np.sum(w * x) > 1.5e-3
            assert np.sqrt(np.sum(w * (x - np.sum(w * x)) ** 2)) < 0.95 * x.std()
            assert summary["adduction"]["posterior_sd"] < 0.9 * summary["adduction"]["prior_sd"]
        else:
            # a rotation trial at 90 deg hardly flexes: the weights stay uniform
            assert ess > 0.99 * len(w)
            assert summary["adduction"]["posterior_sd"] == pytest.approx(summary["adduction"]["prior_sd"], rel=0.01)
    assert slopes["flexion_2s"]["adduction"]["sd"] < slopes["rotation_2s"]["adduction"]["sd"]


def test_a_slope_no_landmark_offset_explains_leaves_the_weights_nearly_uniform(palpated_flexion, monkeypatch):
    """A trial unlike those the coupling prior was learned from must not pick the pool's most
    extreme offsets: here the rotation trial's adduction made to follow its half degree of flexion
    at 3 rad/rad (the modal simulator's rotation trials show such slopes, their adduction
    following the internal rotation that moves the flexion a little). The Student-t weighs a
    slope that far out nearly alike for every offset, where a Gaussian gives a few of them all
    the weight."""
    from probskin.inference import landmarks
    from probskin.inference.discrepancy import prior_landmark_offsets
    from probskin.inference.landmarks import landmark_weights

    trial, truth, cals = palpated_flexion["rotation_2s"]
    shape, angles, S = _posterior_parts(trial, cals)
    steep = angles.copy()
    steep[:, 1] = 3.0 * (angles[:, 0] - angles[:, 0].mean())
    prior = DiscrepancyPrior()
    pool = prior_landmark_offsets(prior, cals, 4000, np.random.default_rng(4))
    w, summary = landmark_weights(prior, shape, cals, steep, S, pool)
    assert summary["adduction"]["estimate"] == pytest.approx(3.0, rel=0.01)
    assert 1 / np.sum(w**2) > 0.9 * len(w)
    monkeypatch.setattr(landmarks, "COUPLING_NU", 1e12)  # the t's limit: a Gaussian
    w_gauss, _ = landmark_weights(prior, shape, cals, steep, S, pool)
    assert 1 / np.sum(w_gauss**2) < 0.05 * len(w)


def test_sample_with_the_landmark_posterior_moves_the_median_towards_the_truth(palpated_flexion):
    # the flexion trial, where the cross-talk shows (the rotation trial leaves the weights uniform)
    trial, truth, cals = palpated_flexion["flexion_2s"]
    runs = {flag: sample(trial, cals, SamplerSettings(seed=3, discrepancy=DiscrepancyPrior(landmark_posterior=flag)))
            for flag in (False, True)}
    ok = runs[False].frame_ok & runs[True].frame_ok
    assert ok.mean() > 0.9
    post = runs[True].diagnostics["landmark_posterior"]
    assert post["pool"] % 8 == 0 and post["pool"] >= 8 * 500 and 1 < post["ess"] < post["pool"]
    assert "landmark_posterior" not in runs[False].diagnostics
    from probskin.inference.landmarks import landmark_sentence

    line = landmark_sentence(post)
    assert line.startswith("Landmark offsets given the trial's cross-talk") and f"of {post['pool']}" in line
    with pytest.raises(ValueError, match="landmark posterior summary"):
        landmark_sentence({"ess": "many"})
    err = {flag: np.sqrt(np.mean((r.median - truth)[ok] ** 2, axis=0)) for flag, r in runs.items()}
    assert err[True][1] < 0.85 * err[False][1]  # adduction: part of the cross-talk the offset made is undone
    width = {flag: np.mean((r.upper - r.lower)[ok], axis=0) for flag, r in runs.items()}
    assert width[True][1] < width[False][1]


def test_floor_draws_of_the_active_components_are_those_of_all_and_the_rest_zero():
    from probskin.inference.discrepancy import floor_draws

    t = np.linspace(0.0, 2.0, 37)
    active = np.array([True, False, False, True, False, True])
    full = floor_draws(t, 5, 6, 0.3, np.random.default_rng(8))
    part = floor_draws(t, 5, 6, 0.3, np.random.default_rng(8), active=active)
    np.testing.assert_array_equal(part[..., active], full[..., active])
    assert not part[..., ~active].any() and full[..., ~active].std() > 0.5
