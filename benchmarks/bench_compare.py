"""Two against four calibrations by leave-one-out ELPD on the project's simulator.

For each simulated subject, compares ``two`` (extended, flexed) against ``four`` (the four
flexed/extended × internal/external corners) on the combined and the flexion trial, for the
realistic knee (screw-home rotation coupled to flexion) and for the same subjects with a
knee that does not screw home (the flexion trial is then pure flexion). Prints
ELPD(two) − ELPD(four) with its standard error, the observations refitted exactly (Pareto k >
0.7) and any left, and each candidate's MAP rotation RMSE against the true angles — the
truth the ELPD is meant to track.

``--null`` instead runs the case where the two candidates are the same model: an artefact
exactly linear in flexion (``sta="linear_flexion"``), which both represent exactly (four's
corners then differ only in rotation, which moves nothing). Their ELPD difference on the
flexion trial is what calibration noise alone produces, since the calibrated shapes are
taken as exact.

Each row also gives the comparison's wall and CPU time (this process and its workers; the CPU
time is what a loaded machine changes least) and the load average when it ended.

    python benchmarks/bench_compare.py [--subjects 5] [--seed 2026] [--jobs 2] [--no-refit] [--null]
                                       [--knees screw-home] [--trials combined_6s]
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np
from _common import CORNERS, subjects

from probskin.comparison import compare
from probskin.estimation import estimate
from probskin.inference import SamplerSettings
from probskin.simulate import SimOptions

KNEES = {"screw-home": SimOptions(), "no screw-home": SimOptions(screw_home=False)}
NULL = {"linear STA": SimOptions(sta="linear_flexion")}
TRIALS = ("combined_6s", "flexion_6s")


def _cpu_s() -> float:
    """CPU time of this process and its finished children, s."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _rmse_deg(motion, cals, truth) -> np.ndarray:
    err = np.rad2deg(estimate(motion, cals).angles - truth)
    return np.sqrt(np.nanmean(err**2, axis=0))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=5)
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--no-refit", dest="refit", action="store_false")
    p.add_argument("--null", action="store_true", help="two and four the same model (STA linear in flexion)")
    p.add_argument("--knees", help=f"comma-separated subset of {', '.join(KNEES)}")
    p.add_argument("--trials", help=f"comma-separated subset of {', '.join(TRIALS)}")
    args = p.parse_args()
    knees, all_trials = (NULL, ("flexion_6s",)) if args.null else (KNEES, TRIALS)
    if args.knees:
        knees = {k: v for k, v in knees.items() if k in args.knees.split(",")}
    # the subjects' motions are drawn in the same order whichever trials are compared
    trials = tuple(t for t in all_trials if t in args.trials.split(",")) if args.trials else all_trials
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start", flush=True)
    print(f"  {'knee':<14}{'subject':<8}{'trial':<13}{'best':<6}{'elpd(two) - elpd(four)':>24}{'blocks SE':>10}"
          f"{'refit two/four':>16}{'k>0.7 left':>12}{'rot. RMSE two/four':>20}{'wall':>7}{'CPU':>7}{'load':>6}")
    summary = {}
    for knee, options in knees.items():
        for k, subject, cals, rng in subjects(args.subjects, seed=args.seed, options=options):
            for trial in all_trials:
                motion, truth = subject.motion(trial, rng)
                if trial not in trials:
                    continue
                candidates = {"two": [cals["extended"], cals["flexed"]], "four": [cals[p] for p in CORNERS]}
                t0, c0 = time.perf_counter(), _cpu_s()
                result = compare(motion, candidates, SamplerSettings(seed=1, jobs=args.jobs), refit=args.refit)
                wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
                rows = {row["candidate"]: row for row in result.table}
                diff = rows["two"]["elpd"] - rows["four"]["elpd"]
                dse = max(rows["two"]["dse"], rows["four"]["dse"])
                rot = {name: _rmse_deg(motion, cals_, truth)[2] for name, cals_ in candidates.items()}
                summary.setdefault((knee, trial), []).append((diff, dse, rot["two"] - rot["four"]))
                blocks = result.block_dse("four" if result.best == "two" else "two")
                print(f"  {knee:<14}{k + 1:<8}{trial:<13}{result.best:<6}{diff:>14.1f} ± {dse:<7.1f}{blocks:>10.1f}"
                      f"{rows['two']['n_refit']:>8}/{rows['four']['n_refit']:<7}"
                      f"{rows['two']['n_high_khat'] + rows['four']['n_high_khat']:>12}"
                      f"{rot['two']:>12.2f}/{rot['four']:<7.2f}{wall:>6.1f}s{cpu:>6.1f}s{os.getloadavg()[0]:>6.1f}",
                      flush=True)
    print("\n  summary: two − four, subjects where two is not worse (difference > −2 SE), and where two's "
          "rotation RMSE is not higher")
    for (knee, trial), values in summary.items():
        v = np.array(values)
        print(f"  {knee:<14}{trial:<13} two not worse in {int(np.sum(v[:, 0] > -2 * v[:, 1]))}/{len(v)}; "
              f"two's rotation no worse in {int(np.sum(v[:, 2] <= 0.05))}/{len(v)}; "
              f"median difference {np.median(v[:, 0]):.0f}")


if __name__ == "__main__":
    main()
