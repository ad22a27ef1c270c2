"""Key values with credible intervals on simulated gait: their cost and their honesty.

Prints (1) the time ``sample`` takes on a 300-frame gait trial (in memory, two calibrations) and
the time the key values add (events detected from the heel and toe markers, cycles, key values
per draw, ``quantities.csv`` written), as a fraction; (2) on the modal simulator's gait trials
(out-of-sample: the family was never used to choose anything), the coverage of the 90 %
intervals of every key value of every cycle (and of the mean over cycles) against the truth's
key values (true angles, true events), per quantity and overall; and the ratio of the
absolute band's width at the peak of flexion to the width of the range-of-motion interval
(issue 24 asks for at least 2), and to the width of its within-session interval.

The estimates use the events detected from the simulated heel and toe markers (Zeni et al.
2008), the truth the simulator's own events, so event errors count against the intervals.

    python benchmarks/bench_quantities.py [--subjects 20] [--cycles 4] [--jobs 2] [--seed 2424]
                                          [--no-speed] [--no-coverage]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from probskin.calibration import Calibration
from probskin.inference import SamplerSettings, sample
from probskin.quantities import KeyValues, detect_events, key_values, trial_cycles, whole_trial
from probskin.quantities.export import write_exports
from probskin.quantities.trajectory import smooth_marker_part
from probskin.simulate.modal import ModalOptions, ModalSubject

POSTURES = ("extended", "flexed")
START_PHASE = 0.3


def gait_subject(k: int, seed: int, cycles: int, side: str = "right"):
    """Subject ``k``'s calibrations and gait record (heel, toe and sacrum markers; true events)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(k + 1)[k])
    options = ModalOptions(side=side, foot_markers=True, gait_cycles=cycles, gait_start_phase=START_PHASE)
    subject = ModalSubject.random(rng, options)
    model = subject.model(Path("memory"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cals = [Calibration.from_static(subject.static(p, rng), model, p) for p in POSTURES]
    return subject, cals, subject.motion_record("gait", rng)


def quantities_of(result, trial, subject, ci: float, folder: Path) -> tuple[KeyValues, KeyValues]:
    """What ``probskin sample`` adds: events detected, cycles, key values of both bands, quantities.csv."""
    events = detect_events(trial, subject.event_markers, subject.options.side)
    cycles, method, _ = trial_cycles(events, subject.options.side, trial.time_s)
    table = KeyValues.from_posterior(result, cycles, method)
    session = KeyValues.from_posterior(result, cycles, method, band="session")
    table.save(folder / "quantities.csv", ci, session)
    return table, session


def speed(seed: int) -> None:
    subject, cals, rec = gait_subject(0, seed, cycles=5)
    trial = rec["trial"].window(1, 300)
    settings = SamplerSettings(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sample(trial, cals, settings)  # compile and cache
        t = time.perf_counter()
        result = sample(trial, cals, settings)
        dt_sample = time.perf_counter() - t
    events = detect_events(trial, subject.event_markers, subject.options.side)
    cycles, method, _ = trial_cycles(events, subject.options.side, trial.time_s)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        _, table = write_exports(tmp, result, cycles, method)
        dt_q = time.perf_counter() - t
    print(f"Speed: sample on a {trial.n_frames}-frame gait trial, two calibrations: {dt_sample:.2f} s; what sample "
          f"adds after it (trajectories of both bands, key values of {len(table.cycles)} cycles, cycle curves, "
          f"{table.values.shape[0]} draws, quantities.csv, cycles_long.csv, angles.mot, angles_long.csv): "
          f"{dt_q * 1000:.0f} ms, {dt_q / dt_sample:.1%} of sample's time", flush=True)
    # linear in frames: the smoother and the key values on synthetic draws of growing trials
    rng = np.random.default_rng(0)
    times = []
    for n in (300, 1000, 3000, 10000):
        time_s = np.arange(n) / 100.0
        truth = np.stack([30 + 25 * np.sin(2 * np.pi * time_s), 3 * np.sin(2 * np.pi * time_s),
                          5 * np.cos(2 * np.pi * time_s)], axis=-1)
        draws = truth[None] + rng.standard_normal((500, n, 3))
        t = time.perf_counter()
        smooth, _ = smooth_marker_part(draws, rng)
        key_values(smooth, time_s, [whole_trial(time_s)])
        times.append((n, time.perf_counter() - t))
    print("Linear in frames: smoothing and key values of 500 draws: " + ", ".join(
        f"{n} frames {dt * 1000:.0f} ms ({dt / n * 1e6:.0f} µs/frame)" for n, dt in times), flush=True)


def _one(task):
    k, seed, cycles, ci = task
    subject, cals, rec = gait_subject(k, seed, cycles)
    trial = rec["trial"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = sample(trial, cals, SamplerSettings(seed=1), ci=ci)
    with tempfile.TemporaryDirectory() as tmp:
        table, session = quantities_of(result, trial, subject, ci, Path(tmp))
    side = subject.options.side
    true_cycles, _, _ = trial_cycles(rec["events"], side, trial.time_s)
    truth = key_values(np.rad2deg(rec["truth"])[None], trial.time_s, true_cycles, "truth")
    n = min(len(table.cycles), len(truth.cycles))
    edge = (1 - ci) / 2
    lo, hi = np.quantile(table.values[:, :n], [edge, 1 - edge], axis=0)  # (n, q)
    inside = (truth.values[0, :n] >= lo) & (truth.values[0, :n] <= hi)
    mean_lo, mean_hi = np.quantile(table.mean_over_cycles(), [edge, 1 - edge], axis=0)
    mean_inside = (truth.values[0, :n].mean(axis=0) >= mean_lo) & (truth.values[0, :n].mean(axis=0) <= mean_hi)
    # the absolute band's width at each cycle's peak flexion (posterior median's largest flexion)
    rom = table.names.index("rom_flexion")
    s_lo, s_hi = np.quantile(session.values[:, :n], [edge, 1 - edge], axis=0)
    ratios, session_ratios = [], []
    for j, cycle in enumerate(table.cycles[:n]):
        frames = np.flatnonzero((trial.time_s >= cycle.start_s) & (trial.time_s <= cycle.end_s))
        peak = frames[np.nanargmax(result.median[frames, 0])]
        band = np.rad2deg(result.upper[peak, 0] - result.lower[peak, 0])
        ratios.append(band / (hi[j, rom] - lo[j, rom]))
        session_ratios.append(band / (s_hi[j, rom] - s_lo[j, rom]))
    return dict(inside=inside, mean_inside=mean_inside, ratios=ratios, session_ratios=session_ratios,
                cycles=(len(table.cycles), len(truth.cycles)), names=table.names)


def coverage(n_subjects: int, cycles: int, jobs: int, seed: int, ci: float = 0.9) -> None:
    tasks = [(k, seed, cycles, ci) for k in range(n_subjects)]
    with ProcessPoolExecutor(jobs) as pool:
        runs = list(pool.map(_one, tasks))
    names = runs[0]["names"]
    inside = np.concatenate([r["inside"] for r in runs])  # (cycles, q)
    mean_inside = np.array([r["mean_inside"] for r in runs])  # (subjects, q)
    ratios = np.concatenate([r["ratios"] for r in runs])
    found = sum(r["cycles"][0] for r in runs), sum(r["cycles"][1] for r in runs)
    print(f"\nModal simulator (out-of-sample), {n_subjects} subjects, gait of {cycles} cycles at 60 Hz, two "
          f"calibrations ({', '.join(POSTURES)}); {found[0]} cycles from detected events, {found[1]} true. "
          f"Coverage of the {ci:.0%} intervals of the key values (per cycle | of the mean over cycles):")
    for j, name in enumerate(names):
        print(f"  {name:<28} {inside[:, j].mean():5.2f} | {mean_inside[:, j].mean():5.2f}")
    print(f"  {'all key values':<28} {inside.mean():5.2f} | {mean_inside.mean():5.2f}   "
          f"(issue 24 asks for [0.80, 0.97])")
    print(f"Absolute band width at the peak of flexion / width of the cycle's range-of-motion interval: median "
          f"{np.median(ratios):.1f}, 10th percentile {np.percentile(ratios, 10):.1f}, smallest {ratios.min():.1f} "
          f"(issue 24 asks for at least 2)", flush=True)
    session_ratios = np.concatenate([r["session_ratios"] for r in runs])
    print(f"... / width of its within-session interval (what a comparison of two trials of one session carries): "
          f"median {np.median(session_ratios):.1f}, smallest {session_ratios.min():.1f}", flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=20)
    p.add_argument("--cycles", type=int, default=4)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=2424)
    p.add_argument("--no-speed", action="store_true")
    p.add_argument("--no-coverage", action="store_true")
    args = p.parse_args()
    if not args.no_speed:
        speed(args.seed)
    if not args.no_coverage:
        coverage(args.subjects, args.cycles, args.jobs, args.seed)


if __name__ == "__main__":
    main()
