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
#: Smallest ratio of the second to the first singular value of a cluster's centred markers.
#: The rotation about the cluster's long axis rests on the spread off that axis (the second
#: singular value s2): with marker noise σ its error is about σ / s2 (Söderkvist & Wedin 1993).
#: At a ratio of 0.05 a 150 mm cluster has s2 ≈ 5 mm, so 0.5 mm of noise already turns it by
#: about 5°; markers on one line (ratio ≈ noise / length, below 0.01) leave it undetermined, and
#: any angle about that line fits as well (internal rotation wrong by up to 180°). Real and
#: simulated clusters lie far above it: 0.30-0.95 for whole clusters, 0.068 for the worst
#: three-marker subset of the simulator's shank (docs/errors.md).
MIN_SPREAD_RATIO = 0.05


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
        False where fewer than three markers were visible, or where the visible markers lie
        nearly on one line (``collinear``).
    collinear : ndarray, shape (n_frames,), bool
        Frames with three or more visible markers whose spread off their common line is
        below :data:`MIN_SPREAD_RATIO` (:func:`spread_ratio`): the pose is not determined.
    """

    R: np.ndarray
    t: np.ndarray
    residual: np.ndarray
    rms_m: np.ndarray
    n_visible: np.ndarray
    valid: np.ndarray
    collinear: np.ndarray

    def __post_init__(self):
        for name in ("R", "t", "residual", "rms_m", "n_visible", "valid", "collinear"):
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


def spread_ratio(points: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """How far a point set is from lying on one line: s2 / s1 of its centred coordinates.

    Parameters
    ----------
    points : ndarray, shape (n_points, 3) or (n_frames, n_points, 3), m
    weights : ndarray, shape (n_points,) or (n_frames, n_points), optional
        Non-negative weights (0 drops a point, e.g. a gap); default all ones.

    Returns
    -------
    float or ndarray, shape (n_frames,)
        s2 / s1 of the weighted, centred points (0 for coincident points or fewer than two).
    """
    points = np.asarray(points, float)
    single = points.ndim == 2
    p = points[None] if single else points
    w = np.ones(p.shape[:2]) if weights is None else np.broadcast_to(np.asarray(weights, float), p.shape[:2])
    w = np.where(np.isfinite(p).all(axis=-1), w, 0.0)
    p = np.where(w[..., None] > 0, p, 0.0)
    wsum = np.maximum(w.sum(axis=1), 1e-300)[:, None]
    centred = (p - (np.einsum("fm,fmi->fi", w, p) / wsum)[:, None]) * np.sqrt(w)[..., None]
    s = np.linalg.svd(centred, compute_uv=False)
    ratio = np.divide(s[:, 1], s[:, 0], out=np.zeros(len(s)), where=s[:, 0] > 0)
    return float(ratio[0]) if single else ratio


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
        Frames with fewer than three visible markers, or whose visible markers lie nearly on
        one line in ``local`` (:data:`MIN_SPREAD_RATIO`), have NaN poses and ``valid=False``.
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
    collinear = (n_visible >= MIN_MARKERS) & (spread_ratio(local, wf) < MIN_SPREAD_RATIO)
    valid = (n_visible >= MIN_MARKERS) & ~collinear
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
    return RigidFit(R=R, t=t, residual=residual, rms_m=rms, n_visible=n_visible, valid=valid, collinear=collinear)
