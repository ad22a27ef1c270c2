"""Frames, Grood & Suntay angles and rigid fits against scipy and analytic answers."""

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probskin import conventions as cv
from probskin.kinematics import fit_rigid, knee_angles, knee_rotation, transform_points


@pytest.mark.parametrize("side", cv.SIDES)
def test_angles_round_trip_against_scipy(side):
    rng = np.random.default_rng(1)
    angles = rng.uniform([-0.3, -0.5, -0.8], [2.3, 0.5, 0.8], size=(500, 3))
    R = knee_rotation(angles, side)
    s = cv.side_sign(side)
    expected = Rotation.from_euler("ZXY", angles * [-1, s, s]).as_matrix()
    np.testing.assert_allclose(R, expected, atol=1e-12)
    np.testing.assert_allclose(knee_angles(np.eye(3), R, side), angles, atol=1e-9)
    # relative rotation is what matters: a common thigh orientation changes nothing
    R_th = Rotation.random(500, random_state=2).as_matrix()
    np.testing.assert_allclose(knee_angles(R_th, R_th @ R, side), angles, atol=1e-9)


def test_design_example_right_knee():
    R = Rotation.from_euler("ZXY", np.deg2rad([-30, 5, 10])).as_matrix()
    np.testing.assert_allclose(np.rad2deg(knee_angles(np.eye(3), R, "right")), [30, 5, 10], atol=1e-12)


@pytest.mark.parametrize("side", cv.SIDES)
def test_symbolic_angles_match_numeric(side):
    rng = np.random.default_rng(3)
    angles = rng.uniform([-0.3, -0.5, -0.8], [2.3, 0.5, 0.8], size=(50, 3))
    R = knee_rotation(angles, side)
    np.testing.assert_allclose(np.stack(cv.knee_angles_from_matrix(R, side), -1), angles, atol=1e-12)
    X = ca.SX.sym("R", 3, 3)
    ops = type(cv.NUMPY_OPS)(atan2=ca.atan2, asin=ca.asin, get=lambda M, i, j: M[i, j])
    f = ca.Function("f", [X], [ca.vertcat(*cv.knee_angles_from_matrix(X, side, ops))])
    for a, r in zip(angles, R):
        np.testing.assert_allclose(np.array(f(r)).ravel(), a, atol=1e-12)


@pytest.mark.parametrize("side", cv.SIDES)
def test_frames_orthonormal_right_handed(side):
    rng = np.random.default_rng(4)
    s = cv.side_sign(side)
    hip = np.array([0.0, 0.42, 0.0]) + rng.normal(0, 0.01, (20, 3))
    le = np.array([0, 0, 0.045 * s]) + rng.normal(0, 0.003, (20, 3))
    me = np.array([0, 0, -0.045 * s]) + rng.normal(0, 0.003, (20, 3))
    R, kjc = cv.thigh_frame(hip, le, me, side)
    np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # axes: y towards the hip, z to the subject's right (lateral for a right leg)
    assert np.all(np.einsum("fi,fi->f", R[:, :, 1], hip - kjc) > 0)
    assert np.all(s * np.einsum("fi,fi->f", R[:, :, 2], le - me) > 0)
    Rs, origin = cv.shank_frame(kjc, le + [0, -0.4, 0.01], me + [0, -0.4, -0.01], side)
    np.testing.assert_allclose(np.linalg.det(Rs), 1.0, atol=1e-12)
    np.testing.assert_array_equal(origin, kjc)


def test_degenerate_landmarks_are_refused():
    p = np.array([0.0, 0.4, 0.0])
    with pytest.raises(ValueError, match="distinct landmarks for the thigh medio-lateral"):
        cv.thigh_frame(p, np.zeros(3), np.zeros(3), "right")
    with pytest.raises(ValueError, match="collinear"):
        cv.thigh_frame(p, np.array([0, 0.1, 0.0]), np.array([0, -0.1, 0.0]), "right")
    with pytest.raises(ValueError, match="side 'right' or 'left'"):
        cv.side_sign("up")


def test_rigid_fit_matches_align_vectors_with_noise_and_weights():
    rng = np.random.default_rng(5)
    local = rng.normal(0, 0.05, (6, 3))
    R = Rotation.random(30, random_state=6).as_matrix()
    t = rng.normal(0, 0.5, (30, 3))
    obs = transform_points(R, t, local) + rng.normal(0, 0.002, (30, 6, 3))
    w = rng.uniform(0.5, 2.0, 6)
    fit = fit_rigid(local, obs, w)
    for f in range(30):
        cw = (w[:, None] * obs[f]).sum(0) / w.sum()
        cl = (w[:, None] * local).sum(0) / w.sum()
        rot, _ = Rotation.align_vectors(obs[f] - cw, local - cl, weights=w)
        np.testing.assert_allclose(fit.R[f], rot.as_matrix(), atol=1e-10)
        resid = obs[f] - (local @ fit.R[f].T + fit.t[f])
        np.testing.assert_allclose(fit.residual[f], np.sum(w * np.sum(resid**2, 1)), rtol=1e-10)


def test_rigid_fit_with_gaps_flags_frames_below_three_markers():
    rng = np.random.default_rng(7)
    local = rng.normal(0, 0.05, (4, 3))
    R = Rotation.random(5, random_state=8).as_matrix()
    t = rng.normal(0, 0.5, (5, 3))
    obs = transform_points(R, t, local)
    obs[1, 0] = np.nan  # three left: exact
    obs[2, :2] = np.nan  # two left: invalid
    fit = fit_rigid(local, obs)
    np.testing.assert_array_equal(fit.valid, [True, True, False, True, True])
    np.testing.assert_array_equal(fit.n_visible, [4, 3, 2, 4, 4])
    np.testing.assert_allclose(fit.R[fit.valid], R[fit.valid], atol=1e-12)
    assert np.all(np.isnan(fit.R[2])) and np.isnan(fit.residual[2])
    with pytest.raises(ValueError, match="read-only"):
        fit.R[0, 0, 0] = 1.0


@pytest.mark.parametrize("seq", ["ZXY", "XYZ", "ZYX", "YXZ", "XZY", "YZX"])
def test_tait_bryan_formulas_match_scipy_for_every_sequence(seq):
    from probskin.kinematics.angles import euler_matrix, matrix_euler

    rng = np.random.default_rng(4)
    euler = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(400, 3))
    np.testing.assert_allclose(euler_matrix(euler, seq), Rotation.from_euler(seq, euler).as_matrix(), atol=1e-13)
    R = Rotation.random(400, random_state=5)
    np.testing.assert_allclose(matrix_euler(R.as_matrix(), seq), R.as_euler(seq), atol=1e-10)


def test_missing_orientation_gives_nan_angles():
    R = np.stack([np.eye(3), np.full((3, 3), np.nan)])
    out = knee_angles(R, R, "right")
    assert np.all(out[0] == 0) and np.all(np.isnan(out[1]))
