"""What estimate and sample do to a trial before and after the estimators: ``--frames`` (a window),
``--lowpass`` (probskin.readers.lowpass), ``--zero`` (probskin.inference.zero), and the reasons that
quantities.csv and the report give for empty key values (probskin.quantities.cycles.cycle_gap).
"""

import json
from dataclasses import replace

import numpy as np
import pytest
from _helpers import csv_rows
from scipy import signal

from probskin.calibration import calibrate, read_trial
from probskin.cli import main
from probskin.config.model import load_model, write_model
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.inference.zero import relative_to, zero_deg
from probskin.quantities import key_values
from probskin.quantities.cycles import Cycle, cycle_gap, frame_runs, runs_text, whole_trial
from probskin.readers.lowpass import MIN_RUN_FRAMES, TWO_PASS_CORRECTION, butterworth, filter_runs, lowpass
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial


@pytest.fixture(scope="module")
def subject(simulated_subject):
    return simulated_subject(7)


# --------------------------------------------------------------------------- the filter
def test_the_filter_is_scipys_zero_lag_butterworth_on_each_gap_free_run():
    rate = 100.0
    t = np.arange(400) / rate
    x = np.sin(2 * np.pi * 1.0 * t) + 0.3 * np.sin(2 * np.pi * 35.0 * t)
    sos = butterworth(6.0, rate)
    # the design frequency carries Winter's correction for two passes: 3 dB down at 6 Hz as applied
    np.testing.assert_allclose(sos, signal.butter(2, 6.0 * TWO_PASS_CORRECTION, fs=rate, output="sos"))
    _, h = signal.sosfreqz(sos, worN=[6.0], fs=rate)
    assert abs(20 * np.log10(abs(h[0]) ** 2) + 3.0) < 0.1
    # a gap: each run is scipy's sosfiltfilt of that run alone, the gap stays a gap
    gappy = x.copy()
    gappy[150:170] = np.nan
    got = filter_runs(gappy[:, None], sos)[:, 0]
    pad = 3 * (2 * len(sos) + 1)
    np.testing.assert_allclose(got[:150], signal.sosfiltfilt(sos, x[:150], padlen=pad), atol=1e-12)
    np.testing.assert_allclose(got[170:], signal.sosfiltfilt(sos, x[170:], padlen=pad), atol=1e-12)
    assert np.isnan(got[150:170]).all()
    # known signals: the 1 Hz wave passes (away from the ends), the 35 Hz one is gone
    inner = slice(50, 130)
    assert np.max(np.abs(got[inner] - np.sin(2 * np.pi * t[inner]))) < 0.01
    # a run shorter than MIN_RUN_FRAMES is left as it is; a short run gets a shorter pad
    short = np.r_[x[:MIN_RUN_FRAMES - 1], np.nan, x[:10]]
    out = filter_runs(short[:, None], sos)[:, 0]
    np.testing.assert_array_equal(out[:MIN_RUN_FRAMES - 1], x[:MIN_RUN_FRAMES - 1])
    np.testing.assert_allclose(out[MIN_RUN_FRAMES:], signal.sosfiltfilt(sos, x[:10], padlen=9), atol=1e-12)


def test_lowpass_filters_every_marker_keeps_the_frames_and_notes_it():
    rng = np.random.default_rng(0)
    t = np.arange(300) / 60.0
    clean = np.stack([np.sin(2 * np.pi * 0.8 * t + k) for k in range(6)], axis=1).reshape(300, 2, 3)
    noisy = clean + 0.05 * rng.standard_normal(clean.shape)
    noisy[100:110, 0] = np.nan  # one marker's gap
    trial = MarkerTrial.from_arrays(["A", "B"], noisy, 60.0, source="walk.trc")
    out = lowpass(trial, 6.0)
    assert out.labels == trial.labels and out.source == "walk.trc"
    np.testing.assert_array_equal(out.frame_numbers, trial.frame_numbers)
    assert np.isnan(out.positions_m[100:110, 0]).all() and np.isfinite(out.positions_m[100:110, 1]).all()
    error = lambda p: np.sqrt(np.nanmean((p - clean)[20:-20] ** 2))  # noqa: E731
    assert error(out.positions_m) < 0.5 * error(trial.positions_m)  # noise above 6 Hz removed
    assert out.notes[-1].startswith("markers low-pass filtered at 6 Hz (Butterworth, order 2 forward and backward")
    assert trial.positions_m is not out.positions_m and np.isnan(trial.positions_m[105, 0, 0])  # input unchanged


@pytest.mark.parametrize("cutoff, message", [
    (0.0, r"Expected --lowpass to be a positive number of Hz, got 0\.0; labs use about 6 Hz for walking\."),
    (float("nan"), r"Expected --lowpass to be a positive number of Hz, got nan"),
    (25.0, r"Expected --lowpass below 24\.1 Hz for markers sampled at 60 Hz \(the Nyquist frequency, 30 Hz, over "
           r"the two-pass correction\), got 25 Hz; lower it\."),
])
def test_a_cutoff_the_filter_cannot_have_is_refused_in_one_sentence(cutoff, message):
    trial = MarkerTrial.from_arrays(["A"], np.zeros((20, 1, 3)), 60.0)
    with pytest.raises(ValueError, match=f"^{message}"):
        lowpass(trial, cutoff, where="--lowpass")


def test_the_model_files_lowpass_hz_filters_motion_trials_not_statics(subject, tmp_path):
    model = load_model(subject / "model.toml")
    assert model.lowpass_hz is None
    text = (subject / "model.toml").read_text()
    (subject / "model_6hz.toml").write_text("lowpass_hz = 6.0\n" + text)
    filtered = load_model(subject / "model_6hz.toml")
    assert filtered.lowpass_hz == 6.0
    raw, smooth = read_trial(subject / "flexion_4s.trc", model), read_trial(subject / "flexion_4s.trc", filtered)
    np.testing.assert_allclose(smooth.positions_m, lowpass(raw, 6.0).positions_m, atol=1e-12)
    assert any("low-pass filtered at 6 Hz" in n for n in smooth.notes)
    for name, cal in calibrate(filtered).items():  # statics are read as they are
        assert cal.angles == pytest.approx(calibrate(model)[name].angles)
    write_model(tmp_path / "again.toml", replace(filtered, calibrations={}))
    assert (tmp_path / "again.toml").read_text().splitlines()[1] == "lowpass_hz = 6.0"
    (subject / "model_bad.toml").write_text('lowpass_hz = "six"\n' + text)
    with pytest.raises(ValueError, match=r"^Expected lowpass_hz in .*model_bad\.toml to be a positive number of Hz, "
                                         r"got 'six' \(str\); give the cut-off"):
        load_model(subject / "model_bad.toml")


# --------------------------------------------------------------------------- the zero
def test_relative_to_subtracts_the_postures_angles_from_every_frame_and_band(subject):
    model = load_model(subject / "model.toml")
    cals = calibrate(model, ["extended", "flexed"])
    trial = read_trial(subject / "flexion_2s.trc", model)
    lu = estimate(trial, [cals["extended"]], method="lu")
    zeroed = relative_to(lu, cals["flexed"])
    np.testing.assert_allclose(zeroed.angles, lu.angles - cals["flexed"].angles)
    assert zeroed.provenance["zero"]["posture"] == "flexed"
    np.testing.assert_allclose(zero_deg(zeroed), np.rad2deg(cals["flexed"].angles))
    np.testing.assert_allclose(zero_deg(lu), 0.0)
    short = trial.window(1, 12)
    posterior = sample(short, [cals["extended"], cals["flexed"]], SamplerSettings(seed=2, jobs=1))
    moved = relative_to(posterior, cals["extended"])
    for name in ("median", "lower", "upper", "map_angles", "curve_lower"):
        np.testing.assert_allclose(getattr(moved, name), getattr(posterior, name) - cals["extended"].angles)
    np.testing.assert_allclose(moved.upper - moved.lower, posterior.upper - posterior.lower)  # same widths
    with pytest.raises(ValueError, match=r"^Expected anatomical angles, got a result already relative to posture "
                                         r"'extended'; apply one zero only\.$"):
        relative_to(moved, cals["flexed"])


def test_zero_frames_and_lowpass_on_the_command_line(subject, tmp_path, capsys):
    model, trial = str(subject / "model.toml"), str(subject / "flexion_4s.trc")
    assert main(["estimate", model, trial, "--method", "lu", "--out", str(tmp_path / "anat")]) == 0
    assert main(["estimate", model, trial, "--method", "lu", "--zero", "extended", "--frames", "11:60",
                 "--lowpass", "8", "--out", str(tmp_path / "zero")]) == 0
    out = capsys.readouterr().out
    assert "Angles are relative to posture 'extended': its flexion / adduction / internal rotation" in out
    static = calibrate(load_model(model), ["extended"])["extended"]
    anat, zero = csv_rows(tmp_path / "anat" / "angles.csv"), csv_rows(tmp_path / "zero" / "angles.csv")
    assert [int(r["frame"]) for r in zero] == list(range(11, 61))
    record = json.loads((tmp_path / "zero" / "result.json").read_text())["provenance"]
    assert record["options"]["frames"] == [11, 60] and record["options"]["lowpass_hz"] == 8.0
    assert record["zero"]["posture"] == "extended"
    # without the filter the window's angles are the whole trial's, minus the static's
    assert main(["estimate", model, trial, "--method", "lu", "--zero", "extended", "--frames", "11:60",
                 "--out", str(tmp_path / "zero_raw")]) == 0
    raw = csv_rows(tmp_path / "zero_raw" / "angles.csv")
    for j, angle in enumerate(("flexion", "adduction", "internal_rotation")):
        expected = np.array([float(r[angle]) for r in anat[10:60]]) - np.rad2deg(static.angles[j])
        np.testing.assert_allclose([float(r[angle]) for r in raw], expected, atol=2e-6)
        filtered = np.array([float(r[angle]) for r in zero])
        assert np.max(np.abs(filtered - expected)) < 2.0  # a filter at 8 Hz moves a 50 Hz trial little
    for argv, message in (
            (["--frames", "60:11"], "argument --frames: expected A:B, the first and last frame numbers"),
            (["--frames", "1:5000"], "Expected a frame window within 1..200 of"),
            (["--zero", "standing"], "standing"),
            (["--lowpass", "30"], "Expected --lowpass below 20.1 Hz for markers sampled at 50 Hz")):
        assert main(["estimate", model, trial, "--method", "lu", *argv, "--out", str(tmp_path / "no")]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "no").exists()


# --------------------------------------------------------------------------- empty key values
def test_frame_runs_and_their_text():
    assert frame_runs([]) == []
    assert frame_runs([3, 4, 5, 9, 11, 12]) == [(3, 5), (9, 9), (11, 12)]
    assert runs_text([(1, 376), (984, 1249)]) == "1-376 and 984-1249"
    assert runs_text([(1, 2), (5, 5), (7, 9)]) == "1-2, 5 and 7-9"


def test_a_cycle_with_frames_without_bands_says_which_why_and_what_to_do():
    t = np.arange(100) / 100.0
    frames = np.arange(1, 101)
    has = np.ones(100, bool)
    has[:20] = has[90:] = False
    status = np.where(has, "ok", "not sampled: too_few_markers")
    whole = whole_trial(t)
    assert cycle_gap(whole, t, frames, has, status) == (
        "frames 1-20 and 91-100 of the trial have no bands (too few markers), and key values need bands at every "
        "frame of a cycle; sample the frames 21-90 alone (`frames` 21:90), the longest run with bands.")
    gait = Cycle("2", 0.5, 0.95, 0.8)  # frames 51-96: its end reaches into the gap
    assert cycle_gap(gait, t, frames, has, status).startswith("frames 91-96 of cycle 2 have no bands (too few "
                                                              "markers)")
    assert cycle_gap(gait, t, frames, has, status).endswith("the mean over cycles leaves this cycle out.")
    assert cycle_gap(Cycle("1", 0.3, 0.6, 0.5), t, frames, has, status) == ""
    draws = np.where(has[None, :, None], 1.0, np.nan) * np.ones((4, 100, 3))
    kv = key_values(draws, t, (whole,), frame_numbers=frames, status=status)
    assert kv.reasons[0].startswith("frames 1-20 and 91-100 of the trial have no bands")
    assert kv.mean_reason().startswith("no cycle has bands at every frame, so there is no mean: frames 1-20")
    rows = kv.summary(0.9)
    assert set(rows["reason"][rows["cycle"] == "trial"]) == {kv.reasons[0]}
    complete = key_values(np.ones((4, 100, 3)), t, (whole,), frame_numbers=frames)
    assert complete.reasons == ("",) and complete.mean_reason() == ""


@pytest.mark.slow
def test_sample_of_a_trial_with_gaps_says_why_its_key_values_are_empty_and_frames_fills_them(subject, tmp_path,
                                                                                           capsys):
    motion = read_trial(subject / "flexion_2s.trc", load_model(subject / "model.toml"))
    positions = np.array(motion.positions_m)
    thigh = [motion.index(label) for label in load_model(subject / "model.toml").segments["thigh"]]
    positions[:15, thigh] = np.nan  # the thigh is out of view at the start and the end
    positions[-10:, thigh] = np.nan
    gappy = MarkerTrial(motion.labels, motion.rate_hz, positions, motion.time_s, motion.frame_numbers, "gappy")
    write_trc(subject / "gappy.trc", gappy)
    model, trial = str(subject / "model.toml"), str(subject / "gappy.trc")
    n = motion.n_frames
    assert main(["sample", model, trial, "--calibrations", "extended,flexed", "--jobs", "1", "--out",
                 str(tmp_path / "all")]) == 0
    out = capsys.readouterr().out
    advice = (f"note: frames 1-15 and {n - 9}-{n} of the trial have no bands (too few markers), and key values need "
              f"bands at every frame of a cycle; sample the frames 16-{n - 10} alone (--frames 16:{n - 10}), the "
              "longest run with bands.")
    assert advice in out
    rows = csv_rows(tmp_path / "all" / "quantities.csv")
    # the file is the library's: it names the parameter as Python spells it, where the note names the flag
    assert all(r["median"] == "" for r in rows)
    assert rows[0]["reason"] == advice.removeprefix("note: ").replace("(--frames ", "(`frames` ")
    assert main(["report", str(tmp_path / "all"), "--out", str(tmp_path / "all.html")]) == 0
    page = (tmp_path / "all.html").read_text()
    assert "Nothing to draw: no cycle has bands at every frame." in page
    assert f"Frames 1-15 and {n - 9}-{n} of the trial have no bands" in page
    assert main(["sample", model, trial, "--calibrations", "extended,flexed", "--jobs", "1", "--frames",
                 f"16:{n - 10}", "--out", str(tmp_path / "window")]) == 0
    rows = csv_rows(tmp_path / "window" / "quantities.csv")
    assert all(r["median"] != "" and r["reason"] == "" for r in rows)
    assert "key values of 1/1 cycle(s) with draws at every frame" in capsys.readouterr().out


def test_a_window_selects_by_frame_number_when_the_frames_skip():
    from probskin.readers.trial import MarkerTrial

    every_fourth = np.arange(1, 30, 4)  # 1, 5, ..., 29: a trial kept at every 4th frame
    positions = np.arange(every_fourth.size * 3 * 3, dtype=float).reshape(-1, 3, 3)
    trial = MarkerTrial(("A", "B", "C"), 200.0, positions, (every_fourth - 1) / 200.0, every_fourth, "kept.trc")
    part = trial.window(9, 21)
    np.testing.assert_array_equal(part.frame_numbers, [9, 13, 17, 21])
    np.testing.assert_array_equal(part.positions_m, positions[2:6])
    with pytest.raises(ValueError, match=r"Expected frames of kept.trc in the window \[10, 12\], got none"):
        trial.window(10, 12)
