"""Posterior sampling: exact on known posteriors, consistent with the CasADi model, reproducible."""

import warnings

import numpy as np
import pytest
from _helpers import calibrate_postures, simulated_case

from probskin.estimation import estimate
from probskin.estimation.problem import cayley_numpy, reference_rotations
from probskin.inference import SamplerSettings, sample
from probskin.inference.ensemble import sample_frames
from probskin.inference.posterior import build_posterior, noise_sigma
from probskin.inference.result import load_posterior
from probskin.readers.trial import MarkerTrial
from probskin.shapes import ShapeModel
from probskin.simulate import SimOptions, Subject


def _gaussian_frames(n_frames=40, d=5, seed=0):
    rng = np.random.default_rng(seed)
    mu = rng.normal(size=(n_frames, d))
    A = rng.normal(size=(n_frames, d, d))
    cov = A @ A.transpose(0, 2, 1) / d + 0.1 * np.eye(d)
    prec = np.linalg.inv(cov)

    def log_prob(theta, frames):
        z = theta - mu[frames]
        return -0.5 * np.einsum("wfi,fij,wfj->wf", z, prec[frames], z), theta[..., :1] ** 2

    return mu, cov, log_prob


def _check_moments(chains, mu, cov, z_rms_max=1.3, z_max=4.5, cov_tol=0.12):
    S = chains.samples.reshape(-1, *mu.shape)
    # τ-based effective sample size of the kept draws, spaced ``thin`` steps apart
    ess = S.shape[0] * np.minimum(1.0, chains.thin / chains.tau)
    m = S.mean(axis=0)
    z = (m - mu) / np.sqrt(np.diagonal(cov, axis1=1, axis2=2) / ess[:, None])
    assert np.sqrt(np.mean(z**2)) < z_rms_max and np.abs(z).max() < z_max
    c = np.einsum("nfi,nfj->fij", S - m, S - m) / S.shape[0]
    assert np.abs(c - cov).max() / np.abs(cov).max() < cov_tol


@pytest.mark.parametrize("independence_weight, proposal_scale", [(0.8, 0.6), (0.8, 1.7), (0.0, 1.0)])
def test_multiframe_sampler_matches_known_gaussian_posteriors(independence_weight, proposal_scale):
    # the independence proposal is deliberately mis-scaled: Metropolis-Hastings must correct it;
    # weight 0 runs the per-frame differential-evolution move alone
    # each frame stops once it reaches its target ESS, so the target sets the Monte Carlo error
    # the moments are checked against: ask for enough effective draws that the tolerances are
    # several of its SEs, and for runs long enough that emcee's τ (the yardstick) is estimable
    mu, cov, log_prob = _gaussian_frames()
    chol = np.linalg.cholesky(cov) * proposal_scale
    chains = sample_frames(log_prob, mu + 0.2, chol, seed=3, independence_weight=independence_weight,
                           n_walkers=16, draws=150, target_ess_bulk=1500, target_ess_tail=750, max_steps=20000)
    assert chains.reached.all()
    _check_moments(chains, mu, cov)
    # derived quantities ride along with their own draws
    np.testing.assert_allclose(chains.aux[..., 0], chains.samples[..., 0] ** 2)


def test_each_frame_stops_once_its_own_draws_reach_the_targets():
    # frame 0's proposal is far too narrow, so it mixes slowly; the others stop at the first
    # check, and frame 0 still reaches the targets on draws spread over its longer run
    mu, cov, log_prob = _gaussian_frames(n_frames=8, d=3)
    chol = np.linalg.cholesky(cov)
    chol[0] *= 0.2
    chains = sample_frames(log_prob, mu, chol, seed=2, independence_weight=0.95, max_steps=20000)
    assert chains.reached.all()
    first = max(42, 10) * 2  # the first check: ``draws`` stored steps, every second step stored
    assert np.median(chains.n_steps[1:]) == first and chains.n_steps[0] > 10 * chains.n_steps[1:].max()
    assert np.all(chains.ess_bulk >= 400) and np.all(chains.ess_tail >= 200) and np.all(chains.rhat < 1.05)
    np.testing.assert_allclose(chains.thin, chains.n_steps / 42)


def test_too_few_kept_draws_for_the_ess_target_are_named_in_the_warning():
    # 12 walkers x 10 kept draws cannot show a bulk ESS of 400: the sampler runs to its cap and
    # the warning says why, and what `draws` to give (the command line says --draws)
    from probskin.inference.ensemble import SamplingWarning

    mu, cov, log_prob = _gaussian_frames(n_frames=2, d=3)
    with pytest.warns(SamplingWarning, match=r"\(120 draws are kept per frame, fewer than the bulk ESS asked of "
                                             r"them: keep at least 400 with `draws`"):
        chains = sample_frames(log_prob, mu, np.linalg.cholesky(cov), seed=1, n_walkers=12, draws=10, max_steps=400)
    assert not chains.reached.any()


def test_sampler_is_reproducible_per_seed():
    mu, cov, log_prob = _gaussian_frames(n_frames=5, d=3)
    chol = np.linalg.cholesky(cov)
    a = sample_frames(log_prob, mu, chol, seed=7, max_steps=400)
    b = sample_frames(log_prob, mu, chol, seed=7, max_steps=400)
    c = sample_frames(log_prob, mu, chol, seed=8, max_steps=400)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert not np.array_equal(a.samples, c.samples)


def test_ctrl_c_inside_the_density_stops_between_steps_without_emcee_printing(capfd):
    # emcee prints a traceback for any exception raised inside the density; the interrupt
    # must wait for the step to end and surface as a plain KeyboardInterrupt
    import os
    import signal

    mu, cov, log_prob = _gaussian_frames(n_frames=5, d=3)
    calls = []

    def interrupted_density(theta, frames):
        calls.append(1)
        if len(calls) == 30:
            os.kill(os.getpid(), signal.SIGINT)  # delivered while the density runs
        return log_prob(theta, frames)

    with pytest.raises(KeyboardInterrupt):
        sample_frames(interrupted_density, mu, np.linalg.cholesky(cov), seed=1, max_steps=400)
    assert len(calls) <= 32  # stopped within the step that was hit
    out, err = capfd.readouterr()
    assert "emcee" not in out + err and "Traceback" not in err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.fixture(scope="module")
def rotation_case():
    _, cals, motion, truth, _ = simulated_case(11, ("internal", "external"), "rotation_2s")
    short = MarkerTrial.from_arrays(motion.labels, motion.positions_m[:40], motion.rate_hz, source="short.trc")
    return cals, short, truth[:40]


def test_casadi_density_matches_an_independent_numpy_likelihood(rotation_case):
    from probskin.estimation import estimate

    cals, trial, _ = rotation_case
    est = estimate(trial, cals)
    shape = ShapeModel.from_calibrations(cals)
    sigma = noise_sigma(est, cals)
    observed = trial.select([*shape.labels["thigh"], *shape.labels["shank"]])
    post = build_posterior(est, observed, shape, sigma, tau=0.1)
    rng = np.random.default_rng(0)
    theta = post.center + 0.01 * rng.normal(size=post.center.shape)
    out = post.evaluate(theta[None], outputs=("logp", "loglik", "angles", "lam"))
    R0_th, R0_sh = reference_rotations(post.pf, post.layout)
    R_th, R_sh = R0_th @ cayley_numpy(theta[:, 0:3]), R0_sh @ cayley_numpy(theta[:, 6:9])
    lam = theta[:, 9:10]
    p_th = shape.local_points("thigh", [lam[:, 0]])
    p_sh = shape.local_points("shank", [lam[:, 0]])
    t_th = theta[:, 3:6]
    t_sh = t_th  # local knee centres are zero in both segments
    pred = np.concatenate([np.einsum("fij,fmj->fmi", R_th, p_th) + t_th[:, None],
                           np.einsum("fij,fmj->fmi", R_sh, p_sh) + t_sh[:, None]], axis=1)
    sq = np.sum((observed - pred) ** 2, axis=-1)
    # per-frame weights: Lu's ratio 1/ε_thigh : 1/ε_shank at the pooled noise level
    W = est.segment_weights
    level = np.sqrt(sigma[0] ** -2 * sigma[1] ** -2 / (W[:, 0] * W[:, 1]))
    w_seg = np.clip(W * level[:, None], sigma**-2 / 10, sigma**-2 * 10)
    w = np.concatenate([np.repeat(w_seg[:, :1], len(shape.labels["thigh"]), 1),
                        np.repeat(w_seg[:, 1:], len(shape.labels["shank"]), 1)], axis=1)
    ll = -0.5 * w * sq + 1.5 * np.log(w) - 1.5 * np.log(2 * np.pi)
    np.testing.assert_allclose(out["loglik"][0], ll, rtol=1e-9, atol=1e-9)
    from probskin.kinematics import knee_angles

    angles = knee_angles(R_th, R_sh, "right")
    np.testing.assert_allclose(out["angles"][0], angles, atol=1e-12)
    lam_pose = shape.lambda_from_angles(angles)
    prior = -0.5 * ((lam - lam_pose) / 0.1) ** 2 - np.log(0.1) - 0.5 * np.log(2 * np.pi)
    haar = sum(-2 * np.log(1 + np.sum(theta[:, s] ** 2, 1) / 4) for s in (slice(0, 3), slice(6, 9)))
    np.testing.assert_allclose(out["logp"][0], ll.sum(1) + prior[:, 0] + haar, rtol=1e-10)


def test_sample_end_to_end_bands_and_datatree(rotation_case, tmp_path):
    cals, trial, truth = rotation_case
    result = sample(trial, cals, SamplerSettings(seed=2), ci=0.9)
    assert result.frame_ok.mean() >= 0.95
    inside = (truth >= result.lower) & (truth <= result.upper)
    assert inside[result.frame_ok].mean() > 0.7
    assert np.all(result.lower[result.frame_ok] <= result.median[result.frame_ok])
    paths = result.save(tmp_path, keep="full")
    dt = load_posterior(paths["posterior"]).datatree
    for group in ("posterior", "log_likelihood", "sample_stats", "observed_data", "constant_data"):
        assert group in dt.children
    assert dict(dt["posterior"]["flexion"].sizes)["frame"] == 40
    assert dt["log_likelihood"]["markers"].dims == ("chain", "draw", "frame", "marker")
    # angles are stored in steps of 0.01°
    assert dt["posterior"]["flexion"].dims == ("chain", "draw", "frame", "band")
    assert list(dt["posterior"]["band"].values) == ["absolute", "markers", "session"]
    # the per-frame diagnostics are the tree's (frame, angle) variables, as the result holds them
    assert dt["diagnostics"]["rhat"].dims == ("frame", "angle")
    np.testing.assert_allclose(dt["diagnostics"]["rhat"].sel(angle="flexion"), result.diagnostics["per_frame"]["rhat_flexion"])
    np.testing.assert_allclose(np.median(dt["posterior"]["internal_rotation"].sel(band="absolute"), axis=(0, 1)),
                               np.rad2deg(result.median[:, 2]), atol=0.006)
    # 500 draws by default, over all walkers
    assert dt["posterior"].sizes["chain"] * dt["posterior"].sizes["draw"] >= 500
    again = sample(trial, cals, SamplerSettings(seed=2), ci=0.9)
    np.testing.assert_array_equal(again.median, result.median)


def test_gappy_frames_get_wider_bands(rotation_case):
    cals, trial, _ = rotation_case
    pos = np.array(trial.positions_m)
    shank = [trial.index(lab) for lab in cals[0].labels["shank"]]
    pos[20:30, shank[:3]] = np.nan  # three of six shank markers missing
    gappy = MarkerTrial.from_arrays(trial.labels, pos, trial.rate_hz, source="gappy.trc")
    # the marker model's band: what fewer markers constrain less (the full band adds the
    # systematic terms, which do not depend on how many markers are seen)
    result = sample(gappy, cals, SamplerSettings(seed=4, discrepancy=None))
    width = result.upper - result.lower
    ok = result.frame_ok
    gap = np.zeros(trial.n_frames, bool)
    gap[20:30] = True
    assert np.nanmedian(width[gap & ok, 2]) > 1.1 * np.nanmedian(width[~gap & ok, 2])


def test_a_marker_written_at_the_origin_is_a_gap_for_the_sampler_too(rotation_case):
    # exporters write (0, 0, 0) for a missing marker: the deterministic fit that seeds the
    # sampler reads it as a gap, so the likelihood must too (as the same gap written as NaN)
    cals, trial, _ = rotation_case
    pos = np.array(trial.positions_m)
    j = trial.index(cals[0].labels["shank"][0])
    zeros, gaps = pos.copy(), pos.copy()
    zeros[10:20, j], gaps[10:20, j] = 0.0, np.nan
    make = lambda p, name: MarkerTrial.from_arrays(trial.labels, p, trial.rate_hz, source=name)  # noqa: E731
    settings = SamplerSettings(seed=5, discrepancy=None)
    with_zeros, with_gaps = sample(make(zeros, "zeros.trc"), cals, settings), sample(make(gaps, "gaps.trc"), cals, settings)
    assert with_zeros.frame_ok.all() and with_gaps.frame_ok.all()
    np.testing.assert_allclose(with_zeros.median, with_gaps.median, atol=1e-12)
    np.testing.assert_allclose(with_zeros.upper, with_gaps.upper, atol=1e-12)


def test_single_calibration_gives_a_lu_posterior_and_bad_ci_is_refused(rotation_case):
    cals, trial, _ = rotation_case
    short = MarkerTrial.from_arrays(trial.labels, trial.positions_m[:8], trial.rate_hz, source="s.trc")
    result = sample(short, cals[:1], SamplerSettings(seed=1))
    assert result.datatree["posterior"].sizes["frame"] == 8 and "lambda" not in result.datatree["posterior"]
    with pytest.raises(ValueError, match="strictly between 0 and 1, got 1.5"):
        sample(short, cals, ci=1.5)


def test_jobs_do_not_change_the_result_and_student_t_runs(rotation_case):
    cals, trial, truth = rotation_case
    one = sample(trial, cals, SamplerSettings(seed=5, frames_per_block=20, jobs=1))
    two = sample(trial, cals, SamplerSettings(seed=5, frames_per_block=20, jobs=2))
    np.testing.assert_array_equal(one.median, two.median)
    np.testing.assert_array_equal(one.lower, two.lower)
    robust = sample(trial, cals, SamplerSettings(seed=5, likelihood="student_t", nu=4.0))
    ok = robust.frame_ok & one.frame_ok
    assert ok.mean() > 0.9
    # same data, heavier-tailed noise model: medians agree within a fraction of a degree
    assert np.rad2deg(np.nanmax(np.abs(robust.median[ok] - one.median[ok]))) < 1.0


def test_posterior_mode_is_the_deterministic_estimate_for_one_posture(rotation_case):
    """With Lu's per-frame segment weights in the likelihood, the posterior of a rigid shape is
    centred on Lu's estimate (the flat priors leave only the Haar term, a tiny pull)."""
    from probskin.estimation import estimate
    from probskin.kinematics import knee_angles

    cals, trial, _ = rotation_case
    est = estimate(trial, cals[:1], method="lu")
    shape = ShapeModel.from_calibrations(cals[:1])
    observed = trial.select([*shape.labels["thigh"], *shape.labels["shank"]])
    post = build_posterior(est, observed, shape, noise_sigma(est, cals[:1]), tau=0.1)
    R0_th, R0_sh = reference_rotations(post.pf, post.layout)
    mode = knee_angles(R0_th @ cayley_numpy(post.center[:, 0:3]), R0_sh @ cayley_numpy(post.center[:, 6:9]), "right")
    np.testing.assert_allclose(np.rad2deg(mode), np.rad2deg(est.angles), atol=0.02)


@pytest.mark.parametrize("method, postures", [("local", ("extended",)), ("lu", ("extended",)),
                                              ("proposed", ("extended", "flexed"))])
def test_noise_sigma_recovers_the_marker_noise_of_an_artefact_free_trial(method, postures):
    """The pooled residual of each segment's own rigid fit (the seed's ε_k) reads the noise, whatever
    the method; the joint-constrained fit's residual read 2 mm of noise as 2.2-2.3 mm."""
    rng = np.random.default_rng(3)
    found = []
    for _ in range(3):
        subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=2.0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cals = calibrate_postures(subject, rng, postures)
            trial, _ = subject.motion("flexion_4s", rng)
            est = estimate(trial, cals, method=method)
        found.append(noise_sigma(est, cals) * 1000)
    np.testing.assert_allclose(np.mean(found, axis=0), 2.0, rtol=0.05)
def test_fewer_draws_lower_the_ess_targets_instead_of_running_every_frame_to_its_cap():
    from probskin.inference.checks import ess_thresholds
    from probskin.inference.settings import BAND_EDGE_SE, ess_targets, kept_draws, monte_carlo

    # the defaults: 500 draws (504 over 12 walkers) reach 400 bulk and 200 tail ESS, checked at 200 and 100
    assert ess_targets(SamplerSettings(), 10) == (400.0, 200.0)
    assert ess_thresholds(SamplerSettings(), 10) == {"min_ess_bulk": 200.0, "min_ess_tail": 100.0}
    # 100 draws (108 kept) cannot: the targets become 0.8 and 0.4 of them, the checks half of those
    few = SamplerSettings(draws=100)
    assert kept_draws(few, 10) == 108 and ess_targets(few, 10) == pytest.approx((86.4, 43.2))
    assert ess_thresholds(few, 10) == pytest.approx({"min_ess_bulk": 43.2, "min_ess_tail": 21.6})
    # the band edge's Monte Carlo SE for a Gaussian: sqrt(p (1 - p) / ESS) / phi(z_p), p = 0.05
    from scipy import stats

    assert BAND_EDGE_SE == pytest.approx(np.sqrt(0.05 * 0.95) / stats.norm.pdf(stats.norm.ppf(0.95)))
    record = monte_carlo(few, 10, tail_ess=[50.0, 60.0, 400.0], band_width_deg=[3.29, 6.58, 1.0])
    assert record["lowered"] and record["median_tail_ess"] == 60.0
    assert record["band_edge_se_sd"] == pytest.approx(BAND_EDGE_SE / np.sqrt(60.0))
    assert record["band_edge_se_deg"][:2] == pytest.approx([record["band_edge_se_sd"], 2 * record["band_edge_se_sd"]],
                                                           rel=1e-3)
    # an ESS above the kept draws is not trusted: the error is at least that of independent draws
    assert monte_carlo(few, 10, tail_ess=[500.0])["band_edge_se_sd"] == pytest.approx(BAND_EDGE_SE / np.sqrt(108))


def test_a_posterior_with_the_fewest_draws_has_bands_at_every_frame_and_states_its_monte_carlo_error(rotation_case):
    from probskin.report.text import monte_carlo_sentence

    cals, trial, _ = rotation_case
    few = sample(trial, cals, SamplerSettings(seed=3, draws=100, jobs=1))
    d = few.diagnostics
    assert d["n_ok"] == d["n_frames"]  # before, every frame ran to the step cap and failed its ESS check
    assert max(d["n_steps_per_block"]) < SamplerSettings().max_steps
    assert d["thresholds"]["min_ess_bulk"] == pytest.approx(43.2)
    mc = d["monte_carlo"]
    assert mc["lowered"] and mc["kept_draws"] == 108 and 0.15 < mc["band_edge_se_sd"] < 0.25
    assert monte_carlo_sentence(mc).startswith(f"Monte Carlo error of each band edge about {mc['band_edge_se_sd']:.2f} "
                                              "posterior SD (")
    assert "108 draws kept per frame lowered the ESS targets to 86 bulk and 43 tail, so raise --draws" in \
        monte_carlo_sentence(mc)
