"""Weighted least-squares rigid fit of a local point set to observed points, gap-aware.

A batched weighted Kabsch solution (singular value decomposition of the weighted
cross-covariance, with the reflection correction), equivalent to scipy's
``Rotation.align_vectors`` after centring but vectorised over frames.

References
----------
Söderkvist I, Wedin PÅ (1993). Determining the movements of the skeleton using
well-configured markers. J Biomech 26:1473-1477.
Challis JH (1995). A procedure for determining rigid body transformation parameters.
J Biomech 28:733-737.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_MARKERS = 3


@dataclass(frozen=True)
class RigidFit:
    """Per-frame rigid poses fitted to observed markers.

    Attributes
    ----------
    R : ndarray, shape (n_frames, 3, 3)
        Rotation from local to lab coordinates; NaN where ``valid`` is False.
    t : ndarray, shape (n_frames, 3), m
        Translation: ``lab = R @ local + t``.
    residual : ndarray, shape (n_frames,), m^2
        Weighted sum of squared marker residuals, eq. 2 of Moltedo & Sakka (ε_k).
    rms_m : ndarray, shape (n_frames,), m
        Root-mean-square marker residual over the visible markers.
    n_visible : ndarray, shape (n_frames,), int
        Markers used in each frame.
    valid : ndarray, shape (n_frames,), bool
        False where fewer than three markers were visible.
    """

    R: np.ndarray
    t: np.ndarray
    residual: np.ndarray
    rms_m: np.ndarray
    n_visible: np.ndarray
    valid: np.ndarray

    def __post_init__(self):
        for name in ("R", "t", "residual", "rms_m", "n_visible", "valid"):
            getattr(self, name).flags.writeable = False


def transform_points(R: np.ndarray, t: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Map local points into the lab: ``R @ p + t``.

    Parameters
    ----------
    R : ndarray, shape (n_frames, 3, 3)
    t : ndarray, shape (n_frames, 3), m
    local : ndarray, shape (n_markers, 3) or (n_frames, n_markers, 3), m

    Returns
    -------
    ndarray, shape (n_frames, n_markers, 3), m
    """
    local = np.asarray(local, float)
    spec = "fij,mj->fmi" if local.ndim == 2 else "fij,fmj->fmi"
    return np.einsum(spec, R, local) + t[:, None, :]


def fit_rigid(
    local: np.ndarray, observed: np.ndarray, weights: np.ndarray | None = None
) -> RigidFit:
    """Fit ``observed ≈ R @ local + t`` per frame by weighted least squares.

    Parameters
    ----------
    local : ndarray, shape (n_markers, 3) or (n_frames, n_markers, 3), m
        Marker coordinates in the segment frame.
    observed : ndarray, shape (n_frames, n_markers, 3), m
        Lab positions; a NaN coordinate marks a gap and drops that marker in that frame.
    weights : ndarray, shape (n_markers,), optional
        Non-negative marker weights (default all ones).

    Returns
    -------
    RigidFit
        Frames with fewer than three visible markers have NaN poses and ``valid=False``.
    """
    observed = np.asarray(observed, float)
    if observed.ndim == 2:
        observed = observed[None]
    n_frames, n_markers, _ = observed.shape
    local = np.broadcast_to(np.asarray(local, float), (n_frames, n_markers, 3))
    w = np.ones(n_markers) if weights is None else np.asarray(weights, float)
    visible = np.all(np.isfinite(observed), axis=-1) & (w > 0)
    wf = np.where(visible, w, 0.0)  # (n_frames, n_markers)
    n_visible = visible.sum(axis=1)
    valid = n_visible >= MIN_MARKERS
    obs = np.where(visible[..., None], observed, 0.0)
    wsum = np.where(valid, wf.sum(axis=1), 1.0)[:, None]
    c_obs = np.einsum("fm,fmi->fi", wf, obs) / wsum
    c_loc = np.einsum("fm,fmi->fi", wf, local) / wsum
    a = obs - c_obs[:, None]
    b = local - c_loc[:, None]
    H = np.einsum("fm,fmi,fmj->fij", wf, a, b)  # sum w a b^T
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(U @ Vt))
    d = np.where(d == 0, 1.0, d)
    D = np.ones((n_frames, 3))
    D[:, 2] = d
    R = (U * D[:, None, :]) @ Vt
    t = c_obs - np.einsum("fij,fj->fi", R, c_loc)
    pred = np.einsum("fij,fmj->fmi", R, local) + t[:, None]
    sq = np.where(visible, np.sum((obs - pred) ** 2, axis=-1), 0.0)
    residual = np.sum(wf * sq, axis=1)
    rms = np.sqrt(np.sum(sq, axis=1) / np.maximum(n_visible, 1))
    nan = ~valid
    R[nan] = np.nan
    t[nan] = np.nan
    residual[nan] = np.nan
    rms[nan] = np.nan
    return RigidFit(R=R, t=t, residual=residual, rms_m=rms, n_visible=n_visible, valid=valid)
