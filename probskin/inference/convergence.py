"""Rank-normalised R-hat and bulk/tail effective sample sizes, vectorised over many series.

The same estimators as ArviZ's ``rhat(method="rank")`` and ``ess(method="bulk"|"tail")``
(Vehtari et al. 2021): split chains, rank normalisation, FFT autocovariances and Geyer's
initial monotone sequence. ArviZ evaluates them one series at a time in Python; a trial has
three angles per frame and thousands of frames, and the sampler checks them after every few
steps, so here they run on all series at once. ``tests/test_convergence.py`` checks them
against ArviZ.

References
----------
Vehtari A, Gelman A, Simpson D, Carpenter B, Bürkner PC (2021). Rank-normalization,
folding, and localization: an improved R-hat for assessing convergence of MCMC. Bayesian
Analysis 16:667-718.
Geyer CJ (1992). Practical Markov chain Monte Carlo. Statistical Science 7:473-483.
"""

from __future__ import annotations

import numpy as np
from scipy import stats
from scipy.fft import irfft, next_fast_len, rfft

__all__ = ["rhat", "ess_bulk", "ess_tail", "TAIL_PROB"]

#: Quantiles whose indicator ESS is the tail ESS (ArviZ's default).
TAIL_PROB = (0.05, 0.95)


def _split(x: np.ndarray) -> np.ndarray:
    """(S, chain, draw) -> (S, 2·chain, draw // 2): each chain's first and last halves."""
    half = x.shape[-1] // 2
    return np.concatenate([x[..., :half], x[..., x.shape[-1] - half:]], axis=1)


def _z_scale(x: np.ndarray) -> np.ndarray:
    """Rank-normalise each series over all its chains and draws (Blom's offset 3/8)."""
    s, c, n = x.shape
    rank = stats.rankdata(x.reshape(s, c * n), method="average", axis=1)
    return stats.norm.ppf((rank - 0.375) / (c * n + 0.25)).reshape(x.shape)


def _rhat_classic(x: np.ndarray) -> np.ndarray:
    n = x.shape[-1]
    between = n * np.var(x.mean(axis=-1), axis=-1, ddof=1)
    within = np.mean(np.var(x, axis=-1, ddof=1), axis=-1)
    return np.sqrt((between / within + n - 1) / n)


def _ess(x: np.ndarray) -> np.ndarray:
    """ESS of (S, chain, draw) series: Geyer's initial monotone sequence on the combined
    autocorrelation."""
    s, c, n = x.shape
    total = c * n
    const = (x.max(axis=(1, 2)) - x.min(axis=(1, 2))) < np.finfo(float).resolution
    m = next_fast_len(2 * n)
    centred = x - x.mean(axis=-1, keepdims=True)
    f = rfft(centred, n=m, axis=-1)
    acov = irfft(f * np.conjugate(f), n=m, axis=-1)[..., :n] / n  # (S, c, n)
    mean_var = acov[..., 0].mean(axis=-1) * n / (n - 1.0)
    var_plus = mean_var * (n - 1.0) / n
    if c > 1:
        var_plus = var_plus + np.var(x.mean(axis=-1), axis=-1, ddof=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = 1.0 - (mean_var[:, None] - acov.mean(axis=1)) / var_plus[:, None]  # (S, n)
    rho[:, 0] = 1.0
    # pairs (0, 1), (2, 3), …; pair k >= 1 is examined while 2k - 1 < n - 3 and the
    # previous pair's sum was positive
    k_max = 1
    while 2 * k_max - 1 < n - 3:
        k_max += 1
    k_max = min(k_max, n // 2)  # pairs 0 .. k_max - 1 exist
    pair = rho[:, 0 : 2 * k_max : 2] + rho[:, 1 : 2 * k_max : 2]  # (S, k_max)
    # L: the last pair examined: the first k >= 1 whose sum is <= 0, else the last one
    nonpos = pair[:, 1:] <= 0
    first_nonpos = 1 + np.argmax(nonpos, axis=1) if k_max > 1 else np.zeros(s, int)
    last = np.where(nonpos.any(axis=1), first_nonpos, k_max - 1)
    stored_last = np.take_along_axis(pair, last[:, None], 1)[:, 0] >= 0
    even_last = rho[np.arange(s), 2 * last]
    # monotone: the stored pair sums 0 .. L-1 made non-increasing
    k = np.arange(k_max)[None, :]
    mono = np.minimum.accumulate(np.where(k < last[:, None], pair, np.inf), axis=1)
    tau = -1.0 + 2.0 * np.where(k < last[:, None], mono, 0.0).sum(axis=1)
    # the last pair's even term: kept when that pair was stored, or when it is positive
    tau = tau + np.where(stored_last | (even_last > 0), even_last, 0.0)
    tau = np.maximum(tau, 1.0 / np.log10(total))
    ess = total / tau
    ess = np.where(np.isnan(rho).any(axis=1), np.nan, ess)
    return np.where(const, float(total), ess)


def _series(x: np.ndarray, chain_axis: int, draw_axis: int) -> tuple[np.ndarray, tuple]:
    x = np.moveaxis(np.asarray(x, float), (chain_axis, draw_axis), (-2, -1))
    lead = x.shape[:-2]
    return x.reshape(-1, *x.shape[-2:]), lead


def rhat(x: np.ndarray, chain_axis: int = 0, draw_axis: int = 1) -> np.ndarray:
    """Rank-normalised split R-hat: the larger of the bulk and folded (tail) values.

    Parameters
    ----------
    x : ndarray
        Draws with a chain and a draw axis; the other axes index independent series.

    Returns
    -------
    ndarray
        One R-hat per series (the shape of ``x`` without its chain and draw axes); NaN with
        fewer than 4 draws or 2 chains.
    """
    s, lead = _series(x, chain_axis, draw_axis)
    if s.shape[-1] < 4 or s.shape[-2] < 2:
        return np.full(lead, np.nan)
    split = _split(s)
    bulk = _rhat_classic(_z_scale(split))
    folded = np.abs(split - np.median(split.reshape(split.shape[0], -1), axis=1)[:, None, None])
    return np.maximum(bulk, _rhat_classic(_z_scale(folded))).reshape(lead)


def ess_bulk(x: np.ndarray, chain_axis: int = 0, draw_axis: int = 1) -> np.ndarray:
    """Bulk effective sample size (rank-normalised split chains), per series.

    Parameters and returns as :func:`rhat` (NaN with fewer than 4 draws).
    """
    s, lead = _series(x, chain_axis, draw_axis)
    if s.shape[-1] < 4:
        return np.full(lead, np.nan)
    return _ess(_z_scale(_split(s))).reshape(lead)


def ess_tail(x: np.ndarray, chain_axis: int = 0, draw_axis: int = 1, prob=TAIL_PROB) -> np.ndarray:
    """Tail effective sample size: the smaller ESS of the indicators of the ``prob`` quantiles.

    Parameters and returns as :func:`rhat` (NaN with fewer than 4 draws).
    """
    s, lead = _series(x, chain_axis, draw_axis)
    if s.shape[-1] < 4:
        return np.full(lead, np.nan)
    flat = s.reshape(s.shape[0], -1)
    out = []
    for p in prob:
        q = np.quantile(flat, p, axis=1)
        out.append(_ess(_split((s <= q[:, None, None]).astype(float))))
    return np.minimum(*out).reshape(lead)


def integrated_time(x: np.ndarray, c: float = 5.0) -> np.ndarray:
    """Integrated autocorrelation time of ensemble chains, as ``emcee.autocorr.integrated_time``.

    The walkers' normalised autocorrelation functions are averaged and summed up to Sokal's
    automatic window (the first lag m with m ≥ c·τ(m)).

    Parameters
    ----------
    x : ndarray, shape (n_steps, n_walkers, ...)
        The trailing axes index independent series.
    c : float
        Window factor.

    Returns
    -------
    ndarray, shape x.shape[2:]
        τ in steps of ``x``.
    """
    x = np.asarray(x, float)
    n_t, n_w = x.shape[:2]
    lead = x.shape[2:]
    flat = x.reshape(n_t, n_w, -1)
    n = 1 << max(0, int(n_t - 1).bit_length())
    f = np.fft.fft(flat - flat.mean(axis=0), n=2 * n, axis=0)
    acf = np.fft.ifft(f * np.conjugate(f), axis=0)[:n_t].real
    with np.errstate(invalid="ignore", divide="ignore"):
        acf = (acf / acf[:1]).mean(axis=1)  # (n_t, S)
    taus = 2.0 * np.cumsum(acf, axis=0) - 1.0
    beyond = np.arange(n_t)[:, None] >= c * taus
    window = np.where(beyond.any(axis=0), np.argmax(beyond, axis=0), n_t - 1)
    return taus[window, np.arange(taus.shape[1])].reshape(lead)
