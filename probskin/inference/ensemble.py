"""Run one emcee ``EnsembleSampler`` over many independent per-frame posteriors.

The generic engine behind :func:`probskin.inference.sample`: it knows nothing about knees.
Give it a vectorised per-frame log density, a centre and a Cholesky scale per frame; it
starts the walkers in that ball, burns in, and extends the run until, on the draws it will
keep, every frame's derived quantities reach a target bulk and tail effective sample size
with R-hat below a limit (or a step cap). Each frame stops as soon as it has: the frames
still running go on alone, so one slow frame does not keep the others sampling.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import emcee
import numpy as np

from probskin.inference.convergence import ess_bulk, ess_tail, integrated_time, rhat
from probskin.inference.moves import INDEPENDENCE_NU, FrameDEMove, FrameIndependenceMove
from probskin.pool import held_interrupt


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
        (:mod:`.convergence`); the tail ESS is NaN when its target is 0, R-hat when its limit
        is ∞ (neither is then computed).
    tau : ndarray, shape (n_frames,)
        Largest integrated autocorrelation time of the frame's derived quantities (its
        parameters when there are none), in steps.
    acceptance : ndarray, shape (n_frames,)
        Fraction of proposals accepted, all moves together.
    n_steps : ndarray of int, shape (n_frames,)
        Production steps of each frame (a frame stops once it reaches its target).
    thin : ndarray, shape (n_frames,)
        Steps between kept draws of each frame (on average).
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
    n_steps: np.ndarray
    thin: np.ndarray
    reached: np.ndarray


def _diagnostics(watched: np.ndarray, tail: bool, r_hat: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bulk ESS, tail ESS and R-hat of (W, draws, F, k) draws, each (F, k); the tail ESS and
    R-hat are NaN where they are not wanted (a target of 0, a limit of ∞)."""
    nan = np.full(watched.shape[2:], np.nan)
    return ess_bulk(watched), ess_tail(watched) if tail else nan, rhat(watched) if r_hat else nan


def _frame_tau(chain: np.ndarray) -> np.ndarray:
    """Per-frame integrated autocorrelation time: chain (steps, walkers, F, d) -> (F,)."""
    return integrated_time(chain).max(axis=-1)


def _run(sampler: emcee.EnsembleSampler, state, iterations: int, interrupted: Callable[[], bool], thin: int = 1,
         store: bool = False, progress: bool = False):
    """Advance ``state`` by ``iterations × thin`` steps, raising ``KeyboardInterrupt`` between
    steps (emcee prints a traceback for any exception raised inside the density, so Ctrl-C is
    held as a flag, :func:`~probskin.pool.held_interrupt`, and turned into an
    interrupt here); returns the last state and, with ``store``, the coordinates and blobs of every
    ``thin``-th step, each (iterations, n_walkers, ...)."""
    chain, blobs = [], []
    last = state
    for last in sampler.sample(state, iterations=iterations, thin_by=thin, store=False,
                               skip_initial_state_check=True, progress=progress):
        if interrupted():
            raise KeyboardInterrupt
        if store:
            chain.append(last.coords.copy())
            blobs.append(np.array(last.blobs, float))
    if not store:
        return last, None, None
    return last, np.stack(chain), np.stack(blobs)


def walker_count(d: int, requested: int | None = None) -> int:
    """Walkers per frame: ``requested`` or ``max(12, d + 2)``, rounded up to even (the
    independence move needs no ensemble; the DE move needs a few walkers per half)."""
    walkers = max(12, d + 2) if requested is None else int(requested)
    return walkers + walkers % 2


class _Ensemble:
    """One emcee sampler over the frames still being sampled, with its two per-frame moves.

    Frames leave as they reach their target; the sampler is then rebuilt over the others
    (:meth:`without`), so a finished frame costs nothing more. The moves' random numbers come
    from one generator shared by every rebuild, so the chains depend only on the seed.
    """

    def __init__(self, log_prob_frames, center, chol, frames, n_walkers, n_aux, weight, nu, random):
        self.frames = frames
        self.d = center.shape[1]
        n = frames.size
        self.indep = FrameIndependenceMove(center[frames], chol[frames], nu=nu, random=random)
        self.de = FrameDEMove(n, self.d, random=random)
        self.indep.n_aux = self.de.n_aux = n_aux
        # the same ensemble over a subset of the frames (:meth:`without`)
        self._over = lambda subset: _Ensemble(log_prob_frames, center, chol, subset, n_walkers, n_aux, weight, nu,
                                              random)

        def log_prob(coords):
            lp, aux = log_prob_frames(coords.reshape(coords.shape[0], n, self.d), frames)
            blobs = np.concatenate([lp[..., None], aux], axis=-1).reshape(coords.shape[0], -1)
            return np.column_stack([lp.sum(axis=1), blobs])

        moves = [(self.indep, weight), (self.de, 1.0 - weight)] if weight < 1.0 else [self.indep]
        moves = [self.de] if weight <= 0.0 else moves
        self.sampler = emcee.EnsembleSampler(n_walkers, n * self.d, log_prob, vectorize=True, moves=moves)

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Proposals accepted and made per frame since this ensemble was built."""
        return self.indep.accepted + self.de.accepted, self.indep.proposed + self.de.proposed

    def without(self, done: np.ndarray, state) -> tuple[_Ensemble, emcee.State]:
        """The ensemble over the frames not ``done`` (mask over :attr:`frames`), and its state."""
        keep = ~done
        nw = state.coords.shape[0]
        coords = state.coords.reshape(nw, self.frames.size, self.d)[:, keep].reshape(nw, -1)
        blobs = np.asarray(state.blobs, float).reshape(nw, self.frames.size, -1)[:, keep]
        sub = self._over(self.frames[keep])
        new = emcee.State(coords, log_prob=blobs[..., 0].sum(axis=1), blobs=blobs.reshape(nw, -1),
                          random_state=state.random_state)
        return sub, new


#: Steps discarded before the chains are kept. The walkers start as draws from the Laplace
#: approximation, which the independence move proposes from and which is close to the
#: posterior; burn-in only has to forget a poor approximation, and R-hat on the split kept
#: chains reports a frame that has not.
BURN = 30
#: Fewest stored steps between two convergence checks of the frames still running; the
#: interval grows with the run (an eighth of it), so a slow frame is not checked hundreds of
#: times.
CHECK_EVERY = 10


def sample_frames(
    log_prob_frames: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    center: np.ndarray,
    chol: np.ndarray,
    seed: int,
    n_walkers: int | None = None,
    draws: int = 42,
    target_ess_bulk: float = 400.0,
    target_ess_tail: float = 200.0,
    max_rhat: float = 1.05,
    thin: int = 2,
    burn: int = BURN,
    block: int = CHECK_EVERY,
    max_steps: int = 6000,
    independence_weight: float = 0.9,
    independence_scale: float = 1.0,
    independence_nu: float = INDEPENDENCE_NU,
    progress: bool = False,
) -> FrameChains:
    """Sample every frame's posterior with one ensemble sampler; each frame stops on its own.

    Parameters
    ----------
    log_prob_frames : callable
        ``(theta (n_walkers, n, d), frames (n,) int) -> (log density (n_walkers, n), derived
        (n_walkers, n, k))`` for the frames ``frames`` (indices into the ``n_frames`` of
        ``center``); -inf allowed. The chain's length is judged on the derived quantities
        (e.g. the knee angles), or on θ when k = 0.
    center : ndarray, shape (n_frames, d)
        Starting centre (the MAP) and the independence proposal's location.
    chol : ndarray, shape (n_frames, d, d)
        Lower Cholesky factor of the Laplace covariance.
    seed : int
        Seeds the walkers' start, the moves and emcee's random state: same seed, same chains.
    n_walkers : int, optional
        Default ``max(12, d + 2)`` rounded up to even (the independence move needs no
        ensemble; the DE move needs a few walkers per half).
    draws : int
        Draws kept per walker, evenly spaced over the frame's run: the output's size.
    target_ess_bulk, target_ess_tail : float
        A frame stops when, on its kept draws, its derived quantities have at least this bulk
        and tail ESS (Vehtari et al. 2021) …
    max_rhat : float
        … and rank-normalised R-hat below this. Frames that have stopped leave the sampler;
        the others go on.
    thin : int
        Every ``thin``-th step is stored; the kept draws are chosen among those.
    burn : int
        Steps discarded before the chains are kept.
    block : int
        Fewest stored steps between convergence checks (the first check comes after
        ``max(draws, block)``; later intervals grow to an eighth of the run).
    max_steps : int
        Cap on a frame's production steps; reaching it warns with :class:`SamplingWarning`.
    independence_weight : float
        Probability of the Laplace independence move at each step (the rest is DE).
    independence_scale : float
        The independence proposal's scale relative to the Laplace covariance's.
    independence_nu : float
        The independence proposal's degrees of freedom (:data:`~.moves.INDEPENDENCE_NU`).
    progress : bool
        emcee's progress bar per run between checks.

    Returns
    -------
    FrameChains
    """
    center = np.asarray(center, float)
    chol = np.asarray(chol, float)
    n_frames, d = center.shape
    n_walkers = walker_count(d, n_walkers)
    rng = np.random.default_rng(seed)
    start = center + np.einsum("fij,wfj->wfi", chol, rng.normal(size=(n_walkers, n_frames, d)))
    frames = np.arange(n_frames)
    k = log_prob_frames(start[:1], frames)[1].shape[-1]
    watched_dim = k if k else d
    # a tail target of 0 or an R-hat limit of ∞ cannot fail: those are not computed
    check_tail, check_rhat = target_ess_tail > 0, bool(np.isfinite(max_rhat))
    out = dict(samples=np.full((n_walkers, draws, n_frames, d), np.nan),
               blobs=np.full((n_walkers, draws, n_frames, 1 + k), np.nan),
               bulk=np.full((n_frames, watched_dim), np.nan), tail=np.full((n_frames, watched_dim), np.nan),
               rhat=np.full((n_frames, watched_dim), np.nan), tau=np.full(n_frames, np.nan),
               steps=np.zeros(n_frames, int), reached=np.zeros(n_frames, bool))
    accepted, proposed = np.zeros(n_frames), np.zeros(n_frames)
    move_rng = np.random.default_rng(rng.integers(2**63))
    ensemble = _Ensemble(log_prob_frames, center, independence_scale * chol, frames, n_walkers, k,
                         independence_weight, independence_nu, move_rng)
    with held_interrupt() as interrupted:
        state = emcee.State(
            start.reshape(n_walkers, -1),
            random_state=np.random.RandomState(rng.integers(2**31)).get_state(),
        )
        state, _, _ = _run(ensemble.sampler, state, burn, interrupted, progress=progress)
        ensemble.indep.reset_counts()
        ensemble.de.reset_counts()
        chain = np.zeros((0, n_walkers, n_frames, d))
        blobs = np.zeros((0, n_walkers, n_frames, 1 + k))
        length = max(draws, block)  # at least ``draws`` stored steps before the first check
        while True:
            state, new_chain, new_blobs = _run(ensemble.sampler, state, length, interrupted, thin=thin, store=True,
                                               progress=progress)
            n_active = ensemble.frames.size
            chain = np.concatenate([chain, new_chain.reshape(length, n_walkers, n_active, d)])
            blobs = np.concatenate([blobs, new_blobs.reshape(length, n_walkers, n_active, 1 + k)])
            stored = chain.shape[0]
            keep = np.unique(np.linspace(0, stored - 1, draws).round().astype(int))
            kept_chain, kept_blobs = chain[keep], blobs[keep]
            watched = (kept_blobs[..., 1:] if k else kept_chain).transpose(1, 0, 2, 3)  # (W, draws, F, k)
            bulk, tail, rh = _diagnostics(watched, check_tail, check_rhat)
            reached = bulk.min(axis=-1) >= target_ess_bulk
            if check_tail:
                reached &= tail.min(axis=-1) >= target_ess_tail
            if check_rhat:
                reached &= rh.max(axis=-1) < max_rhat
            n_steps = stored * thin
            done = reached | (n_steps >= max_steps)
            if done.any():
                f = ensemble.frames[done]
                out["samples"][:, :, f] = kept_chain[:, :, done].transpose(1, 0, 2, 3)
                out["blobs"][:, :, f] = kept_blobs[:, :, done].transpose(1, 0, 2, 3)
                out["bulk"][f], out["tail"][f], out["rhat"][f] = bulk[done], tail[done], rh[done]
                out["tau"][f] = _frame_tau(blobs[:, :, done, 1:] if k else chain[:, :, done]) * thin
                out["steps"][f], out["reached"][f] = n_steps, reached[done]
                # the moves count per frame from their ensemble's start: add them up as it retires
                acc, prop = ensemble.counts()
                accepted[ensemble.frames] += acc
                proposed[ensemble.frames] += prop
                if done.all():
                    break
                ensemble, state = ensemble.without(done, state)
                chain, blobs = chain[:, :, ~done], blobs[:, :, ~done]
            length = max(block, stored // 8)
    if not out["reached"].all():
        warnings.warn(
            f"Sampling stopped at {max_steps} steps before {int((~out['reached']).sum())} of {n_frames} frames "
            f"reached a bulk ESS of {target_ess_bulk:.0f}, a tail ESS of {target_ess_tail:.0f} and R-hat below "
            f"{max_rhat} on the kept draws; their diagnostics say so"
            + (f" ({n_walkers * draws} draws are kept per frame, fewer than the bulk ESS asked of them: keep at "
               f"least {int(np.ceil(target_ess_bulk))} with `draws`, the default is 500)."
               if n_walkers * draws < target_ess_bulk else "."),
            SamplingWarning,
            stacklevel=2,
        )
    return FrameChains(
        samples=out["samples"],
        log_prob=out["blobs"][..., 0],
        aux=out["blobs"][..., 1:],
        ess_bulk=out["bulk"],
        ess_tail=out["tail"],
        rhat=out["rhat"],
        tau=out["tau"],
        acceptance=accepted / np.maximum(proposed, 1),
        n_steps=out["steps"],
        thin=out["steps"] / draws,
        reached=out["reached"],
    )
