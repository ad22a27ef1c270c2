"""Angle curves: the seed paper's normalised view of a trial (section IV.B), and a curve's
agreement with a reference curve, without drawing anything.

Moltedo & Sakka compare estimators across subjects on normalised axes: time 0 at the start
of the motion, 0.5 when the first target posture is reached and 1 at the end; angle 0 and 1
at the calibrated extreme postures' values (flexion: extended, flexed; internal rotation:
external, internal). :func:`normalise_curve` puts one trial on those axes and
:func:`mean_sd` summarises subjects. NumPy only: the batch summary computes the study's
curves with it and :func:`probskin.report.figures.plot_normalised` draws them.
:func:`agreement` compares a curve with a reference sampled at other times, such as OpenSim's
inverse kinematics: the offset between them, the RMSE before and after removing it, and the
correlation.

References
----------
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and knee
internal/external rotation (section IV.B, Figs. 2 and 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.errors import InputError

TURNS = ("extremum", "midpoint")


def normalise_curve(time_s, angle_deg, zero_deg: float, one_deg: float, n_points: int = 101,
                    turn: str = "extremum"):
    """A trial's angle in the seed's normalised view (section IV.B).

    Time is mapped piecewise linearly so that 0 is the trial's first frame, 0.5 the turning
    point and 1 its last frame; the angle so that ``zero_deg`` maps to 0
    and ``one_deg`` to 1 (the calibrated extreme postures' angles, e.g. extended and flexed
    flexion). The trial should span the motion only: cut it with ``MarkerTrial.window``
    first if the subject rests before or after.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,), s
    angle_deg : ndarray, shape (n_frames,), deg
        NaN at frames without an estimate (they stay gaps).
    zero_deg, one_deg : float
        The angles at normalised 0 and 1, deg.
    n_points : int
        Points of the common normalised time grid.
    turn : {"extremum", "midpoint"}
        The instant mapped to 0.5: the frame farthest from the starting posture (the paper's
        "first target configuration reached"), or the trial's mid-time (for prescribed,
        symmetric motions such as the simulator's).

    Returns
    -------
    u : ndarray, shape (n_points,)
        Normalised time, 0 to 1.
    y : ndarray, shape (n_points,)
        Normalised angle at ``u`` (NaN next to gaps).

    Raises
    ------
    InputError
        If the extremes are equal, there are fewer than three estimated frames, or the
        turning point is the first or last frame.
    """
    if turn not in TURNS:
        raise InputError(f"Expected turn to be one of {', '.join(TURNS)}, got {turn!r}.")
    t = np.asarray(time_s, float)
    a = np.asarray(angle_deg, float)
    if not np.isfinite(one_deg - zero_deg) or one_deg == zero_deg:
        raise InputError(f"Expected two different calibrated extremes, got {zero_deg} and {one_deg} deg.")
    ok = np.flatnonzero(np.isfinite(a))
    if ok.size < 3:
        raise InputError(f"Expected at least three estimated frames to normalise, got {ok.size}.")
    y = (a - zero_deg) / (one_deg - zero_deg)
    start, end = ok[0], ok[-1]
    t0, t1 = t[0], t[-1]
    tk = t[ok[np.argmax(np.abs(y[ok] - y[start]))]] if turn == "extremum" else 0.5 * (t0 + t1)
    if not t0 < tk < t1:
        raise InputError(
            "Expected a turning point inside the trial, got the angle moving one way only; "
            "the normalised view needs a there-and-back motion (e.g. flexed, extended, flexed)."
        )
    u_frames = np.interp(t, [t0, tk, t1], [0.0, 0.5, 1.0])
    sl = slice(start, end + 1)
    u = np.linspace(0.0, 1.0, n_points)
    # NaN before the first and after the last estimated frame, and next to interior gaps
    return u, np.interp(u, u_frames[sl], y[sl], left=np.nan, right=np.nan)


def mean_sd(curves: np.ndarray):
    """Mean and SD (ddof 1) over subjects (rows), ignoring NaN, without empty-slice warnings.

    Parameters
    ----------
    curves : ndarray, shape (n_subjects, n_points)

    Returns
    -------
    mean, sd : ndarray, shape (n_points,)
        NaN where no subject (mean) or fewer than two (SD) have a value.
    """
    finite = np.isfinite(curves)
    n = finite.sum(axis=0)
    total = np.where(finite, curves, 0.0).sum(axis=0)
    mean = np.divide(total, n, out=np.full(curves.shape[1], np.nan), where=n > 0)
    sq = np.where(finite, (curves - mean) ** 2, 0.0).sum(axis=0)
    sd = np.sqrt(np.divide(sq, n - 1, out=np.full(curves.shape[1], np.nan), where=n > 1))
    return mean, sd


@dataclass(frozen=True)
class Agreement:
    """How a curve agrees with a reference curve, at the reference's samples (degrees).

    Attributes
    ----------
    n : int
        Reference samples compared: those inside the curve's estimated time span.
    offset_deg : float
        Mean of curve − reference.
    rmse_deg : float
        RMSE of curve − reference.
    centred_rmse_deg : float
        RMSE once the offset is removed: the shapes' disagreement.
    r : float
        Pearson correlation.
    """

    n: int
    offset_deg: float
    rmse_deg: float
    centred_rmse_deg: float
    r: float


def agreement(time_s, angle_deg, reference_time_s, reference_deg) -> Agreement:
    """A curve against a reference curve sampled at other times (e.g. OpenSim's IK).

    The curve is interpolated linearly onto the reference's times; frames without an estimate
    (NaN) are left out, and so are reference samples outside the span of estimated frames.

    Parameters
    ----------
    time_s : ndarray, shape (n_frames,), s
    angle_deg : ndarray, shape (n_frames,), deg
        NaN at frames without an estimate.
    reference_time_s : ndarray, shape (n_samples,), s
    reference_deg : ndarray, shape (n_samples,), deg

    Returns
    -------
    Agreement

    Raises
    ------
    InputError
        If a curve's times and angles are not 1-D arrays of one length (all three angles of a
        result, say), or its times do not increase, or fewer than three reference samples
        fall inside the curve's estimated span.
    """
    t, a = np.asarray(time_s, float), np.asarray(angle_deg, float)
    t_ref, ref = np.asarray(reference_time_s, float), np.asarray(reference_deg, float)
    for what, times, values in (("the curve", t, a), ("the reference", t_ref, ref)):
        if times.ndim != 1 or values.shape != times.shape:
            raise InputError(
                f"Expected the times and angles of {what} as two 1-D arrays of one length, got shapes "
                f"{times.shape} and {values.shape}; pass one angle, e.g. result.angles_deg[:, 0]."
            )
        known = times[np.isfinite(times)]
        if np.any(np.diff(known) <= 0):
            raise InputError(f"Expected the times of {what} to increase, got them out of order or repeated; "
                             "sort the samples by time.")
    ok = np.isfinite(t) & np.isfinite(a)
    if ok.any():
        inside = np.isfinite(t_ref) & np.isfinite(ref) & (t_ref >= t[ok].min()) & (t_ref <= t[ok].max())
    else:
        inside = np.zeros(t_ref.shape, bool)
    if inside.sum() < 3:
        raise InputError(
            f"Expected at least three reference samples inside the curve's estimated time span, got {inside.sum()}; "
            "check that the two curves cover the same trial and time base."
        )
    error = np.interp(t_ref[inside], t[ok], a[ok]) - ref[inside]
    offset = float(np.mean(error))
    return Agreement(
        int(inside.sum()), offset, float(np.sqrt(np.mean(error**2))), float(np.sqrt(np.mean((error - offset) ** 2))),
        float(np.corrcoef(error + ref[inside], ref[inside])[0, 1]),
    )


__all__ = ["Agreement", "agreement", "mean_sd", "normalise_curve"]
