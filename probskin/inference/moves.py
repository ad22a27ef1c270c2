"""emcee moves that advance many independent per-frame ensembles in one vectorised step.

A trial's frames have independent posteriors. Sampling them with one ``EnsembleSampler``
per frame would pay emcee's per-step overhead (~0.2 ms) hundreds of times per step; sampling
the concatenated vector with ordinary ensemble moves would accept or reject all frames
together. These moves do neither: the sampler's coordinates are the concatenation
``(n_walkers, n_frames * d)``, the log-probability function (vectorised: ``(n_walkers,
1 + n_frames * (1 + k))``, the total first) returns the per-frame log densities (and
optionally k derived quantities per frame, e.g. the knee angles) as blobs
``(n_walkers, n_frames * (1 + k))``, and each move proposes and accepts *per frame*:

    accept frame f of walker w  with probability  min(1, p_f(y_wf) / p_f(x_wf) · h_wf),

where h is the move's Hastings factor. Every frame's walkers therefore follow a valid
Metropolis-Hastings kernel for that frame's posterior; the random numbers that choose the
complementary walkers or the step size are independent of the state, so sharing the
evaluation across frames changes nothing in each frame's kernel.

Moves (emcee's documented ``Move.propose(model, state)`` API):

- :class:`FrameDEMove`: differential evolution (ter Braak 2006; Nelson et al. 2014, as in
  emcee's ``DEMove``) with the red-blue split of the ensemble (Goodman & Weare 2010):
  y = x + γ (x_j − x_k) + ε, j ≠ k drawn from the complementary half of the same frame.
- :class:`FrameIndependenceMove`: an independence Metropolis-Hastings proposal from a
  multivariate Student-t fitted to each frame's Laplace approximation; exact whatever the fit,
  and near-independent draws when the posterior is close to Gaussian.

References
----------
Foreman-Mackey D, Hogg DW, Lang D, Goodman J (2013). emcee: the MCMC hammer. PASP 125:306.
Goodman J, Weare J (2010). Ensemble samplers with affine invariance. CAMCoS 5:65-80.
ter Braak CJF, Vrugt JA (2008). Differential evolution Markov chain with snooker updater and
fewer chains. Stat Comput 18:435-446.
"""

from __future__ import annotations

import numpy as np
from emcee.moves import Move
from scipy.special import gammaln


class _FrameMove(Move):
    """Shared bookkeeping: per-frame acceptance counts, blob layout, the state update.

    Each move draws its random numbers from its own ``numpy.random.Generator`` (``random``:
    a seed or a generator), not from emcee's legacy ``RandomState``: the same seed gives the
    same chains, and ziggurat normals cost half as much.
    """

    def __init__(self, n_frames: int, ndim_frame: int, random=None):
        self.n_frames = n_frames
        self.d = ndim_frame
        self.n_aux = 0  # derived quantities per frame carried in the blobs (set by the sampler)
        self.random = np.random.default_rng(random)
        self.proposed = np.zeros(n_frames)
        self.accepted = np.zeros(n_frames)

    def reset_counts(self):
        self.proposed[:] = 0
        self.accepted[:] = 0

    def _frames(self, coords):
        return coords.reshape(coords.shape[0], self.n_frames, self.d)

    def _blobs(self, blobs, n):
        """Blobs as (n, n_frames, 1 + n_aux): log density first, then the derived values."""
        return np.asarray(blobs, float).reshape(n, self.n_frames, 1 + self.n_aux)

    def _accept(self, model, state, subset, proposal, log_hastings):
        """Evaluate ``proposal`` (ns, F, d) for the walkers ``subset`` (indices, or None for
        all) and accept per frame; returns the accepted (walker, frame) pairs, (ns, F)."""
        ns = proposal.shape[0]
        # the model's own vectorised function: emcee's compute_log_prob would convert each
        # walker's row in Python (some 0.2 ms a call) to give back the same numbers
        results = np.asarray(model.log_prob_fn(proposal.reshape(ns, -1)), float)
        new = self._blobs(results[:, 1:], ns)
        X = self._frames(state.coords)
        old = self._blobs(state.blobs, state.coords.shape[0])
        log_u = np.log(self.random.uniform(size=(ns, self.n_frames)))
        current = old if subset is None else old[subset]
        ratio = new[..., 0] - current[..., 0] + log_hastings
        ok = np.isfinite(new[..., 0]) & (log_u < ratio)
        if subset is None:
            np.copyto(X, proposal, where=ok[..., None])
            np.copyto(old, new, where=ok[..., None])
        else:
            X[subset] = np.where(ok[..., None], proposal, X[subset])
            old[subset] = np.where(ok[..., None], new, current)
        state.coords = X.reshape(state.coords.shape)
        state.blobs = old.reshape(old.shape[0], -1)
        state.log_prob = old[..., 0].sum(axis=1)
        self.proposed += ns
        self.accepted += ok.sum(axis=0)
        return ok


class FrameDEMove(_FrameMove):
    """Per-frame differential-evolution move with a red-blue split of the walkers.

    Parameters
    ----------
    n_frames, ndim_frame : int
    gamma0 : float, optional
        Step scale; default 2.38/sqrt(2 d), optimal for Gaussian targets.
    sigma : float
        Relative scale of the small Gaussian jitter ε added to the step (in units of the
        difference vector's size), which keeps the move irreducible.
    mode_hop : float
        Probability of γ = 1 (jumps between modes, as in ter Braak's DE-MC).
    random : int, numpy.random.Generator or None
        Seed or generator of the move's random numbers.
    """

    def __init__(self, n_frames, ndim_frame, gamma0=None, sigma=1e-5, mode_hop=0.1, random=None):
        super().__init__(n_frames, ndim_frame, random)
        self.gamma0 = 2.38 / np.sqrt(2 * ndim_frame) if gamma0 is None else gamma0
        self.sigma = sigma
        self.mode_hop = mode_hop

    def propose(self, model, state):
        nw = state.coords.shape[0]
        half = self.random.permutation(nw) < nw // 2
        accepted = np.zeros(nw, bool)
        for walkers, others in ((half, ~half), (~half, half)):
            subset = np.flatnonzero(walkers)
            S = self._frames(state.coords)[subset]
            C = self._frames(state.coords)[others]
            ns, nc = S.shape[0], C.shape[0]
            j = self.random.integers(nc, size=(ns, self.n_frames))
            k = (j + 1 + self.random.integers(nc - 1, size=(ns, self.n_frames))) % nc
            frames = np.arange(self.n_frames)
            diff = C[j, frames] - C[k, frames]
            gamma = np.where(self.random.uniform(size=(ns, self.n_frames)) < self.mode_hop, 1.0, self.gamma0)
            eps = self.sigma * np.linalg.norm(diff, axis=-1, keepdims=True) * self.random.standard_normal(diff.shape)
            proposal = S + gamma[..., None] * diff + eps
            accepted[subset] = self._accept(model, state, subset, proposal, np.zeros((ns, self.n_frames))).any(axis=1)
        return state, accepted


#: Degrees of freedom of the independence proposal. A knee posterior is Gaussian to within
#: sampling noise about its Laplace approximation (eigenvalues of the sampled covariance in the
#: Laplace metric 0.9-1.1, skewness < 0.1), so the proposal's acceptance is set by how far its
#: shape departs from a Gaussian: in 10 dimensions a t with 6 degrees of freedom at 1.2 × the
#: Laplace scale accepts 55 %, with 20 at 1.0 × 87 %. Its tails stay polynomial, heavier than
#: any Gaussian-tailed posterior's.
INDEPENDENCE_NU = 20.0


class FrameIndependenceMove(_FrameMove):
    """Independence Metropolis-Hastings from a per-frame multivariate Student-t.

    Parameters
    ----------
    center : ndarray, shape (n_frames, d)
        Location of each frame's proposal (the MAP).
    chol : ndarray, shape (n_frames, d, d)
        Lower Cholesky factor of each frame's proposal scale (the Laplace covariance,
        optionally inflated).
    nu : float
        Degrees of freedom: heavier tails than the posterior keep the move geometrically
        ergodic.
    random : int, numpy.random.Generator or None
        Seed or generator of the move's random numbers.

    Notes
    -----
    The proposal density of a draw ``y = center + L z / √g`` is a function of ``z·z / g``,
    known when the draw is made; the current points' density is kept from the step that
    proposed them and recomputed only where another move has moved them since. Each step
    then costs one draw and no triangular solve.
    """

    def __init__(self, center, chol, nu=INDEPENDENCE_NU, random=None):
        center = np.asarray(center, float)
        super().__init__(*center.shape, random=random)
        self.center = center
        self.chol = np.asarray(chol, float)
        self.nu = float(nu)
        self._chol_inv = np.linalg.inv(self.chol)
        self._log_det = np.sum(np.log(np.abs(np.diagonal(self.chol, axis1=1, axis2=2))), axis=1)
        self._known = None  # (points (W, F, d), their proposal log density (W, F))

    def _log_q(self, q, log_det):
        """Proposal log density (up to a constant) at squared Mahalanobis distance ``q``."""
        return -0.5 * (self.nu + self.d) * np.log1p(q / self.nu) - log_det

    def log_density(self, y):
        """Proposal log density (up to a constant) of points ``y`` (..., F, d)."""
        z = np.einsum("fij,...fj->...fi", self._chol_inv, y - self.center)
        return self._log_q(np.sum(z * z, axis=-1), self._log_det)

    def draw(self, random, n):
        """``n`` draws per frame, shape (n, F, d), and their proposal log density, (n, F)."""
        z = random.standard_normal(size=(self.n_frames, self.d, n))
        g = random.chisquare(self.nu, size=(self.n_frames, 1, n)) / self.nu
        u = z / np.sqrt(g)
        y = (self.center[:, :, None] + self.chol @ u).transpose(2, 0, 1)
        return np.ascontiguousarray(y), self._log_q(np.einsum("fdw,fdw->wf", u, u), self._log_det)

    def _current_log_density(self, X):
        """Proposal log density of the current points, reusing what is known of them."""
        if self._known is None or self._known[0].shape != X.shape:
            return self.log_density(X)
        points, logq = self._known
        moved = np.any(points != X, axis=-1)
        if moved.any():
            w, f = np.nonzero(moved)
            z = np.einsum("nij,nj->ni", self._chol_inv[f], X[w, f] - self.center[f])
            logq = logq.copy()
            logq[w, f] = self._log_q(np.sum(z * z, axis=-1), self._log_det[f])
        return logq

    def propose(self, model, state):
        nw = state.coords.shape[0]
        X = self._frames(state.coords)
        current = self._current_log_density(X)
        proposal, proposed = self.draw(self.random, nw)
        ok = self._accept(model, state, None, proposal, current - proposed)
        self._known = (self._frames(state.coords).copy(), np.where(ok, proposed, current))
        return state, ok.any(axis=1)


def student_t_constant(nu: float, d: int) -> float:
    """Log normalising constant of a d-variate Student-t with unit scale."""
    return gammaln((nu + d) / 2) - gammaln(nu / 2) - d / 2 * np.log(nu * np.pi)
