"""Speed, convergence and honesty of the posterior bands on the project's simulator.

Prints (1) frames/s and ESS/s for a 300-frame trial with two calibrations, and (2) per angle,
the coverage of the 90 % equal-tailed bands against the simulator's truth and the median band
width, over simulated subjects × the flexion and rotation trials (all speeds), with the
fraction of frames passing R-hat < 1.05 and bulk ESS > 200.

    python benchmarks/bench_sample.py [--subjects 10] [--seed 2026] [--tau 0.07]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from _common import subjects, two_postures

from probskin import conventions as cv
from probskin.inference import DEFAULT_TAU, SamplerSettings, sample
from probskin.inference.ensemble import SamplingWarning

TRIALS = ("flexion_6s", "flexion_4s", "flexion_2s", "rotation_6s", "rotation_4s", "rotation_2s")


def speed(tau):
    _, subject, cals, rng = next(subjects(1, seed=7))
    motion, _ = subject.motion("rotation_6s", rng)
    postures = [cals[p] for p in two_postures("rotation_6s")]
    sample(motion, postures[:], SamplerSettings(tau=tau, seed=0))  # compile and cache
    t = time.perf_counter()
    result = sample(motion, postures, SamplerSettings(tau=tau, seed=0))
    dt = time.perf_counter() - t
    per = result.diagnostics["per_frame"]
    ess = np.min([per[f"ess_bulk_{a}"] for a in cv.ANGLE_NAMES], axis=0)
    print(f"Speed, one process, {motion.n_frames}-frame rotation_6s, two calibrations: {dt:.1f} s, "
          f"{motion.n_frames / dt:.1f} frames/s; median bulk ESS of the knee angles {np.median(ess):.0f} per frame, "
          f"{np.sum(ess) / dt:.0f} ESS/s over the trial; bands for {result.diagnostics['n_ok']}/{motion.n_frames} frames")


def coverage(n_subjects, seed, tau, ci=0.9):
    rows = {t: [] for t in TRIALS}
    diag = []
    for _, subject, cals, rng in subjects(n_subjects, seed=seed):
        for trial in TRIALS:
            motion, truth = subject.motion(trial, rng)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SamplingWarning)
                r = sample(motion, [cals[p] for p in two_postures(trial)], SamplerSettings(tau=tau, seed=1), ci=ci)
            ok = r.frame_ok
            inside = (truth >= r.lower) & (truth <= r.upper)
            rows[trial].append((inside[ok].mean(axis=0), np.rad2deg(np.median(r.upper - r.lower, axis=0)),
                                np.rad2deg(np.sqrt(np.nanmean((r.median - truth) ** 2, axis=0)))))
            per = r.diagnostics["per_frame"]
            rh = np.max([per[f"rhat_{a}"] for a in cv.ANGLE_NAMES], axis=0)
            es = np.min([per[f"ess_bulk_{a}"] for a in cv.ANGLE_NAMES], axis=0)
            diag.append(((rh < 1.05) & (es > 200)).mean())
    print(f"\nCoverage of the {ci:.0%} bands against truth, {n_subjects} subjects per trial, tau = {tau}. "
          "Coverage: fraction of a trial's frames whose band holds the true angle, mean over subjects "
          "(lowest subject in brackets); width: median band width, deg; rmse: of the posterior median, deg.")
    print(f"  {'trial':<13}{'cov flex':>13}{'cov add':>13}{'cov rot':>13}{'w flex':>8}{'w add':>8}{'w rot':>8}"
          f"{'rmse rot':>9}")
    allc = []
    for trial in TRIALS:
        cs = np.array([x[0] for x in rows[trial]])
        c, lo = cs.mean(axis=0), cs.min(axis=0)
        w = np.median([x[1] for x in rows[trial]], axis=0)
        e = np.median([x[2] for x in rows[trial]], axis=0)
        allc += list(cs)
        cov = "".join(f"{c[i]:>7.2f} ({lo[i]:.2f})" for i in range(3))
        print(f"  {trial:<13}{cov}{w[0]:>8.2f}{w[1]:>8.2f}{w[2]:>8.2f}{e[2]:>9.2f}")
    m = np.mean(allc, axis=0)
    print(f"  {'all trials':<13}" + "".join(f"{m[i]:>13.2f}" for i in range(3)))
    print(f"Frames with R-hat < 1.05 and bulk ESS > 200 for all three angles: {np.mean(diag):.1%} "
          f"(worst trial {np.min(diag):.1%})")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=10)
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--tau", type=float, default=DEFAULT_TAU)
    args = p.parse_args()
    speed(args.tau)
    coverage(args.subjects, args.seed, args.tau)


if __name__ == "__main__":
    main()
