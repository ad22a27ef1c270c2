"""Minimise the per-frame CasADi model for all frames at once.

The default solver is a Levenberg-Marquardt iteration vectorised over frames: each iteration
evaluates the CasADi residual and Jacobian of every active frame in one call (CasADi maps a
function over the columns of its inputs) and solves the small damped normal equations of all
frames with one batched ``numpy.linalg.solve``. Each frame has its own damping, acceptance
and convergence test, so frames are solved independently, exactly as one stacked
block-diagonal NLP would be, without paying a solver call per frame.

Frames that do not converge are retried one by one with Ipopt (through ``casadi.nlpsol``,
silent) from two other starts — the solution of the previous frame (a warm start) and the
frame's own initial guess — and flagged with the solver's status if those fail as well. A
frame never aborts the trial.

References
----------
Moré JJ (1978). The Levenberg-Marquardt algorithm: implementation and theory. Lecture Notes
in Mathematics 630:105-116.
Wächter A, Biegler LT (2006). On the implementation of an interior-point filter line-search
algorithm for large-scale nonlinear programming. Math Program 106:25-57.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import pairwise

import casadi as ca
import numpy as np

from probskin.errors import InputError
from probskin.estimation.compiled import compiled
from probskin.estimation.problem import Layout, cayley_numpy, frame_model, reference_rotations

MAX_ITERATIONS = 100
STEP_TOL = 1e-9  # rad or m
REL_COST_TOL = 1e-10
GRAD_TOL = 1e-12
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                 "ipopt.max_iter": 200}

#: Ipopt outcomes whose point is accepted; "Search_Direction_Becomes_Too_Small" is what Ipopt
#: reports when a least-squares objective already sits at its numerical minimum.
IPOPT_ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
CONVERGED = "converged"
RETRIED = "converged_after_retry"
TOO_FEW = "too_few_markers"
#: The visible markers of a segment lie nearly on one line (:data:`probskin.kinematics.rigid.MIN_SPREAD_RATIO`).
COLLINEAR = "collinear_markers"


@dataclass(frozen=True)
class FrameSolution:
    """Per-frame optimum of the CasADi model.

    Attributes
    ----------
    x : ndarray, shape (n_frames, n_x)
        Chart coordinates and translations (and λ when free) at the optimum.
    R_thigh, R_shank : ndarray, shape (n_frames, 3, 3)
    t_thigh, t_shank : ndarray, shape (n_frames, 3), m
    angles : ndarray, shape (n_frames, 3), rad
    lam : ndarray, shape (n_frames, n_lambda)
    sq : ndarray, shape (n_frames, n_markers), m²
        Squared marker residuals (zero at gaps).
    cost : ndarray, shape (n_frames,)
        Objective ‖r‖² at the optimum.
    status : ndarray of str, shape (n_frames,)
    iterations : ndarray, shape (n_frames,), int
    """

    x: np.ndarray
    R_thigh: np.ndarray
    R_shank: np.ndarray
    t_thigh: np.ndarray
    t_shank: np.ndarray
    angles: np.ndarray
    lam: np.ndarray
    sq: np.ndarray
    cost: np.ndarray
    status: np.ndarray
    iterations: np.ndarray


#: Largest number of points (frames × repeats) evaluated by one mapped function; bigger sets are
#: split. Building a map costs time roughly in proportion to its size, so maps stay small and
#: are reused.
MAX_MAP = 1024


@lru_cache(maxsize=256)
def _mapped(F: ca.Function, m: int, r: int):
    """``F`` mapped over ``m`` frames (their own parameters, the shape parameters shared), then
    over ``r`` repeats of those frames (all parameters shared), and the map's buffer.

    The nested map reads each frame's parameters once however many points (walkers, draws)
    share them, instead of a copy of the parameter table per point.
    """
    mapped = compiled(F).map(f"{F.name()}_map{m}", "serial", m, [2], [])
    if r > 1:
        mapped = mapped.map(f"{F.name()}_map{m}x{r}", "serial", r, [1, 2], [])
    return mapped, mapped.buffer()


@lru_cache(maxsize=256)
def _out_shapes(F: ca.Function) -> tuple[tuple[int, int], ...]:
    """(n_cols, n_rows) of each output of ``F``."""
    return tuple((F.size2_out(i), F.size1_out(i)) for i in range(F.n_out()))


def _bucket(n: int) -> int:
    """Round a frame count up so that few map sizes serve every count with little padding:
    to even up to 64, to a multiple of 8 up to 256, then to a multiple of 32."""
    if n <= 1:
        return 1
    step = 2 if n <= 64 else 8 if n <= 256 else 32
    return -(-n // step) * step


def _spans(n: int, size: int) -> list[tuple[int, int]]:
    """``range(n)`` cut into nearly equal pieces of at most ``size``."""
    if n <= size:
        return [(0, n)]
    k = -(-n // size)
    edges = np.linspace(0, n, k + 1).round().astype(int)
    return list(pairwise(edges.tolist()))


def evaluate_frames(F: ca.Function, x: np.ndarray, pf: np.ndarray, ps: np.ndarray) -> list[np.ndarray]:
    """Evaluate a per-frame CasADi function for N points in few calls.

    Parameters
    ----------
    F : casadi.Function
        Inputs ``(x, pf, ps)``; dense outputs.
    x : ndarray, shape (N, n_x)
    pf : ndarray, shape (M, n_frame_param)
        Per-frame parameters; M divides N and row ``j % M`` serves point ``j`` (so many points
        of the same frames, e.g. all walkers, share one parameter table).
    ps : ndarray, shape (n_shape_param,)

    Returns
    -------
    list of ndarray
        One per output, shape (N, n_cols, n_rows) of each output's per-frame (n_rows × n_cols)
        value; vector outputs have n_cols = 1.
    """
    n, m = x.shape[0], pf.shape[0]
    if n % m:
        raise InputError(f"Expected the number of points ({n}) to be a multiple of the frames ({m}).")
    r = n // m
    X = np.ascontiguousarray(x, dtype=float).reshape(r, m, -1)
    outs = [np.empty((r, m) + shape) for shape in _out_shapes(F)]
    psb = np.ascontiguousarray(ps, dtype=float)
    for f0, f1 in _spans(m, MAX_MAP):
        mb = _bucket(f1 - f0)
        whole = mb == m  # every frame, no padding: the walkers' rows are contiguous
        frames = None if whole else np.arange(f0, f0 + mb).clip(max=f1 - 1)
        pfb = np.ascontiguousarray(pf if whole else pf[frames], dtype=float)
        for w0, w1 in _spans(r, max(1, MAX_MAP // mb)):
            rb = w1 - w0
            xb = X[w0:w1] if whole else np.ascontiguousarray(X[w0:w1][:, frames])
            res = [o[w0:w1] if whole else np.empty((rb, mb) + o.shape[2:]) for o in outs]
            _, (buf, run) = _mapped(F, mb, rb)
            buf.set_arg(0, memoryview(xb))
            buf.set_arg(1, memoryview(pfb))
            buf.set_arg(2, memoryview(psb))
            for i, res_i in enumerate(res):
                buf.set_res(i, memoryview(res_i))
            run()
            if not whole:
                for o, res_i in zip(outs, res):
                    o[w0:w1, f0:f1] = res_i[:, : f1 - f0]
    return [o.reshape((n,) + o.shape[2:]) for o in outs]


def _evaluate(F: ca.Function, x: np.ndarray, pf: np.ndarray, ps: np.ndarray, n_x: int):
    """Residuals (N, m) and Jacobians (N, m, n_x) of N frames."""
    r, J = evaluate_frames(F, x, pf, ps)
    return r[:, 0, :], J.transpose(0, 2, 1)


def levenberg_marquardt(layout: Layout, x0: np.ndarray, pf: np.ndarray, ps: np.ndarray):
    """Minimise ‖r(x)‖² frame by frame, vectorised over frames.

    Parameters
    ----------
    layout : Layout
    x0 : ndarray, shape (n_frames, n_x)
    pf : ndarray, shape (n_frames, n_frame_param)
    ps : ndarray, shape (n_shape_param,)

    Returns
    -------
    x : ndarray, shape (n_frames, n_x)
    cost : ndarray, shape (n_frames,)
    converged : ndarray of bool, shape (n_frames,)
    iterations : ndarray of int, shape (n_frames,)
    """
    F = frame_model(layout)[0]
    n_x = layout.n_x
    x = np.array(x0, float)
    n = x.shape[0]
    r, J = _evaluate(F, x, pf, ps, n_x)
    cost = np.sum(r * r, axis=1)
    mu = np.full(n, 1e-3)
    converged = np.zeros(n, bool)
    iterations = np.zeros(n, int)
    active = np.flatnonzero(np.isfinite(cost))
    eye = np.eye(n_x)
    for _ in range(MAX_ITERATIONS):
        if active.size == 0:
            break
        Ja, ra = J[active], r[active]
        g = np.einsum("fmi,fm->fi", Ja, ra)
        H = np.einsum("fmi,fmj->fij", Ja, Ja)
        small_grad = np.max(np.abs(g), axis=1) < GRAD_TOL
        damp = mu[active, None, None] * (H * eye + 1e-12 * eye)
        step = -np.linalg.solve(H + damp, g[..., None])[..., 0]
        x_try = x[active] + step
        r_try, J_try = _evaluate(F, x_try, pf[active], ps, n_x)
        cost_try = np.sum(r_try * r_try, axis=1)
        old = cost[active]
        better = np.isfinite(cost_try) & (cost_try <= old)
        acc = active[better]
        x[acc], r[acc], J[acc], cost[acc] = x_try[better], r_try[better], J_try[better], cost_try[better]
        mu[active] = np.where(better, np.maximum(mu[active] / 3.0, 1e-12), mu[active] * 4.0)
        iterations[active] += 1
        settled = (np.max(np.abs(step), axis=1) < STEP_TOL) | (old - cost_try <= REL_COST_TOL * old)
        done = (better & settled) | small_grad | (mu[active] > 1e12)
        converged[active[done]] = (better | small_grad)[done] & (mu[active[done]] <= 1e12)
        active = active[~done]
    return x, cost, converged, iterations


@lru_cache(maxsize=None)
def _ipopt(layout: Layout) -> ca.Function:
    F = frame_model(layout)[0]
    x = ca.SX.sym("x", layout.n_x)
    p = ca.SX.sym("p", layout.n_frame_param + layout.n_shape_param)
    r = F(x, p[: layout.n_frame_param], p[layout.n_frame_param :])[0]
    return ca.nlpsol(f"ipopt_{F.name()}", "ipopt", {"x": x, "p": p, "f": ca.sumsqr(r)}, IPOPT_OPTIONS)


def ipopt_frame(layout: Layout, x0: np.ndarray, pf: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, float, str]:
    """Solve one frame with Ipopt from ``x0``; returns (x, cost, Ipopt return status)."""
    solver = _ipopt(layout)
    sol = solver(x0=x0, p=np.concatenate([pf, ps]))
    return np.array(sol["x"]).ravel(), float(sol["f"]), solver.stats()["return_status"]


def solve_frames(
    layout: Layout,
    x0: np.ndarray,
    pf: np.ndarray,
    ps: np.ndarray,
    valid: np.ndarray,
    solver: str = "lm",
) -> FrameSolution:
    """Solve every valid frame; invalid frames are NaN with status ``too_few_markers``.

    Parameters
    ----------
    layout : Layout
    x0 : ndarray, shape (n_frames, n_x)
        Initial guesses (chart coordinates relative to the reference rotations in ``pf``).
    pf : ndarray, shape (n_frames, n_frame_param)
    ps : ndarray, shape (n_shape_param,)
    valid : ndarray of bool, shape (n_frames,)
    solver : {"lm", "ipopt"}
        ``lm``: vectorised Levenberg-Marquardt with Ipopt retries; ``ipopt``: Ipopt frame
        by frame, each warm-started from the previous frame's solution when that is better.

    Returns
    -------
    FrameSolution
    """
    if solver not in ("lm", "ipopt"):
        raise InputError(f"Expected solver 'lm' or 'ipopt', got {solver!r}.")
    n = x0.shape[0]
    x = np.full((n, layout.n_x), np.nan)
    cost = np.full(n, np.nan)
    status = np.full(n, TOO_FEW, dtype=object)
    iterations = np.zeros(n, int)
    idx = np.flatnonzero(valid)
    if idx.size and solver == "lm":
        xs, cs, ok, it = levenberg_marquardt(layout, x0[idx], pf[idx], ps)
        x[idx], cost[idx], iterations[idx] = xs, cs, it
        status[idx] = np.where(ok, CONVERGED, "not_converged")
        retry = idx[~ok]
    else:
        retry = idx
    for k in retry:
        # another start: the previous frame's solution (a warm start), then the frame's own guess
        starts = [x[k - 1]] if k > 0 and np.all(np.isfinite(x[k - 1])) else []
        starts.append(x0[k])
        results = [ipopt_frame(layout, start, pf[k], ps) for start in starts]
        good = [res for res in results if res[2] in IPOPT_ACCEPTED and np.isfinite(res[1])]
        if good:
            best = min(good, key=lambda res: res[1])
            x[k], cost[k] = best[0], best[1]
            status[k] = CONVERGED if solver == "ipopt" else RETRIED
        else:
            x[k], status[k] = np.nan, f"failed: {results[-1][2]}"
    return _finish(layout, x, pf, ps, cost, status, iterations)


def _finish(layout, x, pf, ps, cost, status, iterations) -> FrameSolution:
    n = x.shape[0]
    n_m = layout.n_markers
    ok = np.all(np.isfinite(x), axis=1)
    R_th = np.full((n, 3, 3), np.nan)
    R_sh = np.full((n, 3, 3), np.nan)
    t_sh = np.full((n, 3), np.nan)
    angles = np.full((n, 3), np.nan)
    lam = np.full((n, layout.n_lambda), np.nan)
    sq = np.full((n, n_m), np.nan)
    if ok.any():
        full = frame_model(layout)[1]
        out = dict(zip(full.name_out(), (o[:, 0, :] for o in evaluate_frames(full, x[ok], pf[ok], ps))))
        R0_th, R0_sh = reference_rotations(pf[ok], layout)
        R_th[ok] = R0_th @ cayley_numpy(x[ok, 0:3])
        R_sh[ok] = R0_sh @ cayley_numpy(x[ok, 6:9])
        t_sh[ok] = out["t_shank"]
        angles[ok] = out["angles"]
        lam[ok] = out["lam"]
        sq[ok] = out["sq"]
    t_th = np.where(ok[:, None], x[:, 3:6], np.nan)
    return FrameSolution(
        x=x, R_thigh=R_th, R_shank=R_sh, t_thigh=t_th, t_shank=t_sh, angles=angles, lam=lam, sq=sq,
        cost=cost, status=status.astype(str), iterations=iterations,
    )


__all__ = ["FrameSolution", "solve_frames", "levenberg_marquardt", "ipopt_frame"]
