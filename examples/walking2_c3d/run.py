"""Knee angles through the gaps of OpenSim's walking2.c3d, by probskin's local and lu methods.

The recording (250 Hz, 1249 frames) sees the subject for part of the time only: the cluster
markers have hundreds of missing frames and the landmarks and joint centres exist only in
frames 424-837. ``model.toml`` calibrates from a 0.1 s window of the walk itself (there is no
static trial and no quasi-static window; the calibration warns). The script estimates every
frame, reports how many had the three markers each segment needs, compares the estimates
with the knee angles of the file's own landmarks where those exist, and draws a visibility
raster with the angle curves.

Run from a checkout::

    python examples/walking2_c3d/run.py [--data DIR] [--out out/walking2_c3d]

The recording is not in the repository (README.md beside this file gives its source, licence
and citation). The script takes it from ``--data DIR``, else from beside ``model.toml``, the
project's shared data folder (``$PROBSKIN_SHARED_DATA/real/``, or ``shared/data/real/`` beside
the checkout) or probskin's cache, where it downloads it the first time (``probskin
fetch-example walking2`` does the same; its SHA-256 is checked).

Writes ``usable_frames.png`` and each method's ``angles.csv`` to the output folder (``out/`` is
git-ignored). Exit code 2, with one sentence on what to do, when the recording can be neither
found nor downloaded.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.calibration import Calibration, calibrate, read_trial
from probskin.config.model import KneeModel, load_model
from probskin.datasets.examples import find_example
from probskin.errors import InputError
from probskin.estimation import estimate
from probskin.kinematics import knee_angles
from probskin.kinematics.rigid import MIN_MARKERS
from probskin.readers.trial import MarkerTrial
from probskin.storage.atomic import atomic_path

HERE = Path(__file__).resolve().parent
REPOSITORY = HERE.parents[1]
#: The recording's name for ``probskin fetch-example``.
EXAMPLE = "walking2"
#: Its folder in the project's shared data, where a checkout has it (as tests/_paths.py).
SHARED = (Path(os.environ.get("PROBSKIN_SHARED_DATA") or REPOSITORY.parent / "shared" / "data")
          / "real" / "opensim_walking2")
#: Where the recording is looked for before probskin's cache: beside model.toml, the shared data.
LOOK_IN = (HERE, SHARED)
TRIAL = "walking2.c3d"
METHODS = ("local", "lu")


@dataclass(frozen=True)
class GapReport:
    """What could be estimated in the trial.

    Attributes
    ----------
    model : KneeModel
    trial : MarkerTrial
        With the model's virtual points.
    calibration : Calibration
    usable : ndarray of bool, shape (n_frames,)
        Frames with at least three visible markers on both segments.
    results : dict of method to EstimateResult
    landmark_angles : ndarray, shape (n_frames, 3), rad
        Knee angles of the file's own landmarks (NaN where they are missing).
    """

    model: KneeModel
    trial: MarkerTrial
    calibration: Calibration
    usable: np.ndarray
    results: dict
    landmark_angles: np.ndarray

    @property
    def n_usable(self) -> int:
        return int(self.usable.sum())


def landmark_knee_angles(trial: MarkerTrial, model: KneeModel) -> np.ndarray:
    """Knee angles per frame straight from the landmarks (NaN where one is a gap), rad."""
    lm = {name: trial.marker(label) for name, label in model.landmark_labels.items()}
    R_thigh, kjc = cv.thigh_frame(
        lm[model.proximal_landmark], lm["lateral_epicondyle"], lm["medial_epicondyle"], model.side
    )
    R_shank, _ = cv.shank_frame(kjc, lm["lateral_malleolus"], lm["medial_malleolus"], model.side)
    return knee_angles(R_thigh, R_shank, model.side)


def analyse(data: Path | None = None) -> GapReport:
    """Calibrate from the model's window, find the usable frames, estimate by each method.

    ``data`` is the folder holding the recording (default: found or downloaded, as ``main``).

    Warns
    -----
    QuasiStaticWarning
        The calibration window is part of the walk.
    """
    data = find_example(EXAMPLE, LOOK_IN) if data is None else Path(data)
    model = load_model(HERE / "model.toml", data_dir=data)
    (calibration,) = calibrate(model).values()
    trial = read_trial(data / TRIAL, model)
    results = {method: estimate(trial, [calibration], method=method) for method in METHODS}
    usable = np.all(results[METHODS[0]].n_visible >= MIN_MARKERS, axis=1)
    # --- posterior bands: to be added when `probskin sample` lands (issue 8) --------------------
    # The sampler (`probskin.inference.sample(trial, calibrations, settings, ci=0.9)`, CLI
    # `probskin sample`) is not wired in yet: when it is released, call it here on `trial`
    # with `[calibration]`, keep its per-frame flexion band and shade it in `plot`. Nothing is faked.
    return GapReport(model, trial, calibration, usable, results, landmark_knee_angles(trial, model))


def _runs(mask: np.ndarray, frames: np.ndarray) -> list[tuple[int, int]]:
    """First and last frame number of each run of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(int(frames[a]), int(frames[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def plot(path: Path, report: GapReport) -> None:
    """Per-marker visibility raster over the frames, and the flexion curves below it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trial, model = report.trial, report.model
    labels = [*model.segments["thigh"], *model.segments["shank"], *dict.fromkeys(model.landmark_labels.values())]
    raster = np.vstack([np.all(np.isfinite(trial.select(labels)), axis=-1).T, report.usable])
    rows = [*labels, "usable"]
    frames = trial.frame_numbers
    first, last = model.calibration(report.calibration.name).frames
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(9, 6), sharex=True, constrained_layout=True, gridspec_kw={"height_ratios": [1, 1.4]}
    )
    top.imshow(
        raster, aspect="auto", interpolation="nearest", cmap="Greys",
        extent=(frames[0] - 0.5, frames[-1] + 0.5, len(rows) - 0.5, -0.5),
    )
    top.set_yticks(range(len(rows)), rows, fontsize=7)
    top.set_title(
        f"visible markers (black); usable: {MIN_MARKERS}+ markers on both segments, {report.n_usable} of "
        f"{trial.n_frames} frames", fontsize=9,
    )
    for edge in (first - 0.5, last + 0.5):
        top.axvline(edge, color="tab:red", lw=1)
    bottom.axvspan(first - 0.5, last + 0.5, color="tab:red", alpha=0.3, lw=0)
    bottom.plot(frames, np.rad2deg(report.landmark_angles[:, 0]), color="black", lw=2.5, label="file's landmarks")
    for method, result in report.results.items():
        bottom.plot(frames, result.angles_deg[:, 0], lw=1.2, label=f"probskin {method}")
    bottom.set_xlabel("frame (250 Hz); red: calibration window")
    bottom.set_ylabel("knee flexion (deg)")
    bottom.legend(fontsize=8)
    with atomic_path(path) as tmp:  # no half-written figure if saving fails
        fig.savefig(tmp, format=Path(path).suffix.lstrip(".") or "png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="folder holding the recording (default: found or downloaded)")
    parser.add_argument("--out", type=Path, default=REPOSITORY / "out" / "walking2_c3d", help="output folder")
    args = parser.parse_args(argv)
    try:
        data = find_example(EXAMPLE, LOOK_IN, folder=args.data)
    except InputError as err:  # the library's parameter for the recordings' folder is this script's --data
        print(err.naming({"source": "--data"}), file=sys.stderr)
        return 2
    report = analyse(data)
    trial, cal = report.trial, report.calibration
    args.out.mkdir(parents=True, exist_ok=True)
    for method, result in report.results.items():
        result.save(args.out / method)
    plot(args.out / "usable_frames.png", report)
    runs = ", ".join(f"{a}-{b}" for a, b in _runs(report.usable, trial.frame_numbers))
    print(
        f"calibration {cal.name!r}: {cal.n_frames} frames, cluster speed {cal.speed_mm_s:.0f} mm/s "
        f"(95th percentile), flexion {np.rad2deg(cal.angles[0]):.1f} deg"
    )
    print(f"usable frames (>= {MIN_MARKERS} markers on thigh and shank): {report.n_usable} of {trial.n_frames} ({runs})")
    with_landmarks = np.isfinite(report.landmark_angles[:, 0])
    for method, result in report.results.items():
        both = result.ok & with_landmarks
        error = result.angles_deg[both] - np.rad2deg(report.landmark_angles[both])
        rmse = np.sqrt(np.mean(error**2, axis=0))
        print(
            f"  {method:<5} estimated {int(result.ok.sum())} frames; vs the file's landmarks over {int(both.sum())} "
            f"frames: RMSE flexion {rmse[0]:.2f}, adduction {rmse[1]:.2f}, internal rotation {rmse[2]:.2f} deg"
        )
    print(f"wrote {args.out / 'usable_frames.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
