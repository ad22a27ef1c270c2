"""Two against four calibrations by PSIS-LOO on the project's simulator.

For each simulated subject, compares ``two`` (extended, flexed) against ``four`` (the four
flexed/extended × internal/external corners) on the combined and the flexion trial and
prints ELPD(two) − ELPD(four) with its standard error and the Pareto-k counts.

    python benchmarks/bench_compare.py [--subjects 5] [--seed 2026]
"""

from __future__ import annotations

import argparse

from _common import CORNERS, subjects

from probskin.compare import compare
from probskin.inference import SamplerSettings


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=5)
    p.add_argument("--seed", type=int, default=2026)
    args = p.parse_args()
    print(f"  {'subject':<8}{'trial':<13}{'best':<6}{'elpd(two) - elpd(four)':>24}{'high-k two/four':>18}")
    for k, subject, cals, rng in subjects(args.subjects, seed=args.seed):
        for trial in ("combined_6s", "flexion_6s"):
            motion, _ = subject.motion(trial, rng)
            candidates = {"two": [cals["extended"], cals["flexed"]], "four": [cals[p] for p in CORNERS]}
            result = compare(motion, candidates, SamplerSettings(seed=1))
            rows = {row["candidate"]: row for row in result.table}
            diff = rows["two"]["elpd"] - rows["four"]["elpd"]
            dse = max(rows["two"]["dse"], rows["four"]["dse"])
            high = f"{rows['two']['n_high_khat']}/{rows['four']['n_high_khat']} of {result.n_observations}"
            print(f"  {k + 1:<8}{trial:<13}{result.best:<6}{diff:>14.1f} ± {dse:<7.1f}{high:>18}", flush=True)


if __name__ == "__main__":
    main()
