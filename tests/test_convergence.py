"""The vectorised R-hat and ESS against ArviZ's one-series implementation."""

import numpy as np
import pytest
from arviz_stats.base import array_stats

from probskin.inference.convergence import ess_bulk, ess_tail, integrated_time, rhat


def _series(rng):
    """Chains of several kinds: independent, strongly autocorrelated (AR(1)), a stuck chain,
    heavy tails, and chains with different means (poor mixing)."""
    out = [rng.normal(size=(12, 40))]
    for phi in (0.5, 0.95):
        x = np.zeros((8, 60))
        e = rng.normal(size=(8, 60))
        for t in range(1, 60):
            x[:, t] = phi * x[:, t - 1] + e[:, t]
        out.append(x)
    out.append(rng.standard_t(2, size=(6, 33)))  # odd number of draws
    out.append(rng.normal(size=(4, 50)) + np.arange(4)[:, None])
    return out


@pytest.mark.parametrize("k", range(5))
def test_matches_arviz_series_by_series(k):
    x = _series(np.random.default_rng(3))[k]
    assert rhat(x[None], 1, 2)[0] == pytest.approx(array_stats.rhat(x, chain_axis=0, draw_axis=1), rel=1e-9)
    assert ess_bulk(x[None], 1, 2)[0] == pytest.approx(
        array_stats.ess(x, chain_axis=0, draw_axis=1, method="bulk"), rel=1e-9)
    assert ess_tail(x[None], 1, 2)[0] == pytest.approx(
        array_stats.ess(x, chain_axis=0, draw_axis=1, method="tail", prob=(0.05, 0.95)), rel=1e-9)


def test_vectorised_over_frames_and_angles_equals_one_at_a_time():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(10, 30, 7, 3)).cumsum(axis=1) * 0.2 + rng.normal(size=(10, 30, 7, 3))
    b, t, r = ess_bulk(x), ess_tail(x), rhat(x)
    assert b.shape == t.shape == r.shape == (7, 3)
    for f in range(7):
        for a in range(3):
            one = x[:, :, f, a]
            assert b[f, a] == pytest.approx(array_stats.ess(one, chain_axis=0, draw_axis=1, method="bulk"), rel=1e-9)
            assert t[f, a] == pytest.approx(
                array_stats.ess(one, chain_axis=0, draw_axis=1, method="tail", prob=(0.05, 0.95)), rel=1e-9)
            assert r[f, a] == pytest.approx(array_stats.rhat(one, chain_axis=0, draw_axis=1), rel=1e-9)


def test_independent_draws_give_about_their_number_and_stuck_chains_fail():
    rng = np.random.default_rng(8)
    x = rng.normal(size=(12, 50, 200))
    assert 500 < np.median(ess_bulk(x, 0, 1)) < 700
    assert np.all(rhat(x, 0, 1) < 1.05)
    x[0] += 3.0  # one walker elsewhere
    assert np.all(rhat(x, 0, 1) > 1.05)


def test_integrated_time_matches_emcee():
    import emcee

    rng = np.random.default_rng(11)
    x = np.zeros((300, 10, 4, 2))
    e = rng.normal(size=x.shape)
    for t in range(1, 300):
        x[t] = 0.8 * x[t - 1] + e[t]
    ours = integrated_time(x)
    ref = emcee.autocorr.integrated_time(x.reshape(300, 10, 8), quiet=True, tol=0).reshape(4, 2)
    np.testing.assert_allclose(ours, ref, rtol=1e-9)
    assert 7 < np.median(ours) < 11  # AR(1) with φ = 0.8: τ = (1 + φ)/(1 - φ) = 9


def test_short_chains_match_arviz():
    x = np.random.default_rng(2).normal(size=(12, 9))
    assert ess_bulk(x[None], 1, 2)[0] == pytest.approx(array_stats.ess(x, chain_axis=0, draw_axis=1, method="bulk"))
    assert rhat(x[None], 1, 2)[0] == pytest.approx(array_stats.rhat(x, chain_axis=0, draw_axis=1))
