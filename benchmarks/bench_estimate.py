"""Throughput and accuracy of the estimators on the project's simulator, and a peer's IK.

Prints (1) frames per second of every method on a 300-frame trial in one process; (2) the
same two-segment problem solved by biorbd's inverse kinematics (Levenberg-Marquardt through
scipy, one frame after another) beside lu and proposed(2), in the same run, as a ratio —
when biorbd is installed (``pip install -e ".[bench]"``); and (3) the RMSE of flexion,
adduction and internal rotation against the simulator's truth, median over simulated
subjects, for local, lu, proposed(2) and proposed(4) on the flexion/extension, rotation and
combined trials.

    python benchmarks/bench_estimate.py [--subjects 10] [--seed 2026] [--no-accuracy]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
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


def _biomod(cal) -> str:
    """A bioMod of Lu's problem: a free thigh, the shank on a spherical joint at the knee
    centre (the origin of both segments' frames), the calibration's local markers."""
    lines = ["version 4", "segment thigh", "    translations xyz", "    rotations xyz", "endsegment",
             "segment shank", "    parent thigh", "    rotations xyz", "endsegment"]
    for seg in ("thigh", "shank"):
        for label, p in zip(cal.labels[seg], cal.local[seg]):
            lines += [f"marker {label}", f"    parent {seg}", f"    position {p[0]:.9f} {p[1]:.9f} {p[2]:.9f}",
                      "endmarker"]
    return "\n".join(lines) + "\n"


def versus_biorbd(n_frames=200, n_repeat=3):
    try:
        import biorbd
    except ImportError:
        print("\nbiorbd is not installed (pip install -e \".[bench]\"): no side-by-side IK timing.")
        return
    from probskin.kinematics import knee_angles

    _, subject, cals, rng = next(subjects(1, seed=7))
    motion, truth = subject.motion("combined_6s", rng)
    cal = cals["extended"]
    labels = [*cal.labels["thigh"], *cal.labels["shank"]]
    markers = motion.select(labels)[:n_frames]  # (n, m, 3), m
    trial = type(motion).from_arrays(motion.labels, motion.positions_m[:n_frames], motion.rate_hz, source="cut")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "knee.bioMod")
        with open(path, "w") as fh:
            fh.write(_biomod(cal))
        model = biorbd.Model(path)
        data = np.ascontiguousarray(markers.transpose(2, 1, 0))  # (3, m, n)
        best = np.inf
        for _ in range(n_repeat):
            t = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):  # biorbd prints every 100th frame
                q = biorbd.InverseKinematics(model, data).solve("lm")
            best = min(best, time.perf_counter() - t)
        R = np.array([[model.globalJCS(q[:, f], s).to_array()[:3, :3] for s in (0, 1)] for f in range(n_frames)])
    bio_angles = knee_angles(R[:, 0], R[:, 1], cal.side)
    rates = {"biorbd IK (lm)": n_frames / best}
    angles = {}
    for method in ("lu", "proposed(2)"):
        _run(method, trial, cals, "combined_6s")
        best = np.inf
        for _ in range(n_repeat):
            t = time.perf_counter()
            angles[method] = _run(method, trial, cals, "combined_6s").angles
            best = min(best, time.perf_counter() - t)
        rates[method] = n_frames / best
    print(f"\nThe MAP against biorbd {biorbd.__version__}'s inverse kinematics, one process, {n_frames} frames of "
          "combined_6s, the same two segments (free thigh, spherical knee at the knee centre, the extended "
          f"posture's local markers), best of {n_repeat}:")
    print(f"  {'solver':<18}{'frames/s':>10}{'× biorbd':>10}{'RMS vs lu (deg)':>18}")
    for name, rate in rates.items():
        ref = bio_angles if name.startswith("biorbd") else angles[name]
        diff = np.rad2deg(np.sqrt(np.nanmean((ref - angles["lu"]) ** 2, axis=0)))
        print(f"  {name:<18}{rate:>10.0f}{rate / rates['biorbd IK (lm)']:>10.1f}   "
              f"{' '.join(f'{d:.2f}' for d in diff)}")
    print("  (biorbd weighs every marker alike; lu weighs each segment by 1/ε_k, so their angles differ a little)")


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
    p.add_argument("--no-accuracy", dest="accuracy", action="store_false")
    args = p.parse_args()
    throughput()
    versus_biorbd()
    if args.accuracy:
        accuracy(args.subjects, args.seed)


if __name__ == "__main__":
    main()
