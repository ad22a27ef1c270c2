"""Run one emcee ``EnsembleSampler`` over many independent per-frame posteriors.

The generic engine behind :func:`probskin.inference.sample`: it knows nothing about knees.
Give it a vectorised per-frame log density, a centre and a Cholesky scale per frame; it
starts the walkers in that ball, burns in, and extends the run until, on the draws it will
keep, every frame's derived quantities reach a target bulk and tail effective sample size
with R-hat below a limit (or a step cap).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import warnings
from dataclasses import dataclass
from collections.abc import Callable, Iterator

import emcee
import numpy as np

from probskin.inference.convergence import ess_bulk, ess_tail, integrated_time, rhat
from probskin.inference.moves import FrameDEMove, FrameIndependenceMove


class SamplingWarning(UserWarning):
    """The sampler stopped at its step cap before every frame reached its target ESS."""


@dataclass(frozen=True)
class FrameChains:
    """The kept post-burn-in draws of every frame, with their convergence diagnostics.

    Attributes
    ----------
    samples : ndarray, shape (n_walkers, n_draws, n_frames, d)
        Walkers are ArviZ's chains, kept steps (evenly spaced over the run) its draws.
    log_prob : ndarray, shape (n_walkers, n_draws, n_frames)
    aux : ndarray, shape (n_walkers, n_draws, n_frames, k)
        The derived quantities returned with the log density.
    ess_bulk, ess_tail, rhat : ndarray, shape (n_frames, k)
        Of the kept draws of each derived quantity (of θ when k = 0), as ArviZ computes them
        (:mod:`.convergence`).
    tau : ndarray, shape (n_frames,)
        Largest integrated autocorrelation time of the frame's derived quantities (its
        parameters when there are none), in steps.
    acceptance : ndarray, shape (n_frames,)
        Fraction of proposals accepted, all moves together.
    n_steps : int
        Production steps.
    thin : int
        Steps between kept draws (on average).
    reached : ndarray of bool, shape (n_frames,)
        Whether the frame reached the target ESS and R-hat.
    """

    samples: np.ndarray
    log_prob: np.ndarray
    aux: np.ndarray
    ess_bulk: np.ndarray
    ess_tail: np.ndarray
    rhat: np.ndarray
    tau: np.ndarray
    acceptance: np.ndarray
    n_steps: int
    thin: float
    reached: np.ndarray


def _frame_tau(chain: np.ndarray) -> np.ndarray:
    """Per-frame integrated autocorrelation time: chain (steps, walkers, F, d) -> (F,)."""
    return integrated_time(chain).max(axis=-1)


@contextlib.contextmanager
def _interrupt_between_steps() -> Iterator[Callable[[], bool]]:
    """Hold Ctrl-C until the current step is done, so it never lands inside the density.

    emcee wraps the log density in a handler that prints a traceback for *any* exception
    before re-raising it, so a ``KeyboardInterrupt`` raised mid-evaluation reaches the user
    as a page of emcee output. While this context is active, SIGINT only sets a flag that
    the step loop checks (and turns into ``KeyboardInterrupt`` between steps, or on leaving
    the context when it came after the last one). It does
    nothing outside the main thread or where SIGINT is not Python's default handler (pool
    workers ignore it).

    Yields
    ------
    callable
        ``() -> bool``: whether SIGINT arrived.
    """
    hit = []
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield lambda: False
        return
    previous = signal.signal(signal.SIGINT, lambda *_: hit.append(True))
    try:
        yield lambda: bool(hit)
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:  # arrived after the last step
        raise KeyboardInterrupt


def _run(sampler: emcee.EnsembleSampler, state, steps: int, interrupted: Callable[[], bool], **kwargs):
    """``sampler.run_mcmc(state, steps, **kwargs)``, raising ``KeyboardInterrupt`` between steps."""
    last = state
    for last in sampler.sample(state, iterations=steps, skip_initial_state_check=True, **kwargs):
        if interrupted():
            raise KeyboardInterrupt
    return last


def walker_count(d: int, requested: int | None = None) -> int:
    """Walkers per frame: ``requested`` or ``max(12, d + 2)``, rounded up to even (the
    independence move needs no ensemble; the DE move needs a few walkers per half)."""
    walkers = max(12, d + 2) if requested is None else int(requested)
    return walkers + walkers % 2


def sample_frames(
    log_prob_frames: Callable[[np.ndarray], np.ndarray],
    center: np.ndarray,
    chol: np.ndarray,
    seed: int,
    n_walkers: int | None = None,
    draws: int = 42,
    target_ess_bulk: float = 400.0,
    target_ess_tail: float = 200.0,
    max_rhat: float = 1.05,
    thin: int = 2,
    burn: int = 60,
    block: int = 50,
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
    draws : int
        Draws kept per walker, evenly spaced over the run: the output's size.
    target_ess_bulk, target_ess_tail : float
        Stop when, on the kept draws, every frame's derived quantities have at least this
        bulk and tail ESS (Vehtari et al. 2021) …
    max_rhat : float
        … and rank-normalised R-hat below this.
    thin : int
        emcee stores every ``thin``-th step; the kept draws are chosen among those.
    burn : int
        Steps discarded before the chains are kept.
    block : int
        Stored steps between convergence checks.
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
    n_walkers = walker_count(d, n_walkers)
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
    with _interrupt_between_steps() as interrupted:
        state = emcee.State(
            start.reshape(n_walkers, -1),
            random_state=np.random.RandomState(rng.integers(2**31)).get_state(),
        )
        state = _run(sampler, state, burn, interrupted, progress=progress)
        sampler.reset()
        for move in (indep, de):
            move.reset_counts()
        n_steps = 0
        # at least ``draws`` stored steps before the first check, so every run keeps as many
        state = _run(sampler, state, max(draws, block), interrupted, thin_by=thin, progress=progress)
        n_steps += max(draws, block) * thin
        while True:
            stored = sampler.iteration
            keep = np.unique(np.linspace(0, stored - 1, draws).round().astype(int))
            chain = sampler.get_chain()[keep].reshape(-1, n_walkers, n_frames, d)
            blobs = sampler.get_blobs()[keep].reshape(-1, n_walkers, n_frames, 1 + k)
            watched = (blobs[..., 1:] if k else chain).transpose(1, 0, 2, 3)  # (W, draws, F, k)
            bulk, tail, rh = ess_bulk(watched), ess_tail(watched), rhat(watched)
            reached = ((bulk.min(axis=-1) >= target_ess_bulk) & (tail.min(axis=-1) >= target_ess_tail)
                       & (rh.max(axis=-1) < max_rhat))
            if reached.all() or n_steps >= max_steps:
                break
            state = _run(sampler, state, block, interrupted, thin_by=thin, progress=progress)
            n_steps += block * thin
    if not reached.all():
        warnings.warn(
            f"Sampling stopped at {n_steps} steps before {int((~reached).sum())} of {n_frames} frames reached "
            f"a bulk ESS of {target_ess_bulk:.0f}, a tail ESS of {target_ess_tail:.0f} and R-hat below {max_rhat} "
            "on the kept draws; their diagnostics say so.",
            SamplingWarning,
            stacklevel=2,
        )
    all_steps = sampler.get_blobs().reshape(-1, n_walkers, n_frames, 1 + k)
    tau = _frame_tau(all_steps[..., 1:] if k else sampler.get_chain().reshape(-1, n_walkers, n_frames, d)) * thin
    acceptance = (indep.accepted + de.accepted) / np.maximum(indep.proposed + de.proposed, 1)
    return FrameChains(
        samples=chain.transpose(1, 0, 2, 3),
        log_prob=blobs[..., 0].transpose(1, 0, 2),
        aux=blobs[..., 1:].transpose(1, 0, 2, 3),
        ess_bulk=bulk,
        ess_tail=tail,
        rhat=rh,
        tau=tau,
        acceptance=acceptance,
        n_steps=n_steps,
        thin=n_steps / keep.size,
        reached=reached,
    )
