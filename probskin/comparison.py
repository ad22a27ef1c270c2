"""Compare shape models of one trial by PSIS-LOO on the pointwise marker log-likelihood.

Each candidate is a set of calibration postures (one: rigid, Lu's model; two: linear; four:
bilinear). Every candidate's posterior is sampled on the same trial; the pointwise
log-likelihood of every observed marker in every frame sampled by all candidates (gaps and
frames missing from any candidate left out, so all candidates are scored on the same data)
goes to PSIS-LOO (:func:`psis_loo`: what ``arviz.loo`` returns, for all observations at
once). Observations whose Pareto k̂ exceeds 0.7 (PSIS unreliable) are then
refitted exactly: their frame is sampled again with the marker left out
(:mod:`probskin.inference.loo`), as ``arviz.reloo`` does one refit at a time. The corrected
pointwise values go to ``arviz.compare``.

Reading the table: ``elpd`` is the expected log pointwise predictive density (higher is
better), ``elpd_diff`` the difference to the best candidate (≤ 0) and ``dse`` its standard
error; a difference several times its ``dse`` is a real difference. ``n_refit`` counts the
observations refitted exactly; the ``warning`` column names any observations still left with
k̂ > 0.7 (all of them when refitting is off).

References
----------
Vehtari A, Gelman A, Gabry J (2017). Practical Bayesian model evaluation using leave-one-out
cross-validation and WAIC. Stat Comput 27:1413-1432.
Vehtari A, Simpson D, Gelman A, Yao Y, Gabry J (2024). Pareto smoothed importance sampling.
Journal of Machine Learning Research 25(72):1-58.
"""

from __future__ import annotations

import copy
import warnings
from typing import Mapping, Sequence

import numpy as np

from probskin.calibration import Calibration
from probskin.errors import InputError
from probskin.estimation import calibration_list
from probskin.inference import SamplerSettings, check_settings, sample
from probskin.readers.trial import MarkerTrial
from probskin.results.compare import N_BLOCKS, CompareResult, block_dse  # noqa: F401 (re-exported: the type's home)
from probskin.shapes import check_delta
from probskin.storage.names import check_name

#: Pareto k̂ above which a leave-one-out estimate is unreliable (Vehtari et al. 2024); ArviZ
#: lowers it to 1 - 1/log10(S) for S < 2200 draws, and so does this module.
KHAT_THRESHOLD = 0.7


def parse_candidate(text: str) -> tuple[str, tuple[str, ...]]:
    """``"two=extended,flexed"`` -> ``("two", ("extended", "flexed"))``.

    Raises
    ------
    InputError
        If the text is not ``NAME=A[,B[,C,D]]`` with one, two or four postures.
    """
    name, sep, rest = text.partition("=")
    postures = tuple(p.strip() for p in rest.split(",") if p.strip())
    if not sep or not name.strip() or len(postures) not in (1, 2, 4):
        raise InputError(
            f"Expected a candidate as NAME=A, NAME=A,B or NAME=A,B,C,D, got {text!r}; "
            "for example --candidate two=extended,flexed."
        )
    return name.strip(), postures


def _pointwise(post, frames):
    """Log-likelihood of the visible markers of ``frames``, and where each observation sits.

    Returns
    -------
    values : ndarray, shape (chain, draw, n_obs)
    frame_pos, marker : ndarray of int, shape (n_obs,)
        The observation's position on the datatree's ``frame`` dimension and its marker index.
    """
    dt = post.datatree
    pos = np.searchsorted(np.asarray(dt["posterior"]["frame"]), frames)
    ll = np.asarray(dt["log_likelihood"]["markers"])[:, :, pos]
    visible = np.all(np.isfinite(np.asarray(dt["observed_data"]["markers"])[pos]), axis=-1)
    f, m = np.nonzero(visible)
    return ll[:, :, f, m], pos[f], m


def _khat_limit(loo) -> float:
    """The Pareto k̂ above which this LOO's estimates are unreliable (:data:`KHAT_THRESHOLD`, or
    ArviZ's lower sample-size limit)."""
    return min(KHAT_THRESHOLD, loo.good_k)


def _warning(n_high: int, n_obs: int, limit: float = KHAT_THRESHOLD) -> str:
    """The row's warning: how many observations lie above the Pareto k̂ ``limit`` in force."""
    if n_high == 0:
        return ""
    return (f"{n_high} of {n_obs} observations have Pareto k > {limit:.2g}: their leave-one-out "
            "estimates are unreliable, so treat small ELPD differences with caution")


#: Observations smoothed together by :func:`psislw` (bounds its memory: some 16 MB).
PSIS_CHUNK = 500
_PRIOR_BS, _PRIOR_K = 3, 10  # ArviZ's (and loo's) weakly informative prior of the GPD fit


def psislw(ll: np.ndarray, r_eff: float) -> tuple[np.ndarray, np.ndarray]:
    """Pareto-smoothed importance-sampling log weights of leaving each observation out.

    ArviZ's ``psislw`` (the right tail of the ratios 1/p(y_i | θ) fitted by a generalised
    Pareto distribution, Zhang & Stephens' estimate with ArviZ's prior, the tail replaced by
    its quantiles, the weights normalised) step for step, for all observations at once:
    ArviZ takes them one at a time in Python, some 0.7 ms each (2 s for 3,000 observations).
    ``tests/test_compare.py`` checks it against ArviZ's.

    Parameters
    ----------
    ll : ndarray, shape (chain, draw, n)
        Pointwise log-likelihood.
    r_eff : float
        Relative efficiency of the draws (ESS / draws), which sets the tail's length.

    Returns
    -------
    log_weights : ndarray, shape (chain, draw, n)
        Normalised over the draws of each observation.
    khat : ndarray, shape (n,)
        Pareto k̂ of each observation (NaN where the tail is not Pareto-like at all).

    References
    ----------
    Zhang J, Stephens MA (2009). A new and efficient estimation method for the generalized
    Pareto distribution. Technometrics 51:316-325.
    Vehtari A, Simpson D, Gelman A, Yao Y, Gabry J (2024). Pareto smoothed importance
    sampling. Journal of Machine Learning Research 25(72):1-58.
    """
    from scipy.special import logsumexp

    n_chain, n_draw, n = ll.shape
    n_samples = n_chain * n_draw
    ratios = np.moveaxis(-np.asarray(ll, float), -1, 0).reshape(n, n_samples)
    tail = int(np.floor(3 * (n_samples / r_eff) ** 0.5) if n_samples * r_eff > 225 else np.floor(n_samples / 5))
    if tail < 5:
        raise InputError(f"Expected at least 5 draws in the Pareto tail, got {tail} of {n_samples} draws.")
    m_est = 30 + int(tail**0.5)
    grid = 1 - np.sqrt(m_est / (np.arange(1, m_est + 1, dtype=float) - 0.5))
    probs = np.arange(0.5, tail) / tail
    log_weights, khat = np.empty_like(ratios), np.empty(n)
    for start in range(0, n, PSIS_CHUNK):
        lw = ratios[start : start + PSIS_CHUNK].copy()
        lw -= lw.max(axis=1, keepdims=True)
        order = np.argsort(lw, axis=1)
        tail_at = order[:, n_samples - tail :]
        top = np.take_along_axis(lw, tail_at, axis=1)
        cutoff = np.exp(np.take_along_axis(lw, order[:, n_samples - tail - 1 : n_samples - tail], axis=1)[:, 0])
        largest = top.max(axis=1)
        if np.any(np.abs(largest - top.min(axis=1)) < np.finfo(float).tiny):
            raise InputError("Expected the largest importance ratios of every observation to differ, got equal ones.")
        k, sigma = _gpd_fit(np.exp(top) - cutoff[:, None], grid)
        with np.errstate(invalid="ignore", divide="ignore"):
            kk, ss, mu = k[:, None], sigma[:, None], cutoff[:, None]
            quantiles = np.where(kk == 0, mu - ss * np.log1p(-probs), mu + ss * np.expm1(-kk * np.log1p(-probs)) / kk)
            smoothed = np.log(np.where(ss <= 0, np.nan, quantiles))
        smoothed = np.where(smoothed > largest[:, None], largest[:, None], smoothed)
        rows = np.flatnonzero(np.isfinite(k))
        lw[rows[:, None], tail_at[rows]] = smoothed[rows]
        log_weights[start : start + PSIS_CHUNK] = lw - logsumexp(lw, axis=1, keepdims=True)
        khat[start : start + PSIS_CHUNK] = k
    return np.moveaxis(log_weights.reshape(n, n_chain, n_draw), 0, -1), khat


def _gpd_fit(x: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalised Pareto shape k̂ and scale σ of each row of exceedances ``x`` (n, m), sorted
    ascending (Zhang & Stephens 2009, with ArviZ's prior on k): ArviZ's ``_gpdfit`` by rows."""
    from scipy.special import logsumexp

    m = x.shape[1]
    xstar = x[:, int((m / 4 + 0.5) - 1)]  # first quartile
    flat = xstar <= x[:, 0]  # far from a generalised Pareto: no estimate
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        b = grid[None, :] / (_PRIOR_BS * xstar[:, None]) + 1 / x[:, -1:]
        k_b = np.log1p(-b[:, :, None] * x[:, None, :]).mean(axis=2)
        len_scale = m * (np.log(-b / k_b) - k_b - 1)
        w = np.exp(len_scale - logsumexp(len_scale, axis=1, keepdims=True))
        w = np.where(w >= 10 * np.finfo(float).eps, w, 0.0)  # negligible weights dropped
        w /= w.sum(axis=1, keepdims=True)
        b_post = np.sum(np.where(w > 0, b * w, 0.0), axis=1)
        k = np.log1p(-b_post[:, None] * x).mean(axis=1)
        sigma = -k / b_post
        k = (m * k + _PRIOR_K * 0.5) / (m + _PRIOR_K)
    sigma = np.where(np.isnan(k), np.nan, sigma)
    k = np.where(np.isnan(k), np.inf, k)
    return np.where(flat, np.nan, k), np.where(flat, np.nan, sigma)


def _lppd(ll: np.ndarray) -> np.ndarray:
    """Pointwise log predictive density of draws (chain, draw, n): log of the mean likelihood."""
    from scipy.special import logsumexp

    return logsumexp(ll, axis=(0, 1)) - np.log(ll.shape[0] * ll.shape[1])


def psis_loo(trees: Mapping) -> dict:
    """PSIS-LOO of each tree's pointwise log-likelihood: what ``arviz.loo(tree, pointwise=True)``
    returns, computed for all observations at once.

    ArviZ smooths the importance weights and sums them over the draws one observation at a
    time in Python (about 1.3 ms each: 4 s for 3,000 observations). Here the same smoothing
    (:func:`psislw`, at ArviZ's r_eff: the posterior's mean ESS over its draws) and the same
    sums run on all observations together. ``tests/test_compare.py`` checks the result
    against ``arviz.loo``.

    Parameters
    ----------
    trees : Mapping[str, xarray.DataTree]
        Each with ``log_likelihood`` (one variable, dims chain, draw, observation) and
        ``posterior`` groups, as given to ``arviz.loo``.

    Returns
    -------
    dict[str, arviz_stats.ELPDDataLOO]
    """
    import xarray as xr
    from arviz_stats import ELPDDataLOO
    from scipy.special import logsumexp

    out = {}
    for name, tree in trees.items():
        ds = tree["log_likelihood"].to_dataset()
        ll = np.asarray(ds[next(iter(ds.data_vars))].transpose("chain", "draw", ...), float)
        n_samples, n = ll.shape[0] * ll.shape[1], ll.shape[-1]
        ess = tree["posterior"].to_dataset().azstats.ess(method="mean")
        r_eff = float(np.mean(np.concatenate([np.ravel(ess[v]) for v in ess.data_vars]))) / n_samples
        log_weights, khat = psislw(ll, r_eff)
        elpd_i = logsumexp(log_weights + ll, axis=(0, 1))
        obs = {"observation": np.arange(n)}
        elpd_da = xr.DataArray(elpd_i, dims=("observation",), coords=obs)
        p_da = xr.DataArray(_lppd(ll) - elpd_i, dims=("observation",), coords=obs)
        elpd, se, p, _ = elpd_da.azstats.loo_summary(p_da)
        good_k = min(1 - 1 / np.log10(n_samples), 0.7) if n_samples > 1 else 0.7  # as arviz.loo
        out[name] = ELPDDataLOO(
            elpd=elpd, se=se, p=p, n_samples=n_samples, n_data_points=n, scale="log",
            warning=bool(np.any(khat > good_k)), good_k=good_k, elpd_i=elpd_da,
            pareto_k=xr.DataArray(khat, dims=("observation",), coords=obs), approx_posterior=False,
            log_weights=xr.DataArray(np.moveaxis(log_weights, -1, 0), dims=("observation", "chain", "draw"),
                                     coords=obs),
        )
    return out


def _with_refits(loo, lpd, index, elpd_refit):
    """``loo`` with exact refit values at ``index``, updated as ``arviz.reloo`` does.

    The refitted observations' Pareto k is set to 0 (no importance sampling is left) and
    their p_loo to lpd − elpd; elpd, its SE and p_loo are recomputed from the pointwise values.
    """
    out = copy.deepcopy(loo)
    elpd_i = np.asarray(loo.elpd_i, float).copy()
    khat = np.asarray(loo.pareto_k, float).copy()
    elpd_i[index] = elpd_refit
    khat[index] = 0.0
    out.elpd_i = loo.elpd_i.copy(data=elpd_i)
    out.pareto_k = loo.pareto_k.copy(data=khat)
    out.p_loo_i = loo.elpd_i.copy(data=lpd - elpd_i)
    n = elpd_i.size
    out.elpd = float(elpd_i.sum())
    out.se = float(np.sqrt(n * np.var(elpd_i, ddof=1)))
    out.p = float(np.sum(lpd - elpd_i))
    out.warning = bool(np.any(khat > out.good_k))
    return out


def compare(
    trial: MarkerTrial,
    candidates: Mapping[str, Sequence[Calibration]],
    settings: SamplerSettings = SamplerSettings(),
    ci: float = 0.9,
    progress: bool = False,
    refit: bool = True,
    deltas: Mapping[str, str | None] | None = None,
) -> CompareResult:
    """Sample every candidate and compare them by PSIS-LOO, refitting where PSIS fails.

    Parameters
    ----------
    trial : MarkerTrial
    candidates : Mapping[str, sequence of Calibration]
        Name -> postures (1, 2 or 4). At least two candidates. Names are ASCII letters,
        digits, ``_`` and ``-`` (:func:`probskin.storage.names.check_name`): each becomes a folder of
        :meth:`CompareResult.save`.
    settings : SamplerSettings
    ci : float
    progress : bool
        A progress bar per candidate.
    refit : bool
        Replace the PSIS estimate of every observation with Pareto k > 0.7 by its exact
        leave-one-out value (:func:`probskin.inference.loo.refit_left_out`). Without it,
        those observations stay as PSIS estimates and the table warns about them.
    deltas : Mapping[str, str or None], optional
        Driving angle of a two-posture candidate (as ``delta`` of
        :func:`~probskin.inference.sample`); candidates not named use the default.

    Returns
    -------
    CompareResult

    Raises
    ------
    InputError
        Before any sampling, on fewer than two candidates, a name that is not safe as a folder
        name, calibrations that are not a sequence of Calibration, or ``deltas`` naming a
        candidate that does not exist, an angle that is not a knee angle, or any delta for a
        four-posture candidate; then as
        :func:`~probskin.inference.sample`.
    """
    from arviz_base import from_dict
    from arviz_stats import compare as arviz_compare

    from probskin.inference.loo import refit_left_out

    check_settings(settings)
    if not isinstance(candidates, Mapping):
        raise InputError(f"Expected candidates as a mapping of name to calibrations, got a "
                         f"{type(candidates).__name__}; pass e.g. {{'two': [extended, flexed], 'four': [...]}}.")
    if len(candidates) < 2:
        raise InputError(f"Expected at least two candidates to compare, got {len(candidates)}.")
    for name in candidates:  # each becomes a folder of CompareResult.save and a figure label
        check_name(name, "candidate names", "rename the candidate")
    candidates = {name: calibration_list(cals, f"the calibrations of candidate {name!r}")
                  for name, cals in candidates.items()}
    deltas = dict(deltas or {})
    for name, delta in deltas.items():  # checked before any candidate is sampled
        if name not in candidates:
            raise InputError(f"Expected deltas for the candidates {', '.join(map(repr, candidates))}, got {name!r}; "
                             "name a candidate.")
        check_delta(delta, f"the delta of candidate {name!r}", len(candidates[name]))
    posteriors = {}
    for name, cals in candidates.items():
        if progress:
            print(f"candidate {name}: {', '.join(c.name for c in cals)}", flush=True)
        posteriors[name] = sample(trial, cals, settings, ci=ci, delta=deltas.get(name), progress=progress)
    frames = None
    for post in posteriors.values():
        f = np.asarray(post.datatree["posterior"]["frame"]) if post.datatree is not None else np.zeros(0, int)
        frames = f if frames is None else np.intersect1d(frames, f)
    if frames.size == 0:
        raise InputError("Expected frames sampled by every candidate, got none; check the trial's gaps.")
    observations, trees = {}, {}
    for name, post in posteriors.items():
        ll, frame_pos, marker = _pointwise(post, frames)
        observations[name] = (ll, frame_pos, marker)
        trees[name] = from_dict(
            {"log_likelihood": {"markers": ll}, "observed_data": {"markers": np.zeros(ll.shape[-1])},
             "posterior": {"lp": np.asarray(post.datatree["sample_stats"]["lp"])[:, :, np.unique(frame_pos)].sum(-1)}},
            dims={"markers": ["observation"]},
        )
    plain = psis_loo(trees)
    loos, refits, pointwise = {}, {}, {}
    for name, post in posteriors.items():
        ll, frame_pos, marker = observations[name]
        loo = plain[name]
        high = np.flatnonzero(np.asarray(loo.pareto_k) > _khat_limit(loo))
        done = np.zeros(0, int)
        if refit and high.size:
            if progress:
                print(f"candidate {name}: refitting {high.size} observations with Pareto k > {_khat_limit(loo):.2g}",
                      flush=True)
            elpd_refit, _ = refit_left_out(post.datatree, candidates[name], frame_pos[high], marker[high], settings,
                                           delta=deltas.get(name), progress=progress)
            ok = np.isfinite(elpd_refit)
            done = high[ok]
            loo = _with_refits(loo, _lppd(ll), done, elpd_refit[ok])
        loos[name], refits[name] = loo, done.size
        if not pointwise:
            labels = np.asarray(post.datatree["observed_data"]["marker"])
            pointwise = {"frame": np.asarray(post.datatree["posterior"]["frame"])[frame_pos], "marker": labels[marker]}
        pointwise[name] = np.asarray(loo.elpd_i, float)
    n_obs = next(iter(loos.values())).n_data_points
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Estimated shape parameter of Pareto", category=UserWarning)
        table = arviz_compare(loos, round_to="none")
    rows = []
    for name in table.index:
        khat = np.asarray(loos[name].pareto_k)
        n_high = int(np.sum(khat > _khat_limit(loos[name])))
        rows.append({
            "candidate": str(name),
            "elpd": float(table.loc[name, "elpd"]),
            "se": float(table.loc[name, "se"]),
            "elpd_diff": float(table.loc[name, "elpd_diff"]),
            "dse": float(table.loc[name, "dse"]),
            "p_loo": float(table.loc[name, "p"]),
            "warning": _warning(n_high, n_obs, _khat_limit(loos[name])),
            "n_high_khat": n_high,
            "n_refit": int(refits[name]),
            "dse_blocks": 0.0 if name == table.index[0] else block_dse(pointwise, str(table.index[0]), str(name)),
            "postures": [c.name for c in candidates[name]],
        })
    # every candidate's inputs (their calibrations differ), one record; versions, seed and
    # options are the winner's (the candidates share them unless a candidate's shape sets its own)
    best = dict(posteriors[rows[0]["candidate"]].provenance)
    inputs = {}
    for post in posteriors.values():
        inputs.update(post.provenance.get("inputs", {}))
    provenance = {**best, "inputs": inputs,
                  "candidates": {name: [c.name for c in cals] for name, cals in candidates.items()}}
    return CompareResult(table=rows, posteriors=posteriors, n_observations=int(n_obs), frames=frames,
                         pointwise=pointwise,
                         provenance=provenance)
