"""The amplitude check of ``docs/simulator-modal.md``: peak STA, the local-baseline error and the
palpation's calibration bias over random modal subjects.

Run ``python -m probskin.simulate.modal [--subjects 10 --seed 0]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.kinematics import knee_angles
from probskin.simulate.modal.artefact import FLEXION_REF
from probskin.simulate.modal.sources import DEG, MM, MODAL_POSTURES, MODAL_TRIALS
from probskin.simulate.modal.subject import ModalSubject


def _local_angles(cal, trial):
    from probskin.kinematics import fit_rigid

    R = {}
    for seg in cv.SEGMENTS:
        fit = fit_rigid(cal.local[seg], trial.select(cal.labels[seg]))
        R[seg] = fit.R
    return knee_angles(R["thigh"], R["shank"], cal.side)


def amplitude_check(n_subjects: int = 10, seed: int = 0) -> dict:
    """The docs' amplitude table: peak STA, local-baseline RMSE, palpation calibration bias."""
    from probskin.calibration.static import Calibration

    rngs = np.random.default_rng(seed).spawn(n_subjects)
    peaks = {"thigh": [], "shank": []}
    rot_peaks = {"thigh": [], "shank": []}
    rmse = {t: [] for t in MODAL_TRIALS}
    bias = {p: [] for p in MODAL_POSTURES}
    for rng in rngs:
        subj = ModalSubject.random(rng)
        model = subj.model(Path("."))
        cals = {}
        for posture in MODAL_POSTURES:
            rec = subj.static_record(posture, rng)
            cal = Calibration.from_static(rec["trial"], model, posture)
            cals[posture] = cal
            bias[posture].append(np.abs(cal.angles - rec["truth"].mean(axis=0)) / DEG)
        seg_peak = {"thigh": 0.0, "shank": 0.0}
        for trial in MODAL_TRIALS:
            rec = subj.motion_record(trial, rng)
            for seg in cv.SEGMENTS:
                seg_peak[seg] = max(seg_peak[seg], float(np.linalg.norm(rec["sta_m"][seg], axis=-1).max() / MM))
            est = _local_angles(cals["extended"], rec["trial"])
            rmse[trial].append(np.sqrt(np.mean((est - rec["truth"]) ** 2, axis=0)) / DEG)
        for seg in cv.SEGMENTS:
            peaks[seg].append(seg_peak[seg])
            at_full = subj._mode_amplitudes(seg, np.array([0.0]), np.array([FLEXION_REF]), np.array([0.0]))[0]
            at_full = subj.params["rigid_amplitude"][seg] * at_full  # the subject's size
            rot_peaks[seg].append((np.linalg.norm(at_full[0:3]) / DEG, np.linalg.norm(at_full[3:6]) / MM))
    return {
        "peak_sta_mm": {s: float(np.median(v)) for s, v in peaks.items()},
        "rigid_at_120_deg_flexion": {s: np.median(np.array(v), axis=0).tolist() for s, v in rot_peaks.items()},
        "rmse_deg": {t: np.median(np.array(v), axis=0).tolist() for t, v in rmse.items()},
        "calibration_bias_deg": {p: np.median(np.array(v), axis=0).tolist() for p, v in bias.items()},
    }


def main() -> None:
    """Print the amplitude check (``python -m probskin.simulate.modal``)."""
    import argparse

    parser = argparse.ArgumentParser(description="Amplitude check of the modal STA simulator.")
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = amplitude_check(args.subjects, args.seed)
    print(f"Median over {args.subjects} subjects (seed {args.seed}).")
    print("\nMedian peak STA (marker displacement from its bone-fixed site, all trials), mm:")
    for seg, v in out["peak_sta_mm"].items():
        rot, tr = out["rigid_at_120_deg_flexion"][seg]
        print(f"  {seg}: {v:.1f} mm   (quasi-static rigid modes at 120 deg knee flexion, hip 0: {rot:.1f} deg, {tr:.1f} mm)")
    print("\nLocal rigid-fit baseline (extended calibration), knee-angle RMSE, deg:")
    print("| trial | flexion | adduction | internal_rotation |\n|---|---:|---:|---:|")
    for t, v in out["rmse_deg"].items():
        print(f"| {t} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} |")
    print("\nPalpation-caused calibration bias |calibrated - true| per posture, deg:")
    print("| posture | flexion | adduction | internal_rotation |\n|---|---:|---:|---:|")
    for p, v in out["calibration_bias_deg"].items():
        print(f"| {p} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} |")
