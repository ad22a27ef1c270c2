"""Run one emcee ``EnsembleSampler`` over many independent per-frame posteriors.

The generic engine behind :func:`probskin.inference.sample`: it knows nothing about knees.
Give it a vectorised per-frame log density, a centre and a Cholesky scale per frame; it
starts the walkers in that ball, burns in, and extends the run until the chain is at least
``min_tau_multiple`` integrated autocorrelation times long for every frame (or a cap).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable

import emcee
import numpy as np

from probskin.inference.moves import FrameDEMove, FrameIndependenceMove


class SamplingWarning(UserWarning):
    """The sampler stopped at its step cap before the chains were long enough."""


@dataclass(frozen=True)
class FrameChains:
    """Thinned post-burn-in chains of every frame.

    Attributes
    ----------
    samples : ndarray, shape (n_walkers, n_draws, n_frames, d)
        Walkers are ArviZ's chains, thinned steps its draws.
    log_prob : ndarray, shape (n_walkers, n_draws, n_frames)
    aux : ndarray, shape (n_walkers, n_draws, n_frames, k)
        The derived quantities returned with the log density.
    tau : ndarray, shape (n_frames,)
        Largest integrated autocorrelation time of the frame's derived quantities (its
        parameters when there are none), in steps.
    acceptance : ndarray, shape (n_frames,)
        Fraction of proposals accepted, all moves together.
    n_steps : int
        Production steps (before thinning).
    thin : int
    reached : ndarray of bool, shape (n_frames,)
        Whether the chain reached ``min_tau_multiple`` autocorrelation times.
    """

    samples: np.ndarray
    log_prob: np.ndarray
    aux: np.ndarray
    tau: np.ndarray
    acceptance: np.ndarray
    n_steps: int
    thin: int
    reached: np.ndarray


def _frame_tau(chain: np.ndarray) -> np.ndarray:
    """Per-frame integrated autocorrelation time: chain (steps, walkers, F, d) -> (F,)."""
    steps, walkers, n_frames, d = chain.shape
    taus = emcee.autocorr.integrated_time(
        chain.reshape(steps, walkers, n_frames * d), quiet=True, tol=0
    ).reshape(n_frames, d)
    return taus.max(axis=1)


def sample_frames(
    log_prob_frames: Callable[[np.ndarray], np.ndarray],
    center: np.ndarray,
    chol: np.ndarray,
    seed: int,
    n_walkers: int | None = None,
    thin: int = 2,
    burn: int = 60,
    block: int = 100,
    min_tau_multiple: float = 50.0,
    max_steps: int = 6000,
    independence_weight: float = 0.8,
    independence_scale: float = 1.2,
    progress: bool = False,
) -> FrameChains:
    """Sample every frame's posterior with one ensemble sampler.

    Parameters
    ----------
    log_prob_frames : callable
        ``theta (n_walkers, n_frames, d) -> (log density (n_walkers, n_frames), derived
        (n_walkers, n_frames, k))``; -inf allowed. The chain's length is judged on the derived
        quantities (e.g. the knee angles), or on θ when k = 0.
    center : ndarray, shape (n_frames, d)
        Starting centre (the MAP) and the independence proposal's location.
    chol : ndarray, shape (n_frames, d, d)
        Lower Cholesky factor of the Laplace covariance.
    seed : int
        Seeds the walkers' start and emcee's random state: same seed, same chains.
    n_walkers : int, optional
        Default ``max(12, d + 2)`` rounded up to even (the independence move needs no
        ensemble; the DE move needs a few walkers per half).
    thin : int
        Keep every ``thin``-th step.
    burn : int
        Steps discarded before the chains are kept.
    block : int
        Steps run between convergence checks.
    min_tau_multiple : float
        Stop when the kept chain is at least this many autocorrelation times long.
    max_steps : int
        Cap on production steps; reaching it warns with :class:`SamplingWarning`.
    independence_weight : float
        Probability of the Laplace independence move at each step (the rest is DE).
    independence_scale : float
        The independence proposal's scale relative to the Laplace covariance's; a little
        above 1 keeps its tails wider than the posterior's.
    progress : bool
        emcee's progress bar per block.

    Returns
    -------
    FrameChains
    """
    center = np.asarray(center, float)
    n_frames, d = center.shape
    if n_walkers is None:
        n_walkers = max(12, d + 2)
    n_walkers += n_walkers % 2
    rng = np.random.default_rng(seed)
    indep = FrameIndependenceMove(center, independence_scale * chol)
    de = FrameDEMove(n_frames, d)
    start = center + np.einsum("fij,wfj->wfi", chol, rng.normal(size=(n_walkers, n_frames, d)))
    k = log_prob_frames(start[:1])[1].shape[-1]
    indep.n_aux = de.n_aux = k

    def log_prob(coords):
        lp, aux = log_prob_frames(coords.reshape(coords.shape[0], n_frames, d))
        blobs = np.concatenate([lp[..., None], aux], axis=-1).reshape(coords.shape[0], -1)
        return np.column_stack([lp.sum(axis=1), blobs])

    sampler = emcee.EnsembleSampler(
        n_walkers, n_frames * d, log_prob, vectorize=True,
        moves=[(indep, independence_weight), (de, 1.0 - independence_weight)],
    )
    state = emcee.State(
        start.reshape(n_walkers, -1),
        random_state=np.random.RandomState(rng.integers(2**31)).get_state(),
    )
    state = sampler.run_mcmc(state, burn, progress=progress, skip_initial_state_check=True)
    sampler.reset()
    for move in (indep, de):
        move.reset_counts()
    n_steps = 0
    while True:
        state = sampler.run_mcmc(state, block, thin_by=thin, progress=progress, skip_initial_state_check=True)
        n_steps += block * thin
        chain = sampler.get_chain().reshape(-1, n_walkers, n_frames, d)
        blobs = sampler.get_blobs().reshape(-1, n_walkers, n_frames, 1 + k)
        tau = _frame_tau(blobs[..., 1:] if k else chain) * thin
        reached = n_steps >= min_tau_multiple * tau
        if reached.all() or n_steps >= max_steps:
            break
    if not reached.all():
        warnings.warn(
            f"Sampling stopped at {n_steps} steps before {int((~reached).sum())} of {n_frames} frames reached "
            f"{min_tau_multiple:.0f} autocorrelation times (largest tau {tau.max():.0f} steps); "
            "their diagnostics say so.",
            SamplingWarning,
            stacklevel=2,
        )
    acceptance = (indep.accepted + de.accepted) / np.maximum(indep.proposed + de.proposed, 1)
    return FrameChains(
        samples=chain.transpose(1, 0, 2, 3),
        log_prob=blobs[..., 0].transpose(1, 0, 2),
        aux=blobs[..., 1:].transpose(1, 0, 2, 3),
        tau=tau,
        acceptance=acceptance,
        n_steps=n_steps,
        thin=thin,
        reached=reached,
    )
