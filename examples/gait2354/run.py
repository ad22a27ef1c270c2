"""Knee flexion of OpenSim's Gait2354 subject01 walk by probskin, against OpenSim's IK.

Calibrates the right knee from the standing static (``model.toml``: the hip centre is a
Harrington regression on R.ASIS, L.ASIS and V.Sacral), estimates the walk by ``local`` and
``lu``, and compares knee flexion with OpenSim's ``subject01_walk1_ik.mot`` (its
``knee_angle_r`` is negative in flexion) over the .mot's time range, 0.4-1.6 s. Two
flexions are compared: probskin's anatomical flexion, whose zero is the landmark frames'
alignment, and the same relative to the standing static (minus the static's flexion), whose
zero is the standing posture. See ``docs/real-data.md`` for the numbers and why they differ.

Run from a checkout::

    python examples/gait2354/run.py [--data DIR] [--out out/gait2354]

The recordings are not in the repository (README.md beside this file gives their source,
licence and citation). The script takes them from ``--data DIR``, else from beside
``model.toml``, the project's shared data folder (``$PROBSKIN_SHARED_DATA/real/``, or
``shared/data/real/`` beside the checkout) or probskin's cache, where it downloads them the
first time (``probskin fetch-example gait2354`` does the same; each file's SHA-256 is checked).

Prints RMSE, bias and correlation per method and writes ``flexion.png`` and each method's
``angles.csv`` to the output folder (``out/`` is git-ignored). Exit code 2, with one sentence
on what to do, when the recordings can be neither found nor downloaded.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from probskin.calibration import calibrate, read_trial
from probskin.config.model import load_model
from probskin.datasets.examples import find_example
from probskin.errors import InputError
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.normalised import agreement
from probskin.readers.mot import read_mot
from probskin.storage.atomic import atomic_path

HERE = Path(__file__).resolve().parent
REPOSITORY = HERE.parents[1]
#: The recordings' name for ``probskin fetch-example``.
EXAMPLE = "gait2354"
#: Their folder in the project's shared data, where a checkout has it (as tests/_paths.py).
SHARED = (Path(os.environ.get("PROBSKIN_SHARED_DATA") or REPOSITORY.parent / "shared" / "data")
          / "real" / "gait2354_subject01")
#: Where the recordings are looked for before probskin's cache: beside model.toml, the shared data.
LOOK_IN = (HERE, SHARED)
WALK = "subject01_walk1.trc"
REFERENCE = "subject01_walk1_ik.mot"
METHODS = ("local", "lu")


@dataclass(frozen=True)
class Comparison:
    """probskin against OpenSim on the walk.

    Attributes
    ----------
    time_s : ndarray, shape (n,), s
        The reference's times.
    reference_deg : ndarray, shape (n,)
        OpenSim's flexion (−knee_angle_r), degrees.
    curves : dict of (method, zero) to ndarray, shape (n,)
        probskin's flexion at the reference's times, degrees; zero ``"anatomical"`` or
        ``"standing"``.
    results : dict of method to EstimateResult
    agreements : dict of (method, zero) to probskin.normalised.Agreement
        Each curve against OpenSim's (offset: probskin − OpenSim).
    standing_flexion_deg : float
        The standing static's anatomical flexion.
    posterior : PosteriorResult
        The single-calibration posterior (Lu's rigid model) of the walk.
    band_deg : ndarray, shape (n, 2)
        Its 90 % flexion band at the reference's times, standing zero, degrees.
    """

    time_s: np.ndarray
    reference_deg: np.ndarray
    curves: dict
    results: dict
    agreements: dict
    standing_flexion_deg: float
    posterior: object
    band_deg: np.ndarray


def compare(data: Path | None = None) -> Comparison:
    """Calibrate from the standing static, estimate the walk by each method, compare.

    ``data`` is the folder holding the recordings (default: found or downloaded, as ``main``).
    """
    data = find_example(EXAMPLE, LOOK_IN) if data is None else Path(data)
    model = load_model(HERE / "model.toml", data_dir=data)
    (standing,) = calibrate(model).values()
    trial = read_trial(data / WALK, model)
    mot = read_mot(data / REFERENCE)
    time, reference = mot.time_s, -mot.columns["knee_angle_r"]
    standing_deg = float(np.rad2deg(standing.angles[0]))
    results, curves, agreements = {}, {}, {}
    for method in METHODS:
        result = estimate(trial, [standing], method=method)
        ok = result.ok
        flexion = np.interp(time, result.time_s[ok], result.angles_deg[ok, 0], left=np.nan, right=np.nan)
        results[method] = result
        for zero, curve in (("anatomical", flexion), ("standing", flexion - standing_deg)):
            curves[method, zero] = curve
            agreements[method, zero] = agreement(time, curve, time, reference)
    # posterior bands with the single standing calibration: Lu's rigid model, so the band
    # reflects marker noise and misfit only, not the artefact (docs/uncertainty.md)
    posterior = sample(trial, [standing], SamplerSettings(seed=1), ci=0.9)
    ok = posterior.frame_ok
    band = np.column_stack([
        np.interp(time, posterior.time_s[ok], np.rad2deg(edge[ok, 0]), left=np.nan, right=np.nan) - standing_deg
        for edge in (posterior.lower, posterior.upper)
    ])
    return Comparison(time, reference, curves, results, agreements, standing_deg, posterior, band)


def plot(path: Path, comparison: Comparison) -> None:
    """Both flexion curves of each method beside OpenSim's, saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    time = comparison.time_s
    ax.plot(time, comparison.reference_deg, color="black", lw=2.5, label="OpenSim IK (−knee_angle_r)")
    ax.fill_between(time, comparison.band_deg[:, 0], comparison.band_deg[:, 1], color="tab:orange", alpha=0.3,
                    lw=0, label="probskin sample, 90 % band (one posture), zero = standing")
    colours = {"local": "tab:blue", "lu": "tab:orange"}
    for (method, zero), curve in comparison.curves.items():
        style = "-" if zero == "standing" else ":"
        ax.plot(time, curve, style, color=colours[method], lw=1.5, label=f"probskin {method}, zero = {zero}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("knee flexion (deg)")
    ax.set_title("Gait2354 subject01, walk 1, right knee")
    ax.legend(fontsize=8)
    with atomic_path(path) as tmp:  # no half-written figure if saving fails
        fig.savefig(tmp, format=Path(path).suffix.lstrip(".") or "png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="folder holding the recordings (default: found or downloaded)")
    parser.add_argument("--out", type=Path, default=REPOSITORY / "out" / "gait2354", help="output folder")
    args = parser.parse_args(argv)
    try:
        data = find_example(EXAMPLE, LOOK_IN, folder=args.data)
    except InputError as err:  # the library's parameter for the recordings' folder is this script's --data
        print(err.naming({"source": "--data"}), file=sys.stderr)
        return 2
    comparison = compare(data)
    args.out.mkdir(parents=True, exist_ok=True)
    for method, result in comparison.results.items():
        result.save(args.out / method)
    comparison.posterior.save(args.out / "sample")
    plot(args.out / "flexion.png", comparison)
    time = comparison.time_s
    print(f"standing static: anatomical flexion {comparison.standing_flexion_deg:.1f} deg")
    print(f"knee flexion vs OpenSim IK, {time[0]:.2f}-{time[-1]:.2f} s, {time.size} samples")
    print(f"  {'method':<7} {'zero':<11} {'RMSE deg':>9} {'bias deg':>9} {'r':>7}")
    for (method, zero), a in comparison.agreements.items():
        print(f"  {method:<7} {zero:<11} {a.rmse_deg:>9.2f} {a.offset_deg:>9.2f} {a.r:>7.4f}")
    width = np.nanmedian(comparison.band_deg[:, 1] - comparison.band_deg[:, 0])
    inside = np.mean((comparison.reference_deg >= comparison.band_deg[:, 0])
                     & (comparison.reference_deg <= comparison.band_deg[:, 1]))
    print(f"posterior (one posture): median 90 % flexion band {width:.1f} deg; holds OpenSim's curve at "
          f"{inside:.0%} of its samples")
    print(f"wrote {args.out / 'flexion.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
