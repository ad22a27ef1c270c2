"""Grood & Suntay knee angles and their inverse.

The sequence and signs come from :mod:`probskin.conventions`. The intrinsic Tait-Bryan
decomposition is written out in numpy (the sampler converts millions of rotations); the
tests check it against scipy's ``Rotation``.

References
----------
Grood ES, Suntay WJ (1983). J Biomech Eng 105:136-144.
"""

from __future__ import annotations

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError

_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _sequence(seq: str) -> tuple[int, int, int, float]:
    """Axes (i, j, k) and parity of an intrinsic Tait-Bryan sequence such as "ZXY"."""
    if len(seq) != 3 or not seq.isupper() or len(set(seq)) != 3:
        raise InputError(f"Expected an intrinsic sequence of three distinct axes, got {seq!r}.")
    i, j, k = (_AXIS[a] for a in seq)
    return i, j, k, 1.0 if (j - i) % 3 == 1 else -1.0


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    a, b = (axis + 1) % 3, (axis + 2) % 3
    R[..., axis, axis] = 1.0
    R[..., a, a] = c
    R[..., b, b] = c
    R[..., a, b] = -s
    R[..., b, a] = s
    return R


def euler_matrix(euler: np.ndarray, seq: str = cv.EULER_SEQUENCE) -> np.ndarray:
    """Rotation matrices of intrinsic Tait-Bryan angles: R = R_i(e0) R_j(e1) R_k(e2).

    Parameters
    ----------
    euler : ndarray, shape (..., 3), rad
    seq : str
        Intrinsic sequence (scipy's upper-case notation).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    i, j, k, _ = _sequence(seq)
    e = np.asarray(euler, float)
    return _elementary(i, e[..., 0]) @ _elementary(j, e[..., 1]) @ _elementary(k, e[..., 2])


def matrix_euler(R: np.ndarray, seq: str = cv.EULER_SEQUENCE) -> np.ndarray:
    """Intrinsic Tait-Bryan angles of rotation matrices (inverse of :func:`euler_matrix`).

    The middle angle is in [-π/2, π/2], the others in (-π, π], as scipy's ``as_euler``; at
    gimbal lock (middle angle ±π/2) the split between the outer two is arbitrary.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3), rad
    """
    i, j, k, eps = _sequence(seq)
    R = np.asarray(R, float)
    middle = np.arcsin(np.clip(eps * R[..., i, k], -1.0, 1.0))
    first = np.arctan2(-eps * R[..., j, k], R[..., k, k])
    last = np.arctan2(-eps * R[..., i, j], R[..., i, i])
    return np.stack([first, middle, last], axis=-1)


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

    Examples
    --------
    With scipy's ``Rotation`` as an independent check: the shank turned 30 degrees about the
    thigh's z axis, in the negative sense (:mod:`probskin.conventions`), is a pure flexion of
    30 degrees.

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from probskin import knee_angles
    >>> R_lab_thigh = np.eye(3)
    >>> R_lab_shank = Rotation.from_euler("Z", -30, degrees=True).as_matrix()
    >>> angles = knee_angles(R_lab_thigh, R_lab_shank, "right")
    >>> bool(np.allclose(np.degrees(angles), [30, 0, 0]))
    True

    Intrinsic Z-X-Y angles (a, b, c) are (-flexion, adduction, internal rotation) on a right
    leg; a left leg mirrors adduction and internal rotation.

    >>> R_lab_shank = Rotation.from_euler("ZXY", [-30, 5, 10], degrees=True).as_matrix()
    >>> np.round(np.degrees(knee_angles(R_lab_thigh, R_lab_shank, "right")), 1)
    array([30.,  5., 10.])
    >>> np.round(np.degrees(knee_angles(R_lab_thigh, R_lab_shank, "left")), 1)
    array([ 30.,  -5., -10.])

    Orientations stack, one row of angles per frame; turning the whole leg in the lab leaves
    the knee angles as they were.

    >>> R_lab_thigh = Rotation.from_euler("Y", [[0], [45], [90]], degrees=True).as_matrix()
    >>> R_lab_thigh.shape
    (3, 3, 3)
    >>> np.round(np.degrees(knee_angles(R_lab_thigh, R_lab_thigh @ R_lab_shank, "right")), 1)
    array([[30.,  5., 10.],
           [30.,  5., 10.],
           [30.,  5., 10.]])
    """
    R_rel = np.swapaxes(np.asarray(R_lab_thigh, float), -1, -2) @ np.asarray(R_lab_shank, float)
    with np.errstate(invalid="ignore"):
        out = matrix_euler(R_rel) * _signs(side)
    return np.where(np.all(np.isfinite(R_rel), axis=(-2, -1))[..., None], out, np.nan)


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
    return euler_matrix(np.asarray(angles, float) * _signs(side))
