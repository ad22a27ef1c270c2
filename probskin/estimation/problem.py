"""The per-frame model in CasADi: poses, shape, residuals, constraint and objective.

One frame's unknowns are the thigh and shank poses. Rotations are kept exactly in SO(3) by a
local chart about a reference rotation R0 (the rigid-fit initial guess, or the MAP when
sampling):

    R = R0 · C(a),   C(a) = I + 2 (S + S²) / (1 + g·g),  g = a/2,  S = [g]×,

the Cayley map of the Gibbs vector g. C(a) is exactly orthogonal with determinant 1 for every
a, rational (so smooth and cheap to differentiate, with no 0/0 at the origin as the
exponential map has), and a equals the rotation vector to second order. The chart covers every
rotation but the half-turns about R0, which lie far from any solution since R0 is within a
few degrees of it. This replaces the unit-quaternion norm constraint with an unconstrained,
equivalent parameterisation.

The unknowns of one frame are ``x = (a_thigh, t_thigh, a_shank[, λ])``. The coincidence of
the knee centre (eq. 10 of Moltedo & Sakka),

    R_th J_th(λ) + t_th = R_sh J_sh(λ) + t_sh,

is satisfied exactly by eliminating the shank translation: t_sh = R_th J_th(λ) + t_th -
R_sh J_sh(λ). What remains is an unconstrained weighted least-squares problem whose residual
vector and Jacobian CasADi provides; :mod:`probskin.estimation.solve` minimises it for all
frames at once. The interpolation weights either follow the pose (``λ = λ(δ(R_th, R_sh))``,
the seed method, which makes the shape follow the pose at every iteration) or are free
unknowns with a Gaussian prior about λ(δ(R)) of width τ (the probabilistic model of
:mod:`probskin.inference`; τ → 0 recovers the seed method).

The shape coefficients are *parameters* rather than constants, so one compiled model serves
every subject and trial with the same marker counts and shape kind. Calling a CasADi
function with N columns evaluates it for N frames in one call.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from types import SimpleNamespace

import casadi as ca
import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.shapes import ShapeModel

CASADI_OPS = SimpleNamespace(atan2=ca.atan2, asin=ca.asin, get=lambda M, i, j: M[i, j])
N_BASIS = {"rigid": 1, "linear": 2, "bilinear": 4}
N_LAMBDA = {"rigid": 0, "linear": 1, "bilinear": 2}
N_POSE = 9


def cayley(a):
    """Rotation matrix of chart coordinates ``a`` (CasADi 3-vector); see the module docstring."""
    g = a / 2
    S = ca.skew(g)
    return ca.SX.eye(3) + 2 * (S + S @ S) / (1 + ca.dot(g, g))


def cayley_numpy(a: np.ndarray) -> np.ndarray:
    """Numpy twin of :func:`cayley`: ``a`` (..., 3) -> (..., 3, 3)."""
    g = np.asarray(a, float) / 2
    S = np.zeros(g.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -g[..., 2], g[..., 1], -g[..., 0]
    S = S - np.swapaxes(S, -1, -2)
    gg = np.sum(g * g, axis=-1)[..., None, None]
    return np.eye(3) + 2 * (S + S @ S) / (1 + gg)


def inverse_cayley_numpy(R: np.ndarray) -> np.ndarray:
    """Chart coordinates of rotations ``R`` (..., 3, 3) (not half-turns) -> (..., 3)."""
    R = np.asarray(R, float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    return 2 * v / (1 + tr)[..., None]


@dataclass(frozen=True)
class Layout:
    """Sizes that fix a compiled per-frame model."""

    kind: str
    n_thigh: int
    n_shank: int
    free_lambda: bool = False

    @property
    def n_lambda(self) -> int:
        return N_LAMBDA[self.kind]

    @property
    def n_markers(self) -> int:
        return self.n_thigh + self.n_shank

    @property
    def n_x(self) -> int:
        return N_POSE + (self.n_lambda if self.free_lambda else 0)

    @property
    def n_residual(self) -> int:
        return 3 * self.n_markers + (self.n_lambda if self.free_lambda else 0)

    @property
    def n_frame_param(self) -> int:
        # observed markers, visibility, segment weights, two reference rotations
        return 3 * self.n_markers + self.n_markers + 2 + 18

    @property
    def n_shape_param(self) -> int:
        nb = N_BASIS[self.kind]
        return nb * 3 * self.n_markers + nb * 6 + 5 * self.n_lambda + 2


def shape_parameters(shape: ShapeModel, tau: float = 1.0) -> np.ndarray:
    """Flatten a shape model (and the λ prior width τ) into the compiled model's parameters."""
    parts = [
        shape.coefficients["thigh"].reshape(-1),
        shape.coefficients["shank"].reshape(-1),
        shape.knee_centre_coefficients["thigh"].reshape(-1),
        shape.knee_centre_coefficients["shank"].reshape(-1),
        np.eye(3)[list(shape.delta_index)].reshape(-1),
        shape.delta_offset,
        shape.delta_scale,
        [cv.side_sign(shape.side), tau],
    ]
    return np.concatenate([np.asarray(p, float).reshape(-1) for p in parts])


def frame_parameters(
    observed: np.ndarray, weights: np.ndarray, R0_thigh: np.ndarray, R0_shank: np.ndarray
) -> np.ndarray:
    """Per-frame parameter matrix.

    Parameters
    ----------
    observed : ndarray, shape (n_frames, n_thigh + n_shank, 3), m
        Thigh cluster markers then shank cluster markers; NaN = gap.
    weights : ndarray, shape (n_frames, 2)
        Segment weights 1/ε_k (thigh, shank), 1/m².
    R0_thigh, R0_shank : ndarray, shape (n_frames, 3, 3)
        Chart reference rotations.

    Returns
    -------
    ndarray, shape (n_frames, n_frame_param)
        One row per frame (C order), which is the column-major layout CasADi's mapped
        functions read.
    """
    vis = np.all(np.isfinite(observed), axis=-1)
    obs = np.where(vis[..., None], observed, 0.0)
    n = observed.shape[0]
    # CasADi reshapes column-major: store each 3x3 transposed so reshape(R, 3, 3) is R
    return np.concatenate(
        [
            obs.reshape(n, -1),
            vis.astype(float),
            weights,
            np.swapaxes(R0_thigh, 1, 2).reshape(n, 9),
            np.swapaxes(R0_shank, 1, 2).reshape(n, 9),
        ],
        axis=1,
    )


def reference_rotations(pf: np.ndarray, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """The chart reference rotations stored in per-frame parameters (inverse of
    :func:`frame_parameters` for that part): ``pf`` (n_frames, n_frame_param) -> two (n_frames, 3, 3)."""
    k = 4 * layout.n_markers + 2
    as_matrix = lambda cols: pf[:, cols].reshape(-1, 3, 3).transpose(0, 2, 1)  # noqa: E731
    return as_matrix(slice(k, k + 9)), as_matrix(slice(k + 9, k + 18))



def with_references(pf: np.ndarray, layout: Layout, R0_thigh: np.ndarray, R0_shank: np.ndarray) -> np.ndarray:
    """A copy of per-frame parameters with other chart reference rotations (shapes as
    :func:`frame_parameters`); the inverse of :func:`reference_rotations`."""
    k = 4 * layout.n_markers + 2
    out = np.array(pf, float)
    n = out.shape[0]
    out[:, k : k + 9] = np.swapaxes(R0_thigh, 1, 2).reshape(n, 9)
    out[:, k + 9 : k + 18] = np.swapaxes(R0_shank, 1, 2).reshape(n, 9)
    return out


def set_visibility(pf: np.ndarray, layout: Layout, marker: np.ndarray, visible: bool) -> np.ndarray:
    """A copy of per-frame parameters where marker ``marker[i]`` of row ``i`` is shown or hidden.

    A hidden marker is a gap: the density neither fits nor scores it. Leaving one marker out
    of a frame this way is how an exact leave-one-out refit sees its data.

    Parameters
    ----------
    pf : ndarray, shape (n_rows, n_frame_param)
    layout : Layout
    marker : ndarray of int, shape (n_rows,)
        Index among the thigh-then-shank cluster markers.
    visible : bool
    """
    out = np.array(pf, float)
    out[np.arange(out.shape[0]), 3 * layout.n_markers + np.asarray(marker, int)] = float(visible)
    return out

def _split_shape(layout: Layout, ps):
    nb, nl = N_BASIS[layout.kind], layout.n_lambda
    sizes = [nb * 3 * layout.n_thigh, nb * 3 * layout.n_shank, nb * 3, nb * 3, 3 * nl, nl, nl, 1, 1]
    out, k = [], 0
    for s in sizes:
        out.append(ps[k : k + s])
        k += s
    coef_th, coef_sh, jc_th, jc_sh, select, offset, scale, side, tau = out

    def rows(v, width):  # (nb*width) flat row-major (basis, width) -> list of nb columns
        return [v[b * width : (b + 1) * width] for b in range(nb)]

    select = ca.reshape(select, 3, nl).T if nl else None  # (n_lambda, 3) one-hot rows
    return (
        rows(coef_th, 3 * layout.n_thigh), rows(coef_sh, 3 * layout.n_shank), rows(jc_th, 3), rows(jc_sh, 3),
        select, offset, scale, side, tau,
    )


def _basis(kind: str, lam) -> list:
    if kind == "rigid":
        return [1.0]
    if kind == "linear":
        return [1.0, lam[0]]
    return [1.0, lam[0], lam[1], lam[0] * lam[1]]


@lru_cache(maxsize=None)
def frame_model(layout: Layout) -> tuple[ca.Function, ca.Function]:
    """Compiled per-frame model (evaluate with N columns for N frames).

    Returns two functions of the same inputs, ``x`` (n_x), ``pf`` (n_frame_param) and ``ps``
    (n_shape_param): ``residual`` with outputs ``r`` and ``J`` (all a solver iteration needs)
    and ``full`` with ``r`` and the quantities below.

    Outputs
    -------
    r : (n_residual,)
        Weighted residuals: √w_k v_j (P_j − (R_k p_kj(λ) + t_k)) for every marker coordinate
        (zero at gaps), then (λ − λ(δ(R)))/τ when λ is free. The objective is ‖r‖².
    J : (n_residual, n_x)
        ∂r/∂x.
    angles : (3,) rad
        Knee flexion, adduction, internal rotation of the rotations.
    lam : (n_lambda,)
        Interpolation weights used for the shape.
    lam_pose : (n_lambda,)
        λ(δ(R)) from the rotations.
    t_shank : (3,) m
        The shank translation that satisfies the coincidence constraint.
    sq : (n_markers,) m²
        Unweighted squared marker residuals (zero at gaps).
    """
    x = ca.SX.sym("x", layout.n_x)
    pf = ca.SX.sym("pf", layout.n_frame_param)
    ps = ca.SX.sym("ps", layout.n_shape_param)
    n_th, n_sh, n = layout.n_thigh, layout.n_shank, layout.n_markers
    obs = ca.reshape(pf[: 3 * n], 3, n)
    vis = pf[3 * n : 4 * n]
    w = pf[4 * n : 4 * n + 2]
    R0_th = ca.reshape(pf[4 * n + 2 : 4 * n + 11], 3, 3)
    R0_sh = ca.reshape(pf[4 * n + 11 : 4 * n + 20], 3, 3)
    coef_th, coef_sh, jc_th, jc_sh, select, offset, scale, side, tau = _split_shape(layout, ps)

    R_th = R0_th @ cayley(x[0:3])
    t_th = x[3:6]
    R_sh = R0_sh @ cayley(x[6:9])
    a, b, c = cv.knee_angles_from_matrix(R_th.T @ R_sh, "right", CASADI_OPS)
    # the side enters the signs: flexion = -a, adduction = s b, internal rotation = s c
    angles = ca.vertcat(a, side * b, side * c)
    nl = layout.n_lambda
    lam_pose = ca.vertsplit((select @ angles - offset) / scale) if nl else []
    lam = [x[N_POSE + i] for i in range(nl)] if layout.free_lambda else lam_pose
    basis = _basis(layout.kind, lam)
    p_th = sum(t * c for t, c in zip(basis, coef_th))
    p_sh = sum(t * c for t, c in zip(basis, coef_sh))
    J_th = sum(t * c for t, c in zip(basis, jc_th))
    J_sh = sum(t * c for t, c in zip(basis, jc_sh))
    t_sh = R_th @ J_th + t_th - R_sh @ J_sh
    pred_th = R_th @ ca.reshape(p_th, 3, n_th) + ca.repmat(t_th, 1, n_th)
    pred_sh = R_sh @ ca.reshape(p_sh, 3, n_sh) + ca.repmat(t_sh, 1, n_sh)
    resid = (obs - ca.horzcat(pred_th, pred_sh)) * ca.repmat(vis.T, 3, 1)
    sqrt_w = ca.horzcat(ca.repmat(ca.sqrt(w[0]), 1, n_th), ca.repmat(ca.sqrt(w[1]), 1, n_sh))
    r = ca.vec(resid * ca.repmat(sqrt_w, 3, 1))
    if layout.free_lambda and nl:
        r = ca.vertcat(r, (ca.vertcat(*lam) - ca.vertcat(*lam_pose)) / tau)
    empty = ca.SX(0, 1)
    name = f"frame_{layout.kind}_{n_th}_{n_sh}_{int(layout.free_lambda)}"
    residual = ca.Function(
        f"{name}_rj", [x, pf, ps], [r, ca.densify(ca.jacobian(r, x))], ["x", "pf", "ps"], ["r", "J"], {"cse": True}
    )
    full = ca.Function(
        name,
        [x, pf, ps],
        [
            r,
            angles,
            ca.vertcat(*lam) if nl else empty,
            ca.vertcat(*lam_pose) if nl else empty,
            t_sh,
            ca.sum1(resid**2).T,
        ],
        ["x", "pf", "ps"],
        ["r", "angles", "lam", "lam_pose", "t_shank", "sq"],
        {"cse": True},
    )
    return residual, full


LIKELIHOODS = ("gaussian", "student_t")


@lru_cache(maxsize=None)
def log_posterior_model(layout: Layout, likelihood: str = "gaussian") -> tuple[ca.Function, ca.Function]:
    """Per-frame log posterior built on :func:`frame_model`'s marker model.

    With segment weights w_k = 1/σ_k² in ``pf`` and ``ps`` extended by (ν, c_ν):

    - Gaussian marker likelihood, per visible marker j of segment k:
      ℓ_j = -½ w_k ‖e_j‖² + (3/2) log w_k - (3/2) log 2π;
    - Student-t (3-D, ν degrees of freedom, scale σ_k):
      ℓ_j = c_ν + (3/2) log w_k - (ν+3)/2 · log(1 + w_k ‖e_j‖²/ν), with
      c_ν = lnΓ((ν+3)/2) - lnΓ(ν/2) - (3/2) ln(νπ) computed by the caller;
    - λ prior (free λ only): N(λ(δ(R)), τ²) per component;
    - rotation prior: uniform on SO(3), i.e. the chart's Haar density -2 log(1 + ‖a‖²/4)
      per segment; translations flat.

    Gaps contribute nothing.

    Returns
    -------
    logp : casadi.Function
        ``(x, pf, ps_post) -> (logp, loglik[n_markers], angles[3], lam[n_lambda])``.
    derivatives : casadi.Function
        ``(x, pf, ps_post) -> (logp, grad[n_x], hess[n_x, n_x])``.
    """
    if likelihood not in LIKELIHOODS:
        raise InputError(f"Expected likelihood to be one of {', '.join(LIKELIHOODS)}, got {likelihood!r}.")
    full = frame_model(layout)[1]
    x = ca.SX.sym("x", layout.n_x)
    pf = ca.SX.sym("pf", layout.n_frame_param)
    ps = ca.SX.sym("ps", layout.n_shape_param + 2)
    n_th, n = layout.n_thigh, layout.n_markers
    _, angles, lam, lam_pose, _, sq = full(x, pf, ps[: layout.n_shape_param])
    nu, c_nu = ps[layout.n_shape_param], ps[layout.n_shape_param + 1]
    tau = ps[layout.n_shape_param - 1]
    vis = pf[3 * n : 4 * n]
    w = ca.vertcat(ca.repmat(pf[4 * n], n_th, 1), ca.repmat(pf[4 * n + 1], n - n_th, 1))
    if likelihood == "gaussian":
        ll = -0.5 * w * sq + 1.5 * ca.log(w) - 1.5 * np.log(2 * np.pi)
    else:
        ll = c_nu + 1.5 * ca.log(w) - (nu + 3) / 2 * ca.log(1 + w * sq / nu)
    ll = ll * vis
    logp = ca.sum1(ll)
    if layout.free_lambda and layout.n_lambda:
        z = (lam - lam_pose) / tau
        logp += ca.sum1(-0.5 * z**2 - ca.log(tau) - 0.5 * np.log(2 * np.pi))
    for a in (x[0:3], x[6:9]):
        logp += -2 * ca.log(1 + ca.dot(a, a) / 4)
    name = f"logpost_{layout.kind}_{n_th}_{layout.n_shank}_{int(layout.free_lambda)}_{likelihood}"
    density = ca.Function(name, [x, pf, ps], [logp, ll, angles, lam], ["x", "pf", "ps"],
                          ["logp", "loglik", "angles", "lam"], {"cse": True})
    hess, grad = ca.hessian(logp, x)
    derivatives = ca.Function(f"{name}_d", [x, pf, ps], [logp, grad, ca.densify(hess)], ["x", "pf", "ps"],
                              ["logp", "grad", "hess"], {"cse": True})
    return density, derivatives
