"""Shape models reproduce each posture exactly, refuse degenerate sets, and agree in CasADi."""

import casadi as ca
import numpy as np
import pytest

from probskin.calibration import Calibration
from probskin.frozen import FrozenDict
from probskin.shapes import ShapeModel


def _cal(name, angles_deg, rng, side="right"):
    labels = {"thigh": ("T1", "T2", "T3", "T4"), "shank": ("S1", "S2", "S3")}
    return Calibration(
        name=name, side=side, angles=np.deg2rad(angles_deg), R_lab_thigh=np.eye(3), R_lab_shank=np.eye(3),
        kjc_lab=np.zeros(3), labels=FrozenDict(labels),
        local=FrozenDict({seg: rng.normal(0, 0.05, (len(lab), 3)) for seg, lab in labels.items()}),
        knee_centre=FrozenDict({"thigh": rng.normal(0, 0.005, 3), "shank": rng.normal(0, 0.005, 3)}),
        scatter_mm=FrozenDict({}), residual_mm=0.1, n_frames=10, source=name,
    )


@pytest.fixture
def corners():
    rng = np.random.default_rng(0)
    return [
        _cal("flexed_internal", [110, 2, 20], rng), _cal("flexed_external", [112, 1, -22], rng),
        _cal("extended_internal", [4, 0, 7], rng), _cal("extended_external", [3, -1, -6], rng),
    ]


def _check_reproduces_postures(shape, cals):
    for cal, lam in zip(cals, shape.posture_lambda):
        lam_list = list(lam)
        for seg in ("thigh", "shank"):
            np.testing.assert_allclose(shape.local_points(seg, lam_list), cal.local[seg], atol=1e-14)
            np.testing.assert_allclose(shape.knee_centre(seg, lam_list), cal.knee_centre[seg], atol=1e-14)
        np.testing.assert_allclose(shape.lambda_from_angles(cal.angles), lam, atol=1e-14)


def test_rigid_and_linear_reproduce_their_postures(corners):
    rigid = ShapeModel.rigid(corners[0])
    _check_reproduces_postures(rigid, corners[:1])
    np.testing.assert_allclose(rigid.local_points("thigh", []), corners[0].local["thigh"])
    lin = ShapeModel.linear(corners[0], corners[2])
    assert lin.delta == ("flexion",)
    _check_reproduces_postures(lin, [corners[0], corners[2]])
    np.testing.assert_allclose(lin.posture_lambda.ravel(), [0, 1])
    # halfway in flexion is the average of the two shapes (eq. 6)
    mid = lin.lambda_from_angles(0.5 * (corners[0].angles + corners[2].angles))
    np.testing.assert_allclose(
        lin.local_points("shank", list(mid)), 0.5 * (corners[0].local["shank"] + corners[2].local["shank"]), atol=1e-14
    )
    rot = ShapeModel.linear(corners[1], corners[0])
    assert rot.delta == ("internal_rotation",)


def test_bilinear_reproduces_four_postures_and_is_bilinear(corners):
    shape = ShapeModel.bilinear(corners)
    _check_reproduces_postures(shape, corners)
    lam = np.random.default_rng(1).uniform(-0.2, 1.2, (7, 2))
    p = shape.local_points("thigh", [lam[:, 0], lam[:, 1]])
    assert p.shape == (7, 4, 3)
    # linear in each λ with the other fixed: second differences vanish
    h = 0.1
    f = lambda a, b: shape.local_points("thigh", [np.array(a), np.array(b)])  # noqa: E731
    np.testing.assert_allclose(f(0.2, 0.5) - 2 * f(0.3, 0.5) + f(0.4, 0.5), 0, atol=1e-14)
    np.testing.assert_allclose(f(0.3, 0.2) - 2 * f(0.3, 0.2 + h) + f(0.3, 0.2 + 2 * h), 0, atol=1e-14)


def test_symbolic_evaluation_matches_numpy(corners):
    shape = ShapeModel.bilinear(corners)
    l1, l2 = ca.SX.sym("l1"), ca.SX.sym("l2")
    fun = ca.Function("p", [l1, l2], [shape.local_points("shank", [l1, l2]), shape.knee_centre("thigh", [l1, l2])])
    for a, b in [(0.0, 0.0), (0.3, 0.7), (1.1, -0.2)]:
        p, j = fun(a, b)
        np.testing.assert_allclose(np.array(p).reshape(-1, 3), shape.local_points("shank", [np.array(a), np.array(b)]))
        np.testing.assert_allclose(np.array(j).ravel(), shape.knee_centre("thigh", [np.array(a), np.array(b)]))


def test_refusals(corners):
    rng = np.random.default_rng(2)
    a, b = _cal("a", [30, 0, 0], rng), _cal("b", [33, 1, 2], rng)
    with pytest.raises(ValueError, match="differ by at least 5 deg of flexion, got 3.0 deg"):
        ShapeModel.linear(a, b, delta="flexion")
    with pytest.raises(ValueError, match="delta to be one of"):
        ShapeModel.linear(a, b, delta="twist")
    flat = [_cal(f"c{i}", [f, 0, r], rng) for i, (f, r) in enumerate([(0, -10), (50, 0), (100, 10), (25, -5)])]
    with pytest.raises(ValueError, match="spanning flexion × internal rotation"):
        ShapeModel.bilinear(flat)  # rotation is an affine function of flexion: singular
    with pytest.raises(ValueError, match="spanning at least 5 deg of internal_rotation"):
        ShapeModel.bilinear([_cal(f"d{i}", [f, 0, 1 + i * 0.5], rng) for i, f in enumerate([0, 100, 0, 100])])
    with pytest.raises(ValueError, match="four postures"):
        ShapeModel.bilinear(corners[:3])
    with pytest.raises(ValueError, match="one, two or four calibrations"):
        ShapeModel.from_calibrations(corners[:3])
