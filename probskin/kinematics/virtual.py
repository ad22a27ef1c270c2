"""Virtual points: hip joint centre regressions and midpoints, computed per frame from markers.

Pure numpy, vectorised over frames. A frame where an input marker is a gap (NaN) gives NaN.

Pelvic frame of the regressions (Harrington et al. 2007, Bell et al. 1990; the ISB pelvis
frame of Wu et al. 2002), with the same axis names as probskin's segment frames:

- origin: mid-ASIS, ``(RASIS + LASIS) / 2``;
- z: unit(RASIS − LASIS), to the subject's right;
- x: the component of ``mid-ASIS − mid-PSIS`` perpendicular to z, normalised: anterior;
- y: z × x, superior. Right-handed: x × y = z.

The mid-PSIS point is the midpoint of the two PSIS markers, or a sacral marker placed
between them (the usual substitute when only a sacrum marker exists).

With pelvic width PW = ‖RASIS − LASIS‖ and pelvic depth PD = ‖mid-ASIS − mid-PSIS‖, the
hip joint centre in that frame is, with s = +1 for the right hip and −1 for the left:

- ``harrington2007`` (Harrington et al. 2007, the single-predictor equations they propose
  for the supero-inferior and medio-lateral directions):
  x = −0.24 PD − 9.9 mm, y = −0.30 PW − 10.9 mm, z = s (0.33 PW + 7.3 mm);
- ``bell1990`` (Bell et al. 1990, from the ASIS distance only):
  x = −0.19 PW, y = −0.30 PW, z = s 0.36 PW.

The regressions were fitted to landmark positions; probskin uses the marker centres as they
are, without a correction for marker radius or skin thickness (see ``docs/real-data.md``).

References
----------
Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007). Prediction of the hip
joint centre in adults, children, and patients with cerebral palsy based on magnetic
resonance imaging. J Biomech 40:595-602.
Bell AL, Pedersen DR, Brand RA (1990). A comparison of the accuracy of several hip center
location prediction methods. J Biomech 23:617-621.
Wu G et al. (2002). ISB recommendation on definitions of joint coordinate system of various
joints for the reporting of human joint motion - part I: ankle, hip, and spine. J Biomech
35:543-548.
"""

from __future__ import annotations

import numpy as np

from probskin import conventions as cv

__all__ = ["HIP_REGRESSIONS", "hip_joint_centre", "midpoint", "pelvic_frame"]

_MM = 1.0 / cv.MM_PER_M
#: Hip joint centre regressions: name -> ((x_PD, x_PW, x_0), (y_PD, y_PW, y_0), (z_PD, z_PW, z_0)),
#: the coordinate in the pelvic frame being c_PD · PD + c_PW · PW + c_0 (m), z before the side sign.
HIP_REGRESSIONS = {
    "harrington2007": ((-0.24, 0.0, -9.9 * _MM), (0.0, -0.30, -10.9 * _MM), (0.0, 0.33, 7.3 * _MM)),
    "bell1990": ((0.0, -0.19, 0.0), (0.0, -0.30, 0.0), (0.0, 0.36, 0.0)),
}


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(norm < cv.MIN_LANDMARK_DISTANCE_M):
        raise ValueError(
            f"Expected distinct pelvis markers for the {what}, got points less than "
            f"{cv.MIN_LANDMARK_DISTANCE_M * cv.MM_PER_M:.0f} mm apart; check the pelvis marker labels."
        )
    return v / norm


def pelvic_frame(
    right_asis: np.ndarray, left_asis: np.ndarray, mid_psis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The regressions' pelvic frame (see the module docstring).

    Parameters
    ----------
    right_asis, left_asis : ndarray, shape (..., 3), m
    mid_psis : ndarray, shape (..., 3), m
        Midpoint of the PSIS markers, or a sacral marker.

    Returns
    -------
    R_lab_pelvis : ndarray, shape (..., 3, 3)
        Columns x (anterior), y (superior), z (right) in the lab; NaN where an input is NaN.
    origin : ndarray, shape (..., 3), m
        Mid-ASIS.

    Raises
    ------
    ValueError
        If, in a frame without gaps, the ASIS markers coincide or the mid-PSIS point lies on
        the line through them.
    """
    right_asis, left_asis, mid_psis = (np.asarray(a, dtype=float) for a in (right_asis, left_asis, mid_psis))
    origin = 0.5 * (right_asis + left_asis)
    z = _unit(right_asis - left_asis, "pelvis medio-lateral axis")
    depth = origin - mid_psis
    x = _unit(depth - np.sum(depth * z, axis=-1, keepdims=True) * z, "pelvis anterior axis")
    return np.stack([x, np.cross(z, x), z], axis=-1), origin


def hip_joint_centre(
    method: str, right_asis: np.ndarray, left_asis: np.ndarray, mid_psis: np.ndarray, side: str
) -> np.ndarray:
    """Hip joint centre by a regression on the pelvis markers.

    Parameters
    ----------
    method : {"harrington2007", "bell1990"}
    right_asis, left_asis : ndarray, shape (..., 3), m
    mid_psis : ndarray, shape (..., 3), m
        Midpoint of the PSIS markers, or a sacral marker (``bell1990`` uses it only to orient
        the frame).
    side : {"right", "left"}
        Which hip.

    Returns
    -------
    ndarray, shape (..., 3), m
        The hip joint centre in the lab; NaN where an input is NaN.

    Raises
    ------
    ValueError
        On an unknown method or side, or degenerate pelvis markers (see :func:`pelvic_frame`).
    """
    try:
        coefficients = np.array(HIP_REGRESSIONS[method])
    except KeyError:
        raise ValueError(
            f"Expected a hip joint centre regression among {', '.join(HIP_REGRESSIONS)}, got {method!r}."
        ) from None
    s = cv.side_sign(side)
    R, origin = pelvic_frame(right_asis, left_asis, mid_psis)
    pw = np.linalg.norm(np.asarray(right_asis, float) - np.asarray(left_asis, float), axis=-1)
    pd = np.linalg.norm(origin - np.asarray(mid_psis, float), axis=-1)
    predictors = np.stack([pd, pw, np.ones_like(pw)], axis=-1)
    local = predictors @ coefficients.T * np.array([1.0, 1.0, s])
    return origin + np.einsum("...ij,...j->...i", R, local)


def midpoint(points: np.ndarray) -> np.ndarray:
    """Mean of several points per frame.

    Parameters
    ----------
    points : ndarray, shape (..., k, 3), m

    Returns
    -------
    ndarray, shape (..., 3), m
        NaN (all three coordinates) in a frame where any coordinate of any point is NaN.
    """
    points = np.asarray(points, dtype=float)
    gap = np.isnan(points).any(axis=(-2, -1))
    return np.where(gap[..., None], np.nan, np.mean(points, axis=-2))
