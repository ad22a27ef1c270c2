"""Fewer draws must never be slower: CPU time, steps and Monte Carlo error against ``--draws``.

    python benchmarks/bench_draws.py [--draws 100,150,200,300,500,1000] [--seeds 3,4]

For simulated subjects (two seeds) and three trials (rotation with two postures, combined with
four, swing with one; every second frame), ``sample`` in this process (one job) at each number
of draws: CPU time of this process (what a loaded machine changes least), the most production
steps of a block, the frames with bands, the ESS targets the draws gave
(:func:`probskin.inference.settings.ess_targets`) and the band edges' Monte Carlo error
(:func:`probskin.inference.settings.monte_carlo`). Below 400 draws the targets of 400 bulk and 200
tail ESS are more than the draws can give; without lowering them every frame ran to its step
cap (6,000 steps), ten times longer than the default, and failed its checks.
"""

from __future__ import annotations

import argparse
import resource
import sys
import warnings
from pathlib import Path

import numpy as np

from probskin.calibration import Calibration
from probskin.inference import SamplerSettings, sample
from probskin.readers.trial import MarkerTrial
from probskin.simulate import POSTURES, SimOptions, Subject

CORNERS = ("flexed_internal", "flexed_external", "extended_internal", "extended_external")
TRIALS = (("rotation_4s", ("internal", "external")), ("combined_6s", CORNERS), ("swing_4s", ("extended",)))


def _cpu_s() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_utime + resource.getrusage(resource.RUSAGE_SELF).ru_stime


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", default="100,150,200,300,500,1000")
    p.add_argument("--seeds", default="3,4")
    args = p.parse_args()
    draws = [int(v) for v in args.draws.split(",")]
    print("| subject | trial | postures | draws | CPU s | steps | frames with bands | ESS targets bulk / tail | "
          "band edge MC error (posterior SD) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for seed in (int(v) for v in args.seeds.split(",")):
        rng = np.random.default_rng(seed)
        subject = Subject.random(rng, SimOptions(palpation=True))
        model = subject.model(Path("memory"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cals = {name: Calibration.from_static(subject.static(name, rng), model, name) for name in POSTURES}
        for trial, names in TRIALS:
            motion, _ = subject.motion(trial, rng)
            motion = MarkerTrial.from_arrays(motion.labels, motion.positions_m[::2], motion.rate_hz / 2)
            for n in draws:
                start = _cpu_s()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r = sample(motion, [cals[k] for k in names], SamplerSettings(seed=1, draws=n, jobs=1))
                cpu = _cpu_s() - start
                d = r.diagnostics
                mc = d.get("monte_carlo", {})
                print(f"| {seed} | {trial} | {len(names)} | {n} | {cpu:.1f} | {max(d['n_steps_per_block'])} | "
                      f"{d.get('n_ok', 0)}/{d['n_frames']} | {mc.get('target_ess_bulk', float('nan')):.0f} / "
                      f"{mc.get('target_ess_tail', float('nan')):.0f} | {mc.get('band_edge_se_sd', float('nan')):.3f} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
