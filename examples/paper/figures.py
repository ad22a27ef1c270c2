"""The seed paper's Fig. 2 and 3 from a batch output folder, and the table behind them.

    python examples/paper/figures.py OUT [--trial flexion_4s,rotation_4s]

Reads ``OUT/curves.csv`` (mean ± SD across subjects) and ``OUT/curves_subjects.csv`` (each
subject), prints the mean normalised angle at the start (0), the turn (0.5) and the end (1)
of every trial for each method, and writes ``OUT/fig2.png`` and ``OUT/fig3.png``: per
subject dotted, the mean with circles, mean ± SD solid, Lu & O'Connor beside the proposed
method, at the medium speed as in the paper.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

LABELS = {"lu": "Lu & O'Connor (extended)", "proposed": "proposed (double calibration)",
          "sample": "posterior median (proposed)"}
TITLES = {"fig2": "Fig. 2, flexion/extension: normalised flexion",
          "fig3": "Fig. 3, internal/external rotation: normalised internal rotation"}


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _float(text: str) -> float:
    return float(text) if text else float("nan")


def table(curves: list[dict]) -> None:
    """Mean ± SD of the normalised angle at t = 0, 0.5 and 1, per curve, trial and method."""
    at = defaultdict(dict)
    for r in curves:
        t = round(float(r["time"]), 6)
        if t in (0.0, 0.5, 1.0):
            at[(r["curve"], r["trial"], r["method"], r["model"])][t] = (_float(r["mean"]), _float(r["sd"]), r["n"])
    print("Mean ± SD across subjects of the normalised angle (1 and 0 are the calibrated extremes):")
    print(f"  {'curve':<6}{'trial':<13}{'method':<10}{'model':<10}{'t = 0':>14}{'t = 0.5':>14}{'t = 1':>14}{'n':>4}")
    for (curve, trial, method, model), values in sorted(at.items()):
        cells = "".join(f"{m:>8.2f} ± {s:<4.2f}" for m, s, _ in (values[t] for t in (0.0, 0.5, 1.0)))
        print(f"  {curve:<6}{trial:<13}{method:<10}{model:<10}{cells}{values[0.0][2]:>4}")


def figure(curves, subjects, curve: str, trial: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = sorted({r["method"] for r in curves if r["curve"] == curve and r["trial"] == trial})
    if not methods:
        return
    fig, axes = plt.subplots(1, len(methods), figsize=(5 * len(methods), 4), sharey=True, squeeze=False)
    for ax, method in zip(axes[0], methods):
        per = defaultdict(list)
        for r in subjects:
            if (r["curve"], r["trial"], r["method"]) == (curve, trial, method):
                per[r["subject"]].append((float(r["time"]), _float(r["value"])))
        for points in per.values():
            ax.plot(*zip(*points), ":", color="0.6", lw=0.8)
        mean = [(float(r["time"]), _float(r["mean"]), _float(r["sd"])) for r in curves
                if (r["curve"], r["trial"], r["method"]) == (curve, trial, method)]
        t, m, s = zip(*mean)
        ax.plot(t, m, "-o", color="k", ms=3, markevery=5, label="mean")
        ax.plot(t, [a + b for a, b in zip(m, s)], "-", color="k", lw=1, label="mean ± SD")
        ax.plot(t, [a - b for a, b in zip(m, s)], "-", color="k", lw=1)
        ax.axhline(0, color="C3", lw=0.6)
        ax.axhline(1, color="C3", lw=0.6)
        ax.set_title(LABELS.get(method, method))
        ax.set_xlabel("normalised time")
    axes[0][0].set_ylabel("normalised angle")
    axes[0][0].legend(loc="best")
    fig.suptitle(f"{TITLES.get(curve, curve)} ({trial}, {len(per)} subjects)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path, help="the batch output folder")
    p.add_argument("--trial", default="flexion_4s,rotation_4s", help="trials drawn for Fig. 2 and Fig. 3")
    args = p.parse_args(argv)
    curves = _rows(args.out / "curves.csv")
    subjects = _rows(args.out / "curves_subjects.csv")
    table(curves)
    for curve, trial in zip(("fig2", "fig3"), args.trial.split(",")):
        path = args.out / f"{curve}.png"
        figure(curves, subjects, curve, trial.strip(), path)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
