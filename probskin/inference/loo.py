"""Exact leave-one-out predictive densities of marker observations, by refitting their frame.

PSIS-LOO (``arviz.loo``) reuses the full-data draws; it fails (Pareto k̂ > 0.7) for an
observation that moves its frame's posterior a lot, which is common here: a frame has about
ten parameters and ten markers. The posterior factorises over frames, so leaving out
marker m of frame t changes frame t's posterior only. The exact leave-one-out density

    p(y_tm | y_-tm) = ∫ p(y_tm | θ_t) p(θ_t | y_t,-m) dθ_t

is therefore one small refit: frame t with marker m hidden (a gap), sampled by the same
per-frame ensemble sampler as :func:`probskin.inference.sample`, and the left-out marker
scored on those draws. All refits of a trial are sampled together, as pseudo-frames in
blocks. This is ArviZ's ``reloo`` (exact refits where k̂ is high) done in one vectorised run
instead of one model run per observation.

The noise σ_k and the chart references are those of the full-data posterior: σ_k is a
plug-in estimate from the whole trial and does not change when one of some 3000 markers is
left out.

References
----------
Vehtari A, Gelman A, Gabry J (2017). Practical Bayesian model evaluation using leave-one-out
cross-validation and WAIC. Stat Comput 27:1413-1432.
"""

from __future__ import annotations

import warnings
from typing import Sequence

import numpy as np
from scipy.special import logsumexp

from probskin.calibration.static import Calibration
from probskin.errors import InputError
from probskin.estimation.problem import frame_parameters, set_visibility
from probskin.inference.ensemble import SamplingWarning, sample_frames
from probskin.inference.posterior import FramePosterior, laplace_fit, model_constants, prepare_model
from probskin.inference.settings import chain_options
from probskin.pool import ordered_map
from probskin.shapes import ShapeModel

__all__ = ["refit_left_out", "posterior_theta", "posterior_frame_parameters"]

#: Offset of the refits' seeds from the sampler's, so refits never reuse a block's stream.
_SEED_STREAM = 7919
#: Draws and bulk ESS of a refit: log p(y_i | y_-i) from 200 effective draws has a Monte Carlo
#: SD of about 0.07 × (the left-out marker's likelihood's coefficient of variation), far below
#: the SE of an ELPD difference summed over thousands of observations. (200 draws missed the
#: brute-force refit value by 0.12 nats.)
REFIT_DRAWS = 400
REFIT_ESS_BULK = 200.0
#: Refits per independent sampler (one seed each; the result depends on it, not on ``jobs``).
#: A refit is one small frame that usually stops at its first check, so more of them share
#: each step's fixed cost than frames share a block of :func:`~probskin.inference.sample`.
REFIT_BLOCK = 200


def posterior_theta(datatree) -> np.ndarray:
    """The sampled per-frame parameters θ = (a_thigh, t_thigh, a_shank[, λ]) of a posterior.

    Parameters
    ----------
    datatree : xarray.DataTree
        ``PosteriorResult.datatree``.

    Returns
    -------
    ndarray, shape (n_chain, n_draw, n_frames, d)
        Rotations in the chart about the MAP (rad), translation in m.
    """
    post = datatree["posterior"]
    parts = [np.asarray(post[name]) for name in ("thigh_rotation", "thigh_translation", "shank_rotation")]
    if "lambda" in post:
        parts.append(np.asarray(post["lambda"]))
    return np.concatenate(parts, axis=-1)


def posterior_frame_parameters(datatree) -> np.ndarray:
    """The per-frame parameters (observed markers, visibility, noise weights, the MAP charts) of
    a saved posterior: its draws of :func:`posterior_theta` are coordinates in these charts.

    Returns
    -------
    ndarray, shape (n_frames, n_frame_param)
    """
    observed = np.asarray(datatree["observed_data"]["markers"])
    const = datatree["constant_data"]
    weights = np.asarray(const["weights"])
    return frame_parameters(observed, weights, np.asarray(const["R_map_thigh"]), np.asarray(const["R_map_shank"]))


def _refit_block(task):
    layout, likelihood, pf, ps, x0, marker, seed, sampler_kw = task
    post = laplace_fit(layout, likelihood, set_visibility(pf, layout, marker, False), ps, x0)
    with warnings.catch_warnings():
        # a refit that stops at the step cap is reported through ``reached``
        warnings.simplefilter("ignore", SamplingWarning)
        chains = sample_frames(post.log_prob, post.center, post.chol, seed=seed, **sampler_kw)
    # score the left-out marker in the refit's own charts
    scorer = FramePosterior(layout=layout, likelihood=likelihood, pf=set_visibility(post.pf, layout, marker, True),
                            ps=ps, center=post.center, chol=post.chol)
    ll = scorer.evaluate(chains.samples, outputs=("loglik",))["loglik"]
    picked = ll[:, :, np.arange(marker.size), marker].reshape(-1, marker.size)
    return logsumexp(picked, axis=0) - np.log(picked.shape[0]), chains.reached


def refit_left_out(
    datatree,
    calibrations: Sequence[Calibration],
    frame_index: np.ndarray,
    marker_index: np.ndarray,
    settings,
    delta: str | None = None,
    progress: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact leave-one-out log predictive density of chosen marker observations.

    Parameters
    ----------
    datatree : xarray.DataTree
        The full-data posterior (``PosteriorResult.datatree``) of the trial.
    calibrations : sequence of Calibration
        The postures that posterior was sampled with (1, 2 or 4).
    frame_index, marker_index : ndarray of int, shape (n,)
        Observation i is marker ``marker_index[i]`` (thigh-then-shank cluster order, the
        datatree's ``marker`` coordinate) of sampled frame ``frame_index[i]`` (position on
        the datatree's ``frame`` dimension). The marker must be visible in that frame.
    settings : SamplerSettings
        As used for the full-data posterior (τ, likelihood, walkers, chain length, seed, jobs);
        the refits are sampled :data:`REFIT_BLOCK` at a time.
    delta : str, optional
        Driving angle of a two-posture model, as given to :func:`~probskin.inference.sample`.
    progress : bool
        A progress bar over the refits.

    Returns
    -------
    elpd : ndarray, shape (n,)
        log p(y_i | y_-i), nats; NaN where leaving the marker out would leave its segment with
        fewer than three markers (its pose is then not determined, and no refit is run).
    reached : ndarray of bool, shape (n,)
        Whether the refit's chain reached its target bulk ESS (:data:`REFIT_ESS_BULK`; False
        where no refit was run).

    Raises
    ------
    InputError
        If an index is out of range or names a gap.
    """
    frame_index = np.asarray(frame_index, int)
    marker_index = np.asarray(marker_index, int)
    if frame_index.shape != marker_index.shape or frame_index.ndim != 1:
        raise InputError("Expected frame_index and marker_index as two 1-D arrays of the same length.")
    observed = np.asarray(datatree["observed_data"]["markers"])
    n_frames, n_markers, _ = observed.shape
    if frame_index.size and (frame_index.min() < 0 or frame_index.max() >= n_frames
                             or marker_index.min() < 0 or marker_index.max() >= n_markers):
        raise InputError(f"Expected observations within {n_frames} frames and {n_markers} markers.")
    if not np.all(np.isfinite(observed[frame_index, marker_index])):
        raise InputError("Expected every left-out observation to be a visible marker, got a gap.")
    shape = ShapeModel.from_calibrations(list(calibrations), delta=delta)
    layout, ps = model_constants(shape, settings.tau, settings.nu)
    elpd = np.full(frame_index.size, np.nan)
    reached = np.zeros(frame_index.size, bool)
    visible = np.all(np.isfinite(observed), axis=-1)
    in_thigh = marker_index < layout.n_thigh
    left = np.where(in_thigh, visible[frame_index, : layout.n_thigh].sum(1),
                    visible[frame_index, layout.n_thigh :].sum(1)) - 1
    todo = np.flatnonzero(left >= 3)
    if todo.size == 0:
        return elpd, reached
    frame_index, marker_index = frame_index[todo], marker_index[todo]
    pf = posterior_frame_parameters(datatree)
    # start each refit at its frame's full-data posterior median (close to the left-out MAP)
    x0 = np.median(posterior_theta(datatree), axis=(0, 1))
    # a refit estimates one expectation (the left-out marker's mean likelihood), not a band's
    # tails: REFIT_DRAWS draws and a bulk-ESS target of REFIT_ESS_BULK suffice
    sampler_kw = chain_options(settings, layout.n_x)
    # (R-hat from so few draws per walker is too noisy to wait for over hundreds of refits).
    # Half the draws effective need no thinning: with the independence move accepting some
    # 80 %, consecutive steps are nearly independent, so every step is kept and the first
    # check comes after REFIT_DRAWS / walkers steps
    sampler_kw.update(draws=-(-min(settings.draws, REFIT_DRAWS) // sampler_kw["n_walkers"]),
                      target_ess_bulk=min(settings.target_ess_bulk, REFIT_ESS_BULK), target_ess_tail=0.0,
                      max_rhat=np.inf, thin=1)
    size = REFIT_BLOCK
    chunks = [np.arange(i, min(i + size, frame_index.size)) for i in range(0, frame_index.size, size)]
    seeds = np.random.SeedSequence([settings.seed, _SEED_STREAM]).generate_state(len(chunks))
    tasks = [(layout, settings.likelihood, pf[frame_index[c]], ps, x0[frame_index[c]], marker_index[c], int(s),
              sampler_kw) for c, s in zip(chunks, seeds)]
    from tqdm import tqdm

    prepare_model(layout, settings.likelihood)  # before the workers fork: they inherit it
    parts = []
    with tqdm(total=frame_index.size, desc="refits", unit="refit", disable=not progress) as bar:
        for chunk, part in zip(chunks, ordered_map(_refit_block, tasks, settings.jobs)):
            parts.append(part)
            bar.update(chunk.size)
    elpd[todo] = np.concatenate([p[0] for p in parts])
    reached[todo] = np.concatenate([p[1] for p in parts])
    return elpd, reached
