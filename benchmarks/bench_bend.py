"""How far the clusters' rigid motion on the bone departs from a straight line between two statics: bone truth against the project simulator.

Two calibrated postures remove whatever of the artefact is linear in flexion between them, so
what a two-posture band must hold is the rest. This script measures that rest directly on the
clusters' motion, not on the angle errors the discrepancy prior was fitted to: per trial and
segment, the cluster's rigid motion on its bone since the posture of least flexion (a rotation
vector, Kabsch about the centroid), and the part left once the motion at the frame nearest
min(90°, the largest flexion) is interpolated linearly in flexion between the two, as the RMS
rotation over the trial and the share of it left.

- Bone truth: the ISB STA open data's development samples (never NTU), the frames scored at
  about 50 Hz, the postures chosen as ``bench_bonetruth.py`` chooses them.
- The project simulator (``Subject``, realistic artefact, no marker noise): its flexion-driven
  trials, the markers carried into the true bone frames.

    python benchmarks/bench_bend.py [--data DIR] [--subjects 12] [--seed 100] [--trials flexion_4s,swing_4s]

A simulator whose artefact is nearly linear in flexion leaves little for the band to hold: its
two-posture flexion bands then look too wide, though they are right for real artefact.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from bench_bonetruth import DATA, cases
from scipy.spatial.transform import Rotation

from probskin.simulate import SimOptions, Subject


def rigid_motion(markers: np.ndarray, reference: int) -> np.ndarray:
    """Each frame's rotation vector (rad) of a cluster relative to frame ``reference``, shape (n, 3);
    NaN where fewer than three markers are seen in both.

    Parameters
    ----------
    markers : ndarray, shape (n_frames, n_markers, 3)
        In a frame fixed to the bone; NaN = gap.
    """
    first = markers[reference]
    out = np.full((markers.shape[0], 3), np.nan)
    for t, now in enumerate(markers):
        seen = np.all(np.isfinite(now), axis=1) & np.all(np.isfinite(first), axis=1)
        if seen.sum() >= 3:
            turn, _ = Rotation.align_vectors(now[seen] - now[seen].mean(axis=0), first[seen] - first[seen].mean(axis=0))
            out[t] = turn.as_rotvec()
    return out


def bend(motion: np.ndarray, flexion: np.ndarray, extended: int, flexed: int) -> tuple[float, float]:
    """The RMS rotation of ``motion`` (n, 3) rad, and of what a line in ``flexion`` (n,) through the
    two postures leaves, deg."""
    along = (flexion - flexion[extended]) / (flexion[flexed] - flexion[extended])
    left = motion - along[:, None] * motion[flexed][None]
    seen = np.all(np.isfinite(left), axis=1)
    rms = lambda a: float(np.rad2deg(np.sqrt(np.mean(np.sum(a[seen] ** 2, axis=1)))))  # noqa: E731
    return rms(motion), rms(left)


def postures(flexion: np.ndarray) -> tuple[int, int]:
    """The frame of least flexion and the one nearest min(90°, the largest)."""
    return int(np.argmin(flexion)), int(np.argmin(np.abs(flexion - min(np.pi / 2, flexion.max()))))


def bone_rows(folder: Path) -> list[tuple[str, str, float, float]]:
    rows = []
    for c in cases(folder)[0]:
        s = c.sample
        flexion = s.truth_angles(c.placed)[:, 0]
        p = c.postures()
        extended, flexed = p["extended"][0], p["flexed"][0]
        frames = np.unique(np.concatenate([c.kept, [extended, flexed]]))
        for seg in ("thigh", "shank"):
            markers = np.stack(list(s.segments[seg].markers_bone_m.values()), axis=1)[frames]
            i, j = (int(np.searchsorted(frames, f)) for f in (extended, flexed))
            rows.append((c.name, seg, *bend(rigid_motion(markers, i), flexion[frames], i, j)))
    return rows


def simulated_rows(n: int, seed: int, trials: list[str]) -> list[tuple[str, str, float, float]]:
    rows = []
    for k, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(child)
        subject = Subject.random(rng, SimOptions(noise_mm=0.0))
        for trial in trials:
            rec = subject.record(trial, rng)
            flexion = rec.angles[:, 0]
            extended, flexed = postures(flexion)
            for seg, R in (("thigh", rec.R_lab_thigh), ("shank", rec.R_lab_shank)):
                columns = [rec.trial.labels.index(x) for x in subject.cluster_labels(seg)]
                lab = rec.trial.positions_m[:, columns] - rec.kjc_lab[:, None]
                markers = np.einsum("nji,nmj->nmi", R, lab)  # into the true anatomical (bone-fixed) frame
                rows.append((f"subject {k} {trial}", seg, *bend(rigid_motion(markers, extended), flexion,
                                                               extended, flexed)))
    return rows


def summary(name: str, rows) -> None:
    for seg in ("thigh", "shank"):
        share = np.array([left / total for _, s, total, left in rows if s == seg])
        total = np.array([t for _, s, t, _ in rows if s == seg])
        print(f"  {name}, {seg}: RMS rotation median {np.median(total):.1f} deg; share left by the line: median "
              f"{np.median(share):.2f} (range {share.min():.2f}-{share.max():.2f})")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the development samples")
    p.add_argument("--subjects", type=int, default=12)
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--trials", default="flexion_4s,swing_4s", help="the project simulator's trials")
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bone = bone_rows(args.data)
        sim = simulated_rows(args.subjects, args.seed, [t for t in args.trials.split(",") if t])
    print("The cluster's rigid rotation on its bone since the posture of least flexion (RMS over the trial, deg), "
          "and what a line in flexion through the two postures leaves:\n")
    print("| trial | segment | rotation (deg) | left by the line (deg) | share left |")
    print("|---|---|---|---|---|")
    for name, seg, total, left in bone:
        print(f"| {name} | {seg} | {total:.1f} | {left:.1f} | {left / total:.2f} |")
    print()
    summary("bone truth", bone)
    summary(f"project simulator ({args.subjects} subjects, {args.trials})", sim)


if __name__ == "__main__":
    main()
