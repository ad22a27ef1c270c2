"""One-posture bands on the bone-level gait trials at fixed artefact amplitudes: what a narrower walk band costs.

A band on a walk with one standing static is mostly its shape part (the rigid artefact the one
posture cannot pin down), and with no second posture the amplitude keeps its hyperprior. A
narrower band than that needs an amplitude below 1. This script scores, on the ISB STA open data's
development gait trials (never NTU; exact landmarks), the linearised one-posture band
(:mod:`bonetruth_fit`) with the shipped prior and each segment's amplitude fixed at each of
``--amplitudes``, beside the hyperprior's mixture, so one can read what a given width would cost in
coverage on real walks. The prior was fitted on these labs, so the figures are in-sample.

    python benchmarks/bench_fixed_amplitude.py [--data DIR] [--amplitudes 0.75,0.65,0.55] [--trials walk,running]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import bonetruth_fit as bf
import numpy as np
from bench_bonetruth import DATA, cases
from bench_dislocation import bands

from probskin.inference import discrepancy as dsc


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the development samples")
    p.add_argument("--amplitudes", default="0.75,0.65,0.55", help="amplitudes to fix both segments at")
    p.add_argument("--trials", default="walk,running", help="score the trials whose names hold one of these")
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args()
    amplitudes = [float(v) for v in args.amplitudes.split(",")]
    keys = [k.lower() for k in args.trials.split(",") if k]
    chosen = [c for c in cases(args.data)[0] if any(k in c.name.lower() for k in keys)]
    prior = dsc.DiscrepancyPrior()
    print("One posture, exact landmarks, the shipped prior (in-sample): coverage of the 90 % band and its mean "
          "width (deg), flexion / adduction / internal rotation.\n")
    print("| trial | RMSE (deg) | amplitude | coverage | width | width / RMSE |")
    print("|---|---|---|---|---|---|")
    summary = {a: [] for a in ["hyperprior", *amplitudes]}
    for c in chosen:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = bf.linearise(c, 1, args.jobs)
        err = np.rad2deg(bf.rms(d.err))
        for a, scored in summary.items():
            if a == "hyperprior":
                cov, width = bf.coverage(d, prior), np.rad2deg(bf.band_width(d, prior)).mean(axis=0)
                label = f"the hyperprior (s {prior.amplitude_sd:g})"
            else:
                cov, width = bands(d, prior, np.full((2, 1), a))
                label = f"{a:g}"
            scored.append((cov, width))
            print(f"| {c.name} | {bf.fmt(err)} | {label} | {bf.fmt(cov)} | {bf.fmt(width, '{:.1f}')} | "
                  f"{bf.fmt(width / err, '{:.1f}')} |")
    print(f"\nMean over the {len(chosen)} trials:")
    for a, got in summary.items():
        cov, width = np.array([g[0] for g in got]), np.array([g[1] for g in got])
        print(f"  amplitude {a}: coverage {bf.fmt(cov.mean(axis=0))} (lowest {bf.fmt(cov.min(axis=0))}), "
              f"width {bf.fmt(width.mean(axis=0), '{:.1f}')}")


if __name__ == "__main__":
    main()
