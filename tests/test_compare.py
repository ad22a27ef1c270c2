"""Leave-one-out model comparison: exact refits against brute-force importance sampling and PSIS."""

import warnings

import numpy as np
import pytest
from _helpers import simulated_case
from scipy.special import logsumexp
from scipy.stats import multivariate_t

from probskin.calibration import Calibration
from probskin.comparison import KHAT_THRESHOLD, compare
from probskin.estimation.problem import set_visibility
from probskin.inference import SamplerSettings, sample
from probskin.inference.loo import posterior_frame_parameters, posterior_theta, refit_left_out
from probskin.inference.posterior import FramePosterior, model_constants
from probskin.shapes import ShapeModel
from probskin.simulate import SimOptions, Subject

SETTINGS = SamplerSettings(seed=3)


@pytest.fixture(scope="module")
def case():
    subject, cals, motion, _, _ = simulated_case(11, model_folder="memory")
    trial = motion.window(30, 35)
    return {"subject": subject, "cals": cals, "trial": trial, "posterior": sample(trial, cals, SETTINGS)}


def _scorer(dt, cals):
    """The full-data density of a posterior's frames, in the datatree's charts."""
    shape = ShapeModel.from_calibrations(cals)
    layout, ps = model_constants(shape, SETTINGS.tau, SETTINGS.nu)
    pf = posterior_frame_parameters(dt)
    n, d = pf.shape[0], layout.n_x
    post = FramePosterior(layout, "gaussian", pf, ps, np.zeros((n, d)), np.zeros((n, d, d)))
    return layout, post


def test_hiding_a_marker_removes_exactly_its_log_likelihood(case):
    dt = case["posterior"].datatree
    layout, post = _scorer(dt, case["cals"])
    theta = posterior_theta(dt)[:2, :3]
    full = post.evaluate(theta, outputs=("logp", "loglik"))
    marker = np.arange(post.n_frames) % layout.n_markers
    hidden = FramePosterior(layout, "gaussian", set_visibility(post.pf, layout, marker, False), post.ps,
                            post.center, post.chol).evaluate(theta, outputs=("logp",))["logp"]
    picked = full["loglik"][..., np.arange(post.n_frames), marker]
    np.testing.assert_allclose(hidden, full["logp"] - picked, rtol=0, atol=1e-8)
    # and the stored pointwise log-likelihood is this density's
    stored = np.asarray(dt["log_likelihood"]["markers"])[:2, :3]
    np.testing.assert_allclose(full["loglik"], stored, rtol=1e-6, atol=1e-6)


@pytest.mark.slow
def test_refit_matches_brute_force_importance_sampling(case):
    """p(y_i | y_-i) = Z(y) / Z(y_-i), both normalising constants by plain importance sampling
    from a wide Student-t fitted to the draws (no MCMC, no Laplace fit, no PSIS)."""
    dt = case["posterior"].datatree
    layout, post = _scorer(dt, case["cals"])
    theta = posterior_theta(dt)
    frames = np.arange(post.n_frames)
    markers = np.array([0, layout.n_thigh, 2, layout.n_markers - 1, 1, layout.n_thigh + 1])[: frames.size]
    refit, reached = refit_left_out(dt, case["cals"], frames, markers, SETTINGS)
    assert reached.all()
    rng = np.random.default_rng(5)
    brute = []
    for f, m in zip(frames, markers):
        draws = theta[:, :, f].reshape(-1, theta.shape[-1])
        q = multivariate_t(draws.mean(0), 4.0 * np.cov(draws.T), df=5, seed=rng)
        x = q.rvs(200_000)
        x_frames = np.zeros((x.shape[0], post.n_frames, x.shape[1]))
        x_frames[:, f] = x
        out = post.evaluate(x_frames, outputs=("logp", "loglik"))
        lw = out["logp"][:, f] - q.logpdf(x)
        brute.append(logsumexp(lw) - logsumexp(lw - out["loglik"][:, f, m]))
    np.testing.assert_allclose(refit, brute, rtol=0, atol=0.12)
    # leaving a marker out can only make it harder to predict than seeing it
    ll = np.asarray(dt["log_likelihood"]["markers"])[:, :, frames, markers].reshape(-1, frames.size)
    in_sample = logsumexp(ll, axis=0) - np.log(ll.shape[0])
    assert np.all(refit < in_sample)


def test_refit_agrees_with_psis_where_psis_is_reliable_and_refuses_gaps(case):
    import arviz as az

    dt = case["posterior"].datatree
    ll = np.asarray(dt["log_likelihood"]["markers"])
    f, m = np.nonzero(np.isfinite(np.asarray(dt["observed_data"]["markers"])).all(-1))
    tree = az.from_dict({"log_likelihood": {"y": ll[:, :, f, m]}, "posterior": {"x": ll[:, :, 0, 0]}},
                        dims={"y": ["obs"]})
    with pytest.warns(UserWarning, match="Pareto"):
        loo = az.loo(tree, pointwise=True)
    good = np.flatnonzero(np.asarray(loo.pareto_k) < 0.5)
    assert good.size >= 5
    refit, _ = refit_left_out(dt, case["cals"], f[good], m[good], SETTINGS)
    diff = refit - np.asarray(loo.elpd_i)[good]
    assert abs(diff.mean()) < 0.1 and np.abs(diff).max() < 0.5
    obs = np.asarray(dt["observed_data"]["markers"]).copy()
    with pytest.raises(ValueError, match="within"):
        refit_left_out(dt, case["cals"], [obs.shape[0]], [0], SETTINGS)


@pytest.mark.parametrize("r_eff", [0.9, 0.3])
def test_psis_log_weights_and_khat_are_arvizs(r_eff):
    import arviz_stats  # noqa: F401 - the azstats accessor
    import xarray as xr

    from probskin.comparison import psislw

    rng = np.random.default_rng(4)
    ll = rng.normal(size=(12, 42, 60)) * rng.uniform(0.05, 4, 60) - 3
    ll[:, :, 5] = np.round(ll[:, :, 5])  # ties
    ll[:, :, 6] = -np.abs(rng.standard_t(1, size=(12, 42)))  # a heavy tail: k > 0.7
    ll[:, :, 7] = -3.0
    ll[0, :30, 7] = -5 - np.linspace(0, 1, 30)  # the tail's first quartile at its minimum: no k
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        lw_ref, k_ref = xr.DataArray(ll, dims=("chain", "draw", "obs")).azstats.psislw(r_eff=r_eff, dim=["chain", "draw"])
    lw, k = psislw(ll, r_eff)
    np.testing.assert_allclose(k, k_ref.values, rtol=0, atol=1e-12)  # NaN where ArviZ's is NaN
    np.testing.assert_allclose(lw, lw_ref.transpose("chain", "draw", "obs").values, rtol=0, atol=1e-12)
    assert np.isnan(k[7]) and k[6] > 0.7


def test_psis_loo_is_arvizs_loo(monkeypatch):
    import arviz as az

    import probskin.comparison as compare_module

    rng = np.random.default_rng(2)
    trees = {}
    for name, scale in (("a", 0.5), ("b", 3.0)):  # b has observations with high Pareto k
        ll = rng.normal(size=(12, 42, 25)) * rng.uniform(0.1, scale, 25) - 3
        trees[name] = az.from_dict({"log_likelihood": {"y": ll}, "posterior": {"lp": rng.normal(size=(12, 42))}},
                                   dims={"y": ["observation"]})
    monkeypatch.setattr(compare_module, "PSIS_CHUNK", 10)  # several chunks per candidate
    ours = compare_module.psis_loo(trees)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # high Pareto k, on purpose
        refs = {name: az.loo(tree, pointwise=True) for name, tree in trees.items()}
    for name, ref in refs.items():
        mine = ours[name]
        for key in ("elpd", "se", "p", "good_k"):
            np.testing.assert_allclose(getattr(mine, key), getattr(ref, key), rtol=1e-12)
        for key in ("elpd_i", "pareto_k", "log_weights"):
            np.testing.assert_allclose(getattr(mine, key).transpose(*getattr(ref, key).dims), getattr(ref, key),
                                       rtol=1e-12, atol=1e-12)
        assert (mine.warning, mine.n_samples, mine.n_data_points) == (ref.warning, ref.n_samples, ref.n_data_points)
    assert ours["b"].warning
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        mine, theirs = az.compare(ours, round_to="none"), az.compare(refs, round_to="none")
    np.testing.assert_allclose(mine[["elpd", "elpd_diff", "dse"]].to_numpy(float),
                               theirs[["elpd", "elpd_diff", "dse"]].to_numpy(float), rtol=1e-12)


def test_compare_refits_every_high_k_observation(case):
    cands = {"two": case["cals"], "rigid": case["cals"][:1]}
    plain = compare(case["trial"], cands, SETTINGS, refit=False)
    exact = compare(case["trial"], cands, SETTINGS)
    high = {r["candidate"]: r["n_high_khat"] for r in plain.table}
    assert sum(high.values()) > 0, "the case should have observations where PSIS fails"
    for row in exact.table:
        assert row["n_refit"] == high[row["candidate"]] and row["n_high_khat"] == 0 and row["warning"] == ""
    for row in plain.table:
        assert row["n_refit"] == 0 and (row["warning"] != "") == (row["n_high_khat"] > 0)
    # refits only replace over-optimistic PSIS values: ELPDs do not rise by more than MC error
    for name in cands:
        e_plain = next(r["elpd"] for r in plain.table if r["candidate"] == name)
        e_exact = next(r["elpd"] for r in exact.table if r["candidate"] == name)
        assert e_exact < e_plain + 1.0


def test_a_pareto_k_just_above_the_threshold_warns_and_just_below_does_not(case, monkeypatch):
    # ArviZ's sample-size limit (good_k) lifted above KHAT_THRESHOLD, so KHAT_THRESHOLD is the
    # limit in force; every observation's k set to 0 but the first, which sits 0.01 above the
    # threshold for one candidate and 0.01 below it for the other
    import probskin.comparison as compare_module

    real = compare_module.psis_loo
    first_k = {"two": KHAT_THRESHOLD + 0.01, "rigid": KHAT_THRESHOLD - 0.01}

    def with_set_k(trees):
        loos = real(trees)
        for name, loo in loos.items():
            k = np.zeros(loo.pareto_k.size)
            k[0] = first_k[name]
            loo.pareto_k = loo.pareto_k.copy(data=k)
            loo.good_k = 0.9
        return loos

    monkeypatch.setattr(compare_module, "psis_loo", with_set_k)
    cands = {"two": case["cals"], "rigid": case["cals"][:1]}
    rows = {r["candidate"]: r for r in compare(case["trial"], cands, SETTINGS, refit=False).table}
    n_obs = int(np.isfinite(np.asarray(case["posterior"].datatree["observed_data"]["markers"])).all(-1).sum())
    assert rows["two"]["n_high_khat"] == 1
    assert rows["two"]["warning"] == (f"1 of {n_obs} observations have Pareto k > {KHAT_THRESHOLD}: their leave-one-out "
                                      "estimates are unreliable, so treat small ELPD differences with caution")
    assert rows["rigid"]["n_high_khat"] == 0 and rows["rigid"]["warning"] == ""


def test_refit_skips_observations_that_would_leave_a_segment_underdetermined(case):
    import xarray as xr

    dt = case["posterior"].datatree.copy()
    n_thigh = len(case["cals"][0].labels["thigh"])
    ds = dt["observed_data"].to_dataset().copy()
    obs = ds["markers"].values.copy()
    obs[0, : n_thigh - 3] = np.nan  # frame 0's thigh keeps three markers: leaving one out would leave two
    ds["markers"] = (ds["markers"].dims, obs)
    dt["observed_data"] = xr.DataTree(ds)
    elpd, reached = refit_left_out(dt, case["cals"], [0, 0], [n_thigh - 1, n_thigh], SETTINGS)
    assert np.isnan(elpd[0]) and not reached[0]
    assert np.isfinite(elpd[1]) and reached[1]


def test_a_knee_without_screw_home_keeps_the_anatomy_and_flexes_without_rotating():
    with_, without = (Subject.random(np.random.default_rng(4), SimOptions(screw_home=s)) for s in (True, False))
    np.testing.assert_array_equal(with_.geometry.points("thigh")["LE"], without.geometry.points("thigh")["LE"])
    assert with_.knee.screw_home > 0 and without.knee.screw_home == 0
    spans = []
    for subject in (with_, without):
        _, angles = subject.motion("flexion_6s", np.random.default_rng(0))
        spans.append(np.rad2deg(np.ptp(angles[:, 2])))
    assert spans[0] > 6.0 and spans[1] < 1.0


def test_a_candidates_driving_angle_reaches_its_posterior_and_its_refits(case, monkeypatch):
    import probskin.inference.loo as loo_module

    seen = []
    real = loo_module.refit_left_out

    def spy(*args, **kwargs):
        seen.append((len(args[1]), kwargs.get("delta")))
        return real(*args, **kwargs)

    monkeypatch.setattr(loo_module, "refit_left_out", spy)
    cands = {"two": case["cals"], "rigid": case["cals"][:1]}
    result = compare(case["trial"], cands, SETTINGS, deltas={"two": "internal_rotation"})
    post = result.posteriors["two"].datatree["posterior"]
    assert list(post["lambda_dim"].values) == ["internal_rotation"]
    assert (2, "internal_rotation") in seen and all(d is None for n, d in seen if n == 1)


def test_block_standard_error_sees_serial_correlation():
    from probskin.comparison import block_dse

    rng = np.random.default_rng(0)
    frames = np.repeat(np.arange(300), 8)  # 8 markers per frame
    iid = rng.normal(0, 1, frames.size)
    smooth = iid + np.repeat(np.sin(np.linspace(0, 2 * np.pi, 300)) * 3, 8)  # a misfit smooth in time
    dse = lambda d: np.sqrt(d.size * np.var(d, ddof=1))  # noqa: E731 - arviz's dse of independent terms
    zero = np.zeros(frames.size)
    iid_se = block_dse({"frame": frames, "a": iid, "b": zero}, "a", "b")
    smooth_se = block_dse({"frame": frames, "a": smooth, "b": zero}, "a", "b")
    assert 0.5 < iid_se / dse(iid) < 1.6  # independent terms: the same SE (9 degrees of freedom)
    assert smooth_se > 3 * dse(smooth)
    assert np.isnan(block_dse({"frame": frames[:40], "a": iid[:40], "b": zero[:40]}, "a", "b"))


def test_the_warning_names_the_pareto_k_limit_in_force():
    # ArviZ lowers the limit below 0.7 for few draws (1 - 1 / log10 S: 0.63 at 504 draws); the
    # warning names the limit that was applied, not 0.7
    from probskin.comparison import _warning

    limit = 1 - 1 / np.log10(504)
    assert _warning(3, 60, limit).startswith("3 of 60 observations have Pareto k > 0.63: ")
    assert _warning(3, 60).startswith("3 of 60 observations have Pareto k > 0.7: ")
    assert _warning(0, 60, limit) == ""
