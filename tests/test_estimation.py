"""Estimators recover known truths on the simulator's exact modes, handle gaps, agree across solvers."""


import numpy as np
import pytest
from _helpers import simulated_case

from probskin.estimation import estimate
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions

CORNERS = ["flexed_internal", "flexed_external", "extended_internal", "extended_external"]


def _setup(sta, trial, postures, side="right", seed=5, noise_mm=0.0):
    _, cals, motion, truth, _ = simulated_case(seed, postures, trial, SimOptions(sta=sta, noise_mm=noise_mm, side=side))
    return cals, motion, truth


def _max_err_deg(result, truth):
    return np.rad2deg(np.nanmax(np.abs(result.angles - truth), axis=0))


@pytest.mark.parametrize("side", ["right", "left"])
def test_zero_sta_local_and_lu_exact(side):
    cals, motion, truth = _setup("zero", "combined_6s", ["extended"], side=side)
    for method in ("local", "lu"):
        result = estimate(motion, cals, method=method)
        assert np.all(result.status == "converged")
        assert np.all(_max_err_deg(result, truth) < 0.01), method


@pytest.mark.parametrize(
    "sta, trial, postures",
    [
        ("linear_flexion", "flexion_2s", ["extended", "flexed"]),
        ("linear_internal_rotation", "rotation_2s", ["internal", "external"]),
        ("bilinear", "combined_6s", CORNERS),
    ],
)
def test_proposed_exact_when_sta_follows_its_model(sta, trial, postures):
    cals, motion, truth = _setup(sta, trial, postures)
    result = estimate(motion, cals, method="proposed")
    assert result.shape_kind == ("bilinear" if len(postures) == 4 else "linear")
    assert np.all(result.status == "converged")
    assert np.all(_max_err_deg(result, truth) < 0.05)
    assert np.nanmax(result.knee_mismatch_mm) < 1e-6
    # the rigid baseline is clearly wrong on the same data: the test can fail
    lu = estimate(motion, cals[:1], method="lu")
    assert np.max(_max_err_deg(lu, truth)) > 1.0


def test_lm_and_ipopt_reach_the_same_optimum():
    cals, motion, truth = _setup("realistic", "rotation_4s", ["internal", "external"], noise_mm=0.3)
    short = MarkerTrial.from_arrays(motion.labels, motion.positions_m[:12], motion.rate_hz, source="short")
    a = estimate(short, cals, method="proposed", solver="lm")
    b = estimate(short, cals, method="proposed", solver="ipopt")
    np.testing.assert_allclose(a.angles, b.angles, atol=np.deg2rad(1e-4))


def test_realistic_sta_double_calibration_beats_rigid_baselines():
    cals, motion, truth = _setup("realistic", "rotation_4s", ["extended", "internal", "external"], noise_mm=0.3)
    rmse = lambda r: np.rad2deg(np.sqrt(np.nanmean((r.angles - truth) ** 2, axis=0)))  # noqa: E731
    local = rmse(estimate(motion, cals[:1], method="local"))
    lu_result = estimate(motion, cals[:1], method="lu")
    prop = rmse(estimate(motion, cals[1:], method="proposed"))
    assert prop[2] < 0.5 * min(local[2], rmse(lu_result)[2])
    assert np.nanmax(lu_result.knee_mismatch_mm) < 1e-6


def test_gaps_use_remaining_markers_and_flag_frames_without_enough():
    cals, motion, truth = _setup("zero", "flexion_4s", ["extended"])
    pos = np.array(motion.positions_m)
    shank = [motion.index(lab) for lab in cals[0].labels["shank"]]
    thigh = [motion.index(lab) for lab in cals[0].labels["thigh"]]
    pos[10:20, thigh[0]] = np.nan  # one thigh marker missing: still exact
    pos[30:35, shank[:-3]] = np.nan  # two shank markers left: too few
    pos[:, shank[-1]] = np.nan  # one marker missing throughout
    gappy = MarkerTrial.from_arrays(motion.labels, pos, motion.rate_hz, source="gappy")
    for method in ("local", "lu"):
        result = estimate(gappy, cals, method=method)
        bad = np.zeros(gappy.n_frames, bool)
        bad[30:35] = True
        assert np.all(np.isnan(result.angles[bad])) and np.all(result.status[bad] == "too_few_markers")
        assert np.all(result.status[~bad] == "converged")
        assert np.all(_max_err_deg(result, truth) < 0.01)
        np.testing.assert_array_equal(result.n_visible[15], [len(thigh) - 1, len(shank) - 1])


def test_bad_requests_are_refused():
    cals, motion, _ = _setup("zero", "flexion_4s", ["extended", "flexed"])
    with pytest.raises(ValueError, match="two or four calibrations for the proposed method, got 1"):
        estimate(motion, cals[:1], method="proposed")
    with pytest.raises(ValueError, match="method to be one of local, lu, proposed, got 'kalman'"):
        estimate(motion, cals, method="kalman")
    renamed = MarkerTrial.from_arrays(
        tuple("X" + lab if i == 0 else lab for i, lab in enumerate(motion.labels)), motion.positions_m,
        motion.rate_hz, source="renamed.trc",
    )
    with pytest.raises(ValueError, match=rf"Expected marker '{motion.labels[0]}' in renamed.trc.*Closest"):
        estimate(renamed, cals, method="lu")
