"""Gait events, cycles and key values (probskin.readers.event_files, probskin.quantities)."""

import csv
import warnings
from dataclasses import replace
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from _helpers import calibrate_postures

from probskin.cli import main
from probskin.config.model import EventMarkers, load_model, write_model
from probskin.quantities import (KeyValues, detect_events, gait_cycles, key_values, normalise, trial_cycles,
                                 trial_events, whole_trial)
from probskin.quantities.cycles import Cycle
from probskin.readers.c3d import read_c3d_events
from probskin.readers.event_files import GaitEvents, event_frame, read_events_csv
from probskin.readers.trc import write_trc
from probskin.simulate.modal import ModalOptions, ModalSubject

CONFORMANCE_C3D = Path(__file__).parent / "data" / "conformance" / "c3d"


# --------------------------------------------------------------------------- reading events
def test_reads_the_event_group_of_a_public_qualisys_file():
    # tests/data/conformance/c3d/Qualisys.c3d: an excerpt (frames 705-724, 200 Hz) of ezc3d's
    # test/c3dFiles/Qualisys.c3d (pyomeca/ezc3d, see the corpus README). Its EVENT group has no
    # CONTEXTS, only LABELS LHS RTO RHS LTO LHS RTO RHS at 3.590 … 5.030 s; only the first,
    # LHS at 3.59 s = frame round(3.59 * 200) + 1 = 719, falls inside the excerpt.
    events = read_c3d_events(CONFORMANCE_C3D / "Qualisys.c3d")
    assert events.foot_strike_s["left"] == pytest.approx([3.59], abs=1e-6)
    assert events.foot_strike_s["right"].size == 0 and events.foot_off_s["left"].size == 0
    assert event_frame(events.foot_strike_s["left"], 200.0).tolist() == [719]
    assert "6 foot event(s)" in events.notes[0] and "705-724" in events.notes[0]
    assert "Qualisys.c3d" in events.method


def test_files_without_foot_events_give_none():
    # walking2.c3d (shared real data) and the Vicon excerpt have an EVENT group with USED = 0
    assert read_c3d_events(CONFORMANCE_C3D / "Vicon.c3d") is None
    assert read_c3d_events(CONFORMANCE_C3D / "pc_real.c3d") is None  # no EVENT group at all


def test_reads_vicon_style_events_with_contexts_and_a_first_frame(tmp_path):
    # written here with ezc3d: Vicon's CONTEXTS/LABELS, times in (minutes, seconds) from frame 1
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["A"]
    c3d["data"]["points"] = np.ones((4, 1, 50))
    c3d["header"]["points"]["first_frame"] = 9  # frames 10-59
    c3d.add_parameter("EVENT", "USED", [5])
    c3d.add_parameter("EVENT", "CONTEXTS", ["Right", "Right", "Left", "General", "Right"])
    c3d.add_parameter("EVENT", "LABELS", ["Foot Strike", "Foot Off", "Foot Strike", "Event", "Foot Strike"])
    c3d.add_parameter("EVENT", "TIMES", np.array([[0, 0, 0, 0, 1.0], [0.15, 0.3, 0.2, 0.25, 0.0]]))
    c3d.write(str(tmp_path / "walk.c3d"))
    events = read_c3d_events(tmp_path / "walk.c3d")
    assert events.foot_strike_s["right"] == pytest.approx([0.15]) and events.foot_off_s["right"] == pytest.approx([0.3])
    assert events.foot_strike_s["left"] == pytest.approx([0.2])
    assert event_frame(events.foot_strike_s["right"], 100.0).tolist() == [16]
    # the strike at 1 min is frame 6001, outside 10-59; the General event is neither kind
    assert any("outside its frames 10-59" in n for n in events.notes)
    assert any("neither a foot strike nor a foot off" in n for n in events.notes)


def test_events_csv_and_its_errors(tmp_path):
    path = tmp_path / "events.csv"
    path.write_text("side,event,time_s\nright,foot_strike,1.0\nR,Foot Off,0.6\nleft,foot_strike,0.5\n"
                    "right,foot_strike,0.1\n")
    events = read_events_csv(path)
    assert events.foot_strike_s["right"].tolist() == [0.1, 1.0] and events.foot_off_s["right"].tolist() == [0.6]
    assert events.count("left") == 1 and "events.csv" in events.method
    path.write_text("side,event,time_s\nright,heel_down,1.0\n")
    with pytest.raises(ValueError, match="Expected on line 2 of .* an event \\(foot_strike or foot_off\\)"):
        read_events_csv(path)
    path.write_text("side,time\nright,1.0\n")
    with pytest.raises(ValueError, match="Expected the columns side, event, time_s"):
        read_events_csv(path)


def test_model_events_table_round_trips_and_is_checked(tmp_path):
    subject = ModalSubject.random(np.random.default_rng(0), ModalOptions(foot_markers=True))
    model = subject.model(tmp_path)
    write_model(tmp_path / "model.toml", model)
    back = load_model(tmp_path / "model.toml")
    assert back.events == EventMarkers("R_HEE", "R_TOE", ("SACR",)) == model.events
    text = (tmp_path / "model.toml").read_text().replace('heel = "R_HEE"\n', "")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ValueError, match="Expected events.heel in .*bad.toml"):
        load_model(tmp_path / "bad.toml")


# --------------------------------------------------------------------------- detecting events
def _gait(seed, side="right", cycles=5, options=None):
    rng = np.random.default_rng(seed)
    options = options or ModalOptions(side=side, foot_markers=True, gait_cycles=cycles, gait_start_phase=0.3)
    subject = ModalSubject.random(rng, options)
    return subject, subject.motion_record("gait", rng), rng


@pytest.mark.parametrize("side", ["right", "left"])
def test_detected_foot_strikes_fall_within_two_frames_of_the_truth(side):
    errors, missed = [], 0
    for seed in range(4):
        subject, rec, _ = _gait(seed, side)
        trial, truth = rec["trial"], rec["events"]
        found = detect_events(trial, subject.event_markers, side)
        assert "Zeni et al. 2008" in found.method
        true_frames = truth.foot_strike_s[side] * trial.rate_hz  # 0-based fractional frame index
        detected = found.foot_strike_s[side] * trial.rate_hz
        interior = true_frames[(true_frames >= 1) & (true_frames <= trial.n_frames - 2)]
        assert detected.size == interior.size == 5  # start phase 0.3: five strikes inside five cycles
        for frame in interior:
            gap = np.abs(detected - frame).min()
            missed += gap > 2
            errors.append(gap)
        offs = found.foot_off_s[side] * trial.rate_hz
        assert np.abs(offs[:, None] - truth.foot_off_s[side][None] * trial.rate_hz).min(axis=1).max() <= 2
    assert missed <= 0.05 * len(errors) and max(errors) < 1.0


def test_simulator_without_foot_markers_is_unchanged_and_still_knows_its_events():
    plain = _gait(3, options=ModalOptions())[1]
    feet = _gait(3, options=ModalOptions(foot_markers=True))[1]
    n = plain["trial"].n_markers
    assert feet["trial"].labels[:n] == plain["trial"].labels and feet["trial"].labels[n:] == ("R_HEE", "R_TOE", "SACR")
    np.testing.assert_array_equal(feet["trial"].positions_m[:, :n], plain["trial"].positions_m)
    strikes = plain["events"].foot_strike_s["right"]
    cycle = ModalSubject.random(np.random.default_rng(3)).params["gait"]["cycle_s"]
    np.testing.assert_allclose(strikes, cycle * np.arange(strikes.size))  # phase 0 at every cycle's start


# --------------------------------------------------------------------------- cycles
def test_normalise_interpolates_linearly_in_time():
    t = np.arange(0, 2.01, 0.1)
    values = np.stack([3 * t, -t, t**2], axis=-1)[None].repeat(2, axis=0)
    curves = normalise(values, t, Cycle("1", 0.25, 1.25, 0.85))
    assert curves.shape == (2, 101, 3)
    grid = 0.25 + np.linspace(0, 1, 101)
    np.testing.assert_allclose(curves[0, :, 0], 3 * grid)
    np.testing.assert_allclose(curves[1, :, 1], -grid)
    assert np.all(curves[0, :, 2] >= grid**2 - 1e-12) and np.max(curves[0, :, 2] - grid**2) <= 0.1**2 / 4 + 1e-12


def test_gait_cycles_need_one_foot_off_between_strikes():
    events = GaitEvents({"right": [0.0, 1.0, 2.1, 3.0]}, {"right": [0.6, 2.7]}, "test")
    cycles, notes = gait_cycles(events, "right")
    assert [(c.label, c.start_s, c.end_s) for c in cycles] == [("1", 0.0, 1.0), ("2", 2.1, 3.0)]
    assert cycles[0].foot_off_percent == pytest.approx(60.0) and "1 stride(s)" in notes[0]
    whole, method, notes = trial_cycles(GaitEvents({}, {}, "none here"), "right", np.linspace(0, 4, 9))
    assert whole == (Cycle("trial", 0.0, 4.0),) and "whole trial" in method and "none here" in notes[-1]


# --------------------------------------------------------------------------- key values
def _gait_curve(percent, shift):
    """A knee-like cycle: flexion peaks 20 deg at 15 %, dips to 5 at 40 %, peaks 60 at 73 %."""
    flexion = (5 + 15 * np.exp(-0.5 * ((percent - 15) / 6) ** 2) + 55 * np.exp(-0.5 * ((percent - 73) / 10) ** 2))
    return np.stack([flexion + shift, 2 * np.sin(2 * np.pi * percent / 100) + shift,
                     -3 + 4 * np.cos(2 * np.pi * percent / 100)], axis=-1)


def test_key_values_of_known_curves_and_the_two_parts_of_the_spread():
    rate, cycle_s = 100.0, 1.0
    t = np.arange(0, 3 * cycle_s + 1e-9, 1 / rate)
    percent = 100 * (t % cycle_s) / cycle_s
    offsets = np.linspace(-2, 2, 41)  # per-draw offsets shared by every frame (a landmark offset, say)
    # cycle k's swing peak is 2k deg higher: a between-cycle variability the draws do not carry
    bump = 2 * np.floor(t / cycle_s)[:, None] * np.exp(-0.5 * ((percent[:, None] - 73) / 10) ** 2) * [1, 0, 0]
    draws = np.stack([_gait_curve(percent, o) + bump for o in offsets])
    events = GaitEvents({"right": [0, 1, 2, 3]}, {"right": [0.6, 1.6, 2.6]}, "known")
    cycles, method, _ = trial_cycles(events, "right", t)
    table = key_values(draws, t, cycles, method)
    q = {name: table.values[:, :, j] for j, name in enumerate(table.names)}
    mid = 20  # offset 0
    np.testing.assert_allclose(q["peak_flexion_stance"][mid], 20.0 + 55 * np.exp(-0.5 * (58 / 10) ** 2), atol=0.01)
    np.testing.assert_allclose(q["peak_flexion_stance_timing"][mid], 15.0)
    np.testing.assert_allclose(q["peak_flexion_swing"][mid], [60.0 + 15 * np.exp(-0.5 * (58 / 6) ** 2) + d
                                                              for d in (0, 2, 4)], atol=0.01)
    np.testing.assert_allclose(q["peak_flexion_swing_timing"][mid], 73.0)
    np.testing.assert_allclose(q["rom_adduction"], 4.0, atol=0.01)  # the offset cancels in every draw
    np.testing.assert_allclose(q["max_internal_rotation"], 1.0, atol=1e-9)
    ic = 5 + 15 * np.exp(-0.5 * (15 / 6) ** 2) + 55 * np.exp(-0.5 * 7.3**2)  # both peaks' tails at 0 %
    np.testing.assert_allclose(q["flexion_initial_contact"][:, 0], ic + offsets, atol=1e-6)
    rows = table.summary(0.9)
    pick = lambda name, cycle: np.flatnonzero((rows["quantity"] == name) & (rows["cycle"] == cycle))[0]  # noqa: E731
    swing = pick("peak_flexion_swing", "mean")
    assert rows["median"][swing] == pytest.approx(62.0 + 15 * np.exp(-0.5 * (58 / 6) ** 2), abs=0.01)
    assert rows["upper"][swing] - rows["lower"][swing] == pytest.approx(0.9 * 4, abs=0.01)  # offsets ±2: 90 % of 4
    assert rows["between_cycle_sd"][swing] == pytest.approx(2.0, abs=0.01)  # 60, 62, 64
    rom = pick("rom_adduction", "2")
    assert rows["upper"][rom] - rows["lower"][rom] == pytest.approx(0.0, abs=1e-6)
    assert np.isnan(rows["between_cycle_sd"][pick("rom_adduction", "1")]) and rows["unit"][pick(
        "peak_flexion_swing_timing", "1")] == "% cycle"


def test_whole_trial_gives_ranges_and_extremes_and_a_gap_leaves_a_cycle_out():
    t = np.linspace(0, 4, 241)
    draws = np.stack([np.stack([45 - 40 * np.cos(np.pi * t) + o, 0 * t, 10 * np.sin(np.pi * t)], axis=-1)
                      for o in (-1, 0, 1)])
    table = key_values(draws, t, [whole_trial(t)])
    v = dict(zip(table.names, table.values[1, 0]))
    assert v["rom_flexion"] == pytest.approx(80.0) and v["max_flexion"] == pytest.approx(85.0)
    assert v["min_internal_rotation"] == pytest.approx(-10.0) and "peak_flexion_swing" not in v
    draws[:, 50, 0] = np.nan  # t = 0.83 s, inside cycle 1
    two = key_values(draws, t, [Cycle("1", 0, 1.5, 1.0), Cycle("2", 2.0, 4.0, 3.0)])
    assert two.complete().tolist() == [False, True]
    np.testing.assert_allclose(two.mean_over_cycles(), two.values[:, 1])
    with pytest.raises(ValueError, match="Expected draws of shape \\(n_draws, 241, 3\\)"):
        key_values(draws[:, :10], t, [whole_trial(t)])


def test_a_shared_smooth_error_widens_a_range_without_biasing_it():
    """The absolute band's key values take the shared error to first order: a zero-mean error
    z_k·g(t) shared by every frame of draw k widens the range of adduction symmetrically about
    the within-session range, where the range of the perturbed draws themselves is biased
    upwards (Jensen: the range of a curve is convex in the curve)."""
    t = np.linspace(0, 4, 241)
    base = np.stack([45 - 40 * np.cos(np.pi * t), 2 * np.sin(np.pi * t), 0 * t], axis=-1)
    z = np.random.default_rng(0).standard_normal(2000)
    z = np.concatenate([z, -z])  # a symmetric sample: its median is exactly 0
    g = np.stack([0 * t, 3 * np.cos(1.3 * np.pi * t), 0 * t], axis=-1)  # not aligned with the curve's extremes
    session = np.broadcast_to(base, (z.size, t.size, 3))
    shared = z[:, None, None] * g
    cycle = [whole_trial(t)]
    linear = key_values(session, t, cycle, shared_deg=shared)
    naive = key_values(session + shared, t, cycle)
    j = linear.names.index("rom_adduction")
    true_rom = np.ptp(base[:, 1])
    at_max, at_min = np.argmax(base[:, 1]), np.argmin(base[:, 1])
    # first order: each draw's range moves by the shared error's difference at the extremes (not below 0)
    np.testing.assert_allclose(linear.values[:, 0, j], np.maximum(true_rom + z * (g[at_max, 1] - g[at_min, 1]), 0),
                               atol=1e-9)
    assert np.median(linear.values[:, 0, j]) == pytest.approx(true_rom, abs=1e-9)
    assert np.median(naive.values[:, 0, j]) - true_rom > 1.0  # the perturbed draws' range is biased upwards
    k = linear.names.index("max_flexion")
    np.testing.assert_allclose(linear.values[:, 0, k], 85.0 + z * g[np.argmax(base[:, 0]), 0], atol=1e-9)
    with pytest.raises(ValueError, match="Expected the shared error of shape"):
        key_values(session, t, cycle, shared_deg=shared[:, :10])


def test_the_shared_error_leaves_timings_and_adds_at_the_point_a_gait_value_is_taken():
    rate, cycle_s = 100.0, 1.0
    t = np.arange(0, cycle_s + 1e-9, 1 / rate)
    percent = 100 * t / cycle_s
    session = np.broadcast_to(_gait_curve(percent, 0.0), (3, t.size, 3))
    shared = np.array([-1.0, 0.0, 1.0])[:, None, None] * np.stack([1 + 0 * t, 0 * t, 0 * t], axis=-1)
    shared = shared * (1 + percent / 100)[None, :, None]  # 1 at 0 %, 2 at 100 %
    cycles, method, _ = trial_cycles(GaitEvents({"right": [0, 1]}, {"right": [0.6]}, "known"), "right", t)
    table = key_values(session, t, cycles, method, shared_deg=shared)
    q = dict(zip(table.names, np.moveaxis(table.values[:, 0], 1, 0)))
    np.testing.assert_allclose(q["flexion_initial_contact"] - q["flexion_initial_contact"][1], [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(q["peak_flexion_swing"] - q["peak_flexion_swing"][1], [-1.73, 0.0, 1.73], atol=1e-9)
    np.testing.assert_allclose(q["peak_flexion_swing_timing"], 73.0)


# --------------------------------------------------------------------------- sample
@pytest.fixture(scope="module")
def gait_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gait")
    subject, rec, rng = _gait(11, cycles=3)
    model = subject.model(folder)
    for posture in ("extended", "flexed"):
        write_trc(folder / f"static_{posture}.trc", subject.static(posture, rng))
    model = replace(model, calibrations={p: model.calibrations[p] for p in ("extended", "flexed")})
    write_model(folder / "model.toml", model)
    write_trc(folder / "gait.trc", rec["trial"])
    return folder, subject, rec


@pytest.mark.filterwarnings("ignore::probskin.inference.ensemble.SamplingWarning")  # a frame of a short trial may stop at its step cap
def test_sample_writes_quantities_from_detected_events(gait_folder, tmp_path, capsys):
    folder, _, rec = gait_folder
    out = tmp_path / "post"
    code = main(["sample", str(folder / "model.toml"), str(folder / "gait.trc"), "--calibrations", "extended,flexed",
                 "--jobs", "2", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "key values of 2/2 cycle(s)" in text and "Zeni et al. 2008" in text
    with open(out / "quantities.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[:9] == ["quantity", "cycle", "median", "lower", "upper", "session_lower", "session_upper",
                                 "unit", "between_cycle_sd"]
    assert {r["cycle"] for r in rows} == {"1", "2", "mean"} and len(rows) == 13 * 3
    swing = [r for r in rows if r["quantity"] == "peak_flexion_swing" and r["cycle"] == "mean"][0]
    assert float(swing["lower"]) <= float(swing["median"]) <= float(swing["upper"]) and float(swing["between_cycle_sd"]) >= 0
    # the within-session interval leaves out the landmark offset and the discrepancy the statics
    # pin: far narrower than the absolute one for a value of one posture
    width = {band: float(swing[f"{pre}upper"]) - float(swing[f"{pre}lower"]) for band, pre in (("abs", ""),
                                                                                              ("session", "session_"))}
    assert 0 < width["session"] < 0.5 * width["abs"], width
    # the exports beside them: the MOT reads back as angles.csv's medians and band edges, and the
    # cycle curves at 0 % are the draws' flexion at initial contact, per cycle and averaged
    from probskin.quantities.curves import CycleCurves
    from probskin.readers.mot import read_mot
    from probskin.storage.tables import read_csv

    angles, mot = read_csv(out / "angles.csv"), read_mot(out / "angles.mot")
    np.testing.assert_allclose(mot.columns["knee_flexion_upper"], angles["flexion_upper"], atol=1e-6, equal_nan=True)
    assert mot.in_degrees and len(mot.names) == 9 and len(read_csv(out / "angles_long.csv")["value"]) == 12 * len(
        angles["frame"])
    curves = CycleCurves.from_columns(read_csv(out / "cycles_long.csv"))
    assert curves.labels == ("1", "2", "mean")
    contact = {r["cycle"]: float(r["median"]) for r in rows if r["quantity"] == "flexion_initial_contact"}
    np.testing.assert_allclose(curves.band("absolute")[0][:, 0, 0], [contact[c] for c in curves.labels], atol=2e-6)
    # the true events given as a CSV cut the same cycles as the detected ones, within a frame
    events = rec["events"]
    lines = ["side,event,time_s"] + [f"right,{kind},{float(t)!r}" for kind, times in
                                     (("foot_strike", events.foot_strike_s), ("foot_off", events.foot_off_s))
                                     for t in times["right"]]
    (tmp_path / "events.csv").write_text("\n".join(lines) + "\n")
    model, trial = load_model(folder / "model.toml"), rec["trial"]
    given = trial_cycles(trial_events(folder / "gait.trc", trial, model, tmp_path / "events.csv"), "right", trial.time_s)
    found = trial_cycles(trial_events(folder / "gait.trc", trial, model), "right", trial.time_s)
    assert "the events file" in given[1] and "Zeni" in found[1]
    starts = [[c.start_s for c in cycles] for cycles in (given[0], found[0])]
    assert len(starts[0]) == len(starts[1]) == 2 and np.abs(np.subtract(*starts)).max() <= 1 / trial.rate_hz


@pytest.mark.slow
def test_key_value_intervals_cover_the_truth_on_out_of_sample_gait():
    # a loose version of issue 24's acceptance (benchmarks/bench_quantities.py measures it on 20 subjects)
    from probskin.inference import SamplerSettings, sample

    inside, ratios = [], []
    for seed in (21, 22, 23):
        subject, rec, rng = _gait(seed, cycles=3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cals = calibrate_postures(subject, rng)
            result = sample(rec["trial"], cals, SamplerSettings(seed=1, jobs=2))
        trial = rec["trial"]
        cycles, method, _ = trial_cycles(detect_events(trial, subject.event_markers, "right"), "right", trial.time_s)
        table = KeyValues.from_posterior(result, cycles, method)
        truth = key_values(np.rad2deg(rec["truth"])[None], trial.time_s, trial_cycles(rec["events"], "right",
                                                                                     trial.time_s)[0])
        lo, hi = np.quantile(table.values, [0.05, 0.95], axis=0)
        inside.append((truth.values[0] >= lo) & (truth.values[0] <= hi))
        rom = table.names.index("rom_flexion")
        peak = np.nanargmax(result.median[:, 0])
        ratios.append(np.rad2deg(result.upper[peak, 0] - result.lower[peak, 0]) / np.median(hi[:, rom] - lo[:, rom]))
    rate = np.mean(inside)
    assert 0.6 <= rate <= 1.0, rate
    # draws are whole trajectories: a range of motion's interval is no wider than the band at the
    # peak (independent frames would make it about 1.4 times wider). Issue 24 hopes for 2 times
    # narrower; measured about 1.1-1.3 (docs/quantities.md, "What was measured")
    assert min(ratios) >= 0.9, ratios


def test_a_shared_error_larger_than_the_range_leaves_it_at_zero_not_below():
    t = np.linspace(0, 4, 241)
    base = np.stack([45 - 40 * np.cos(np.pi * t), 0.5 * np.sin(np.pi * t), 0 * t], axis=-1)  # a 1 deg range
    z = np.array([-3.0, 0.0, 3.0])
    g = np.stack([0 * t, np.sin(np.pi * t), 0 * t], axis=-1)  # the range moves by 2 z
    table = key_values(np.broadcast_to(base, (3, t.size, 3)), t, [whole_trial(t)],
                       shared_deg=z[:, None, None] * g)
    rom = table.values[:, 0, table.names.index("rom_adduction")]
    assert rom[0] == 0.0 and rom[1] == pytest.approx(1.0) and rom[2] == pytest.approx(7.0)
