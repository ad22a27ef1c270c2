"""Marker low-pass filtering (``--lowpass``): what it removes on a real walk, and whether the bands stay honest.

    python benchmarks/bench_lowpass.py [--subjects 10] [--jobs 2] [--cutoff 6] [--data DIR]

Prints

1. the filter against scipy.signal: its gain at the cut-off (two passes, Winter's correction),
   and the largest difference from ``scipy.signal.sosfiltfilt`` run on one gap-free run;
2. the Gait2354 walk (60 Hz; its files from ``--data``, else the shared data or probskin's cache):
   RMS above the cut-off of each method's knee angles, without and with the filter, and their
   ranges of motion. "RMS above 6 Hz" is that of the curve minus its zero-lag fourth-order
   Butterworth low-pass at 6 Hz (``scipy.signal.filtfilt`` with ``butter(4, 6 Hz)``), the
   measure the filter's request quoted (1.16 deg for lu's adduction);
3. both simulator families (two postures; ``flexion_4s`` and a gait trial at 50 Hz, every
   frame): coverage of the 90 % per-frame bands against the simulated truth, their median width,
   the RMSE of the posterior median, and how often the 90 % interval of each range of motion
   over the trial (whole-trajectory draws, :mod:`probskin.quantities`) holds the true range,
   without and with the filter. The noise model keeps the statics' unfiltered marker noise as
   its floor, so the filter does not narrow the bands by what it removed; the ranges' draws
   combine frames as independent, which is what the unfiltered markers carry.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sample import _subject  # noqa: E402  (the benchmarks' simulated subjects)

from probskin.calibration import calibrate, read_trial  # noqa: E402
from probskin.config.model import load_model  # noqa: E402
from probskin.conventions import ANGLE_NAMES  # noqa: E402
from probskin.datasets.examples import find_example  # noqa: E402
from probskin.estimation import estimate  # noqa: E402
from probskin.inference import SamplerSettings, sample  # noqa: E402
from probskin.quantities import KeyValues, whole_trial  # noqa: E402
from probskin.readers.lowpass import butterworth, filter_runs, lowpass  # noqa: E402

REPOSITORY = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PROBSKIN_SHARED_DATA") or REPOSITORY.parent / "shared" / "data") / "real"
TRIALS = {"project": ("flexion_4s", "swing_4s"), "modal": ("flexion_4s", "gait")}


def above(curves: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """RMS (per column) of ``curves`` minus their zero-lag fourth-order Butterworth low-pass at ``cutoff_hz``."""
    b, a = signal.butter(4, cutoff_hz / (rate_hz / 2))
    ok = np.isfinite(curves).all(axis=1)
    x = curves[ok]
    return np.sqrt(np.mean((x - signal.filtfilt(b, a, x, axis=0)) ** 2, axis=0))


def filter_check(cutoff: float) -> None:
    print("## 1. The filter against scipy.signal\n")
    for rate in (60.0, 100.0, 250.0):
        sos = butterworth(cutoff, rate)
        _, h = signal.sosfreqz(sos, worN=[cutoff], fs=rate)
        t = np.arange(500) / rate
        x = np.sin(2 * np.pi * 1.3 * t) + 0.2 * np.sin(2 * np.pi * 0.4 * rate * t)
        mine = filter_runs(x[:, None], sos)[:, 0]
        theirs = signal.sosfiltfilt(sos, x, padlen=3 * (2 * len(sos) + 1))
        print(f"- {rate:g} Hz: gain at {cutoff:g} Hz after both passes {abs(h[0]) ** 2:.3f} "
              f"({20 * np.log10(abs(h[0]) ** 2):.2f} dB); largest difference from sosfiltfilt "
              f"{np.max(np.abs(mine - theirs)):.1e}")


def gait2354(data: Path, cutoff: float) -> None:
    print(f"\n## 2. Gait2354 walk: RMS above {cutoff:g} Hz and ranges of motion (deg; flexion / adduction / "
          "internal rotation)\n")
    model = load_model(REPOSITORY / "examples" / "gait2354" / "model.toml", data_dir=data)
    (standing,) = calibrate(model).values()
    print("| method | filter | RMS above | range of motion |")
    print("|---|---|---|---|")
    for method in ("local", "lu"):
        for hz in (None, cutoff):
            trial = read_trial(data / "subject01_walk1.trc", replace(model, lowpass_hz=hz))
            a = estimate(trial, [standing], method=method).angles_deg
            rom = np.nanmax(a, axis=0) - np.nanmin(a, axis=0)
            print(f"| {method} | {'none' if hz is None else f'{hz:g} Hz'} | "
                  f"{' / '.join(f'{v:.2f}' for v in above(a, trial.rate_hz, cutoff))} | "
                  f"{' / '.join(f'{v:.1f}' for v in rom)} |")


def _one(task):
    family, k, cutoff = task
    subject, cals, rng = _subject(family, k, 4243 if family == "modal" else 2027)
    rows = []
    for trial in TRIALS[family]:
        motion, truth = subject.motion(trial, rng)
        two = [cals[p] for p in (("internal", "external") if trial.startswith("rotation") else ("extended", "flexed"))]
        for hz in (None, cutoff):
            moved = motion if hz is None else lowpass(motion, hz)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = sample(moved, two, SamplerSettings(seed=1), ci=0.9)
            ok = r.frame_ok
            inside = (truth >= r.lower) & (truth <= r.upper)
            kv = KeyValues.from_posterior(r, (whole_trial(r.time_s),))  # as quantities.csv has them
            q, _ = kv.quantiles(0.9)
            true_deg = np.rad2deg(truth)
            rom_truth = true_deg.max(axis=0) - true_deg.min(axis=0)
            idx = [kv.names.index(f"rom_{a}") for a in ANGLE_NAMES]
            rom_in = (q[1, 0, idx] <= rom_truth) & (rom_truth <= q[2, 0, idx])
            rows.append(dict(trial=trial, hz=hz, coverage=inside[ok].mean(axis=0),
                             width=np.rad2deg(np.median((r.upper - r.lower)[ok], axis=0)),
                             sq=np.rad2deg(r.median - truth)[ok] ** 2, rom_in=rom_in))
    return family, rows


def simulators(n: int, jobs: int, cutoff: float) -> None:
    print(f"\n## 3. Simulators: 90 % bands without and with the filter at {cutoff:g} Hz ({n} subjects per family, "
          "two postures, every frame at 50 Hz)\n")
    tasks = [(family, k, cutoff) for family in TRIALS for k in range(n)]
    with ProcessPoolExecutor(jobs) as pool:
        done = list(pool.map(_one, tasks))
    print("| family | trial | filter | coverage | width (deg) | RMSE median (deg) | ROM interval holds the truth |")
    print("|---|---|---|---|---|---|---|")
    for family, trials in TRIALS.items():
        runs = [row for f, rows in done if f == family for row in rows]
        for trial in trials:
            for hz in (None, cutoff):
                sel = [r for r in runs if r["trial"] == trial and r["hz"] == hz]
                fmt = lambda v, f=".2f": " / ".join(f"{x:{f}}" for x in v)  # noqa: E731
                print(f"| {family} | {trial} | {'none' if hz is None else f'{hz:g} Hz'} | "
                      f"{fmt(np.mean([r['coverage'] for r in sel], axis=0))} | "
                      f"{fmt(np.median([r['width'] for r in sel], axis=0), '.1f')} | "
                      f"{fmt(np.sqrt(np.mean(np.concatenate([r['sq'] for r in sel]), axis=0)))} | "
                      f"{fmt(np.mean([r['rom_in'] for r in sel], axis=0))} |")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=10)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--cutoff", type=float, default=6.0)
    p.add_argument("--data", type=Path, help="folder of the Gait2354 recordings (default: found or fetched)")
    args = p.parse_args()
    filter_check(args.cutoff)
    gait2354(find_example("gait2354", (SHARED / "gait2354_subject01",), folder=args.data), args.cutoff)
    if args.subjects > 0:
        simulators(args.subjects, args.jobs, args.cutoff)
    return 0


if __name__ == "__main__":
    sys.exit(main())
