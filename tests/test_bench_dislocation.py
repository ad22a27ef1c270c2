"""The dislocation benchmark's own machinery: the prediction it scores the knee's apparent
dislocation against, and the fit of its evidence, tested against independent calculations."""

import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_dislocation as bd  # noqa: E402

from probskin.inference import discrepancy as dsc  # noqa: E402


def _static(centroid_m):
    """A one-posture stand-in: the static at zero knee angles, clusters about ``centroid_m``."""
    cluster = np.asarray(centroid_m, float) + 0.03 * np.array([[1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]])
    return SimpleNamespace(angles=np.zeros(3), local={"thigh": cluster, "shank": -cluster})


def test_the_predicted_knee_offset_is_what_drawn_rigid_motions_of_the_clusters_give():
    # draw each cluster's rotation (about its centroid) and translation at the prior's SDs, carry the
    # knee centre (the origin) with them, and compare the mean square offset with the prediction
    prior = replace(dsc.DiscrepancyPrior(), lag_s=0.0)
    cal = _static([0.01, 0.22, -0.02])
    angles = np.array([[0.6, 0.0, 0.1]])  # 34 deg of flexion from the static, some internal rotation
    rate2 = np.zeros((1, 2))
    both = bd.predicted(prior, cal, angles, rate2, "scaled") + bd.predicted(prior, cal, angles, rate2, "fixed")
    rng = np.random.default_rng(0)
    # one posture at zero: the effective distance² of a squared-exponential GP pinned there
    q2 = np.array([2 * ell**2 * (1 - np.exp(-0.5 * (angles[0, i] / ell) ** 2))
                   for i, ell in zip(dsc.INPUT_INDEX, prior.length_scale)])
    rot, tr = np.asarray(prior.rotation_rate), np.asarray(prior.translation_rate)
    for k, seg in enumerate(("thigh", "shank")):
        centroid = cal.local[seg].mean(axis=0)
        sd_rot = np.sqrt(q2 @ rot[k] ** 2 + np.asarray(prior.floor_rotation)[k] ** 2)
        sd_tr = np.sqrt(q2 @ tr[k] ** 2 + np.asarray(prior.floor_translation)[k] ** 2)
        n = 20000
        turn = Rotation.from_rotvec(rng.standard_normal((n, 3)) * sd_rot)
        shift = rng.standard_normal((n, 3)) * sd_tr
        offset = turn.apply(-centroid) + centroid + shift  # where the cluster carries the origin
        np.testing.assert_allclose(np.mean(np.sum(offset**2, axis=1)), both[k], rtol=0.03)


def test_the_dislocation_fit_recovers_the_ratio_and_the_spread_it_was_simulated_with():
    prior = dsc.DiscrepancyPrior()
    rng = np.random.default_rng(1)
    kappa, nu, rows = 0.6, 6.0, []
    for _ in range(150):
        scaled, fixed = rng.uniform(1e-4, 6e-4, 2), rng.uniform(0.0, 1e-4, 2)
        a2 = np.exp(2 * prior.amplitude_sd * rng.standard_t(prior.amplitude_nu, 2))
        d2 = kappa**2 * (a2 @ scaled + fixed.sum()) * rng.chisquare(nu) / nu
        rows.append({"D": 1e3 * np.sqrt(d2), "scaled": scaled, "fixed": fixed})
    log_kappa, log_nu = bd.fit_evidence(rows, prior)
    np.testing.assert_allclose(np.exp(log_kappa), kappa, rtol=0.1)
    np.testing.assert_allclose(np.exp(log_nu), nu, rtol=0.5)
