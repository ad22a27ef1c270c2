"""The coverage bench's reference for single subjects: what an exactly honest band leaves below 0.60.

These are the figures issue 12's per-subject criterion is judged by, so they are tested like
the library: against scipy's binomial, and on draws whose error structure is known."""

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_sample import honest_low, honest_wide, tail_count  # noqa: E402

from probskin.conventions import ANGLE_NAMES  # noqa: E402


@pytest.mark.parametrize("n, p", [(30, 0.1), (27, 0.05), (12, 0.5)])
def test_tail_count_is_the_binomial_quantile_for_equal_chances(n, p):
    assert tail_count(np.full(n, p)) == stats.binom.ppf(0.95, n, p)


def test_tail_count_of_certain_outcomes():
    assert tail_count(np.array([1.0, 1.0, 0.0, 0.0])) == 2
    assert tail_count(np.zeros(5)) == 0


def _result(draws_deg: np.ndarray, ci: float = 0.9):
    """A stand-in for a PosteriorResult: draws (n_draws, n_frames, 3) deg, equal-tailed band."""
    lo, hi = np.quantile(np.deg2rad(draws_deg), [(1 - ci) / 2, (1 + ci) / 2], axis=0)
    posterior = {a: xr.DataArray(draws_deg[None, ..., j, None], dims=("chain", "draw", "frame", "band"),
                                 coords={"band": ["absolute"]}) for j, a in enumerate(ANGLE_NAMES)}
    return SimpleNamespace(frame_ok=np.ones(draws_deg.shape[1], bool), lower=lo, upper=hi,
                           median=np.median(np.deg2rad(draws_deg), axis=0), datatree={"posterior": posterior})


def test_a_purely_systematic_error_leaves_a_tenth_of_subjects_below():
    # each draw one offset for the whole trial: a draw is inside on every frame or on none
    rng = np.random.default_rng(0)
    offsets = rng.standard_normal((4000, 1, 3)) * 3.0
    p = honest_low(_result(np.broadcast_to(offsets, (4000, 50, 3)).copy()))
    np.testing.assert_allclose(p, 0.1, atol=0.01)


def test_an_error_new_on_every_frame_leaves_no_subject_below():
    rng = np.random.default_rng(1)
    p = honest_low(_result(rng.standard_normal((4000, 50, 3)) * 3.0))
    np.testing.assert_array_less(p, 0.001)


def test_half_offset_half_scatter_matches_the_gaussian_calculation():
    # ρ = 0.6 of the variance a per-trial offset: docs/uncertainty.md gives 0.055 below 0.60
    rng = np.random.default_rng(2)
    n = 6000
    draws = np.sqrt(0.6) * rng.standard_normal((n, 1, 3)) + np.sqrt(0.4) * rng.standard_normal((n, 400, 3))
    np.testing.assert_allclose(honest_low(_result(draws)), 0.055, atol=0.012)


def test_a_purely_systematic_error_is_six_times_narrower_than_the_band_as_often_as_the_normal_says():
    # one offset z·σ per trial: the 90 % band is 3.29 σ wide and the RMSE is |z| σ, so the band
    # exceeds 6 × the RMSE when |z| < 3.29 / 6
    rng = np.random.default_rng(3)
    offsets = rng.standard_normal((8000, 1, 3)) * 2.0
    p = honest_wide(_result(np.broadcast_to(offsets, (8000, 40, 3)).copy()))
    expected = 2 * stats.norm.cdf(2 * stats.norm.ppf(0.95) / 6.0) - 1
    np.testing.assert_allclose(p, expected, atol=0.015)


def test_an_error_new_on_every_frame_is_never_six_times_narrower_than_the_band():
    # the RMSE over 50 frames is close to σ and the band 3.29 σ wide
    rng = np.random.default_rng(4)
    p = honest_wide(_result(rng.standard_normal((4000, 50, 3)) * 3.0))
    np.testing.assert_array_equal(p, 0.0)
    assert np.all(honest_wide(_result(rng.standard_normal((4000, 50, 3)) * 3.0), ratio=3.0) > 0.5)
