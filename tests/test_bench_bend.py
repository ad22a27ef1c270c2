"""The bend benchmark's measure, against analytic cases: what a line through two postures leaves."""

import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_bend as bb  # noqa: E402


def _cluster_turning(angles_rad):
    """Four markers turned about a fixed axis by each angle, shape (n, 4, 3)."""
    base = np.array([[0.05, 0.0, 0.0], [0.0, 0.08, 0.0], [0.0, 0.0, 0.04], [0.03, 0.03, 0.03]])
    axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    return np.stack([Rotation.from_rotvec(a * axis).apply(base) + [0.1, 0.2, 0.0] for a in angles_rad])


def test_a_motion_linear_in_flexion_leaves_nothing_and_a_quadratic_one_the_analytic_share():
    flexion = np.linspace(0.0, 1.5, 301)
    linear = bb.rigid_motion(_cluster_turning(0.1 * flexion), 0)
    total, left = bb.bend(linear, flexion, 0, 300)
    assert total > 1.0 and left < 1e-6
    # motion c f², the line through f = 0 and f = F: c F f, so the share left is
    # sqrt(mean((f² - F f)²) / mean(f⁴)) = sqrt(1/6) for f uniform on [0, F]
    quadratic = bb.rigid_motion(_cluster_turning(0.05 * flexion**2), 0)
    total, left = bb.bend(quadratic, flexion, 0, 300)
    np.testing.assert_allclose(left / total, np.sqrt(1 / 6), rtol=0.01)


def test_the_postures_are_the_least_flexion_and_the_nearest_to_ninety_degrees():
    flexion = np.deg2rad([10.0, 3.0, 40.0, 88.0, 120.0, 95.0])
    assert bb.postures(flexion) == (1, 3)
    assert bb.postures(np.deg2rad([5.0, 20.0, 60.0, 50.0])) == (0, 2)  # short of 90 degrees: the largest
