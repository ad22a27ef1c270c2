"""Cycle-normalised curves (probskin.quantities.curves) and the exports of a posterior's angles
(probskin.quantities.export): known answers, round trips through the files, and the MOT read back."""

import numpy as np
import pytest

from probskin import conventions as cv
from probskin.quantities import trial_cycles, whole_trial
from probskin.quantities.curves import CURVE_COLUMNS, CycleCurves, cycle_curves
from probskin.quantities.export import angles_long, mot_columns, write_exports
from probskin.readers.event_files import GaitEvents
from probskin.readers.mot import read_mot
from probskin.storage.tables import read_csv, write_csv


def _draws(t, offsets, cycle_s=1.0):
    """Per draw a shared offset on a known gait-like flexion; cycle k's curve is 2k deg higher."""
    percent = 100 * (t % cycle_s) / cycle_s
    flexion = 5 + 55 * np.exp(-0.5 * ((percent - 73) / 10) ** 2) + 2 * np.floor(t / cycle_s)
    base = np.stack([flexion, np.sin(2 * np.pi * percent / 100), 0 * t], axis=-1)
    return base[None] + np.asarray(offsets)[:, None, None], base


def test_cycle_curves_known_answers_for_cycles_mean_and_both_bands():
    t = np.arange(0, 3 + 1e-9, 0.01)
    offsets = np.linspace(-2, 2, 41)
    draws, base = _draws(t, offsets)
    events = GaitEvents({"right": [0, 1, 2, 3]}, {"right": [0.6, 1.6, 2.6]}, "known")
    cycles, _, _ = trial_cycles(events, "right", t)
    session = draws - offsets[:, None, None]  # the offset left out: no spread at all
    curves = cycle_curves(draws, session, t, cycles, ci=0.9)
    assert curves.labels == ("1", "2", "3", "mean") and curves.quantiles.shape == (2, 3, 4, 101, 3)
    median, lower, upper = curves.band("absolute")
    # cycle k at 73 %: 60 + 2(k-1) deg; the mean of cycles 60, 62, 64 is 62
    np.testing.assert_allclose(median[:, 73, 0], [60, 62, 64, 62], atol=1e-9)
    np.testing.assert_allclose(upper - lower, 0.9 * 4, atol=1e-9)  # offsets ±2: 90 % of 4 everywhere
    s_median, s_lower, s_upper = curves.band("session")
    np.testing.assert_allclose(s_upper - s_lower, 0.0, atol=1e-9)
    np.testing.assert_allclose(s_median[:3], median[:3], atol=1e-9)
    np.testing.assert_allclose(curves.foot_off_percent, [60, 60, 60, 60], atol=1e-9)
    with pytest.raises(ValueError, match="Expected band to be one of 'absolute', 'session', got 'within'"):
        curves.band("within")
    with pytest.raises(ValueError, match=r"Expected session draws of shape \(n_draws, 301, 3\)"):
        cycle_curves(draws, session[:, :10], t, cycles, ci=0.9)


def test_a_cycle_without_draws_is_left_out_of_the_mean_and_the_whole_trial_has_no_foot_off():
    t = np.arange(0, 3 + 1e-9, 0.01)
    draws, _ = _draws(t, [-1.0, 0.0, 1.0])
    draws[:, 50] = np.nan  # inside cycle 1
    cycles, _, _ = trial_cycles(GaitEvents({"right": [0, 1, 2, 3]}, {"right": [0.6, 1.6, 2.5]}, "known"), "right", t)
    curves = cycle_curves(draws, draws, t, cycles, ci=0.5)
    median = curves.band()[0]
    assert np.isnan(median[0]).any() and np.isfinite(median[1:]).all()
    np.testing.assert_allclose(median[3, 73, 0], 63.0, atol=1e-9)  # the mean of cycles 2 and 3 only
    np.testing.assert_allclose(curves.foot_off_percent[3], 55.0, atol=1e-9)  # (60 + 50) / 2
    whole = cycle_curves(draws, draws, t, [whole_trial(t)], ci=0.5)
    assert whole.labels == ("trial", "mean") and np.isnan(whole.foot_off_percent).all()


def test_cycles_long_csv_is_tidy_and_round_trips(tmp_path):
    t = np.arange(0, 2 + 1e-9, 0.01)
    draws, _ = _draws(t, np.linspace(-1, 1, 11))
    cycles, _, _ = trial_cycles(GaitEvents({"right": [0, 1, 2]}, {"right": [0.6, 1.6]}, "known"), "right", t)
    curves = cycle_curves(draws, draws * 0.5, t, cycles, ci=0.8)
    cols = curves.columns()
    assert tuple(cols) == CURVE_COLUMNS and len(cols["value"]) == 3 * 101 * 3 * 2 * 3
    pick = ((cols["cycle"] == "mean") & (cols["angle"] == "flexion") & (cols["band"] == "absolute")
            & (cols["statistic"] == "median") & (cols["percent"] == 73.0))
    assert pick.sum() == 1 and cols["value"][pick][0] == pytest.approx(61.0)
    write_csv(tmp_path / "cycles_long.csv", cols)
    back = CycleCurves.from_columns(read_csv(tmp_path / "cycles_long.csv"), ci=0.8)
    assert back.labels == curves.labels
    np.testing.assert_allclose(back.quantiles, curves.quantiles, atol=1e-6)  # 6 decimals in the file
    np.testing.assert_allclose(back.foot_off_percent, curves.foot_off_percent, atol=1e-6)
    with pytest.raises(ValueError, match="Expected every cycle × band × statistic × angle × percent once"):
        CycleCurves.from_columns({k: v[:-1] for k, v in cols.items()})


class _Result:
    """An angles.csv's columns, as a posterior has them."""

    def __init__(self, n=7):
        rng = np.random.default_rng(3)
        self.time_s = np.arange(n) / 100.0
        self._cols = {"frame": np.arange(1, n + 1), "time": self.time_s}
        for angle in cv.ANGLE_NAMES:
            mid = rng.normal(size=n) * 10
            self._cols |= {angle: mid, f"{angle}_lower": mid - 2, f"{angle}_upper": mid + 3, f"{angle}_map": mid + 0.5}
        self._cols["flexion_lower"][2] = np.nan  # a frame without a band
        self.datatree = None  # no draws: no key values or cycle curves

    def columns(self):
        return self._cols


def test_mot_with_median_and_band_edges_is_read_back_and_the_long_angles_pivot_to_angles_csv(tmp_path):
    result = _Result()
    cols = result.columns()
    paths, table = write_exports(tmp_path, result)
    assert table is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["angles.mot", "angles_long.csv"]
    names, time_s, mot, in_degrees = read_mot(paths["mot"])
    assert in_degrees and names == tuple(f"knee_{a}_{s}" for a in cv.ANGLE_NAMES for s in ("median", "lower", "upper"))
    np.testing.assert_allclose(time_s, cols["time"])
    np.testing.assert_allclose(mot["knee_adduction_upper"], cols["adduction_upper"], atol=1e-8)
    assert np.isnan(mot["knee_flexion_lower"][2])
    assert mot_columns(cols).keys() == mot.keys()
    long = read_csv(paths["angles_long"])
    assert list(long) == ["frame", "time_s", "angle", "statistic", "value"] and len(long["value"]) == 7 * 3 * 4
    for angle in cv.ANGLE_NAMES:
        for stat, suffix in (("median", ""), ("lower", "_lower"), ("upper", "_upper"), ("map", "_map")):
            one = (long["angle"] == angle) & (long["statistic"] == stat)
            np.testing.assert_array_equal(long["frame"][one], cols["frame"])
            np.testing.assert_allclose(long["value"][one], cols[f"{angle}{suffix}"], atol=1e-6)
    assert angles_long(cols)["value"].size == 84
