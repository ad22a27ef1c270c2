"""The bones of a modal subject and how its knee moves (right-leg form, SI units).

Flexion is about a fixed functional axis tilted a few degrees from the epicondylar axis and
offset from the knee centre, then adduction about the tibial anterior axis, then axial rotation
about the tibial long axis. Tibial rotation is coupled to flexion by a smoothstep-plus-linear
law (:func:`coupled_rotation`), adduction by a quadratic law, anterior tibial translation by a
polynomial law; the thigh turns about the hip centre by the hip flexion angle
(:func:`bone_poses`). Every function takes the subject's drawn parameters ``p``
(:attr:`ModalSubject.params <probskin.simulate.modal.ModalSubject>`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from probskin.simulate.modal.artefact import FLEXION_REF
from probskin.simulate.modal.sources import DEG


def _rot(axis_angle):
    return Rotation.from_rotvec(np.asarray(axis_angle, float)).as_matrix()


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def femur_points(p: dict) -> dict[str, np.ndarray]:
    """Greater trochanter, epicondyles and hip centre in the femur frame (3,), m."""
    half = p["epicondylar_width"] / 2
    return {
        "GT": np.array([0.0, p["thigh_length"], 0.0]),
        "LE": np.array([0.0, 0.0, half]),
        "ME": np.array([0.0, 0.0, -half]),
        "HJC": np.array([0.0, p["thigh_length"] + p["hip_proximal"], -p["hip_medial"]]),
    }


def tibia_points(p: dict) -> dict[str, np.ndarray]:
    """The malleoli in the tibia frame (3,), m, turned by the tibial torsion."""
    tau, half = p["tibial_torsion"], p["malleolar_width"] / 2
    ajc = np.array([0.0, -p["shank_length"], 0.0])
    h = np.array([-half * np.sin(tau), -p["malleolar_drop"] / 2, half * np.cos(tau)])
    return {"LM": ajc + h, "MM": ajc - h}


def rotation_scale(p: dict, flexion):
    """Share of the 90° rotation range available at ``flexion`` (rad): the screw-home lock."""
    lock = p["rotation_lock"]
    return lock + (1 - lock) * _smoothstep(np.asarray(flexion) / (90 * DEG))


def coupled_rotation(p: dict, flexion):
    """Internal tibial rotation coupled to ``flexion``, rad."""
    f = np.asarray(flexion, float)
    base = _smoothstep(f / p["coupled_rotation_knee"])
    extra = p["coupled_rotation_slope"] * np.maximum(f - p["coupled_rotation_knee"], 0) / (90 * DEG)
    return p["coupled_rotation"] * (base + extra)


def knee_pose(p: dict, flexion, voluntary, translation: bool = True):
    """Tibia pose in the femur frame at each frame.

    Parameters
    ----------
    p : dict
    flexion, voluntary : ndarray, shape (n,), rad
        Knee flexion and the voluntary internal rotation added to the coupled one.
    translation : bool
        False: the flexion axis through the knee centre and no anterior translation.

    Returns
    -------
    R_FT : ndarray, shape (n, 3, 3)
    origin : ndarray, shape (n, 3), m
    rotation : ndarray, shape (n,), rad
        The knee's axial rotation, coupled plus voluntary.
    """
    f = np.asarray(flexion, float)
    bx, by = p["axis_tilt"]
    axis = _rot([0, by, 0]) @ _rot([bx, 0, 0]) @ np.array([0.0, 0.0, 1.0])
    R_flex = Rotation.from_rotvec(-f[:, None] * axis[None, :]).as_matrix()
    add = p["neutral_varus"] + p["coupled_adduction"] * (f / (90 * DEG)) ** 2
    rot = coupled_rotation(p, f) + np.asarray(voluntary, float)
    R_add = Rotation.from_rotvec(add[:, None] * np.array([[1.0, 0, 0]])).as_matrix()
    R_ax = Rotation.from_rotvec(rot[:, None] * np.array([[0, 1.0, 0]])).as_matrix()
    R_FT = R_flex @ R_add @ R_ax
    if translation:
        d = p["axis_offset"]
        u = f / FLEXION_REF
        origin = d - np.einsum("fij,j->fi", R_flex, d)
        origin = origin + R_FT[:, :, 0] * (p["anterior_translation"] * 0.5 * (u + u**2))[:, None]
    else:
        origin = np.zeros((f.shape[0], 3))
    return R_FT, origin, rot


def bone_poses(p: dict, hip, flexion, voluntary, hjc_lab, translation: bool = True):
    """Lab poses of femur and tibia (right-leg form) from the hip flexion, the knee's drive and
    the hip centre's path ``hjc_lab`` (n, 3), m: ``R_lab_F, o_F, R_lab_T, o_T, rotation``."""
    tilt = _rot(p["seated_tilt"])
    R_lab_F = Rotation.from_rotvec(np.asarray(hip)[:, None] * np.array([[0, 0, 1.0]])).as_matrix() @ tilt
    o_F = hjc_lab - np.einsum("fij,j->fi", R_lab_F, femur_points(p)["HJC"])
    R_FT, o_FT, rot = knee_pose(p, flexion, voluntary, translation)
    R_lab_T = R_lab_F @ R_FT
    o_T = o_F + np.einsum("fij,fj->fi", R_lab_F, o_FT)
    return R_lab_F, o_F, R_lab_T, o_T, rot
