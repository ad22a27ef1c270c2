"""From draws of what the markers cannot see to knee angles, and the band's parts.

**Propagation.** A segment frame error (rotation ΔR_k, origin offset a_k) changes the
estimate in two ways: the estimated frame is the bone frame rotated by ΔR_k, and the two
segments' estimated knee centres no longer mark the same point, which the coincidence
constraint absorbs by rotating the segments. The first is exact,
R_knee = ΔR_th · R_knee^est · ΔR_shᵀ; the second is linear, A_est + S Δ with
Δ = R_kneeᵀ a_th − a_sh and S = ∂A/∂J_sh the sensitivity of each frame's posterior mode to
the shank's local knee centre (:func:`probskin.inference.posterior.knee_centre_sensitivity`).
For the cluster perturbation ΔR_k = exp(ω_k) and a_k = v_k − ω_k × c_k.

What the band does not include is stated in
:func:`~probskin.inference.discrepancy.prior.band_statement`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from probskin import conventions as cv
from probskin.frozen import FrozenDict
from probskin.inference.discrepancy.draws import Perturbations
from probskin.kinematics import knee_angles, knee_rotation
from probskin.shapes import ShapeModel


def _landmark_frame_errors(calibrations: Sequence, side: str, offset: Mapping[str, np.ndarray]):
    """Per draw and posture, each segment's frame error from offset landmarks: rotation
    vectors and origin offsets, thigh and shank, each (n_draws, P, 3), in the true frame."""
    keys = list(calibrations[0].landmarks_local)
    proximal = next(k for k in keys if k in cv.PROXIMAL_THIGH_LANDMARKS)
    rv_th, o_th, rv_sh, o_sh = [], [], [], []
    for cal in calibrations:
        lm = {key: cal.landmarks_local[key] + offset[key] for key in keys}
        R_th, kjc = cv.thigh_frame(lm[proximal], lm["lateral_epicondyle"], lm["medial_epicondyle"], side)
        # thigh coordinates -> shank coordinates at this posture: R_kneeᵀ
        kjc_sh = kjc @ knee_rotation(cal.angles, side)
        R_sh, _ = cv.shank_frame(kjc_sh, lm["lateral_malleolus"], lm["medial_malleolus"], side)
        rv_th.append(Rotation.from_matrix(R_th).as_rotvec())
        rv_sh.append(Rotation.from_matrix(R_sh).as_rotvec())
        o_th.append(kjc)
        o_sh.append(kjc_sh)
    return tuple(np.stack(v, axis=1) for v in (rv_th, o_th, rv_sh, o_sh))


def _rotations(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices of rotation vectors (..., 3) rad (Rodrigues' formula)."""
    v = np.asarray(rotvec, float)
    theta2 = np.sum(v * v, axis=-1)[..., None, None]
    theta = np.sqrt(theta2)
    small = theta2 < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)  # sin θ / θ
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / safe**2)  # (1 - cos θ) / θ²
    # I + a K + b K², with K² = v vᵀ − θ² I written out (a batched 3 × 3 matmul is the slow part)
    R = b * (v[..., :, None] * v[..., None, :])
    diagonal = 1.0 - b[..., 0, 0] * theta2[..., 0, 0]
    for i in range(3):
        R[..., i, i] += diagonal
    av = a[..., 0] * v
    R[..., 0, 1] -= av[..., 2]
    R[..., 0, 2] += av[..., 1]
    R[..., 1, 2] -= av[..., 0]
    R[..., 1, 0] += av[..., 2]
    R[..., 2, 0] -= av[..., 1]
    R[..., 2, 1] += av[..., 0]
    return R


def perturbed_angles(angles: np.ndarray, map_angles: np.ndarray, sensitivity: np.ndarray, shape: ShapeModel,
                     calibrations: Sequence, draws: Perturbations) -> np.ndarray:
    """Knee-angle draws with the shape discrepancy and landmark error of ``draws`` applied.

    Parameters
    ----------
    angles : ndarray, shape (n_draws, n, 3), rad
        Draws of the marker posterior.
    map_angles : ndarray, shape (n, 3), rad
        Where each frame is (for the shape's posture weights and cluster centroid).
    sensitivity : ndarray, shape (n, 3, 3), rad/m
        ∂(angles)/∂(shank knee centre) of each frame's posterior mode.
    shape : ShapeModel
    calibrations : sequence of Calibration
        In ``shape.calibration_names`` order.
    draws : Perturbations
        From :func:`draw_perturbations` (or chosen by hand).

    Returns
    -------
    ndarray, shape (n_draws, n, 3), rad
    """
    n_draws, n, _ = angles.shape
    side = shape.side
    weights = shape.posture_weights(map_angles)  # (n, P)
    lam = shape.lambda_from_angles(map_angles)
    rv = [draws.omega[:, :, k] for k in range(2)]  # frame-error rotation vectors (n_draws, n, 3)
    offset = []  # a_k: the estimated knee centre's offset from the true one, segment frame
    for k, seg in enumerate(cv.SEGMENTS):
        centroid = shape.local_points(seg, [lam[:, i] for i in range(shape.n_lambda)]).mean(axis=-2)
        offset.append(draws.translation[:, :, k] - np.cross(rv[k], np.broadcast_to(centroid, (n, 3))[None]))
    R_cal = [np.eye(3), np.eye(3)]
    if draws.landmarks:
        rv_th, o_th, rv_sh, o_sh = (np.einsum("np,dpa->dna", weights, e)
                                    for e in _landmark_frame_errors(calibrations, side, draws.landmarks))
        R_cal = [_rotations(rv_th), _rotations(rv_sh)]
        offset = [offset[0] + o_th, offset[1] + o_sh]
    mismatch = np.einsum("dnji,dnj->dni", knee_rotation(angles, side), offset[0]) - offset[1]
    consistent = angles + np.einsum("nij,dnj->dni", sensitivity, mismatch)
    dR = [R_cal[k] @ _rotations(rv[k]) for k in range(2)]
    # R_knee = ΔR_th · R(consistent) · ΔR_shᵀ, and knee_angles(A, B) is the angles of Aᵀ B
    return knee_angles(np.swapaxes(dR[0], -1, -2), knee_rotation(consistent, side) @ np.swapaxes(dR[1], -1, -2), side)


#: The parts of the band whose SDs :func:`part_sds` reports, in that order.
BAND_PARTS = ("markers", "landmarks", "shape")


def part_sds(angles: np.ndarray, map_angles: np.ndarray, sensitivity: np.ndarray, shape: ShapeModel,
             calibrations: Sequence, draws: Perturbations) -> dict[str, np.ndarray]:
    """Each frame's SD of each part of the band: the marker model's draws, and the effect on
    them of the landmark error alone and of the shape discrepancy alone.

    The parts are independent, so their variances add to about the full band's; this says
    which one a trial's band is made of (more postures narrow the shape part, a better
    palpation the landmark part, neither the marker part).

    Parameters
    ----------
    angles, map_angles, sensitivity, shape, calibrations, draws
        As for :func:`perturbed_angles`.

    Returns
    -------
    dict of str to ndarray, shape (n, 3), rad
        Keyed by :data:`BAND_PARTS`; a part the draws do not hold is zero (to rounding).
    """
    zero = np.zeros_like(draws.omega)
    alone = {"landmarks": Perturbations(zero, zero, draws.landmarks),
             "shape": Perturbations(draws.omega, draws.translation, FrozenDict())}
    out = {"markers": angles.std(axis=0)}
    for part, only in alone.items():
        effect = perturbed_angles(angles, map_angles, sensitivity, shape, calibrations, only) - angles
        out[part] = effect.std(axis=0)
    return out


def parts_sentence(parts_deg: Mapping[str, Sequence[float]]) -> str:
    """One line of the band's SD by part (median over frames, deg), as ``probskin sample`` prints it.

    Parameters
    ----------
    parts_deg : mapping of str to sequence of 3 floats
        As ``diagnostics.json["band_parts_sd_deg"]``.
    """
    cells = ", ".join(f"{part} {' / '.join(f'{v:.1f}' for v in parts_deg[part])}" for part in BAND_PARTS
                      if part in parts_deg)
    return f"Band SD by part, median over frames (flexion / adduction / internal rotation, deg): {cells}."
