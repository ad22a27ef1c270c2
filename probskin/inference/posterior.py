"""The per-frame knee posterior: noise model, MAP, Laplace approximation and evaluation.

Per frame the unknowns are θ = (a_thigh, t_thigh, a_shank[, λ]): the thigh and shank
rotations in a Cayley chart about a reference rotation (the MAP), the thigh translation, and
the interpolation weights; the shank translation follows from the knee-centre coincidence.
The log density is :func:`probskin.estimation.problem.log_posterior_model` — the same CasADi
expression serves the MAP (Newton iterations on its exact gradient and Hessian), the
Laplace covariance, and the sampler (evaluated for all walkers and frames in one call).

Noise model. The marker residual of segment k has standard deviation σ_k per coordinate,
estimated as the larger of (a) the calibration scatter (how still the markers were during
the postures) and (b) the pooled residual of each segment's own rigid fit to the trial,
√(Σ ε_k / (3 N_obs − 6 N_frames)), with ε_k the frame's sum of squared residuals of the
segment's best rigid fit to a calibrated shape (the seed's ε_k, whose inverse weighs the
segment in the global fit): the part of the artefact that deforms a cluster. The residual the
knee-centre coincidence adds to the joint-constrained fits is not counted: it is the rigid
motion of the clusters on their bones, which the discrepancy part of the band carries
(:mod:`probskin.inference.discrepancy`); counted here too, it widened the marker part of sparse
clusters several-fold (a 3-marker cluster's σ 5 mm where its own fit leaves 0.8 mm).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from probskin.calibration.static import Calibration
from probskin.estimation import EstimateResult
from probskin.estimation.compiled import compiled
from probskin.estimation.problem import (
    Layout,
    cayley_numpy,
    frame_parameters,
    log_posterior_model,
    reference_rotations,
    shape_parameters,
    with_references,
)
from probskin.estimation.solve import evaluate_frames
from probskin.frozen import FrozenDict
from probskin.inference.moves import student_t_constant
from probskin.shapes import ShapeModel

NEWTON_ITERATIONS = 30
#: Relative jitter added to a Hessian that is not negative definite at the MAP.
HESSIAN_JITTER = 1e-9


def noise_sigma(estimate: EstimateResult, calibrations: Sequence[Calibration]) -> np.ndarray:
    """Per-segment marker noise σ_k (m, per coordinate), shape (2,) for thigh and shank.

    The larger of the calibrations' noise (:attr:`Calibration.noise_mm`: the markers' scatter
    about a rigid cluster during the postures, pooled over the postures) and the pooled residual
    of each segment's own rigid fit to this trial (the seed's ε_k, module docstring). The floor
    is measurement noise only: the sway of a held posture moves the clusters rigidly and does
    not count, so candidates that differ only in which statics they use get the same floor.
    """
    ok = estimate.ok
    out = []
    for i, seg in enumerate(("thigh", "shank")):
        n_vis = estimate.n_visible[ok, i]
        if estimate.method == "local":  # its fit is the segment's own
            eps = (estimate.rms_mm[ok, i] / 1000.0) ** 2 * n_vis
        else:
            with np.errstate(divide="ignore"):
                eps = 1.0 / np.asarray(estimate.segment_weights, float)[ok, i]
        eps = eps[np.isfinite(eps)]
        dof = max(3 * n_vis.sum() - 6 * ok.sum(), 1)
        sigma_fit = np.sqrt(eps.sum() / dof) if eps.size else 0.0
        noise = [cal.noise_mm.get(seg, np.nan) for cal in calibrations]
        noise = [v for v in noise if np.isfinite(v)]
        sigma_cal = np.sqrt(np.mean(np.square(noise))) / 1000.0 if noise else 0.0
        out.append(max(sigma_fit, sigma_cal, 1e-5))
    return np.array(out)


@dataclass(frozen=True)
class FramePosterior:
    """The knee posterior of a set of frames, ready to evaluate and sample.

    Attributes
    ----------
    layout : Layout
    likelihood : {"gaussian", "student_t"}
    pf : ndarray, shape (n_frames, n_frame_param)
        Per-frame parameters; the chart references are the MAP rotations.
    ps : ndarray
        Shape, τ and likelihood parameters.
    center : ndarray, shape (n_frames, d)
        MAP in the chart about itself (rotation coordinates zero).
    chol : ndarray, shape (n_frames, d, d)
        Lower Cholesky factor of the Laplace covariance.
    """

    layout: Layout
    likelihood: str
    pf: np.ndarray
    ps: np.ndarray
    center: np.ndarray
    chol: np.ndarray

    @property
    def n_frames(self) -> int:
        return self.pf.shape[0]

    @property
    def d(self) -> int:
        return self.layout.n_x

    def _functions(self):
        return log_posterior_model(self.layout, self.likelihood)

    @property
    def weights(self) -> np.ndarray:
        """Likelihood weights of the thigh and shank markers (:func:`frame_weights`), 1/m²,
        shape (n_frames, 2)."""
        k = 4 * self.layout.n_markers
        return self.pf[:, k : k + 2]

    def evaluate(self, theta: np.ndarray, outputs=("logp",), frames: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Evaluate the density at ``theta`` (..., n, d) for all leading indices.

        ``frames`` (n,) picks the frames ``theta`` is of (default all ``n_frames``).
        Returns a dict of the requested outputs (``logp``, ``loglik``, ``angles``, ``lam``),
        each of shape ``theta.shape[:-1] + (k,)`` (``logp`` without the last axis).
        """
        density = self._functions()[0]
        pf = self.pf if frames is None else self.pf[frames]
        n = pf.shape[0]
        lead = theta.shape[:-2]
        names = density.name_out()
        res = evaluate_frames(density, theta.reshape(-1, self.d), pf, self.ps)
        out = {}
        for name in outputs:
            v = res[names.index(name)][:, 0, :]
            shape = lead + (n,) + ((v.shape[1],) if name != "logp" else ())
            out[name] = v.reshape(shape)
        return out

    def log_prob(self, theta: np.ndarray, frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Log density and knee angles: theta (W, n, d) -> (W, n), (W, n, 3), of the frames
        ``frames`` (n,) (default all): the sampler's ``log_prob_frames``.

        The log density is -inf where it is not finite.
        """
        out = self.evaluate(theta, outputs=("logp", "angles"), frames=frames)
        lp = out["logp"]
        return np.where(np.isfinite(lp), lp, -np.inf), out["angles"]


def prepare_model(layout: Layout, likelihood: str) -> None:
    """Build the compiled density and its derivatives in this process (once; they are cached).

    Called before a pool of workers is forked, it saves each worker building and loading its
    own (some 0.2 s each, per pool).
    """
    for F in log_posterior_model(layout, likelihood):
        compiled(F)


def _newton(layout, likelihood, x, pf, ps):
    """Maximise the log density frame by frame (damped Newton, vectorised); returns x, H."""
    deriv = log_posterior_model(layout, likelihood)[1]
    n, d = x.shape
    lp, g, H = evaluate_frames(deriv, x, pf, ps)
    lp, g, H = lp[:, 0, 0], g[:, 0, :], H
    mu = np.full(n, 1e-6)
    active = np.isfinite(lp)
    eye = np.eye(d)
    for _ in range(NEWTON_ITERATIONS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        A = -H[idx] + mu[idx, None, None] * (np.abs(np.diagonal(-H[idx], axis1=1, axis2=2))[:, :, None] * eye + eye * 1e-12)
        step = np.linalg.solve(A, g[idx][..., None])[..., 0]
        xt = x[idx] + step
        lpt, gt, Ht = evaluate_frames(deriv, xt, pf[idx], ps)
        lpt = lpt[:, 0, 0]
        better = np.isfinite(lpt) & (lpt >= lp[idx])
        acc = idx[better]
        x[acc], lp[acc], g[acc], H[acc] = xt[better], lpt[better], gt[better, 0, :], Ht[better]
        mu[idx] = np.where(better, np.maximum(mu[idx] / 10, 1e-12), mu[idx] * 10)
        small = np.max(np.abs(step), axis=1) < 1e-10
        active[idx[(better & small) | (mu[idx] > 1e8)]] = False
    return x, H


def model_constants(shape: ShapeModel, tau: float, nu: float = 4.0) -> tuple[Layout, np.ndarray]:
    """The compiled model's sizes and its shape, τ and likelihood parameters.

    Parameters
    ----------
    shape : ShapeModel
    tau : float
        Prior standard deviation of λ about λ(δ(R)) (ignored for rigid shapes).
    nu : float
        Student-t degrees of freedom.

    Returns
    -------
    layout : Layout
    ps : ndarray, shape (n_shape_param + 3,)
    """
    layout = Layout(shape.kind, len(shape.labels["thigh"]), len(shape.labels["shank"]), free_lambda=shape.n_lambda > 0)
    ps = np.concatenate([shape_parameters(shape, tau=max(tau, 1e-9)), [nu, student_t_constant(nu, 3)]])
    return layout, ps


def laplace_fit(layout: Layout, likelihood: str, pf: np.ndarray, ps: np.ndarray, x0: np.ndarray) -> FramePosterior:
    """MAP (damped Newton from ``x0``) and Laplace approximation of every frame of ``pf``.

    Parameters
    ----------
    layout : Layout
    likelihood : {"gaussian", "student_t"}
    pf : ndarray, shape (n_frames, n_frame_param)
        Per-frame parameters (:func:`~probskin.estimation.problem.frame_parameters`); their
        visibility columns say which markers the density sees.
    ps : ndarray
        From :func:`model_constants`.
    x0 : ndarray, shape (n_frames, d)
        Starting point in the charts of ``pf``.

    Returns
    -------
    FramePosterior
        With the charts re-centred on the MAP.
    """
    x, _ = _newton(layout, likelihood, np.array(x0, float), pf, ps)
    # re-centre the rotation charts on the MAP, then take the Laplace approximation there
    R_th, R_sh = reference_rotations(pf, layout)
    pf = with_references(pf, layout, R_th @ cayley_numpy(x[:, 0:3]), R_sh @ cayley_numpy(x[:, 6:9]))
    center = x.copy()
    center[:, 0:3] = 0.0
    center[:, 6:9] = 0.0
    deriv = log_posterior_model(layout, likelihood)[1]
    H = evaluate_frames(deriv, center, pf, ps)[2]
    negH = -0.5 * (H + np.swapaxes(H, 1, 2))
    chol = np.empty_like(negH)
    for f in range(negH.shape[0]):
        jitter = 0.0
        while True:
            try:
                L = np.linalg.cholesky(negH[f] + jitter * np.eye(layout.n_x))
                break
            except np.linalg.LinAlgError:
                jitter = max(jitter * 10, HESSIAN_JITTER * np.abs(negH[f]).max())
        # covariance = (LLᵀ)^-1: its Cholesky factor is the inverse transpose, lower-triangularised
        cov = np.linalg.inv(L @ L.T)
        chol[f] = np.linalg.cholesky(0.5 * (cov + cov.T))
    return FramePosterior(layout=layout, likelihood=likelihood, pf=pf, ps=ps, center=center, chol=chol)


#: Largest factor by which a frame's segment weight may depart from 1/σ_k² (a segment whose
#: rigid fit happens to be near-perfect in one frame must not make that frame overconfident).
MAX_WEIGHT_FACTOR = 10.0


def frame_weights(estimate: EstimateResult, sigma: np.ndarray) -> np.ndarray:
    """Per-frame likelihood weights of the thigh and shank markers, 1/m², shape (n_frames, 2).

    The deterministic fit weights segment k of each frame by 1/ε_k (its rigid-fit residual;
    Lu & O'Connor 1999); the likelihood keeps that ratio between the segments, so the
    posterior's mode is the paper's estimate, and keeps the noise level of the pooled σ_k:
    the weights' geometric mean in each frame is that of 1/σ_k². Each weight stays within
    :data:`MAX_WEIGHT_FACTOR` of 1/σ_k². Where the fit has no weights (local) or a frame has
    none, 1/σ_k².
    """
    pooled = 1.0 / np.asarray(sigma, float) ** 2
    W = np.asarray(estimate.segment_weights, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = W * np.sqrt(np.prod(pooled) / np.prod(W, axis=1, keepdims=True))
    w = np.clip(w, pooled / MAX_WEIGHT_FACTOR, pooled * MAX_WEIGHT_FACTOR)
    good = np.all(np.isfinite(w) & (W > 0), axis=1, keepdims=True)
    return np.where(good, w, pooled)


def build_posterior(
    estimate: EstimateResult,
    observed: np.ndarray,
    shape: ShapeModel,
    sigma: np.ndarray,
    tau: float,
    likelihood: str = "gaussian",
    nu: float = 4.0,
) -> FramePosterior:
    """MAP and Laplace approximation of every estimated frame, seeded by a deterministic fit.

    Parameters
    ----------
    estimate : EstimateResult
        The seed method's (or Lu's) MAP; only its frames with finite angles are used.
    observed : ndarray, shape (n_frames, n_markers, 3), m
        Cluster markers (thigh then shank) of the same frames as ``estimate``.
    shape : ShapeModel
    sigma : ndarray, shape (2,), m
        Per-segment noise (the likelihood's level; the weights of :func:`frame_weights`).
    tau : float
        Prior standard deviation of λ about λ(δ(R)) (ignored for rigid shapes).
    likelihood : {"gaussian", "student_t"}
    nu : float
        Student-t degrees of freedom.

    Returns
    -------
    FramePosterior
        Over the frames where ``estimate.ok``.
    """
    ok = estimate.ok
    layout, ps = model_constants(shape, tau, nu)
    n = int(ok.sum())
    weights = frame_weights(estimate, sigma)[ok]
    x0 = np.concatenate([np.zeros((n, 3)), estimate.t_thigh[ok], np.zeros((n, 3)), estimate.lam[ok]], axis=1)
    pf = frame_parameters(observed[ok], weights, estimate.R_lab_thigh[ok], estimate.R_lab_shank[ok])
    return laplace_fit(layout, likelihood, pf, ps, x0)


def knee_centre_sensitivity(post: FramePosterior, shape: ShapeModel, tau: float, nu: float = 4.0,
                            step_m: float = 1e-3) -> np.ndarray:
    """How each frame's posterior mode moves with the shank's local knee centre.

    The coincidence constraint ties the two segments at the knee centre, so a knee centre that
    is wrong in one segment (landmark error, or a cluster translated on its bone) rotates both
    segments. Each of the three components of the shank's local knee centre is moved by
    ``step_m`` (every posture alike) and the mode re-found from the current one.

    Parameters
    ----------
    post : FramePosterior
    shape : ShapeModel
        The shape ``post`` was built from.
    tau, nu : float
        As for :func:`model_constants`.
    step_m : float
        Forward-difference step, m.

    Returns
    -------
    ndarray, shape (n_frames, 3, 3), rad/m
        ``S[f, i, j]`` = ∂(knee angle i)/∂(shank knee centre coordinate j).
    """
    base = post.evaluate(post.center[None], outputs=("angles",))["angles"][0]
    out = np.empty((post.n_frames, 3, 3))
    for j in range(3):
        coef = np.array(shape.knee_centre_coefficients["shank"])
        coef[0, j] += step_m
        moved = dataclasses.replace(
            shape, knee_centre_coefficients=FrozenDict({**shape.knee_centre_coefficients, "shank": coef}))
        _, ps = model_constants(moved, tau, nu)
        x, _ = _newton(post.layout, post.likelihood, post.center.copy(), post.pf, ps)
        angles = dataclasses.replace(post, ps=ps).evaluate(x[None], outputs=("angles",))["angles"][0]
        out[:, :, j] = (angles - base) / step_m
    return out


__all__ = ["noise_sigma", "FramePosterior", "model_constants", "laplace_fit", "build_posterior",
           "knee_centre_sensitivity", "prepare_model"]
