"""The artefact's amplitude per trial and segment (probskin.inference.amplitude)."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from probskin.inference.amplitude import (
    amplitude_posterior,
    amplitude_sentence,
    flexion_pairs,
    mismatch,
    mismatch_covariance,
)
from probskin.inference.discrepancy import DiscrepancyPrior, draw_perturbations


def _cluster(rng, n=5):
    return rng.normal(0.0, 0.05, (n, 3)) + np.array([0.0, 0.15, 0.03])


def _posture(local, angles_deg, name="p"):
    """What amplitude reads of a calibration: its clusters in the anatomical frames and its angles."""
    return SimpleNamespace(name=name, local=local, angles=np.deg2rad(angles_deg))


def test_the_mismatch_is_the_clusters_rigid_motion_between_the_postures():
    rng = np.random.default_rng(0)
    thigh, shank = _cluster(rng), _cluster(rng, 4)
    turn = [Rotation.from_rotvec([0.02, -0.05, 0.08]), Rotation.from_rotvec([-0.03, 0.01, 0.0])]
    shift = [np.array([0.004, -0.002, 0.001]), np.array([0.0, 0.003, -0.006])]
    moved = [turn[k].apply(c - c.mean(axis=0)) + c.mean(axis=0) + shift[k] for k, c in enumerate((thigh, shank))]
    first = _posture({"thigh": thigh, "shank": shank}, [5, 0, 0])
    second = _posture({"thigh": moved[0], "shank": moved[1]}, [90, 0, 0])
    found = mismatch([first, second])
    assert found.shape == (2, 1, 6)
    for k in range(2):
        np.testing.assert_allclose(found[k, 0, :3], turn[k].as_rotvec(), atol=1e-12)
        np.testing.assert_allclose(found[k, 0, 3:], shift[k], atol=1e-12)


def test_the_mismatch_covariance_of_two_postures_is_the_kernels_closed_form():
    prior = DiscrepancyPrior()
    angles = np.deg2rad([[5.0, 0.0, 0.0], [90.0, 0.0, 10.0]])
    cov = mismatch_covariance(prior, angles)
    d = (angles[1] - angles[0])[[0, 2]]
    ell = np.asarray(prior.length_scale)
    unit = 2 * ell**2 * (1 - np.exp(-0.5 * (d / ell) ** 2))  # Var f(θ2) − f(θ1) of a unit SE kernel
    rot, tr, floor = np.asarray(prior.rotation_rate), np.asarray(prior.translation_rate), prior.floor_sd
    for k in range(2):
        for c in range(3):
            expected = rot[k, :, c] ** 2 @ unit + 2 * floor[k, 0, c] ** 2
            assert cov[k, c, 0, 0] == pytest.approx(expected, rel=1e-12)
        assert cov[k, 3, 0, 0] == pytest.approx(tr[k] ** 2 @ unit + 2 * floor[k, 1, 0] ** 2, rel=1e-12)
    # four corners: the diagonal holds the pairs' variances; without a floor the additive kernel makes
    # the fourth corner's difference the sum of the other two (rank 2), with a floor it is full rank
    four = np.deg2rad([[5, 0, -20], [5, 0, 20], [90, 0, -20], [90, 0, 20]])
    big = mismatch_covariance(prior, four)
    assert big.shape == (2, 6, 3, 3)
    assert np.linalg.matrix_rank(big[0, 0], tol=1e-12) == 2 and np.all(np.linalg.eigvalsh(big[1, 0]) > 0)
    for p in range(1, 4):
        pair = mismatch_covariance(prior, four[[0, p]])
        np.testing.assert_allclose(big[:, :, p - 1, p - 1], pair[:, :, 0, 0], rtol=1e-12)


@pytest.mark.parametrize("nu, scale", [(np.inf, 0.5), (3.0, 0.3)])
def test_one_posture_leaves_the_hyperprior(nu, scale):
    """(The grid holds amplitudes 1/20 to 20: the t's tails beyond hold 0.2 % at this scale.)"""
    prior = DiscrepancyPrior(amplitude_sd=scale, amplitude_nu=nu)
    post = amplitude_posterior(prior, [_posture({"thigh": np.eye(3), "shank": np.eye(3)}, [0, 0, 0])])
    q = post.quantiles([0.05, 0.5, 0.95])
    edge = stats.t.ppf(0.95, nu) * scale  # 0.8224 for the normal
    np.testing.assert_allclose(q, np.exp([[-edge, 0.0, edge]] * 2), rtol=1e-2)
    assert post.z is None and "none" in post.to_dict()["evidence"]
    assert post.to_dict()["prior_interval"] == pytest.approx([np.exp(-edge), np.exp(edge)], rel=1e-9)
    draws = post.draws(20000, np.random.default_rng(1))
    np.testing.assert_allclose(np.quantile(np.log(draws), [0.05, 0.5, 0.95], axis=0).T,
                               np.log(q), atol=0.03)
    still = amplitude_posterior(replace(prior, amplitude_sd=0.0), [_posture({"thigh": np.eye(3)}, [0, 0, 0])])
    np.testing.assert_allclose(still.draws(5, np.random.default_rng(0)), 1.0, atol=0.01)


def test_the_amplitudes_posterior_covers_the_amplitude_the_mismatch_was_drawn_with():
    """Calibration of the posterior: amplitudes drawn from the hyperprior, mismatches drawn from the
    Gaussian process with them; the 90 % interval holds the amplitude in about 90 % of trials,
    and a still cluster gets a small amplitude, a moving one a large one."""
    prior = DiscrepancyPrior(amplitude_sd=0.5, mismatch_ratio=(1.0, 1.0))  # the default t hyperprior
    rng = np.random.default_rng(2)
    angles = np.deg2rad([[5.0, 0.0, 0.0], [90.0, 0.0, 0.0]])
    cov = mismatch_covariance(prior, angles)[:, :, 0, 0]  # (2, 6)
    base = _cluster(rng)
    held, widths = [], []
    for _ in range(400):
        a = np.exp(0.5 * rng.standard_t(prior.amplitude_nu, 2))
        step = rng.standard_normal((2, 6)) * np.sqrt(cov) * a[:, None]
        moved = [Rotation.from_rotvec(step[k, :3]).apply(base - base.mean(0)) + base.mean(0) + step[k, 3:]
                 for k in range(2)]
        post = amplitude_posterior(prior, [_posture({"thigh": base, "shank": base}, [5, 0, 0]),
                                           _posture({"thigh": moved[0], "shank": moved[1]}, [90, 0, 0])])
        q = post.quantiles([0.05, 0.95])
        held.append((q[:, 0] <= a) & (a <= q[:, 1]))
        widths.append(np.log(q[:, 1] / q[:, 0]))
    assert np.mean(held) == pytest.approx(0.90, abs=0.03)
    assert np.mean(widths) < 2 * stats.t.ppf(0.95, prior.amplitude_nu) * 0.5  # the mismatch narrows the hyperprior's
    still = amplitude_posterior(prior, [_posture({"thigh": base, "shank": base}, [5, 0, 0]),
                                        _posture({"thigh": base, "shank": base}, [90, 0, 0])])
    assert np.all(still.quantiles([0.5])[:, 0] < 0.6)
    moved = [Rotation.from_rotvec(6 * np.sqrt(cov[k, :3])).apply(base - base.mean(0)) + base.mean(0)
             for k in range(2)]
    moving = amplitude_posterior(prior, [_posture({"thigh": base, "shank": base}, [5, 0, 0]),
                                         _posture({"thigh": moved[0], "shank": moved[1]}, [90, 0, 0])])
    assert np.all(moving.quantiles([0.5])[:, 0] > 2.0)
    assert "thigh" in amplitude_sentence(moving.to_dict()) and "mismatch" in moving.to_dict()["evidence"]
    assert "second static" not in amplitude_sentence(moving.to_dict())  # the statics were evidence
    with pytest.raises(ValueError, match="Expected an artefact amplitude summary"):
        amplitude_sentence({"thigh": {}})


def test_the_amplitude_scales_each_segments_discrepancy():
    from probskin.shapes import ShapeModel  # noqa: F401  (the perturbations need only the shape's protocol)

    prior = DiscrepancyPrior(landmarks=False)
    shape = SimpleNamespace(posture_weights=lambda a: np.ones((a.shape[0], 1)),
                            posture_angles=np.zeros((1, 3)))
    angles = np.deg2rad(np.column_stack([np.linspace(0, 60, 20), np.zeros(20), np.zeros(20)]))
    kw = dict(time_s=np.linspace(0, 1, 20))
    ones = draw_perturbations(prior, shape, [], angles, np.zeros_like(angles), 8, np.random.default_rng(3), **kw)
    scaled = draw_perturbations(prior, shape, [], angles, np.zeros_like(angles), 8, np.random.default_rng(3),
                                amplitude=np.tile([2.0, 0.5], (8, 1)), **kw)
    np.testing.assert_allclose(scaled.omega[:, :, 0], 2.0 * ones.omega[:, :, 0])
    np.testing.assert_allclose(scaled.omega[:, :, 1], 0.5 * ones.omega[:, :, 1])
    np.testing.assert_allclose(scaled.floor_omega[:, :, 1], 0.5 * ones.floor_omega[:, :, 1])
    # internal rotation alone: its rates are the literature's, which the amplitude leaves as they are
    # (only the floor, learned on bone-level truth with the flexion-driven rates, scales)
    twist = np.deg2rad(np.column_stack([np.zeros(20), np.zeros(20), np.linspace(-20, 20, 20)]))
    ones = draw_perturbations(prior, shape, [], twist, np.zeros_like(twist), 8, np.random.default_rng(3), **kw)
    scaled = draw_perturbations(prior, shape, [], twist, np.zeros_like(twist), 8, np.random.default_rng(3),
                                amplitude=np.tile([2.0, 0.5], (8, 1)), **kw)
    assert np.abs(ones.omega - ones.floor_omega).max() > 1e-3  # the rotation-driven part is there
    np.testing.assert_allclose(scaled.omega - scaled.floor_omega, ones.omega - ones.floor_omega, atol=1e-12)
    np.testing.assert_allclose(scaled.floor_omega[:, :, 0], 2.0 * ones.floor_omega[:, :, 0])
    with pytest.raises(ValueError, match="non-negative spread"):
        replace(prior, amplitude_sd=-1.0)
    with pytest.raises(ValueError, match="two positive mismatch ratios"):
        replace(prior, mismatch_ratio=(1.0,))


def test_postures_that_differ_in_rotation_only_leave_the_amplitude_its_hyperprior():
    """The amplitude was learned on postures that differ in flexion; internal and external rotation
    at one flexion are no evidence on it, however far their clusters turn, and the four corners'
    evidence is their two pairs along flexion."""
    prior = DiscrepancyPrior(mismatch_ratio=(1.0, 1.0))
    base = _cluster(np.random.default_rng(4))
    turned = Rotation.from_rotvec([0.0, 0.3, 0.0]).apply(base - base.mean(0)) + base.mean(0)  # 17 deg axial
    hyper = amplitude_posterior(prior, [_posture({"thigh": base, "shank": base}, [0, 0, 0])])
    rotated = amplitude_posterior(prior, [_posture({"thigh": base, "shank": base}, [90, 0, -25]),
                                          _posture({"thigh": turned, "shank": turned}, [90, 0, 25])])
    assert rotated.z is None and rotated.to_dict()["evidence"].startswith("none (no two postures that differ in flexion")
    assert "second static" in amplitude_sentence(rotated.to_dict())
    np.testing.assert_allclose(rotated.weights, hyper.weights)
    flexed = amplitude_posterior(prior, [_posture({"thigh": base, "shank": base}, [5, 0, 0]),
                                         _posture({"thigh": turned, "shank": turned}, [90, 0, 0])])
    assert np.all(flexed.quantiles([0.5])[:, 0] > 1.4)  # the same turn along flexion: 1.5 and 2.1 (thigh, shank)
    corners = np.deg2rad([[90, 0, -25], [90, 0, 25], [0, 0, -10], [0, 0, 10]])
    assert flexion_pairs(corners) == [(0, 2), (1, 3)]
    assert flexion_pairs(np.deg2rad([[0, 0, 0], [15, 0, 0]])) == []  # too little flexion between them
