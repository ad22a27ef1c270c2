"""Grood & Suntay knee angles and their inverse, through scipy ``Rotation``.

The sequence and signs come from :mod:`probskin.conventions`.

References
----------
Grood ES, Suntay WJ (1983). J Biomech Eng 105:136-144.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from probskin import conventions as cv


def _signs(side: str) -> np.ndarray:
    s = cv.side_sign(side)
    return np.array(
        [sign * (s if uses else 1.0) for sign, uses in zip(cv.EULER_TO_ANGLE_SIGN, cv.ANGLE_USES_SIDE)]
    )


def knee_angles(R_lab_thigh: np.ndarray, R_lab_shank: np.ndarray, side: str) -> np.ndarray:
    """Knee angles of thigh and shank orientations.

    Parameters
    ----------
    R_lab_thigh, R_lab_shank : ndarray, shape (..., 3, 3)
        Segment orientations (columns = segment axes in the lab). NaN entries give NaN angles.
    side : {"right", "left"}

    Returns
    -------
    ndarray, shape (..., 3), rad
        Flexion, adduction (varus), internal rotation.
    """
    R_rel = np.swapaxes(np.asarray(R_lab_thigh, float), -1, -2) @ np.asarray(R_lab_shank, float)
    lead = R_rel.shape[:-2]
    flat = R_rel.reshape(-1, 3, 3)
    out = np.full((flat.shape[0], 3), np.nan)
    ok = np.all(np.isfinite(flat), axis=(1, 2))
    if np.any(ok):
        out[ok] = Rotation.from_matrix(flat[ok]).as_euler(cv.EULER_SEQUENCE) * _signs(side)
    return out.reshape(lead + (3,))


def knee_rotation(angles: np.ndarray, side: str) -> np.ndarray:
    """Relative rotation ``R_thigh_shank`` from knee angles (inverse of :func:`knee_angles`).

    Parameters
    ----------
    angles : ndarray, shape (..., 3), rad
        Flexion, adduction, internal rotation.
    side : {"right", "left"}

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    angles = np.asarray(angles, float)
    euler = angles.reshape(-1, 3) * _signs(side)
    R = Rotation.from_euler(cv.EULER_SEQUENCE, euler).as_matrix()
    return R.reshape(angles.shape[:-1] + (3, 3))
