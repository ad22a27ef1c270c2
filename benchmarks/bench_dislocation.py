"""The knee's apparent dislocation as evidence on a trial's artefact size (one posture): a measurement.

With one calibrated posture there is no mismatch between postures, so the artefact's amplitude
keeps its hyperprior (:mod:`probskin.inference.amplitude`) and every trial gets the labs' typical
band. The markers of the motion still show one thing a rigid artefact does: each segment's own
rigid fit (``local``) puts its knee centre where its cluster says, and the two clusters' rigid
motions on their bones pull the thigh's and the shank's knee centres apart
(``EstimateResult.knee_mismatch_mm``). This script measures, on the ISB STA open data's development
samples (never NTU), how well that apparent dislocation per radian of flexion away from the static
predicts Lu's error per radian (the one-posture estimate the band is centred on):

- per trial: the RMS distance of flexion from the static, the RMS dislocation, their ratio D/F
  (mm/rad), Lu's RMSE per angle against the bone and E/F, the error's norm per degree of flexion;
- the correlation of log D/F with log E/F over the trials;
- leave one lab out: log E/F predicted from log D/F by a straight line fitted on the other labs,
  against the other labs' mean alone (what one size for every trial does), as the RMS of the log
  error (a factor: exp of it).

    python benchmarks/bench_dislocation.py [--data DIR]

It changes no default: it measures a candidate source of evidence for the amplitude.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from bench_bonetruth import DATA, cases

from probskin.estimation import estimate


def measure(case) -> dict:
    """One trial's flexion distance from the static, dislocation and Lu's error (one posture)."""
    cals = case.calibrations(1)
    trial, truth = case.scored_trial(), case.truth()[case.kept]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        local = estimate(trial, cals, method="local")
        lu = estimate(trial, cals, method="lu")
    ok = local.ok & lu.ok
    distance = np.abs(truth[ok, 0] - np.asarray(cals[0].angles)[0])
    error = np.rad2deg(lu.angles[ok] - truth[ok])
    return {"name": case.name, "lab": case.lab, "F": float(np.sqrt(np.mean(distance**2))),
            "D": float(np.sqrt(np.mean(np.asarray(local.knee_mismatch_mm)[ok] ** 2))),
            "rmse": np.sqrt(np.mean(error**2, axis=0))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the development samples")
    args = p.parse_args()
    rows = [measure(c) for c in cases(args.data)[0]]
    print("One posture (the frame of least flexion), every usable development sample; D: RMS knee-centre "
          "dislocation of the local fits, F: RMS flexion distance from the static, E: norm of Lu's RMSE.\n")
    print("| trial | F (deg) | D (mm) | D/F (mm/rad) | lu RMSE (deg) | E/F (deg/deg) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        r["DF"], r["EF"] = r["D"] / r["F"], float(np.linalg.norm(r["rmse"]) / np.rad2deg(r["F"]))
        print(f"| {r['name']} | {np.rad2deg(r['F']):.1f} | {r['D']:.1f} | {r['DF']:.1f} | "
              f"{' / '.join(f'{v:.2f}' for v in r['rmse'])} | {r['EF']:.3f} |")
    x, y = np.log([r["DF"] for r in rows]), np.log([r["EF"] for r in rows])
    log_f = np.log([r["F"] for r in rows])
    print(f"\ncorrelation over {len(rows)} trials: log D/F with log E/F {np.corrcoef(x, y)[0, 1]:.2f}; "
          f"log D with log E {np.corrcoef(x + log_f, y + log_f)[0, 1]:.2f}; log F with log E/F "
          f"{np.corrcoef(log_f, y)[0, 1]:.2f} (the share a ratio to F alone would make)")
    labs = np.array([r["lab"] for r in rows])
    errors = {"D/F": [], "F alone (a line in log F)": [], "the other labs' mean alone": []}
    for lab in sorted(set(labs)):
        train, test = labs != lab, labs == lab
        for key, z in (("D/F", x), ("F alone (a line in log F)", log_f)):
            slope, intercept = np.polyfit(z[train], y[train], 1)
            errors[key] += list(y[test] - (intercept + slope * z[test]))
        errors["the other labs' mean alone"] += list(y[test] - y[train].mean())
    print("leave one lab out, log E/F predicted from the other labs (RMS of the log error, and the factor it is):")
    for key, err in errors.items():
        rms = float(np.sqrt(np.mean(np.square(err))))
        print(f"  from {key}: {rms:.2f} (x {np.exp(rms):.2f})")


if __name__ == "__main__":
    main()
