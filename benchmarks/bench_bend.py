"""How far the clusters' rigid motion on the bone departs from a straight line between two statics: bone truth against the simulators.

Two calibrated postures remove whatever of the artefact is linear in flexion between them, so
what a two-posture band must hold is the rest. This script measures that rest directly on the
clusters' motion, not on the angle errors the discrepancy prior was fitted to: per trial and
segment, the cluster's rigid motion on its bone since the posture of least flexion (a rotation
vector, Kabsch about the centroid), and the part left once the motion at the frame nearest
min(90°, the largest flexion) is interpolated linearly in flexion between the two, as the RMS
rotation over the trial and the share of it left.

- Bone truth: the ISB STA open data's development samples (never NTU), the frames scored at
  about 50 Hz, the postures chosen as ``bench_bonetruth.py`` chooses them.
- Both simulator families (no marker noise): their flexion-driven trials (``--trials``: the
  project family's flexion and swing, the modal family's flexion and gait by default), the markers
  carried into the true anatomical frames, which are fixed to the bone.

    python benchmarks/bench_bend.py [--data DIR] [--subjects 12] [--seed 100]
                                    [--trials project:flexion_4s,project:swing_4s,modal:flexion_4s,modal:gait]

A simulator whose artefact is nearly linear in flexion leaves little for the band to hold: its
two-posture flexion bands then look too wide, though they are right for real artefact.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from _common import cluster_motion
from bench_bonetruth import DATA, cases
from scipy.spatial.transform import Rotation

from probskin.simulate import SimOptions, Subject
from probskin.simulate.modal import ModalOptions, ModalSubject


def _project_record(subject, trial, rng):
    rec = subject.record(trial, rng)
    frames = {"thigh": rec.R_lab_thigh, "shank": rec.R_lab_shank}
    return rec.angles, rec.trial, rec.kjc_lab, frames, {seg: subject.cluster_labels(seg) for seg in frames}


def _modal_record(subject, trial, rng):
    rec = subject.motion_record(trial, rng)
    frames = {"thigh": rec["R_lab_thigh"], "shank": rec["R_lab_shank"]}
    return rec["truth"], rec["trial"], rec["kjc_lab"], frames, subject.cluster_labels


#: Each family's subject, drawn without marker noise, and one of its trials as (true knee angles,
#: markers, knee centre, true anatomical frames by segment, cluster labels by segment): the two
#: families' records spell them differently.
FAMILIES = {
    "project": (lambda rng: Subject.random(rng, SimOptions(noise_mm=0.0)), _project_record),
    "modal": (lambda rng: ModalSubject.random(rng, ModalOptions(noise_mm=0.0)), _modal_record),
}


def rigid_motion(markers: np.ndarray, reference: int) -> np.ndarray:
    """Each frame's rotation vector (rad) of a cluster relative to frame ``reference``, shape (n, 3);
    NaN where fewer than three markers are seen in both (:func:`_common.cluster_motion`).

    Parameters
    ----------
    markers : ndarray, shape (n_frames, n_markers, 3)
        In a frame fixed to the bone; NaN = gap.
    """
    fit = cluster_motion(markers, reference)
    out = np.full((fit.R.shape[0], 3), np.nan)
    out[fit.valid] = Rotation.from_matrix(fit.R[fit.valid]).as_rotvec()
    return out


def bend(motion: np.ndarray, flexion: np.ndarray, extended: int, flexed: int) -> tuple[float, float]:
    """The RMS rotation of ``motion`` (n, 3) rad, and of what a line in ``flexion`` (n,) through the
    two postures leaves, deg."""
    along = (flexion - flexion[extended]) / (flexion[flexed] - flexion[extended])
    left = motion - along[:, None] * motion[flexed][None]
    seen = np.all(np.isfinite(left), axis=1)
    total, rest = (float(np.rad2deg(np.sqrt(np.mean(np.sum(a[seen] ** 2, axis=1))))) for a in (motion, left))
    return total, rest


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


def simulated_rows(family: str, n: int, seed: int, trials: list[str]) -> list[tuple[str, str, float, float]]:
    """Per subject, trial and segment of ``family``: the RMS rotation and what the line leaves, deg."""
    draw, record = FAMILIES[family]
    rows = []
    for k, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(child)
        subject = draw(rng)
        for trial in trials:
            angles, markers, kjc, frames, clusters = record(subject, trial, rng)
            flexion = angles[:, 0]
            extended, flexed = postures(flexion)
            for seg, R in frames.items():
                columns = [markers.labels.index(x) for x in clusters[seg]]
                lab = markers.positions_m[:, columns] - kjc[:, None]
                bone = np.einsum("nji,nmj->nmi", R, lab)  # into the true anatomical frame, fixed to the bone
                rows.append((f"subject {k} {trial}", seg, *bend(rigid_motion(bone, extended), flexion,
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
    p.add_argument("--trials", default="project:flexion_4s,project:swing_4s,modal:flexion_4s,modal:gait",
                   help="family:trial pairs of the simulators (comma-separated)")
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bone = bone_rows(args.data)
        chosen = [t.split(":") for t in args.trials.split(",") if t]
        if any(len(t) != 2 or t[0] not in FAMILIES for t in chosen):
            p.error(f"--trials: expected family:trial pairs with a family of {', '.join(FAMILIES)}, got {args.trials!r}")
        sim = {family: simulated_rows(family, args.subjects, args.seed, [t for f, t in chosen if f == family])
               for family in FAMILIES if any(f == family for f, _ in chosen)}
    print("The cluster's rigid rotation on its bone since the posture of least flexion (RMS over the trial, deg), "
          "and what a line in flexion through the two postures leaves:\n")
    print("| trial | segment | rotation (deg) | left by the line (deg) | share left |")
    print("|---|---|---|---|---|")
    for name, seg, total, left in bone:
        print(f"| {name} | {seg} | {total:.1f} | {left:.1f} | {left / total:.2f} |")
    print()
    summary("bone truth", bone)
    for family, rows in sim.items():
        trials = ", ".join(t for f, t in chosen if f == family)
        summary(f"{family} simulator ({args.subjects} subjects; {trials})", rows)


if __name__ == "__main__":
    main()
