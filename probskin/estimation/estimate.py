"""The deterministic estimator: :func:`estimate` and the checks and rigid fits around it.

It refuses what the trial or the calibrations cannot support, seeds every frame with the
best rigid fit of a calibration's cluster shape (:func:`initial_poses`), solves the chosen
model (:mod:`.solve`), flags the frames it cannot trust and collects the notes a user should
act on (:mod:`.quality`). The methods are described in :mod:`probskin.estimation`.
"""

from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.calibration import MIN_PLAUSIBLE_FLEXION, Calibration
from probskin.errors import InputError
from probskin.estimation.problem import Layout, frame_parameters, shape_parameters
from probskin.estimation.quality import CrossTalk, mismatch_notes, residual_notes
from probskin.estimation.result import EstimateResult
from probskin.estimation.solve import COLLINEAR, CONVERGED, TOO_FEW, solve_frames
from probskin.kinematics import fit_rigid, knee_angles, transform_points
from probskin.kinematics.rigid import MIN_MARKERS
from probskin.messages import beyond
from probskin.provenance import provenance
from probskin.readers.trial import MarkerTrial
from probskin.shapes import ShapeModel, check_delta

METHODS = ("local", "lu", "proposed")
#: Floor of the per-marker rigid-fit residual in the weights 1/ε_k (m²): (0.1 mm)², so a
#: perfect fit cannot divide by zero.
RESIDUAL_FLOOR_M2 = 1e-8
#: A frame whose segment marker RMS residual exceeds this (mm) is flagged and gets no angles;
#: the real recordings peak at about 24 mm, the simulator at about 10 mm.
MAX_FRAME_RMS_MM = 100.0
#: Share of a trial's frames that may lie below ``calibration.MIN_PLAUSIBLE_FLEXION`` before the
#: side is taken to be swapped (walking2 with the side swapped: half of its frames, down to -70 deg).
HYPEREXTENDED_SHARE = 0.1
#: Frames solved per batch (memory stays small and the progress bar moves on long trials).
CHUNK = 2000
#: Largest factor (either way) between a cluster's inter-marker distances in a trial and in its
#: calibration; the soft-tissue artefact changes them by 10-20 %, other units by 10× or more.
MAX_CLUSTER_SCALE = 2.0

def calibration_list(calibrations, what: str = "calibrations") -> list[Calibration]:
    """The calibrations as a list, or a ``ValueError`` saying in one sentence what to pass instead.

    Parameters
    ----------
    calibrations : sequence of Calibration
    what : str
        The argument's name in the message.

    Raises
    ------
    InputError
        If ``calibrations`` is the dict :func:`probskin.calibrate` returns, one Calibration,
        a string, or holds anything that is not a Calibration (a posture name, say).
    """
    hint = "e.g. list(probskin.calibrate(model, ['extended', 'flexed']).values())"
    if isinstance(calibrations, Mapping):
        raise InputError(
            f"Expected {what} as a sequence of Calibration, got a mapping of {', '.join(map(str, calibrations))}; "
            "pass list(calibrations.values()), or the postures you want in order."
        )
    if isinstance(calibrations, Calibration):
        raise InputError(f"Expected {what} as a sequence of Calibration, got one Calibration "
                         f"({calibrations.name!r}); pass it in a list, [calibration].")
    if isinstance(calibrations, (str, bytes)) or not isinstance(calibrations, Iterable):
        raise InputError(f"Expected {what} as a sequence of Calibration, got {calibrations!r}; pass calibrations, "
                         f"{hint}.")
    out = list(calibrations)
    for k, cal in enumerate(out, start=1):
        if not isinstance(cal, Calibration):
            raise InputError(f"Expected {what} as a sequence of Calibration, got {type(cal).__name__} {cal!r} at "
                             f"position {k}; calibrate the postures first, {hint}.")
    return out


def _observed(trial: MarkerTrial, labels) -> np.ndarray:
    return trial.select([*labels["thigh"], *labels["shank"]])


def initial_poses(observed: np.ndarray, calibrations: Sequence[Calibration]) -> dict:
    """Per segment, the rigid fit of every calibration's shape; keep the lowest residual (eq. 7).

    Parameters
    ----------
    observed : ndarray, shape (n_frames, n_thigh + n_shank, 3), m
    calibrations : sequence of Calibration

    Returns
    -------
    dict
        Per segment ``{"R", "t", "residual", "n_visible", "valid", "collinear", "best"}``; ``best``
        is the index of the calibration whose shape fitted best in each frame, ``collinear``
        marks frames whose visible markers lie nearly on one line (not estimated).
    """
    n_th = len(calibrations[0].labels["thigh"])
    parts = {"thigh": observed[:, :n_th], "shank": observed[:, n_th:]}
    out = {}
    for seg, obs in parts.items():
        fits = [fit_rigid(cal.local[seg], obs) for cal in calibrations]
        res = np.stack([np.where(f.valid, f.residual, np.inf) for f in fits])
        best = np.argmin(res, axis=0)
        pick = lambda name: np.stack([getattr(f, name) for f in fits])[best, np.arange(obs.shape[0])]  # noqa: E731
        out[seg] = {
            "R": pick("R"), "t": pick("t"), "residual": pick("residual"),
            "n_visible": fits[0].n_visible, "valid": fits[0].valid, "collinear": fits[0].collinear, "best": best,
        }
    return out


def _check_markers(trial: MarkerTrial, labels, observed: np.ndarray) -> list[str]:
    """Notes on cluster markers that are gaps in every frame; refuse a segment left with too few."""
    seen = np.isfinite(observed).all(axis=-1).any(axis=0)
    where = trial.source or "the trial"
    notes, k = [], 0
    for seg in cv.SEGMENTS:
        never = [label for label, s in zip(labels[seg], seen[k : k + len(labels[seg])]) if not s]
        k += len(labels[seg])
        left = len(labels[seg]) - len(never)
        if left < MIN_MARKERS:
            raise InputError(
                f"Expected at least {MIN_MARKERS} {seg} cluster markers with data in {where}, got {left} "
                f"({', '.join(never)} only gaps in every frame); fill the gaps or choose another trial."
            )
        notes += [f"{seg} marker {label!r} has only gaps in {where} and was left out" for label in never]
    return notes


def _collinear_notes(trial: MarkerTrial, labels, observed: np.ndarray, init: dict) -> list[str]:
    """One note per segment and set of visible markers that lie nearly on one line."""
    notes, k = [], 0
    frames = trial.frame_numbers
    for seg in cv.SEGMENTS:
        names = labels[seg]
        visible = np.isfinite(observed[:, k : k + len(names)]).all(axis=-1)
        k += len(names)
        bad = np.flatnonzero(init[seg]["collinear"])
        groups: dict[tuple, list[int]] = {}
        for f in bad:
            groups.setdefault(tuple(n for n, v in zip(names, visible[f]) if v), []).append(int(frames[f]))
        for markers, at in groups.items():
            notes.append(
                f"{seg} markers {', '.join(markers)}, the only ones visible in {len(at)} frame(s) of "
                f"{trial.source or 'the trial'} (first {at[0]}), lie nearly on one line, so those frames were "
                f"not estimated (status {COLLINEAR})"
            )
    return notes


def _check_scale(trial: MarkerTrial, calibration: Calibration, observed: np.ndarray) -> None:
    """Refuse a trial whose clusters are far smaller or larger than calibrated (wrong units)."""
    k = 0
    for seg in cv.SEGMENTS:
        local = calibration.local[seg]
        obs = observed[:, k : k + len(local)]
        k += len(local)
        i, j = np.triu_indices(len(local), 1)
        d_cal = np.linalg.norm(local[i] - local[j], axis=-1)
        keep = d_cal > 0
        d = np.linalg.norm(obs[:, i[keep]] - obs[:, j[keep]], axis=-1) / d_cal[keep]
        d = d[np.isfinite(d)]
        ratio = float(np.median(d)) if d.size else 1.0
        if not 1.0 / MAX_CLUSTER_SCALE <= ratio <= MAX_CLUSTER_SCALE:
            guess = "metres written as millimetres?" if ratio < 1 else "millimetres written as metres?"
            raise InputError(
                f"Expected the {seg} cluster in {trial.source or 'the trial'} to have the size calibrated in "
                f"{calibration.name!r}, got distances {ratio:.3g} times the calibrated ones; the trial's units "
                f"are probably wrong ({guess}), so check its units."
            )


def _segment_rms_mm(sq: np.ndarray, observed: np.ndarray, n_th: int) -> np.ndarray:
    vis = np.all(np.isfinite(observed), axis=-1)
    out = []
    for sl in (slice(0, n_th), slice(n_th, None)):
        n = vis[:, sl].sum(axis=1)
        out.append(np.sqrt(np.where(vis[:, sl], sq[:, sl], 0).sum(axis=1) / np.maximum(n, 1)) * cv.MM_PER_M)
    rms = np.stack(out, axis=1)
    return np.where(np.isfinite(sq).all(axis=1, keepdims=True), rms, np.nan)


def _rigid_mismatch_mm(init: dict, calibrations: Sequence[Calibration]) -> np.ndarray:
    """Distance between the knee centres carried by each segment's own rigid fit (mm), per frame."""
    centre = {}
    for seg in cv.SEGMENTS:
        local = np.stack([cal.knee_centre[seg] for cal in calibrations])[init[seg]["best"]]
        centre[seg] = np.einsum("fij,fj->fi", init[seg]["R"], local) + init[seg]["t"]
    return np.linalg.norm(centre["thigh"] - centre["shank"], axis=1) * cv.MM_PER_M


def estimate(
    trial: MarkerTrial,
    calibrations: Sequence[Calibration],
    method: str = "proposed",
    delta: str | None = None,
    solver: str = "lm",
    progress: bool = False,
) -> EstimateResult:
    """Estimate per-frame poses and knee angles of a trial.

    Parameters
    ----------
    trial : MarkerTrial
        The motion; cluster labels must be present (gaps are allowed).
    calibrations : sequence of Calibration
        ``local`` and ``lu`` use the first; ``proposed`` needs two (linear) or four (bilinear).
    method : {"local", "lu", "proposed"}
    delta : {"flexion", "adduction", "internal_rotation"}, optional
        Angle driving a two-posture shape model; default the one that differs most.
    solver : {"lm", "ipopt"}
        See :func:`probskin.estimation.solve.solve_frames`.
    progress : bool
        Show a progress bar (tqdm) on long trials.

    Returns
    -------
    EstimateResult

    Raises
    ------
    InputError
        On an unknown method, a wrong number of calibrations, a cluster label absent from
        the trial, a segment with fewer than three markers that are ever visible, clusters
        whose size disagrees with the calibration (wrong units), or a median flexion (or that
        of a tenth of the frames, :data:`HYPEREXTENDED_SHARE`) below
        ``calibration.MIN_PLAUSIBLE_FLEXION`` (the side or lateral/medial labels swapped).
        A cluster marker that is a gap in every frame is left out, with a note in
        ``EstimateResult.notes``.

    Notes
    -----
    ``EstimateResult.notes`` holds only what the user should act on (:mod:`.quality`): a
    marker left out, residuals or a knee-centre mismatch beyond what the artefact explains,
    and cross-talk when adduction follows flexion (:attr:`CrossTalk.follows_flexion
    <probskin.kinematics.axis.CrossTalk.follows_flexion>`): over at least
    ``MIN_FLEXION_RANGE_DEG`` (20°) of flexion, with a correlation of at least
    ``CROSSTALK_CORRELATION`` (0.7) and more than ``CROSSTALK_RANGE_DEG`` (15°) of adduction.
    The knee's own coupled varus-valgus spans a few degrees, and the realistic simulator's
    artefact makes adduction follow a 100° flexion over 11° with the axis right, so a correct
    estimate of the built-in simulated trials gets no such note; a flexion axis misaligned by
    the epicondyle markers (or artefact beyond the literature's) does.

    Examples
    --------
    Twenty frames of a simulated flexion trial, with the two-posture (linear) shape model of
    the extended and flexed statics, beside the simulator's truth (degrees).
    >>> import numpy as np
    >>> import probskin
    >>> from probskin.simulate import example_subject
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> model = probskin.load_model(subject / "model.toml")
    >>> trial = probskin.read_trial(subject / "flexion_4s.trc", model).window(41, 60)
    >>> extended, flexed = probskin.calibrate(model, ["extended", "flexed"]).values()
    >>> result = probskin.estimate(trial, [extended, flexed])
    >>> result.method, result.shape_kind, result.angles_deg.shape
    ('proposed', 'linear', (20, 3))
    >>> bool(result.ok.all()), result.notes
    (True, ())
    >>> np.round(result.angles_deg[0], 1)  # frame 41: flexion, adduction, internal rotation
    array([72.4, -2.5,  5.1])
    >>> truth = np.loadtxt(subject / "truth_flexion_4s.csv", delimiter=",", skiprows=1)
    >>> np.round(truth[40, 2:], 1)
    array([72.2, -3.3,  6.3])
    """
    if method not in METHODS:
        raise InputError(f"Expected method to be one of {', '.join(METHODS)}, got {method!r}.")
    check_delta(delta)  # refused whatever the method, though only proposed uses it
    calibrations = calibration_list(calibrations)
    if not calibrations:
        raise InputError("Expected at least one calibration, got none.")
    if method == "proposed":
        if len(calibrations) not in (2, 4):
            raise InputError(
                f"Expected two or four calibrations for the proposed method, got {len(calibrations)}; "
                "name them with `calibrations` A,B or A,B,C,D."
            )
        shape = ShapeModel.from_calibrations(calibrations, delta=delta)
    else:
        shape = ShapeModel.rigid(calibrations[0])
        calibrations = calibrations[:1]
    labels = calibrations[0].labels
    n_th = len(labels["thigh"])
    trial = trial.with_sentinels_as_gaps([*labels["thigh"], *labels["shank"]])
    observed = _observed(trial, labels)
    notes = [*trial.notes, *_check_markers(trial, labels, observed)]
    _check_scale(trial, calibrations[0], observed)
    init = initial_poses(observed, calibrations)
    th, sh = init["thigh"], init["shank"]
    valid = th["valid"] & sh["valid"]
    n = trial.n_frames
    n_visible = np.stack([th["n_visible"], sh["n_visible"]], axis=1)

    if method == "local":
        R_th, t_th, R_sh, t_sh = th["R"], th["t"], sh["R"], sh["t"]
        angles = knee_angles(R_th, R_sh, shape.side)
        sq = np.concatenate(
            [
                np.sum((observed[:, :n_th] - transform_points(R_th, t_th, calibrations[0].local["thigh"])) ** 2, -1),
                np.sum((observed[:, n_th:] - transform_points(R_sh, t_sh, calibrations[0].local["shank"])) ** 2, -1),
            ],
            axis=1,
        )
        kjc_th = np.einsum("fij,j->fi", R_th, calibrations[0].knee_centre["thigh"]) + t_th
        kjc_sh = np.einsum("fij,j->fi", R_sh, calibrations[0].knee_centre["shank"]) + t_sh
        mismatch = np.linalg.norm(kjc_th - kjc_sh, axis=1) * cv.MM_PER_M
        lam = np.zeros((n, 0))
        status = np.where(valid, CONVERGED, TOO_FEW)
        weights = np.full((n, 2), np.nan)
    else:
        floor = RESIDUAL_FLOOR_M2
        weights = np.stack(
            [1.0 / np.maximum(th["residual"], th["n_visible"] * floor),
             1.0 / np.maximum(sh["residual"], sh["n_visible"] * floor)],
            axis=1,
        )
        weights = np.where(np.isfinite(weights), weights, 0.0)
        eye = np.broadcast_to(np.eye(3), (n, 3, 3))
        R0_th = np.where(valid[:, None, None], th["R"], eye)
        R0_sh = np.where(valid[:, None, None], sh["R"], eye)
        # start the shared knee centre midway between the two segments' rigid-fit estimates
        t0 = np.where(valid[:, None], 0.5 * (th["t"] + sh["t"]), 0.0)
        x0 = np.concatenate([np.zeros((n, 3)), t0, np.zeros((n, 3))], axis=1)
        layout = Layout(shape.kind, n_th, len(labels["shank"]))
        pf = frame_parameters(observed, weights, R0_th, R0_sh)
        ps = shape_parameters(shape)
        chunks = range(0, n, CHUNK)
        if progress and n > CHUNK:
            from tqdm import tqdm

            chunks = tqdm(chunks, desc=f"{method} ({shape.kind})", unit="chunk")
        parts = [
            solve_frames(layout, x0[i : i + CHUNK], pf[i : i + CHUNK], ps, valid[i : i + CHUNK], solver)
            for i in chunks
        ]
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
        R_th, t_th, R_sh, t_sh = cat("R_thigh"), cat("t_thigh"), cat("R_shank"), cat("t_shank")
        angles, lam, sq, status = cat("angles"), cat("lam"), cat("sq"), cat("status")
        J = shape.knee_centre
        lam_list = [lam[:, i] for i in range(shape.n_lambda)]
        kjc_th = np.einsum("fij,fj->fi", R_th, np.broadcast_to(J("thigh", lam_list), (n, 3))) + t_th
        kjc_sh = np.einsum("fij,fj->fi", R_sh, np.broadcast_to(J("shank", lam_list), (n, 3))) + t_sh
        mismatch = np.linalg.norm(kjc_th - kjc_sh, axis=1) * cv.MM_PER_M

    collinear = th["collinear"] | sh["collinear"]
    if collinear.any():
        status = np.where(collinear, COLLINEAR, status)
        notes += _collinear_notes(trial, labels, observed, init)
    estimated = np.all(np.isfinite(angles), axis=1)
    if estimated.any() and np.median(angles[estimated, 0]) < MIN_PLAUSIBLE_FLEXION:
        raise InputError(
            f"Expected a median knee flexion above {np.rad2deg(MIN_PLAUSIBLE_FLEXION):.0f} deg in "
            f"{trial.source or 'the trial'}, got {beyond(np.rad2deg(np.median(angles[estimated, 0])), np.rad2deg(MIN_PLAUSIBLE_FLEXION))} deg; the model's "
            f"side ({shape.side}) or the lateral/medial landmark labels are probably swapped."
        )
    # a walk spends most of its frames near extension, so with the side swapped its median stays
    # above the limit while its swing reads as 70 deg of hyperextension: look at the low tail too
    if estimated.any() and np.quantile(angles[estimated, 0], HYPEREXTENDED_SHARE) < MIN_PLAUSIBLE_FLEXION:
        low = np.rad2deg(np.quantile(angles[estimated, 0], HYPEREXTENDED_SHARE))
        raise InputError(
            f"Expected a knee flexion above {np.rad2deg(MIN_PLAUSIBLE_FLEXION):.0f} deg in most frames of "
            f"{trial.source or 'the trial'}, got {beyond(low, np.rad2deg(MIN_PLAUSIBLE_FLEXION))} deg or less in a tenth of them (down to "
            f"{np.rad2deg(np.min(angles[estimated, 0])):.0f} deg); the model's side ({shape.side}) or the "
            "lateral/medial landmark labels are probably swapped."
        )
    rms_mm = _segment_rms_mm(sq, observed, n_th)
    # a fit this far from its markers is not a knee pose (swapped, corrupt or misplaced markers):
    # flag it rather than report confident nonsense
    wild = np.nanmax(np.where(np.isfinite(rms_mm), rms_mm, -np.inf), axis=1) > MAX_FRAME_RMS_MM
    if wild.any():
        angles = np.where(wild[:, None], np.nan, angles)
        status = np.where(wild, f"failed: marker residual above {MAX_FRAME_RMS_MM:.0f} mm", status)
        notes.append(f"{int(wild.sum())} frames fitted their markers worse than {MAX_FRAME_RMS_MM:.0f} mm RMS and "
                     "were flagged; check those frames for swapped or corrupt markers")
    estimated = np.all(np.isfinite(angles), axis=1)
    notes += residual_notes(rms_mm, estimated)
    notes += mismatch_notes(_rigid_mismatch_mm(init, calibrations), estimated)
    if calibrations[0].axis_correction is not None:
        notes.append(calibrations[0].axis_correction.sentence())
    crosstalk = CrossTalk.from_angles(angles)
    if crosstalk is not None and crosstalk.follows_flexion:  # a note only when there is something to check
        notes.append(crosstalk.sentence())
    return EstimateResult(
        method=method,
        shape_kind=shape.kind,
        calibrations=shape.calibration_names,
        delta=shape.delta,
        side=shape.side,
        frame_numbers=trial.frame_numbers,
        time_s=trial.time_s,
        R_lab_thigh=R_th,
        R_lab_shank=R_sh,
        t_thigh=t_th,
        t_shank=t_sh,
        angles=angles,
        lam=lam,
        rms_mm=rms_mm,
        knee_mismatch_mm=mismatch,
        n_visible=n_visible,
        status=status,
        segment_weights=weights,
        provenance=provenance(
            {"trial": trial.source, **{f"calibration:{c.name}": c.source for c in calibrations},
             **({"flexion_axis": axis.source} if (axis := calibrations[0].axis_correction) else {})},
            options={"method": method, "shape": shape.kind, "delta": list(shape.delta), "solver": solver,
                     **({"flexion_axis_tilt_deg": [float(v) for v in np.rad2deg(axis.tilt_rad)]} if axis else {})},
        ),
        notes=tuple(notes),
    )
