"""Bone-level truth: every method, and the bands, against the ISB STA open data's bone poses.

    python benchmarks/bench_bonetruth.py [--data DIR] [--palpation-draws 10] [--protocol-draws 5] [--jobs 2]
                                         [--tau 0.07]

The development samples of the ISB soft-tissue-artefact open data (Cereatti et al. 2017;
``../shared/data/sta_opendata``) give skin markers with the bone's true pose. Each usable
sample becomes a lab's trial (:mod:`probskin.readers.sta_data`): the statics are frames of the trial (the
skin markers plus landmark markers at the true landmarks), at the frame of least flexion and
the frame nearest min(90°, the largest flexion); the treadmill walk is calibrated on its
first cycle and scored on the next two. The data set's NTU samples are a blind test: this
script refuses to read them.

It prints, in order:

1. the samples, and whether the markers kept their place on the bone between the trials of
   one subject (only then could one trial's statics calibrate another);
2. RMSE of ``local``, ``lu`` and ``proposed`` against the truth in probskin's convention and
   against a tibia-fixed shank frame;
3. the artefact prior fitted to the bone truth (:mod:`bonetruth_fit`: the rates by composite
   maximum likelihood of the MAP errors, the amplitude's hyperparameters from the calibration
   mismatches, a per-axis calibration across labs), the knee's coupling prior and the functional
   axis's prior: on all labs (the shipped defaults; in-sample) and with each lab left out;
4. leave-one-lab-out bands: ``sample`` with one and two postures, exact landmarks declared
   (``landmarks=False``: the artefact part alone), each lab scored with the prior fitted
   without it: coverage of the 90 % band, mean width, RMSE of the posterior median and of
   the MAP, width / RMSE (and the widest trial's), the amplitude per segment, per angle;
5. leave-one-lab-out with palpated landmarks: the statics' landmarks moved by draws of the
   default palpation SDs (the same offset for every posture of a trial), with the model before
   (one amplitude for every trial, the landmark offsets given the cross-talk alone) and the
   defaults (the amplitude given the mismatch, the offsets given the cross-talk and the trial's
   functional axis);
6. the variants of the amplitude model, scored leave-one-lab-out on the linearised bands (no
   sampling);
7. what an extra recording buys: palpated, leave one lab out, one static, two statics, two
   statics and another trial of the session (the first half of the trial, the second scored),
   two statics and a lab's declared palpation SDs.

Leave one lab out means: whatever is learned (artefact scales, floors, lag, the amplitude's
hyperparameters, the coupling prior and the functional axis's prior of the landmark posterior)
is learned from the other labs only, and the left-out lab is scored with it. The defaults in
:mod:`probskin.inference.discrepancy` are the fit on all labs; figures computed with them on
these samples are in-sample.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import bonetruth_fit
import numpy as np
from bench_sample import honest_coverage, honest_wide, tail_count
from bonetruth_fit import (  # noqa: F401  (the tests read the fit's machinery through this module)
    CI,
    LITERATURE_LAG_S,
    LITERATURE_LENGTH_SCALE,
    N_PARAMS,
    OFF,
    Z,
    axis_prior,
    band_variance,
    band_width,
    calibrated,
    coupling_prior,
    describe,
    fmt,
    learn,
    linearise,
    literature_prior,
    prior_from,
    prior_line,
    rms,
    variants,
)
from scipy.spatial.transform import Rotation

from probskin import conventions as cv
from probskin.calibration import Calibration
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.inference import discrepancy as dsc
from probskin.inference.evidence import functional_axis
from probskin.inference.landmarks import axis_angles
from probskin.readers.sta_data import STASample, nominal_landmarks, read_sta
from probskin.readers.trial import MarkerTrial

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "sta_opendata"
#: Samples probskin cannot use, and why.
UNUSABLE = {
    "UNIMELB": "angles only: no bone poses, so no markers in the lab",
    "FOROIT_hipFunct": "thigh markers only: no knee to estimate",
}
#: Segment dimensions (m) for samples without landmarks: thigh length, shank length, epicondylar and
#: malleolar width. OTTAWA: the subject's own (LE-GT 38.2 cm, LM-lateral tibial plateau 41 cm, femur
#: width 9.4 cm, malleoli 7 cm). CSUOHIO (stature 1.87 m) and LMAM (1.67 m): Winter's proportions
#: (thigh 0.245 H, shank 0.246 H), epicondylar 0.052 H and malleolar 0.039 H (assumed).
NOMINAL = {
    "OTTAWA": (0.382, 0.41, 0.094, 0.070),
    "CSUOHIO": (0.245 * 1.87, 0.246 * 1.87, 0.052 * 1.87, 0.039 * 1.87),
    "LMAM": (0.245 * 1.67, 0.246 * 1.67, 0.052 * 1.67, 0.039 * 1.67),
}
#: A trial's band is judged against what an exactly honest band would leave (the per-subject
#: criterion of docs/validation.md): trials below this coverage, and trials whose mean width exceeds
#: this many times the posterior median's RMSE (the acceptance's "no trial below 0.5" and "no trial
#: wider than 6 × its own RMSE").
LOW_COVERAGE, WIDE_RATIO = 0.5, 6.0
#: The acceptance's interval for a table's mean coverage.
TARGET_COVERAGE = (0.85, 0.95)
#: Sampling rate the bands are scored at (every k-th frame of faster recordings), Hz.
SCORE_RATE_HZ = 50.0
#: A cluster kept its place between two trials if its markers, fitted rigidly from one trial's
#: mean in the bone frame to the other's, turn by less than this (deg) and move by less (mm RMS).
KEPT_PLACE = (3.0, 3.0)


@dataclass(frozen=True)
class Case:
    """One sample as a lab's trial: what to calibrate on and what to score."""

    sample: STASample
    placed: dict | None
    calibration_frames: np.ndarray
    scored: np.ndarray

    @property
    def lab(self) -> str:
        return self.sample.lab

    @property
    def name(self) -> str:
        return self.sample.name

    def postures(self) -> dict[str, list[int]]:
        """The frame of least flexion and the one nearest min(90°, the largest), in the calibration window."""
        flexion = np.rad2deg(self.sample.truth_angles(self.placed))[self.calibration_frames, 0]
        lo = int(self.calibration_frames[np.argmin(flexion)])
        hi = int(self.calibration_frames[np.argmin(np.abs(flexion - min(90.0, flexion.max())))])
        return {"extended": [lo], "flexed": [hi]}

    def calibrations(self, n_postures: int, landmarks: dict | None = None) -> list[Calibration]:
        """Calibrations of the first ``n_postures`` postures, the statics' landmarks at ``landmarks``
        (bone frame; default the true ones)."""
        landmarks = landmarks or self.sample.landmarks(self.placed)
        model = self.sample.knee_model(landmarks)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # one-frame statics: no noise estimate, no speed
            return [Calibration.from_static(self.sample.static(frames, landmarks), model, name)
                    for name, frames in list(self.postures().items())[:n_postures]]

    def scored_trial(self) -> MarkerTrial:
        """The scored frames, every k-th frame down to about :data:`SCORE_RATE_HZ`."""
        trial = self.sample.markers()
        keep = self.kept
        return MarkerTrial(trial.labels, trial.rate_hz, trial.positions_m[keep], trial.time_s[keep],
                           trial.frame_numbers[keep], trial.source)

    @property
    def kept(self) -> np.ndarray:
        step = max(1, int(round(self.sample.rate_hz / SCORE_RATE_HZ)))
        return self.scored[::step]

    def truth(self, tibia_fixed: bool = False) -> np.ndarray:
        ref = self.postures()["extended"][0]
        return self.sample.truth_angles(self.placed, tibia_fixed=tibia_fixed, reference_frame=ref)


def cases(folder: Path) -> tuple[list[Case], list[tuple[str, str]]]:
    """The usable development samples as cases, and the unusable ones with the reason."""
    usable, skipped = [], []
    for path in sorted(folder.glob("dataSample_*")):
        if "NTU" in path.name.upper():
            raise SystemExit(f"{path.name} is an NTU sample, kept for the blind test: remove it from {folder}.")
        if path.suffix.lower() not in (".xml", ".mat"):
            continue
        reason = next((why for key, why in UNUSABLE.items() if key in path.stem), None)
        if reason:
            skipped.append((path.stem.replace("dataSample_", ""), reason))
            continue
        s = read_sta(path)
        placed = None if s.has_landmarks else nominal_landmarks(s, *NOMINAL[s.lab])
        frames = np.arange(s.n_frames)
        strikes = sorted(s.events.get("HeelStrike", ()))
        if s.lab == "LMAM" and len(strikes) >= 2:  # calibrate on the first cycle, score the others
            usable.append(Case(s, placed, frames[strikes[0]:strikes[1] + 1], frames[strikes[1] + 1:]))
        else:
            usable.append(Case(s, placed, frames, frames))
    return usable, skipped


# ------------------------------------------------------------------------------------ 1. place


def kept_place(all_cases: list[Case]) -> None:
    print("\n## 1. Did the markers keep their place between trials of one subject?")
    print("(cluster fitted rigidly from one trial's mean in the bone frame to the other's)\n")
    print("| subject | trials | thigh: turn deg / RMS mm | shank: turn deg / RMS mm | kept place |")
    print("|---|---|---|---|---|")
    by_subject = {}
    for c in all_cases:
        by_subject.setdefault((c.lab, c.sample.info.get("subject.ref_code", "")), []).append(c)
    for (lab, ref), group in by_subject.items():
        for i, a in enumerate(group):
            for b in group[i + 1:]:
                cells, kept = [], True
                for seg in cv.SEGMENTS:
                    ma, mb = (np.nanmean(np.stack(list(x.sample.segments[seg].markers_bone_m.values()), 1), 0)
                              for x in (a, b))
                    if ma.shape != mb.shape:
                        cells.append("different markers")
                        kept = False
                        continue
                    ca, cb = ma.mean(0), mb.mean(0)
                    R, _ = Rotation.align_vectors(ma - ca, mb - cb)
                    moved = R.apply(mb - cb) + ca
                    turn, dist = np.rad2deg(R.magnitude()), rms(np.linalg.norm(moved - ma, axis=1)) * 1000
                    kept &= turn < KEPT_PLACE[0] and dist < KEPT_PLACE[1]
                    cells.append(f"{turn:.1f} / {dist:.1f}")
                print(f"| {lab} {ref} | {a.sample.task} · {b.sample.task} | {cells[0]} | {cells[1]} | "
                      f"{'yes' if kept else 'no: calibrate each trial on its own frames'} |")


# ------------------------------------------------------------------------------------ 2. methods


def methods(all_cases: list[Case]) -> None:
    print("\n## 2. RMSE of the MAP against the bone truth (deg, flexion / adduction / internal rotation)")
    print("proposed: two postures; local and lu: the extended posture. In brackets: against a tibia-fixed"
          " shank frame.\n")
    print("| sample | frames scored | postures (frames) | local | lu | proposed |")
    print("|---|---|---|---|---|---|")
    for c in all_cases:
        cals = c.calibrations(2)
        trial = c.sample.markers()
        truth, tibia = c.truth(), c.truth(tibia_fixed=True)
        cells = []
        for method, used in (("local", cals[:1]), ("lu", cals[:1]), ("proposed", cals)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = estimate(trial, used, method=method)
            e = np.rad2deg(r.angles - truth)[c.scored]
            et = np.rad2deg(r.angles - tibia)[c.scored]
            cells.append(f"{fmt(rms(e), '{:.1f}')} ({fmt(rms(et), '{:.1f}')})")
        posture = ", ".join(f"{k} {v[0] + 1}" for k, v in c.postures().items())
        print(f"| {c.name} | {c.scored.size} | {posture} | " + " | ".join(cells) + " |")


# ------------------------------------------------------------------------------------ 4./5. bands


def score(c: Case, n_postures: int, prior: dsc.DiscrepancyPrior, jobs: int, landmarks=None, seed: int = 1,
          session: bool = False):
    """Coverage, mean width, RMSE of the median and of the MAP of one sampled case (deg).

    ``session``: the case's scored frames split in two, the first part given to ``sample`` as
    another trial of the session (:mod:`probskin.inference.evidence`) and the second scored."""
    cals = c.calibrations(n_postures, landmarks)
    trial, kept = c.scored_trial(), c.kept
    others = ()
    if session:  # split at the middle of the frames both clusters are seen in (CSUOHIO's thigh is not, late)
        seen = np.ones(trial.n_frames, bool)
        for seg in cv.SEGMENTS:
            columns = [trial.labels.index(x) for x in c.sample.cluster_labels(seg)]
            seen &= np.isfinite(trial.positions_m[:, columns, 0]).sum(axis=1) >= 3
        visible = np.flatnonzero(seen)
        half = int(visible[visible.size // 2])
        numbers = trial.frame_numbers  # every k-th frame: MarkerTrial.window selects by number
        others = (trial.window(int(numbers[0]), int(numbers[half - 1])),)
        trial, kept = trial.window(int(numbers[half]), int(numbers[-1])), kept[half:]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sample(trial, cals, SamplerSettings(seed=seed, tau=bonetruth_fit.TAU, jobs=jobs, discrepancy=prior),
                   ci=CI, session=others)
    ok = r.frame_ok
    truth = np.rad2deg(c.truth()[kept][ok])
    tibia = np.rad2deg(c.truth(tibia_fixed=True)[kept][ok])
    lo, hi, med, mp = (np.rad2deg(getattr(r, k)[ok]) for k in ("lower", "upper", "median", "map_angles"))
    amp = r.diagnostics.get("artefact_amplitude")
    return dict(coverage=np.mean((truth >= lo) & (truth <= hi), 0), width=np.mean(hi - lo, 0),
                coverage_tibia=np.mean((tibia >= lo) & (tibia <= hi), 0),
                rmse_median=rms(med - truth), rmse_map=rms(mp - truth), ok=ok.mean(),
                ess=r.diagnostics.get("landmark_posterior", {}).get("ess", np.nan),
                amplitude=np.array([amp[s]["median"] for s in cv.SEGMENTS]) if amp else np.ones(2),
                honest_coverage=honest_coverage(r), honest_wide=honest_wide(r, WIDE_RATIO),
                curves=(r.time_s[ok], truth, lo, hi, med))


def figure(rows: list[tuple[str, dict]], path: Path) -> None:
    """Each case's truth, posterior median and band, one row per case and a column per angle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 3, figsize=(12, 1.9 * len(rows)), squeeze=False)
    for row, (name, s) in zip(axes, rows):
        t, truth, lo, hi, med = s["curves"]
        for i, ax in enumerate(row):
            ax.fill_between(t, lo[:, i], hi[:, i], color="tab:blue", alpha=0.3, lw=0, label="90 % band")
            ax.plot(t, med[:, i], color="tab:blue", lw=1, label="posterior median")
            ax.plot(t, truth[:, i], color="k", lw=1, ls="--", label="bone truth")
            ax.set_title(f"{name}: {cv.ANGLE_NAMES[i].replace('_', ' ')} (coverage {s['coverage'][i]:.2f})", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("deg", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)
    print(f"\n(figure: {path})")


def table(rows: list[tuple[str, dict]], title: str) -> dict:
    print(f"\n{title}\n")
    print("| sample | coverage | mean width (deg) | RMSE median | RMSE MAP | width / RMSE | amplitude thigh / shank | "
          "coverage, tibia-fixed truth |")
    print("|---|---|---|---|---|---|---|---|")
    for name, s in rows:
        print(f"| {name} | {fmt(s['coverage'])} | {fmt(s['width'], '{:.1f}')} | {fmt(s['rmse_median'])} | "
              f"{fmt(s['rmse_map'])} | {fmt(s['width'] / np.maximum(s['rmse_median'], 1e-9), '{:.1f}')} | "
              f"{fmt(s['amplitude'])} | {fmt(s['coverage_tibia'])} |")
    keys = ("coverage", "width", "rmse_median", "rmse_map", "coverage_tibia")
    mean = {k: np.mean([s[k] for _, s in rows], axis=0) for k in keys}
    low = np.min([s["coverage"] for _, s in rows], axis=0)
    widest = np.max([s["width"] / np.maximum(s["rmse_median"], 1e-9) for _, s in rows], axis=0)
    print(f"| **mean over trials** | {fmt(mean['coverage'])} (lowest {fmt(low)}) | {fmt(mean['width'], '{:.1f}')} | "
          f"{fmt(mean['rmse_median'])} | {fmt(mean['rmse_map'])} | {fmt(mean['width'] / mean['rmse_median'], '{:.1f}')} "
          f"(widest trial {fmt(widest, '{:.1f}')}) | | {fmt(mean['coverage_tibia'])} |")
    print(f"median / MAP RMSE ratio per angle: {fmt(mean['rmse_median'] / mean['rmse_map'], '{:.3f}')}; "
          f"median - MAP RMSE, deg: {fmt(mean['rmse_median'] - mean['rmse_map'], '{:+.3f}')}")
    if all("honest_wide" in s for _, s in rows):
        honest(rows)
    return mean


def honest(rows: list[tuple[str, dict]], n: int = 4000) -> None:
    """What an exactly honest band would leave on these trials, each trial's posterior draws taken
    in turn as its truth (the per-subject criterion of docs/validation.md): the mean coverage's
    95 % interval (one draw per trial, ``n`` times) and its chance of falling in
    :data:`TARGET_COVERAGE`, and the number of trials below
    :data:`LOW_COVERAGE` and wider than :data:`WIDE_RATIO` × their RMSE, beside the measured ones."""
    rng = np.random.default_rng(0)
    per_draw = [s["honest_coverage"] for _, s in rows]  # each (draws, 3)
    means = np.mean([c[rng.integers(0, len(c), n)] for c in per_draw], axis=0)  # (n, 3)
    lo, hi = np.quantile(means, [0.025, 0.975], axis=0)
    measured = np.mean([s["coverage"] for _, s in rows], axis=0)
    target = np.mean((means >= TARGET_COVERAGE[0]) & (means <= TARGET_COVERAGE[1]), axis=0)
    print(f"an exactly honest band's mean coverage over these {len(rows)} trials: 95 % within "
          + " / ".join(f"[{a:.2f}, {b:.2f}]" for a, b in zip(lo, hi)) + f" (measured {fmt(measured)}); in "
          f"[{TARGET_COVERAGE[0]:g}, {TARGET_COVERAGE[1]:g}] with chance {fmt(target)}")
    width_ratio = np.array([s["width"] / np.maximum(s["rmse_median"], 1e-9) for _, s in rows])
    for what, count, chances in (
            (f"below {LOW_COVERAGE:g} coverage", np.array([s["coverage"] for _, s in rows]) < LOW_COVERAGE,
             np.array([(c < LOW_COVERAGE).mean(axis=0) for c in per_draw])),
            (f"wider than {WIDE_RATIO:g} x their RMSE", width_ratio > WIDE_RATIO,
             np.array([s["honest_wide"] for _, s in rows]))):
        print(f"trials {what}: {fmt(count.sum(axis=0), '{:d}')} of {len(rows)}; an exactly honest band leaves "
              f"{fmt(chances.sum(axis=0), '{:.1f}')} on average, at most "
              f"{fmt([tail_count(chances[:, j]) for j in range(3)], '{:d}')} at 95 %")


def palpated(c: Case, rng: np.random.Generator, sd_mm=None) -> dict[str, np.ndarray]:
    """The true landmarks moved by one draw of the palpation SDs ``sd_mm`` (default the priors'),
    bone frame, m."""
    sd_mm = dsc.LANDMARK_SD_MM if sd_mm is None else sd_mm
    return {k: v + rng.standard_normal(3) * sd_mm[k] / cv.MM_PER_M for k, v in c.sample.landmarks(c.placed).items()}


def skin_axes(all_cases: list[Case]) -> dict:
    """Per case, the four angles of the functional axis of its two-posture MAP (exact landmarks),
    where it counts as evidence (:func:`probskin.inference.evidence.functional_axis`), else None."""
    out = {}
    for c in all_cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = estimate(c.scored_trial(), c.calibrations(2), method="proposed")
        axis, _ = functional_axis(r)
        out[c.name] = None if axis is None else np.concatenate([axis_angles(axis.direction_thigh),
                                                                axis_angles(axis.direction_shank)])
    return out


def palpated_rows(all_cases, labs, prior_of, draws: int, jobs: int, n_postures: int = 2, session: bool = False,
                  sd_mm=None) -> list:
    """Each case scored ``draws`` times with palpated landmarks (the same offset for every posture),
    its lab's prior ``prior_of(case)``; the rows of :func:`table`, averaged over the draws."""
    rows = []
    for c in all_cases:
        rng = np.random.default_rng(np.random.SeedSequence([2026, labs.index(c.lab), c.scored.size]))
        runs = [score(c, n_postures, prior_of(c), jobs, palpated(c, rng, sd_mm), seed=k, session=session)
                for k in range(draws)]
        rows.append((c.name, {k: np.mean([d[k] for d in runs], axis=0) for k in runs[0]
                              if k not in ("curves", "honest_coverage", "honest_wide")}))  # one band's, not a mean's
    return rows


# ------------------------------------------------------------------------------------ main


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the development samples")
    p.add_argument("--palpation-draws", type=int, default=10, help="palpation draws per trial and posture count")
    p.add_argument("--protocol-draws", type=int, default=5, help="palpation draws per trial of each protocol (7.)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--skip", default="", help="comma-separated sections to skip (1-7)")
    p.add_argument("--tau", type=float, default=bonetruth_fit.TAU,
                   help="the prior width τ of the interpolation weights λ in every sample run")
    p.add_argument("--figure", type=Path, help="write the two-posture leave-one-lab-out bands against the truth here (PNG)")
    args = p.parse_args(argv)
    bonetruth_fit.TAU = args.tau
    skip = {int(v) for v in args.skip.split(",") if v}
    if not args.data.is_dir():
        print(f"No development samples at {args.data}; give --data.", file=sys.stderr)
        return 2
    t0 = time.time()
    all_cases, skipped = cases(args.data)
    labs = sorted({c.lab for c in all_cases})
    print("# Bone-level truth: the ISB STA open data (Cereatti et al. 2017, doi:10.1016/j.jbiomech.2017.02.004)\n")
    print("| sample | side | Hz | frames | scored | thigh / shank markers | landmarks |")
    print("|---|---|---|---|---|---|---|")
    for c in all_cases:
        s = c.sample
        print(f"| {c.name} | {s.side} | {s.rate_hz:g} | {s.n_frames} | {c.scored.size} (bands: {c.kept.size}) | "
              f"{len(s.segments['thigh'].markers_bone_m)} / {len(s.segments['shank'].markers_bone_m)} | "
              f"{'the sample' if s.has_landmarks else 'placed on the bone axes (NOMINAL)'} |")
    for name, why in skipped:
        print(f"| {name} | not usable: {why} | | | | | |")
    if 1 not in skip:
        kept_place(all_cases)
    if 2 not in skip:
        methods(all_cases)
    print("\n## 3. The artefact prior fitted to the bone truth")
    data = [linearise(c, n, args.jobs) for c in all_cases for n in (1, 2)]
    skins = skin_axes(all_cases)
    learned, raw, fits, gammas, couplings, axes = {}, {}, {}, {}, {}, {}
    for lab in [None, *labs]:
        train = [d for d in data if d.case.lab != lab]
        prior, fits[lab], gammas[lab] = learn(train)
        raw[lab] = prior
        couplings[lab] = coupling_prior([c for c in all_cases if c.lab != lab])
        axis, nu, note = axis_prior([c for c in all_cases if c.lab != lab], skins)
        axes[lab] = (axis, nu)
        learned[lab] = replace(prior, coupling_prior=couplings[lab], axis_prior=axis, axis_nu=nu)
        who = "All labs (the shipped defaults; in-sample)" if lab is None else f"Without {lab}"
        print(f"\n{who}: {describe(fits[lab], gammas[lab], prior)}; coupling prior "
              + ", ".join(f"{k} slope {m:+.3f} ± {s:.3f}" for k, (m, s) in couplings[lab].items())
              + f"; functional axis ({note}, t with {nu:g} d.o.f.): "
              + ", ".join(f"{k} {np.rad2deg(m):+.1f} ± {np.rad2deg(s):.1f} deg" for k, (m, s) in axis.items()))
    print(f"\nThe shipped defaults: {prior_line(learned[None])}; AXIS_PRIOR "
          + "{" + ", ".join(f'"{k}": ({m:.4f}, {s:.4f})' for k, (m, s) in axes[None][0].items()) + "}"
          + f"; AXIS_NU {axes[None][1]:g}")
    spread = np.exp(np.stack([fits[lab] for lab in labs]))
    g = np.stack([gammas[lab] for lab in labs])
    amp = np.array([[learned[lab].amplitude_sd, *learned[lab].mismatch_ratio] for lab in labs])
    print(f"Range over the left-out fits: scale {spread[:, 0].min():.2f}-{spread[:, 0].max():.2f}, lag "
          f"{spread[:, 1].min() * 1000:.0f}-{spread[:, 1].max() * 1000:.0f} ms, calibration x "
          f"{g[:, 0].min():.2f}-{g[:, 0].max():.2f}, y {g[:, 1].min():.2f}-{g[:, 1].max():.2f}, "
          f"z {g[:, 2].min():.2f}-{g[:, 2].max():.2f}; amplitude spread {amp[:, 0].min():.2f}-{amp[:, 0].max():.2f}, "
          f"mismatch ratio thigh {amp[:, 1].min():.2f}-{amp[:, 1].max():.2f}, shank {amp[:, 2].min():.2f}-"
          f"{amp[:, 2].max():.2f}", flush=True)
    before = {lab: replace(learned[lab], amplitude_sd=0.0, axis_prior={k: (0.0, float(np.pi)) for k in axis})
              for lab in learned}  # one amplitude for every trial, the cross-talk alone
    if 4 not in skip:
        print("\n## 4. Leave one lab out, exact landmarks declared (the artefact part alone)")
        for n_postures in (1, 2):
            rows = [(c.name, score(c, n_postures, replace(learned[c.lab], landmarks=False), args.jobs))
                    for c in all_cases]
            table(rows, f"### {n_postures} posture{'s' if n_postures > 1 else ''}, out-of-sample (each lab scored "
                        "with the prior fitted without it)")
            if n_postures == 2 and args.figure:
                figure(rows, args.figure)
        rows = [(c.name, score(c, 2, replace(learned[None], landmarks=False), args.jobs)) for c in all_cases]
        table(rows, "### 2 postures, the shipped defaults (in-sample)")
    if 5 not in skip and args.palpation_draws > 0:
        print(f"\n## 5. Leave one lab out, palpated landmarks ({args.palpation_draws} draws of the default SDs per "
              "trial), two postures")
        for title, priors in (("one amplitude for every trial, landmark offsets given the cross-talk alone "
                               "(the model before; learned leave one lab out)", before),
                              ("the amplitude given the postures' mismatch, landmark offsets given the cross-talk and "
                               "the trial's functional axis (the defaults; out-of-sample)", learned)):
            rows = palpated_rows(all_cases, labs, lambda c, priors=priors: priors[c.lab], args.palpation_draws,
                                 args.jobs)
            mean = table(rows, f"### {title}")
            print(f"mean half-width: {fmt(mean['width'] / 2, '{:.1f}')} deg", flush=True)
    if 6 not in skip:
        variants(data, labs, {lab: raw[lab] for lab in labs})
    if 7 not in skip and args.protocol_draws > 0:
        protocols(all_cases, labs, learned, args.protocol_draws, args.jobs)
    print(f"\n({time.time() - t0:.0f} s)")
    return 0


#: A lab that measured its palpation repeatability and declares it: half the default SDs.
DECLARED_SD_FACTOR = 0.5


def protocols(all_cases, labs, learned, draws: int, jobs: int) -> None:
    """What an extra recording buys: palpated landmarks, leave one lab out, per protocol."""
    print(f"\n## 7. What an extra trial buys (leave one lab out, palpated landmarks, {draws} draws per trial)\n")
    print("The 'other trial of the session' is the first half of the trial's scored frames, given to sample as "
          "evidence (a companion recorded with the same markers); the second half is scored. The data hold no "
          "separate functional trial of one placement: every trial's own flexion is its functional axis here.\n")
    print("| protocol | coverage | lowest | mean half-width (deg) | RMSE median |")
    print("|---|---|---|---|---|")
    declared = {k: v * DECLARED_SD_FACTOR for k, v in dsc.LANDMARK_SD_MM.items()}
    runs = {"one static": dict(n_postures=1), "two statics": dict(),
            "two statics + another trial of the session": dict(session=True),
            f"two statics + the lab's declared palpation SDs ({DECLARED_SD_FACTOR:g} × the defaults)":
                dict(sd_mm=declared, declared=True)}
    for name, kw in runs.items():
        sd = kw.pop("declared", False)
        prior_of = ((lambda c: replace(learned[c.lab], landmark_sd_mm=declared)) if sd else
                    (lambda c: learned[c.lab]))
        rows = palpated_rows(all_cases, labs, prior_of, draws, jobs, **kw)
        cov = np.array([r[1]["coverage"] for r in rows])
        width = np.array([r[1]["width"] for r in rows])
        err = np.array([r[1]["rmse_median"] for r in rows])
        print(f"| {name} | {fmt(cov.mean(0))} | {fmt(cov.min(0))} | {fmt(width.mean(0) / 2, '{:.1f}')} | "
              f"{fmt(err.mean(0))} |", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
