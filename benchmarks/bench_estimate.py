"""Throughput and accuracy of the estimators on the project's simulator.

Prints (1) frames per second of every method on a 300-frame trial in one process, and (2) the
RMSE of flexion, adduction and internal rotation against the simulator's truth, median over
simulated subjects, for local, lu, proposed(2) and proposed(4) on the flexion/extension,
rotation and combined trials.

    python benchmarks/bench_estimate.py [--subjects 10] [--seed 2026]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import CORNERS, subjects, two_postures

from probskin.estimation import estimate

TRIALS = ("flexion_6s", "flexion_4s", "flexion_2s", "rotation_6s", "rotation_4s", "rotation_2s", "combined_6s")
METHODS = ("local", "lu", "proposed(2)", "proposed(4)")


def _run(method, motion, cals, trial, solver="lm"):
    if method == "local" or method == "lu":
        return estimate(motion, [cals["extended"]], method=method, solver=solver)
    postures = two_postures(trial) if method == "proposed(2)" else CORNERS
    return estimate(motion, [cals[p] for p in postures], method="proposed", solver=solver)


def throughput(n_repeat=5):
    _, subject, cals, rng = next(subjects(1, seed=7))
    motion, _ = subject.motion("combined_6s", rng)
    print(f"Throughput, one process, {motion.n_frames}-frame trial (combined_6s), best of {n_repeat}:")
    print(f"  {'method':<14}{'solver':<8}{'frames/s':>10}{'ms/frame':>10}")
    for method in METHODS:
        for solver in (("lm", "ipopt") if method in ("lu", "proposed(2)") else ("lm",)):
            if method == "local" and solver != "lm":
                continue
            _run(method, motion, cals, "combined_6s", solver)  # build and cache the compiled model
            best = np.inf
            for _ in range(1 if solver == "ipopt" else n_repeat):
                t = time.perf_counter()
                _run(method, motion, cals, "combined_6s", solver)
                best = min(best, time.perf_counter() - t)
            print(f"  {method:<14}{solver:<8}{motion.n_frames / best:>10.0f}{1e3 * best / motion.n_frames:>10.3f}")


def accuracy(n_subjects, seed):
    errors = {(t, m): [] for t in TRIALS for m in METHODS}
    for _, subject, cals, rng in subjects(n_subjects, seed=seed):
        for trial in TRIALS:
            motion, truth = subject.motion(trial, rng)
            for method in METHODS:
                r = _run(method, motion, cals, trial)
                errors[trial, method].append(np.rad2deg(np.sqrt(np.nanmean((r.angles - truth) ** 2, axis=0))))
    print(f"\nRMSE against truth (deg), median over {n_subjects} simulated subjects "
          "(proposed(2): extended/flexed, rotation trials internal/external; proposed(4): the four corners):")
    print(f"  {'trial':<13}{'method':<13}{'flexion':>9}{'adduction':>11}{'int. rot.':>11}")
    for trial in TRIALS:
        for method in METHODS:
            f, a, r = np.median(errors[trial, method], axis=0)
            print(f"  {trial:<13}{method:<13}{f:>9.2f}{a:>11.2f}{r:>11.2f}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=10)
    p.add_argument("--seed", type=int, default=2026)
    args = p.parse_args()
    throughput()
    accuracy(args.subjects, args.seed)


if __name__ == "__main__":
    main()
