"""Gaps in motion trials: every estimator keeps exact angles wherever three markers per segment
remain, and flags (NaN, ``too_few_markers``) the frames where they do not.

With ``sta="zero"`` and no noise the clusters are rigid, so every method recovers the true
knee angles exactly; a gap may only take frames away, never change the others.
"""

from dataclasses import replace

import numpy as np
import pytest
from _helpers import simulated_case

from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.kinematics.rigid import MIN_SPREAD_RATIO, spread_ratio
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions

METHODS = {"local": ["extended"], "lu": ["extended"], "proposed": ["extended", "flexed"]}
EXACT_DEG = 0.01


@pytest.fixture(scope="module")
def case():
    _, calibrations, motion, truth, _ = simulated_case(21, trial="flexion_4s", options=SimOptions(sta="zero", noise_mm=0.0))
    cals = {cal.name: cal for cal in calibrations}
    complete = {m: estimate(motion, [cals[p] for p in ps], method=m) for m, ps in METHODS.items()}
    return cals, motion, truth, complete


def _columns(motion, cals, segment):
    return [motion.index(label) for label in cals["extended"].labels[segment]]


def _with_gaps(motion, positions, name="gappy.trc"):
    return MarkerTrial.from_arrays(motion.labels, positions, motion.rate_hz, source=name)


def _expected_ok(trial, cals):
    """Three or more markers per segment, and not nearly on one line (rigid.MIN_SPREAD_RATIO)."""
    vis = np.isfinite(trial.positions_m).all(axis=-1)
    ok = []
    for seg in ("thigh", "shank"):
        v = vis[:, _columns(trial, cals, seg)]
        spread = spread_ratio(np.broadcast_to(cals["extended"].local[seg], (*v.shape, 3)), v.astype(float))
        ok.append((v.sum(axis=1) >= 3) & (spread >= MIN_SPREAD_RATIO))
    return np.all(ok, axis=0)


def _check(result, ok, truth, complete):
    assert result.n_frames == truth.shape[0]
    assert np.all(result.status[ok] == "converged"), set(result.status[ok])
    assert np.all(np.isin(result.status[~ok], ["too_few_markers", "collinear_markers"]))
    assert np.all(np.isnan(result.angles[~ok]))
    assert np.all(np.isfinite(result.angles[ok]))
    assert np.rad2deg(np.max(np.abs(result.angles[ok] - truth[ok]))) < EXACT_DEG
    np.testing.assert_allclose(result.angles[ok], complete.angles[ok], atol=np.deg2rad(1e-3))


def _short_gaps(motion, cals, rng):
    """Gaps of 1-5 frames scattered over every cluster marker."""
    pos = np.array(motion.positions_m)
    for j in _columns(motion, cals, "thigh") + _columns(motion, cals, "shank"):
        for start in rng.choice(motion.n_frames - 5, size=6, replace=False):
            pos[start : start + rng.integers(1, 6), j] = np.nan
    return pos


def _long_gaps(motion, cals, rng):
    """One thigh marker gone for half the trial, one shank marker for a quarter."""
    pos = np.array(motion.positions_m)
    pos[40:140, _columns(motion, cals, "thigh")[1]] = np.nan
    pos[100:150, _columns(motion, cals, "shank")[0]] = np.nan
    return pos


def _missing_throughout(motion, cals, rng):
    """One shank marker is a gap in every frame (it fell off before the trial)."""
    pos = np.array(motion.positions_m)
    pos[:, _columns(motion, cals, "shank")[-1]] = np.nan
    return pos


def _segment_missing(motion, cals, rng):
    """The whole thigh cluster is hidden for 11 frames, the shank left with two markers for 6."""
    pos = np.array(motion.positions_m)
    pos[80:91, _columns(motion, cals, "thigh")] = np.nan
    pos[150:156, _columns(motion, cals, "shank")[2:]] = np.nan
    return pos


def _everything_at_once(motion, cals, rng):
    pos = _short_gaps(motion, cals, rng)
    for pattern in (_long_gaps, _missing_throughout, _segment_missing):
        gapped = pattern(motion, cals, rng)
        pos[np.isnan(gapped)] = np.nan
    return pos


PATTERNS = [_short_gaps, _long_gaps, _missing_throughout, _segment_missing, _everything_at_once]


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("pattern", PATTERNS, ids=lambda f: f.__name__.strip("_"))
def test_angles_stay_exact_where_three_markers_remain(case, method, pattern):
    cals, motion, truth, complete = case
    trial = _with_gaps(motion, pattern(motion, cals, np.random.default_rng(3)))
    ok = _expected_ok(trial, cals)
    assert 0 < ok.sum() <= motion.n_frames
    result = estimate(trial, [cals[p] for p in METHODS[method]], method=method)
    _check(result, ok, truth, complete[method])


def test_patterns_leave_out_the_frames_they_should(case):
    cals, motion, _, _ = case
    rng = np.random.default_rng(3)
    assert _expected_ok(_with_gaps(motion, _long_gaps(motion, cals, rng)), cals).all()
    assert _expected_ok(_with_gaps(motion, _missing_throughout(motion, cals, rng)), cals).all()
    ok = _expected_ok(_with_gaps(motion, _segment_missing(motion, cals, rng)), cals)
    bad = np.zeros(motion.n_frames, bool)
    bad[80:91] = bad[150:156] = True
    np.testing.assert_array_equal(ok, ~bad)


def test_a_marker_missing_throughout_is_noted(case):
    cals, motion, _, _ = case
    trial = _with_gaps(motion, _missing_throughout(motion, cals, None))
    result = estimate(trial, [cals["extended"]], method="lu")
    label = cals["extended"].labels["shank"][-1]
    assert result.notes[:1] == (f"shank marker {label!r} has only gaps in gappy.trc and was left out",)  # then cross-talk
    assert result.summary()["notes"] == list(result.notes)
    np.testing.assert_array_equal(result.n_visible[:, 1], len(cals["extended"].labels["shank"]) - 1)


@pytest.mark.parametrize("solver", ["lm", "ipopt"])
def test_gap_at_the_first_frame_and_solver_choice(case, solver):
    """A gap in the first frames (no previous frame to warm-start from) changes nothing."""
    cals, motion, truth, complete = case
    pos = np.array(motion.positions_m[:30])
    pos[:4, _columns(motion, cals, "shank")] = np.nan
    pos[4:8, _columns(motion, cals, "thigh")[:1]] = np.nan
    trial = _with_gaps(motion, pos)
    result = estimate(trial, [cals["extended"], cals["flexed"]], method="proposed", solver=solver)
    ok = _expected_ok(trial, cals)
    assert not ok[:4].any() and ok[4:].all()
    _check(result, ok, truth[:30], replace(complete["proposed"], angles=complete["proposed"].angles[:30]))


def test_sampler_skips_frames_without_enough_markers_and_says_why(case):
    cals, motion, _, _ = case
    pos = np.array(motion.positions_m[:24])
    pos[5:8, _columns(motion, cals, "thigh")] = np.nan
    trial = _with_gaps(motion, pos)
    # a noise-free trial has no residual to learn σ from: the sampler uses its floor
    result = sample(trial, [cals["extended"], cals["flexed"]], SamplerSettings(seed=1))
    status = result.columns()["status"]
    assert np.all(status[5:8] == "not sampled: too_few_markers")
    assert not result.frame_ok[5:8].any()
    assert np.all(np.isnan(result.lower[5:8])) and np.all(np.isnan(result.median[5:8]))
    assert result.datatree["posterior"].sizes["frame"] == 21
    np.testing.assert_array_equal(result.datatree["posterior"]["frame"], np.delete(trial.frame_numbers, [5, 6, 7]))
