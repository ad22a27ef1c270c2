"""The demo's flexion_4s table over the subjects of seeds 0..N-1, as ``probskin demo --seed S`` would print it.

For each seed: the subject ``probskin demo --seed S`` simulates (``simulate_study(..., 1, S,
SimOptions(palpation=True))``), its extended and flexed calibrations, ``lu`` (extended) and
``proposed`` (extended, flexed) on ``flexion_4s``, and the two-posture posterior sampled with
``SamplerSettings(seed=S, jobs=2)``. Printed: the coverage of the 90 % bands against the bones, their
median width, and the RMSE of lu, proposed and the posterior median against the bones and against the
truth as the palpated landmarks define it; then the means over the seeds, which the demo's closing note
quotes (``DEMO_COVERAGE_SEEDS_0_9``, ``DEMO_RMSE_SEEDS_0_9`` in ``probskin/cli/demo.py``): re-run it when the
simulator or the prior changes.

    python benchmarks/bench_demo.py [--seeds 10] [--jobs 2]
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.calibration import calibrate, read_trial
from probskin.config.model import load_model
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.report.truth import errors_against_truth
from probskin.simulate import SimOptions, simulate_study
from probskin.storage.tables import read_csv

METHODS = ("lu", "proposed", "posterior median")


def one_seed(seed: int, jobs: int) -> dict:
    """The demo's flexion_4s scores for one seed (as :func:`errors_against_truth` rows, per angle)."""
    with tempfile.TemporaryDirectory() as tmp:
        (subject,) = simulate_study(Path(tmp) / "subject", 1, seed, SimOptions(palpation=True))
        model = load_model(subject / "model.toml")
        cals = calibrate(model, ["extended", "flexed"])
        trial = read_trial(subject / "flexion_4s.trc", model)
        two = [cals["extended"], cals["flexed"]]
        scored = {"lu": estimate(trial, two[:1], method="lu"), "proposed": estimate(trial, two, method="proposed")}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scored["posterior median"] = sample(trial, two, SamplerSettings(seed=seed, jobs=jobs))
        table = errors_against_truth(scored, read_csv(subject / "truth_flexion_4s.csv"),
                                     read_csv(subject / "truth_palpated_flexion_4s.csv"))
    per = lambda key, i: np.array([table[f"{key}_{a}"][i] for a in cv.ANGLE_NAMES])  # noqa: E731
    return {"coverage": per("coverage", 2), "width": per("band_width", 2),
            **{(m, k): per(k, i) for i, m in enumerate(METHODS) for k in ("rmse", "rmse_palpated")}}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args()
    f = lambda v, d=2: " / ".join(f"{x:.{d}f}" for x in v)  # noqa: E731
    print("Per seed (flexion / adduction / internal rotation): coverage of the 90 % bands against the bones; median "
          "band width, deg; RMSE against the bones | against the palpated landmarks, deg, of lu, proposed (linear) "
          "and the posterior median.", flush=True)
    rows = []
    for seed in range(args.seeds):
        r = one_seed(seed, args.jobs)
        rows.append(r)
        cells = "; ".join(f"{m} {f(r[(m, 'rmse')])} | {f(r[(m, 'rmse_palpated')])}" for m in METHODS)
        print(f"  seed {seed}: coverage {f(r['coverage'], 3)}; width {f(r['width'], 1)}; {cells}", flush=True)
    mean = {k: np.mean([r[k] for r in rows], axis=0) for k in rows[0]}
    print(f"Mean over seeds 0-{args.seeds - 1}: coverage {f(mean['coverage'], 4)}; width {f(mean['width'], 1)}")
    for m in METHODS:
        print(f"  {m}: RMSE against the bones {f(mean[(m, 'rmse')])}, against the palpated landmarks "
              f"{f(mean[(m, 'rmse_palpated')])}")


if __name__ == "__main__":
    main()
