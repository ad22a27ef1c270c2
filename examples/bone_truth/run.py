"""Proposed, lu and local against bone-level truth: the ISB STA open data's development samples.

Eight knee trials of four labs give skin markers together with the bone's true pose (bone pins,
pins ex vivo, fluoroscopy of a knee replacement). Each trial becomes a lab's recording through
:mod:`probskin.readers.sta_data`: its two postures are frames of the trial itself, the frame of least
flexion (``extended``) and the frame nearest min(90°, its largest flexion) (``flexed``), each a
static made of the skin markers plus landmark markers at the bone's landmarks in that frame.
Then, for every trial:

1. ``local`` and ``lu`` (the extended posture) and ``proposed`` (both postures) estimate every
   frame, the landmarks exact: RMSE against the truth, flexion / adduction / internal rotation;
2. ``sample`` (both postures, default settings) gives the 90 % bands with the landmarks
   palpated: the statics' landmarks moved by one draw of the literature's palpation SDs (the
   same draw for both postures, seeded by the trial), which is what a lab's bands must carry.
   Printed: how often the bands hold the truth, their mean width and the posterior median's
   RMSE.

The truth is that of :meth:`probskin.readers.sta_data.STASample.truth_angles`: probskin's frames built on
the bone's landmarks, the shank's through the femoral knee centre of each frame.
OTTAWA and CSUOHIO give no landmarks: they are placed on the bone frames from the subject's
dimensions (:data:`DIMENSIONS`). Trials are scored every k-th frame, about 50 Hz.

Run from a checkout::

    python examples/bone_truth/run.py [--data DIR] [--jobs 2] [--trials FOROIT_hipKneeFlex ...]

The samples are not in the repository (README.md beside this file gives the source and what to
cite). The script takes them from ``--data DIR``, else from beside this file, the project's
shared data folder (``$PROBSKIN_SHARED_DATA/sta_opendata/``) or probskin's cache, where it
downloads them the first time (``probskin fetch-example bone_truth`` does the same; each file's
SHA-256 is checked). Exit code 2, with one sentence on what to do, when they can be neither found
nor downloaded. It takes under a minute on two cores.

Reference: Cereatti A, Bonci T, Akbarshahi M, et al. (2017). Standardization proposal of soft
tissue artefact description for data sharing in human motion measurements. J Biomech 62:5-13.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from probskin.calibration import Calibration
from probskin.datasets.examples import find_example, get_example
from probskin.errors import InputError
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.readers.sta_data import STASample, nominal_landmarks, read_sta
from probskin.readers.trial import MarkerTrial

HERE = Path(__file__).resolve().parent
REPOSITORY = HERE.parents[1]
#: The samples' name for ``probskin fetch-example``.
EXAMPLE = "bone_truth"
#: Their folder in the project's shared data, where a checkout has one beside it.
SHARED = Path(os.environ.get("PROBSKIN_SHARED_DATA") or REPOSITORY.parent / "shared" / "data") / "sta_opendata"
LOOK_IN = (HERE, SHARED)
#: The trials, by ``LAB_task`` (the example's files without ``dataSample_`` and ``.xml``).
TRIALS = tuple(f.name[len("dataSample_"):-len(".xml")] for f in get_example(EXAMPLE).files
               if f.name.endswith(".xml"))
#: Segment dimensions (m) of the samples without landmarks: thigh length, shank length,
#: epicondylar and malleolar width. OTTAWA: the subject's own notes (epicondyle to trochanter
#: 38.2 cm, malleolus to tibial plateau 41 cm, femur 9.4 cm, malleoli 7 cm); CSUOHIO (stature
#: 1.87 m): Winter's proportions (thigh 0.245 H, shank 0.246 H), widths 0.052 H and 0.039 H.
DIMENSIONS = {
    "OTTAWA": (0.382, 0.41, 0.094, 0.070),
    "CSUOHIO": (0.245 * 1.87, 0.246 * 1.87, 0.052 * 1.87, 0.039 * 1.87),
}
#: Trials are scored at about this rate (every k-th frame of faster recordings), Hz.
SCORE_RATE_HZ = 50.0
CI = 0.9
METHODS = ("local", "lu", "proposed")


@dataclass(frozen=True)
class Scored:
    """One trial against its bone truth.

    Attributes
    ----------
    name : str
        ``LAB_task``.
    n_frames : int
        Frames scored.
    postures : dict of str to int
        ``extended`` and ``flexed``: the 1-based frames of the trial the postures were taken from.
    flexion_range_deg : tuple of float
        The truth's least and largest flexion.
    rmse_deg : dict of str to ndarray, shape (3,)
        Per method, RMSE of flexion, adduction, internal rotation, landmarks exact.
    coverage : ndarray, shape (3,)
        Fraction of the frames whose 90 % band (landmarks palpated) holds the truth.
    width_deg : ndarray, shape (3,)
        The bands' mean width.
    rmse_median_deg : ndarray, shape (3,)
        RMSE of the posterior median (landmarks palpated).
    """

    name: str
    n_frames: int
    postures: dict
    flexion_range_deg: tuple
    rmse_deg: dict
    coverage: np.ndarray
    width_deg: np.ndarray
    rmse_median_deg: np.ndarray


def landmarks_placed(sample: STASample) -> dict | None:
    """The landmarks a sample without them gets on its bone frames (:data:`DIMENSIONS`), else None."""
    return None if sample.has_landmarks else nominal_landmarks(sample, *DIMENSIONS[sample.lab])


def postures(truth_deg: np.ndarray) -> dict[str, int]:
    """The 0-based frames of least flexion and nearest min(90°, the largest flexion)."""
    flexion = truth_deg[:, 0]
    return {"extended": int(np.argmin(flexion)),
            "flexed": int(np.argmin(np.abs(flexion - min(90.0, flexion.max()))))}


def calibrations(sample: STASample, landmarks: dict, frames: dict[str, int]) -> list[Calibration]:
    """One calibration per posture: a one-frame static of the trial with its landmarks at ``landmarks``
    (bone frame, m)."""
    model = sample.knee_model(landmarks)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a one-frame static has no noise estimate and no speed
        return [Calibration.from_static(sample.static([k], landmarks), model, name) for name, k in frames.items()]


def palpated(sample: STASample, landmarks: dict, seed: int) -> dict:
    """The landmarks moved by one draw of the literature's palpation SDs (bone frame, m)."""
    sd_mm = SamplerSettings().discrepancy.landmark_sd_mm
    rng = np.random.default_rng(seed)
    return {name: point + rng.standard_normal(3) * sd_mm[name] / 1000.0 for name, point in landmarks.items()}


def scored_frames(sample: STASample) -> tuple[MarkerTrial, np.ndarray]:
    """The trial's skin markers at every k-th frame (about :data:`SCORE_RATE_HZ`), and those 0-based frames."""
    trial = sample.markers()
    keep = np.arange(0, sample.n_frames, max(1, int(round(sample.rate_hz / SCORE_RATE_HZ))))
    return MarkerTrial(trial.labels, trial.rate_hz, trial.positions_m[keep], trial.time_s[keep],
                       trial.frame_numbers[keep], trial.source), keep


def rms(error: np.ndarray) -> np.ndarray:
    return np.sqrt(np.nanmean(np.square(error), axis=0))


def score(path: Path, seed: int = 0, jobs: int = 1) -> tuple[Scored, dict]:
    """Every method, and the bands, on one sample against its bone truth.

    Returns
    -------
    scored : Scored
    results : dict
        ``local``, ``lu``, ``proposed`` (EstimateResult, landmarks exact), ``posterior``
        (PosteriorResult, landmarks palpated) and ``truth_deg`` (the scored frames' truth,
        shape (n, 3)), for figures.
    """
    sample = read_sta(path)
    placed = landmarks_placed(sample)
    truth_all = np.rad2deg(sample.truth_angles(placed))
    frames = postures(truth_all)
    exact = sample.landmarks(placed)
    cals = calibrations(sample, exact, frames)
    trial, keep = scored_frames(sample)
    truth = truth_all[keep]
    results = {method: estimate(trial, cals if method == "proposed" else cals[:1], method=method)
               for method in METHODS}
    rmse = {method: rms(r.angles_deg - truth) for method, r in results.items()}
    by_trial = sum(map(ord, sample.name))  # each trial its own palpation draw, the same on every run
    moved = calibrations(sample, palpated(sample, exact, seed + by_trial), frames)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a short trial's step-cap warning: the diagnostics keep it
        posterior = sample_posterior(trial, moved, seed, jobs)
    lower, upper = np.rad2deg(posterior.lower), np.rad2deg(posterior.upper)
    ok = posterior.frame_ok
    inside = (truth >= lower) & (truth <= upper)
    median = np.rad2deg(posterior.median)
    scored = Scored(sample.name, int(keep.size), {k: v + 1 for k, v in frames.items()},
                    (float(truth_all[:, 0].min()), float(truth_all[:, 0].max())), rmse,
                    inside[ok].mean(axis=0), (upper - lower)[ok].mean(axis=0), rms((median - truth)[ok]))
    return scored, {**results, "posterior": posterior, "truth_deg": truth}


def sample_posterior(trial: MarkerTrial, cals: list[Calibration], seed: int, jobs: int):
    """``sample`` with two postures and the default settings, 90 % bands."""
    return sample(trial, cals, SamplerSettings(seed=seed, jobs=jobs), ci=CI)


def _cells(values, spec: str = "{:.1f}") -> str:
    return " / ".join(spec.format(v) for v in values)


def print_tables(rows: list[Scored]) -> None:
    """The two tables: the methods' RMSE (landmarks exact), then the bands (landmarks palpated)."""
    print("RMSE against the bone truth, deg (flexion / adduction / internal rotation), landmarks exact:")
    print(f"  {'trial':<26} {'frames':>6}  {'local':<19} {'lu':<19} {'proposed'}")
    for r in rows:
        print(f"  {r.name:<26} {r.n_frames:>6}  " + " ".join(f"{_cells(r.rmse_deg[m]):<19}" for m in METHODS))
    mean = {m: np.mean([r.rmse_deg[m] for r in rows], axis=0) for m in METHODS}
    print(f"  {'mean over trials':<26} {'':>6}  " + " ".join(f"{_cells(mean[m]):<19}" for m in METHODS))
    print(f"\n{CI:.0%} bands of sample (two postures), landmarks palpated (one draw of the literature's SDs per "
          "trial):")
    print(f"  {'trial':<26} {'coverage':<18} {'mean width deg':<18} {'RMSE median deg':<18}")
    for r in rows:
        print(f"  {r.name:<26} {_cells(r.coverage, '{:.2f}'):<18} {_cells(r.width_deg):<18} "
              f"{_cells(r.rmse_median_deg):<18}")
    print(f"  {'mean over trials':<26} {_cells(np.mean([r.coverage for r in rows], 0), '{:.2f}'):<18} "
          f"{_cells(np.mean([r.width_deg for r in rows], 0)):<18} "
          f"{_cells(np.mean([r.rmse_median_deg for r in rows], 0)):<18}")
    wins = sum(r.rmse_deg["proposed"][0] < r.rmse_deg["lu"][0] for r in rows)
    print(f"\nproposed's flexion RMSE is below lu's on {wins} of {len(rows)} trials "
          f"(mean {mean['proposed'][0]:.1f} against {mean['lu'][0]:.1f} deg; local {mean['local'][0]:.1f}).")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="folder holding the samples (default: found or downloaded)")
    parser.add_argument("--trials", nargs="+", choices=TRIALS, default=TRIALS, metavar="LAB_task",
                        help=f"trials to score (default: all: {', '.join(TRIALS)})")
    parser.add_argument("--jobs", type=int, default=min(2, len(os.sched_getaffinity(0))),
                        help="worker processes sampling")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the palpation draws and the sampler")
    args = parser.parse_args(argv)
    try:
        data = find_example(EXAMPLE, LOOK_IN, folder=args.data)
    except InputError as err:  # the library's parameter for the recordings' folder is this script's --data
        print(err.naming({"source": "--data"}), file=sys.stderr)
        return 2
    start = time.perf_counter()
    rows = []
    for name in args.trials:
        rows.append(score(data / f"dataSample_{name}.xml", seed=args.seed, jobs=args.jobs)[0])
        print(f"[{time.perf_counter() - start:5.1f} s] {name}: postures at frames "
              f"{rows[-1].postures['extended']} and {rows[-1].postures['flexed']} (truth's flexion "
              f"{rows[-1].flexion_range_deg[0]:.0f} to {rows[-1].flexion_range_deg[1]:.0f} deg)", flush=True)
    print()
    print_tables(rows)
    print(f"\n{len(rows)} trials in {time.perf_counter() - start:.0f} s. Data: ISB STA open data, Cereatti et al. "
          "(2017), J Biomech 62:5-13, doi:10.1016/j.jbiomech.2017.02.004 (cite it wherever you use them).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
