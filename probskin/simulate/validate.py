"""Check the simulated STA against the literature: marker amplitudes and rigid-fit angle errors.

For each subject of a study (drawn exactly as :func:`~probskin.simulate.simulate_study` draws
them), the ``extended`` static is calibrated (:meth:`probskin.calibration.Calibration.from_static`)
and every motion trial is tracked by fitting each segment's cluster rigidly to its calibrated
shape — the per-segment "local" baseline. Reported: the median over subjects of the peak
STA of thigh and shank markers (bone-frame displacement relative to the extended static) and
of the knee-angle RMSE against the truth, per trial.

Run ``python -m probskin.simulate.validate --subjects 10 --seed 0``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from probskin.calibration.static import Calibration
from probskin.conventions import ANGLE_NAMES, MM_PER_M, SEGMENTS
from probskin.kinematics import fit_rigid, knee_angles
from probskin.shapes import ShapeModel
from probskin.simulate.protocol import POSTURES, TRIALS
from probskin.simulate.subject import Recording, SimOptions, Subject

#: Shape models compared: name -> calibration postures (rigid, linear, linear, bilinear).
SHAPES = {
    "rigid (extended)": ("extended",),
    "linear flexion (extended, flexed)": ("extended", "flexed"),
    "linear rotation (external, internal)": ("external", "internal"),
    "bilinear (four corners)": ("extended_external", "extended_internal", "flexed_external", "flexed_internal"),
}


def local_angles(calibration: Calibration, recording: Recording) -> np.ndarray:
    """Knee angles of per-segment rigid fits of the calibrated cluster shapes, shape (n_frames, 3), rad."""
    R = {seg: fit_rigid(calibration.local[seg], recording.trial.select(calibration.labels[seg])).R
         for seg in SEGMENTS}
    return knee_angles(R["thigh"], R["shank"], calibration.side)


def shape_error(shape: ShapeModel, recording: Recording) -> float:
    """How well a shape model describes the markers, given the true knee angles.

    Returns the RMS distance (m), over frames and cluster markers, between the model's local
    coordinates at the true angles and the markers' coordinates in the true anatomical frames
    (noise included). With palpated landmarks this is the shape model's own error; with skin
    landmarks it includes the calibration bias, since the calibrated frames are then built
    from displaced skin markers.
    """
    lam = shape.lambda_from_angles(recording.angles)
    sq = []
    for seg in SEGMENTS:
        observed = recording.trial.select(shape.labels[seg]) - recording.kjc_lab[:, None]
        actual = np.einsum("nmi,nij->nmj", observed, getattr(recording, f"R_lab_{seg}"))
        predicted = shape.local_points(seg, [lam[:, i] for i in range(shape.n_lambda)])
        sq.append(np.sum((actual - predicted) ** 2, axis=-1))
    return float(np.sqrt(np.mean(np.concatenate(sq, axis=1))))


def subject_summary(subject: Subject, rng: np.random.Generator) -> dict:
    """Peak STA, rigid-fit errors, lag share, shape-model errors and calibration bias of one subject.

    ``peak_sta_mm``: segment -> peak over trials, frames and cluster markers of the STA relative
    to the extended static (mm). Per trial: ``rmse_deg`` (3,) of the local baseline,
    ``lag_mm`` the lag's share of the STA, ``shape_mm`` each of :data:`SHAPES`'
    :func:`shape_error` (mm). ``calibration_bias_deg``: posture -> (3,) absolute difference
    between the calibrated and the mean true angles.

    The lag's share is the RMS, over frames and cluster markers, of the STA minus the STA the
    markers would have if held still at the same knee angles
    (:meth:`~probskin.simulate.Subject.quasi_static_sta`): what any model of STA as a function
    of the current knee angles cannot capture.

    Records the postures, then the trials, in the order :func:`~probskin.simulate.write_subject`
    does, so the numbers describe the files a study writes.
    """
    statics = {p: subject.record(p, rng) for p in POSTURES}
    extended = statics["extended"]
    model = subject.model(Path("."))
    cals = {p: Calibration.from_static(rec.trial, model, p) for p, rec in statics.items()}
    calibration = cals["extended"]
    shapes = {name: _shape([cals[p] for p in postures]) for name, postures in SHAPES.items()}
    reference = dict(zip(extended.trial.labels, extended.sta_m.mean(axis=0), strict=True))
    peak = {seg: 0.0 for seg in SEGMENTS}
    rmse, lag, shape_mm = {}, {}, {}
    clusters = [*subject.cluster_labels("thigh"), *subject.cluster_labels("shank")]
    for trial in TRIALS:
        rec = subject.record(trial, rng)
        share = rec.sta_m[:, [rec.trial.index(lab) for lab in clusters]] - subject.quasi_static_sta(rec.angles)
        lag[trial] = float(np.sqrt(np.mean(np.sum(share**2, axis=-1)))) * MM_PER_M
        for seg in SEGMENTS:
            idx = [rec.trial.index(lab) for lab in subject.cluster_labels(seg)]
            ref = np.array([reference[rec.trial.labels[i]] for i in idx])
            magnitude = np.linalg.norm(rec.sta_m[:, idx] - ref, axis=-1)
            peak[seg] = max(peak[seg], float(magnitude.max()) * MM_PER_M)
        shape_mm[trial] = {name: np.nan if shape is None else shape_error(shape, rec) * MM_PER_M
                           for name, shape in shapes.items()}
        error = local_angles(calibration, rec) - rec.angles
        rmse[trial] = np.rad2deg(np.sqrt(np.mean(error**2, axis=0)))
    bias = {p: np.rad2deg(np.abs(cals[p].angles - rec.angles.mean(axis=0))) for p, rec in statics.items()}
    return {"peak_sta_mm": peak, "rmse_deg": rmse, "lag_mm": lag, "shape_mm": shape_mm,
            "calibration_bias_deg": bias}


def _shape(calibrations) -> ShapeModel | None:
    """The shape model of these calibrations, or None where their postures cannot span it (skin
    landmarks that ride a large artefact can bring four corners too close for the bilinear model):
    that subject's shape-model error is then left out of the median."""
    try:
        return ShapeModel.from_calibrations(calibrations)
    except ValueError:
        return None


def _median(values: list):
    """Element-wise median over subjects of equally nested dicts of numbers or arrays (subjects
    without a value, NaN, left out)."""
    if isinstance(values[0], dict):
        return {key: _median([v[key] for v in values]) for key in values[0]}
    return np.nanmedian(values, axis=0)


def amplitude_table(n_subjects: int = 10, seed: int = 0, options: SimOptions = SimOptions()) -> dict:
    """Medians over the subjects of a study of :func:`subject_summary`.

    Subject k is drawn from ``np.random.default_rng(seed).spawn(n_subjects)[k - 1]``, as
    :func:`~probskin.simulate.simulate_study` draws it.

    Returns
    -------
    dict
        The keys of :func:`subject_summary`, each value the median over subjects.
    """
    rngs = np.random.default_rng(seed).spawn(n_subjects)
    return _median([subject_summary(Subject.random(rng, options), rng) for rng in rngs])


def format_table(table: dict) -> str:
    """The table as Markdown."""
    peak = table["peak_sta_mm"]
    lines = [f"Median peak STA: thigh markers {peak['thigh']:.1f} mm, shank markers {peak['shank']:.1f} mm.",
             "", "| trial | " + " | ".join(f"{a} RMSE (deg)" for a in ANGLE_NAMES) + " | lag share of STA (mm) |",
             "|---|" + "---:|" * (len(ANGLE_NAMES) + 1)]
    lines += [f"| {t} | " + " | ".join(f"{v:.1f}" for v in table["rmse_deg"][t])
              + f" | {table['lag_mm'][t]:.2f} |" for t in TRIALS]
    lines += ["", "Shape-model error at the true angles, RMS over cluster markers (mm):", "",
              "| trial | " + " | ".join(SHAPES) + " |", "|---|" + "---:|" * len(SHAPES)]
    lines += [f"| {t} | " + " | ".join(f"{table['shape_mm'][t][n]:.2f}" for n in SHAPES) + " |" for t in TRIALS]
    lines += ["", "Calibration bias, |calibrated - true| posture angles (deg):", "",
              "| posture | " + " | ".join(ANGLE_NAMES) + " |", "|---|" + "---:|" * len(ANGLE_NAMES)]
    lines += [f"| {p} | " + " | ".join(f"{v:.2f}" for v in table["calibration_bias_deg"][p]) + " |"
              for p in POSTURES]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m probskin.simulate.validate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--landmarks", choices=("palpated", "skin"), default="palpated")
    args = parser.parse_args(argv)
    options = SimOptions(landmarks=args.landmarks)
    print(f"{args.subjects} subjects, seed {args.seed}, {options}")
    print(format_table(amplitude_table(args.subjects, args.seed, options)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
