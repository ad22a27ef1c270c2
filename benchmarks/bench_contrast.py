"""``probskin contrast`` on simulated gait: a known difference found, no difference not invented.

Two gait trials of one modal-simulator subject (out-of-sample: the family was never used to
choose anything), calibrated on the same two statics (extended, flexed):

1. *Known difference*: the second trial's swing peak of flexion is raised by ``--difference``
   degrees (5 by default) in the simulator's gait curves; the true difference of every key value
   is that of the two truths. Issue 24 asks that the 90 % interval of peak swing flexion holds
   the true difference and that P(difference > 0) exceeds 0.95.
2. *No difference*: two trials of the same gait with their own marker noise and tremor. Issue 24
   asks that P(difference > 0) lies between 0.05 and 0.95 in at least 80 % of seeds.

Each trial is sampled in memory, its cycles come from events detected on its heel and toe
markers, and the contrast uses the within-session draws, as the command does.

    python benchmarks/bench_contrast.py [--pairs 8] [--cycles 3] [--difference 5] [--jobs 2] [--seed 2424]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from bench_quantities import gait_subject

from probskin.inference import SamplerSettings, sample
from probskin.quantities import KeyValues, detect_events, key_values, trial_cycles
from probskin.quantities.contrast import contrast

QUANTITY = "peak_flexion_swing"


def _tables(subject, cals, rec):
    """The trial's key values of both bands and its true key values (means over cycles)."""
    trial = rec["trial"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = sample(trial, cals, SamplerSettings(seed=int(rec["seed"])))
    cycles, method, _ = trial_cycles(detect_events(trial, subject.event_markers, "right"), "right", trial.time_s)
    truth_cycles = trial_cycles(rec["events"], "right", trial.time_s)[0]
    truth = key_values(np.rad2deg(rec["truth"])[None], trial.time_s, truth_cycles, "truth")
    return ({band: KeyValues.from_posterior(result, cycles, method, band=band) for band in ("session", "absolute")},
            truth.mean_over_cycles()[0])


def _pair(task):
    k, seed, cycles, difference = task
    subject, cals, rec_a = gait_subject(k, seed, cycles)
    rng = np.random.default_rng([seed, k, 99])
    second = subject
    if difference:
        params = copy.deepcopy(subject.params)
        params["gait"]["swing_peak"] += np.deg2rad(difference)
        second = dataclasses.replace(subject, params=params)
    rec_b = second.motion_record("gait", rng)
    rec_a["seed"], rec_b["seed"] = 1, 2
    (a, truth_a), (b, truth_b) = _tables(subject, cals, rec_a), _tables(second, cals, rec_b)
    rows = contrast(a["session"], b["session"], seed=0).summary(0.9)
    abs_rows = contrast(a["absolute"], b["absolute"], seed=0).summary(0.9)
    j = list(rows["quantity"]).index(QUANTITY)
    true = truth_b - truth_a
    return dict(true=float(true[j]), median=float(rows["difference"][j]),
                lower=float(rows["lower"][j]), upper=float(rows["upper"][j]), p=float(rows["p_positive"][j]),
                abs_width=float(abs_rows["upper"][j] - abs_rows["lower"][j]),
                inside_all=np.mean([(lo <= t <= hi) for lo, hi, t in zip(rows["lower"], rows["upper"], true)]))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=8, help="subjects of each experiment")
    p.add_argument("--cycles", type=int, default=3)
    p.add_argument("--difference", type=float, default=5.0, help="deg added to the second trial's swing peak")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=2424)
    args = p.parse_args()
    for difference in (args.difference, 0.0):
        tasks = [(k, args.seed, args.cycles, difference) for k in range(args.pairs)]
        with ProcessPoolExecutor(args.jobs) as pool:
            runs = list(pool.map(_pair, tasks))
        print(f"\n{'Known difference' if difference else 'No difference'}: second trial's swing peak "
              f"+{difference:g} deg, {args.pairs} subjects (modal simulator, out-of-sample), {QUANTITY}:")
        for k, r in enumerate(runs):
            held = r["lower"] <= r["true"] <= r["upper"]
            print(f"  subject {k}: true {r['true']:+.2f}, found {r['median']:+.2f} [{r['lower']:+.2f}, "
                  f"{r['upper']:+.2f}] ({'holds' if held else 'MISSES'}), P(> 0) = {r['p']:.3f}; absolute-band "
                  f"interval width {r['abs_width']:.2f} vs within-session {r['upper'] - r['lower']:.2f}; all key "
                  f"values' intervals hold the true difference: {r['inside_all']:.2f}")
        held = np.mean([r["lower"] <= r["true"] <= r["upper"] for r in runs])
        ps = np.array([r["p"] for r in runs])
        if difference:
            print(f"  interval holds the true difference in {held:.0%}; P(> 0) > 0.95 in {np.mean(ps > 0.95):.0%} "
                  "(issue 24: the interval holds it and P > 0.95)")
        else:
            print(f"  P(> 0) in [0.05, 0.95] in {np.mean((ps >= 0.05) & (ps <= 0.95)):.0%} of subjects "
                  f"(issue 24: at least 80 %); interval holds 0 in {held:.0%}")
        print(f"  all key values: intervals hold the true differences in "
              f"{np.mean([r['inside_all'] for r in runs]):.2f} of cases", flush=True)


if __name__ == "__main__":
    main()
