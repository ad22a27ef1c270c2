"""Whole-trajectory draws (probskin.quantities.trajectory) and contrasts (probskin.quantities.contrast)."""

import json
import shutil
import warnings

import numpy as np
import pytest
from _helpers import calibrate_postures

from probskin.cli import main
from probskin.quantities import KeyValues, key_values, whole_trial
from probskin.quantities.contrast import contrast
from probskin.quantities.cycles import Cycle
from probskin.quantities.trajectory import _gram, _neg_log_marginal, _posterior, smooth_marker_part
from probskin.readers.trc import read_trc, write_trc


def _d2(n):
    D = np.zeros((n - 2, n))
    for r in range(n - 2):
        D[r, r:r + 3] = [1.0, -2.0, 1.0]
    return D


def _dense(ab):
    n = ab.shape[1]
    A = np.zeros((n, n))
    for k in range(3):
        i = np.arange(n - (2 - k))
        A[i, i + (2 - k)] = A[i + (2 - k), i] = ab[k, 2 - k:] if k < 2 else ab[2]
    return A


@pytest.mark.parametrize("n", [3, 4, 5, 30])
def test_banded_gram_is_the_second_difference_gram(n):
    D = _d2(n)
    np.testing.assert_allclose(_dense(_gram(n)), D.T @ D)


def test_smoothed_mean_and_covariance_are_the_dense_gaussian_posterior():
    rng = np.random.default_rng(0)
    n = 40
    w = rng.uniform(0.5, 2.0, n)
    w[[7, 8, 20]] = 0.0  # frames without draws
    y = np.sin(np.linspace(0, 3, n)) * 10 + rng.standard_normal(n)
    lam = 3.0
    U, mean = _posterior(lam, _gram(n), w, y)
    Q = lam * _d2(n).T @ _d2(n) + np.diag(w)
    np.testing.assert_allclose(mean, np.linalg.solve(Q, w * y), rtol=1e-9, atol=1e-9)
    from scipy import linalg

    Uinv = linalg.solve_banded((0, 2), U, np.eye(n))
    np.testing.assert_allclose(Uinv @ Uinv.T, np.linalg.inv(Q), rtol=1e-8, atol=1e-10)


def test_marginal_likelihood_matches_a_nearly_flat_proper_prior():
    # the restricted likelihood of the improper second-difference prior is the limit of a proper
    # one's marginal likelihood, up to a constant: differences between two λ agree
    rng = np.random.default_rng(1)
    n = 25
    s = rng.uniform(0.5, 1.5, n)
    y = 5 * np.cos(np.linspace(0, 2, n)) + s * rng.standard_normal(n)
    P = _d2(n).T @ _d2(n)

    def dense_log_marginal(lam, eps=1e-8):
        # ∫ N(y; f, W⁻¹) N(f; 0, (λP + εI)⁻¹) df, dense
        prior, W = lam * P + eps * np.eye(n), np.diag(1 / s**2)
        Q = prior + W
        return 0.5 * (np.linalg.slogdet(W)[1] + np.linalg.slogdet(prior)[1] - np.linalg.slogdet(Q)[1]
                      - (y @ W @ y - y @ W @ np.linalg.solve(Q, W @ y)))

    # the proper prior's drift terms are tiny: its null space (lines) is nearly flat
    g, w = _gram(n), 1 / s**2
    ours = -(_neg_log_marginal(np.log10(0.3), g, w, y) - _neg_log_marginal(np.log10(30.0), g, w, y))
    assert ours == pytest.approx(dense_log_marginal(0.3) - dense_log_marginal(30.0), abs=1e-3)


def _noisy_draws(truth, sd, n_draws, rng):
    """Per-frame posteriors of a smooth truth seen with independent noise at every frame."""
    seen = truth + sd * rng.standard_normal(truth.shape)  # the data's realised noise
    return seen[None] + sd * rng.standard_normal((n_draws, *truth.shape))


def test_smoothing_removes_the_range_of_motion_bias_of_frame_independent_draws():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2, 240)
    # extremes inside the trial, as in a cycle cut from a longer one (the ends are bridged from one side)
    truth = np.stack([30 + 25 * np.sin(np.pi * t), 3 * np.sin(np.pi * t), 5 * np.sin(2 * np.pi * t)], axis=-1)
    draws = _noisy_draws(truth, 1.5, 400, rng)
    smooth, info = smooth_marker_part(draws, rng)
    cycle = [whole_trial(t)]
    true = key_values(truth[None], t, cycle).values[0, 0]
    raw, fine = (key_values(d, t, cycle) for d in (draws, smooth))
    names = raw.names
    rom = [names.index(f"rom_{a}") for a in ("flexion", "adduction", "internal_rotation")]
    # frame-independent draws: every range of motion is biased up by several SDs and misses the truth
    lo, hi = np.quantile(raw.values[:, 0, rom], [0.05, 0.95], axis=0)
    assert np.all(lo > true[rom] + 2.0)
    # smoothed: the intervals hold the truth and the median is within 1 deg of it
    lo, mid, hi = np.quantile(fine.values[:, 0, rom], [0.05, 0.5, 0.95], axis=0)
    assert np.all((lo <= true[rom]) & (true[rom] <= hi)), (lo, true[rom], hi)
    assert np.abs(mid - true[rom]).max() < 1.0
    assert np.all(info.sd_after < 0.5 * info.sd_before) and np.allclose(info.sd_before, 1.5, rtol=0.1)
    # the smoothed curve is closer to the truth than the per-frame means
    assert np.sqrt(np.mean((smooth.mean(0) - truth) ** 2)) < 0.5 * np.sqrt(np.mean((draws.mean(0) - truth) ** 2))


def test_smoothing_bridges_frames_without_draws_and_refuses_too_few():
    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 60)
    truth = np.stack([20 * np.sin(np.pi * t)] * 3, axis=-1)
    draws = _noisy_draws(truth, 0.5, 100, rng)
    draws[:, 25:30] = np.nan
    smooth, _ = smooth_marker_part(draws, rng)
    assert np.isfinite(smooth).all()
    assert np.abs(smooth[:, 25:30].mean(0) - truth[25:30]).max() < 1.5
    with pytest.raises(ValueError, match="three frames or more"):
        smooth_marker_part(np.full((10, 5, 3), np.nan), rng)


def _table(values, names=("rom_flexion", "max_flexion")):
    cycles = (Cycle("trial", 0.0, 1.0),)
    return KeyValues(names, ("deg",) * len(names), cycles, np.asarray(values)[:, None, :])


def test_contrast_of_known_distributions():
    rng = np.random.default_rng(5)
    a = _table(np.column_stack([rng.normal(10, 1, 800), rng.normal(50, 1, 800)]))
    b = _table(np.column_stack([rng.normal(15, 1, 600), rng.normal(50, 1, 600)]))
    found = contrast(a, b, seed=1)
    assert found.difference.shape == (600, 2)
    rows = found.summary(0.9)
    assert rows["difference"][0] == pytest.approx(5.0, abs=0.2)
    # the difference of two independent N(·, 1): SD √2, 90 % half-width 1.645 √2 = 2.33
    assert (rows["upper"][0] - rows["lower"][0]) / 2 == pytest.approx(2.33, abs=0.25)
    assert rows["p_positive"][0] == 1.0 and 0.4 < rows["p_positive"][1] < 0.6
    with pytest.raises(ValueError, match="same key values"):
        contrast(a, _table(np.zeros((5, 2)), names=("rom_flexion", "peak_flexion_swing")))


@pytest.fixture(scope="module")
def seated_samples(tmp_path_factory):
    """Two sample folders of one simulated subject's seated trials, calibrated alike."""
    root = tmp_path_factory.mktemp("contrast")
    assert main(["simulate", str(root / "subjects"), "--seed", "3"]) == 0
    s = root / "subjects" / "subject_01"
    outs = []
    for trial in ("flexion_2s.trc", "combined_6s.trc"):
        short = s / f"short_{trial}"  # 40 frames keep the test quick
        write_trc(short, read_trc(s / trial).window(1, 40))
        out = root / trial.split(".")[0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert main(["sample", str(s / "model.toml"), str(short), "--calibrations", "extended,flexed",
                         "--jobs", "2", "--out", str(out)]) == 0
        outs.append(out)
    return root, outs


def test_contrast_command_of_a_trial_with_itself_finds_no_difference(seated_samples, capsys):
    root, (flexion, _) = seated_samples
    assert main(["contrast", str(flexion), str(flexion), "--out", str(root / "self")]) == 0
    from probskin.storage.tables import read_csv

    rows = read_csv(root / "self" / "contrast.csv")
    assert np.all(rows["lower"] <= 0) and np.all(rows["upper"] >= 0)
    assert np.all(np.abs(rows["difference"]) < 0.25 * (rows["upper"] - rows["lower"]))
    assert np.all((rows["p_positive"] > 0.2) & (rows["p_positive"] < 0.8))
    assert "rom_flexion" in capsys.readouterr().out


def test_contrast_command_of_two_sessions_uses_the_absolute_bands_and_refuses_two_model_files(seated_samples, capsys):
    from probskin.storage.tables import read_csv

    root, (flexion, combined) = seated_samples
    other = root / "other"
    shutil.copytree(combined, other)
    path = other / "diagnostics.json"
    d = json.loads(path.read_text())
    d["provenance"]["inputs"]["calibration:flexed"]["sha256"] = "0" * 64  # another session's static
    path.write_text(json.dumps(d))
    assert main(["contrast", str(flexion), str(other), "--out", str(root / "sessions")]) == 0
    out = capsys.readouterr().out
    assert "the statics differ" in out and "independent" in out
    between = read_csv(root / "sessions" / "contrast.csv")
    assert set(between["band"]) == {"absolute"}
    assert main(["contrast", str(flexion), str(combined), "--out", str(root / "pair")]) == 0
    assert "within-session band" in capsys.readouterr().out
    within = read_csv(root / "pair" / "contrast.csv")
    assert set(within["band"]) == {"session"}
    # the same trials: the sessions' intervals carry both trials' calibration errors, so they are wider
    assert np.all(between["upper"] - between["lower"] > within["upper"] - within["lower"])
    # one session's statics sampled with two model files is refused
    d = json.loads(path.read_text())
    d["provenance"]["inputs"]["calibration:flexed"] = json.loads(
        (combined / "diagnostics.json").read_text())["provenance"]["inputs"]["calibration:flexed"]
    d["provenance"]["inputs"]["model"]["sha256"] = "1" * 64
    path.write_text(json.dumps(d))
    assert main(["contrast", str(flexion), str(other), "--out", str(root / "refused")]) == 2
    err = capsys.readouterr().err
    assert "same model file" in err and err.count("\n") == 1
    assert not (root / "refused").exists()


def test_a_contrast_of_two_sessions_holds_a_known_difference_a_within_session_contrast_misses():
    """Two sessions of one simulated subject, re-palpated (independent palpation errors), the same
    seated flexion in both: the true difference of every key value is the two truths'. The
    between-session contrast (absolute bands) holds it; a within-session contrast of the same
    trials leaves the re-palpation's offsets out and misses the spurious difference they make."""
    import dataclasses

    from probskin import conventions as cv
    from probskin.inference import SamplerSettings, sample
    from probskin.simulate import SimOptions, Subject
    from probskin.simulate.subject import PALPATION_SD_MM

    rng = np.random.default_rng(8)
    first = Subject.random(rng, SimOptions(palpation=True))
    second = dataclasses.replace(first, palpation_m={k: rng.normal(0.0, sd / cv.MM_PER_M, 3)
                                                      for k, sd in PALPATION_SD_MM.items()})
    tables, truths = {}, []
    for k, subject in enumerate((first, second)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cals = calibrate_postures(subject, rng)
            motion, truth = subject.motion("flexion_2s", rng)
            result = sample(motion, cals, SamplerSettings(seed=k + 1, jobs=2))
        cycle = [whole_trial(motion.time_s)]
        tables[k] = {band: KeyValues.from_posterior(result, cycle, band=band) for band in ("session", "absolute")}
        truths.append(key_values(np.rad2deg(truth)[None], motion.time_s, cycle).mean_over_cycles()[0])
    true = truths[1] - truths[0]
    between = contrast(tables[0]["absolute"], tables[1]["absolute"], band="absolute").summary(0.9)
    within = contrast(tables[0]["session"], tables[1]["session"]).summary(0.9)
    held_between = (between["lower"] <= true) & (true <= between["upper"])
    held_within = (within["lower"] <= true) & (true <= within["upper"])
    assert held_between.mean() >= 0.8, dict(zip(between["quantity"], held_between))
    assert held_within.mean() <= 0.6  # the extremes of adduction and rotation move with the palpation
    assert np.all(between["upper"] - between["lower"] > within["upper"] - within["lower"])


def test_both_bands_at_once_are_the_bands_one_at_a_time(seated_samples):
    from probskin.inference.result import load_posterior
    from probskin.quantities.trajectory import band_draws, posterior_draws

    _, (flexion, _) = seated_samples
    result = load_posterior(flexion)
    both, _ = band_draws(result, ("absolute", "session"))
    for band in ("absolute", "session"):
        np.testing.assert_array_equal(both[band], posterior_draws(result, band))
    assert not np.allclose(both["absolute"], both["session"], equal_nan=True)
