"""Gait events detected from heel and toe markers (Zeni et al. 2008) against the simulator's truth.

On the modal simulator's gait trials with foot markers (``ModalOptions(foot_markers=True)``),
prints per side the share of true foot strikes (and foot offs) inside the trial that a detected
event falls within 2 frames of, the largest error in frames, and how many were missed.

    python benchmarks/bench_events.py [--subjects 30] [--cycles 5] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from probskin.quantities import detect_events
from probskin.simulate.modal import ModalOptions, ModalSubject


def errors(side: str, n_subjects: int, cycles: int, seed: int):
    """Frame errors of the nearest detected event to each true one inside the trial, by kind."""
    out = {"foot_strike": [], "foot_off": []}
    for child in np.random.SeedSequence(seed).spawn(n_subjects):
        rng = np.random.default_rng(child)
        subject = ModalSubject.random(rng, ModalOptions(side=side, foot_markers=True, gait_cycles=cycles,
                                                        gait_start_phase=0.3))
        rec = subject.motion_record("gait", rng)
        trial = rec["trial"]
        found = detect_events(trial, subject.event_markers, side)
        for kind, truth, detected in (("foot_strike", rec["events"].foot_strike_s, found.foot_strike_s),
                                      ("foot_off", rec["events"].foot_off_s, found.foot_off_s)):
            true_frames = truth[side] * trial.rate_hz
            for frame in true_frames[(true_frames >= 1) & (true_frames <= trial.n_frames - 2)]:
                gap = np.abs(detected[side] * trial.rate_hz - frame)
                out[kind].append(gap.min() if gap.size else np.inf)
    return {kind: np.array(v) for kind, v in out.items()}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=30)
    p.add_argument("--cycles", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"Modal simulator gait, {args.subjects} subjects per side, {args.cycles} cycles at 60 Hz, events detected "
          "from heel, toe and sacrum markers (Zeni et al. 2008):")
    for side in ("right", "left"):
        for kind, e in errors(side, args.subjects, args.cycles, args.seed).items():
            print(f"  {side:<5} {kind:<11} {np.mean(e <= 2):6.1%} of {e.size} within 2 frames; largest error "
                  f"{e[np.isfinite(e)].max():.2f} frames; missed {int(np.sum(~np.isfinite(e)))} (issue 24 asks for "
                  f"95 % of foot strikes)")


if __name__ == "__main__":
    main()
