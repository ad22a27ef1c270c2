"""Figures of one trial's angles: the three knee angles over time with their bands, MAP and
baselines; an estimate's residuals; a posterior's angles over its normalised gait cycles.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.report.figures.style import (_BASELINE_STYLES, _COLOURS, ANGLE_LABELS, METHOD_COLOURS, TRUTH_STYLE,
                                           Panels, _colours, _legend, _panels, _result_with, _text, _truth)


def plot_angles(result, baselines: Mapping[str, object] | None = None, label: str | None = None,
                title: str | None = None, truth=None, ax=None) -> Panels:
    """The three knee angles over time; with the posterior median, band and MAP for a posterior.

    Parameters
    ----------
    result : EstimateResult, PosteriorResult, or the path of an estimate or sample folder
        Anything whose ``columns()`` are an ``angles.csv`` (also a loaded ``EstimateResult`` or
        ``PosteriorResult``): a posterior's bands (``<angle>_lower``/``_upper``) are shaded and
        its MAP (``<angle>_map``) dashed.
    baselines : Mapping[str, result or path], optional
        Other estimates of the same trial (e.g. ``{"local": …, "lu": "out/lu"}``), drawn as
        lines. Each is coloured by its method (:func:`method_colour`) when its name starts
        with one.
    label : str, optional
        Legend entry of ``result``'s curve (default "posterior median" or "estimate").
    title : str, optional
    truth : path or Mapping[str, array_like], optional
        The true angles of the trial, drawn at ``result``'s time as a thin solid black line
        labelled "truth" (:data:`TRUTH_STYLE`): a simulator's ``truth_<trial>.csv`` (its path
        or its columns, read with :func:`probskin.storage.tables.read_csv`), or a mapping of each
        angle name to its values in degrees, with a ``frame`` column or one value per frame of
        ``result`` (:func:`probskin.report.truth.truth_at`).
    ax : sequence of 3 matplotlib Axes, optional
        Where to draw flexion, adduction and internal rotation; the legend and title go on the
        figure that holds them (``axes[0].figure``). Default: a new :class:`~probskin.report.figures.Figure`, the
        panels sharing their time axis.

    Returns
    -------
    Panels
        The three Axes drawn on; ``.figure`` is the figure that holds them.

    Raises
    ------
    InputError
        If ``result`` or a baseline is neither such a result nor such a folder (a comparison,
        say), ``truth`` lacks an angle or a frame of ``result``, or ``ax`` are not three Axes.
        Every ``plot_*`` function refuses likewise what it cannot draw (a posterior's
        residuals), and reads a folder's path with :func:`probskin.results.load_result`.
    """
    kinds = "a result or result folder (estimate or sample)"
    result = _result_with(result, "columns", kinds, "plot_angles")
    cols = result.columns()
    baselines = {name: _result_with(other, "columns", kinds, "plot_angles")
                 for name, other in (baselines or {}).items()}
    t = np.asarray(cols["time"], float)
    true = _truth(truth, cols["frame"])
    banded = f"{cv.ANGLE_NAMES[0]}_lower" in cols
    ci = getattr(result, "ci", None)
    label = label or ("posterior median" if banded else "estimate")
    colour, *others = _colours([label, *baselines])
    axes = _panels(ax, 3, "plot_angles", "flexion, adduction, internal rotation", figsize=(10, 7.5), sharex=True)
    for ax, angle in zip(axes, cv.ANGLE_NAMES):
        if banded:
            band = f"{ci:.0%} credible band" if ci is not None else "credible band"
            ax.fill_between(t, cols[f"{angle}_lower"], cols[f"{angle}_upper"], color=colour, alpha=0.3,
                            lw=0, label=band)
        ax.plot(t, cols[angle], color=colour, lw=1.6, label=_text(label))
        if f"{angle}_map" in cols:
            ax.plot(t, cols[f"{angle}_map"], color="black", lw=1.0, ls="--", label="MAP (deterministic fit)")
        for i, ((name, other), other_colour) in enumerate(zip(baselines.items(), others)):
            other_cols = other.columns()
            ax.plot(other_cols["time"], other_cols[angle], color=other_colour, lw=1.2,
                    ls=_BASELINE_STYLES[i % len(_BASELINE_STYLES)], label=_text(name))
        if true is not None:
            ax.plot(t, true[angle], **TRUTH_STYLE)
        ax.set_ylabel(ANGLE_LABELS[angle])
        ax.grid(alpha=0.3)
    _legend(axes.figure, axes, title)
    axes[-1].set_xlabel("time (s)")
    return axes


def _failed_frames(status) -> np.ndarray:
    status = np.asarray(status, dtype=str)
    return np.array([not (s.startswith("converged") or s == "ok") for s in status], bool)


def plot_residuals(result, title: str | None = None, ax=None) -> Panels:
    """Per-segment marker residuals, the knee-centre mismatch and λ of an estimate, per frame.

    Parameters
    ----------
    result : EstimateResult, or the path of an estimate folder
        Anything whose ``residual_columns()`` are a ``residuals.csv`` (also a loaded ``EstimateResult``).
    title : str, optional
    ax : sequence of matplotlib Axes, optional
        Where to draw: two (residuals, knee mismatch), or three with λ when ``result``'s shape
        interpolates (it has ``lambda_*`` columns). Default: a new :class:`~probskin.report.figures.Figure`, the panels
        sharing their time axis.

    Returns
    -------
    Panels
        The Axes drawn on: thigh and shank RMS residual (mm); knee mismatch (mm); λ when the
        shape interpolates. Frames whose status is not converged are ticked in red.

    Raises
    ------
    InputError
        If ``result`` is not an estimate (nor its folder), or ``ax`` are not as many Axes as
        the panels.
    """
    cols = _result_with(result, "residual_columns", "an EstimateResult or estimate folder",
                        "plot_residuals").residual_columns()
    t = np.asarray(cols["time"], float)
    lam = [k for k in cols if k.startswith("lambda_")]
    axes = _panels(ax, 2 + bool(lam), "plot_residuals", "marker residuals, knee mismatch" + (", λ" if lam else ""),
                   figsize=(10, 2.4 * (2 + bool(lam)) + 0.6), sharex=True)
    for seg, colour in zip(cv.SEGMENTS, _COLOURS):
        axes[0].plot(t, cols[f"{seg}_rms_mm"], color=colour, lw=1.2, label=seg)
    axes[0].set_ylabel("marker RMS residual (mm)")
    axes[1].plot(t, cols["knee_mismatch_mm"], color="tab:gray", lw=1.2)
    axes[1].set_ylabel("knee-centre mismatch (mm)")
    if lam:
        for k, colour in zip(lam, _COLOURS[2:]):
            axes[2].plot(t, cols[k], color=colour, lw=1.2, label=f"λ ({k.removeprefix('lambda_')})")
        axes[2].axhline(0, color="black", lw=0.6)
        axes[2].axhline(1, color="black", lw=0.6)
        axes[2].set_ylabel("interpolation weight λ")
    failed = _failed_frames(cols["status"])
    for ax in axes:
        ax.grid(alpha=0.3)
        if failed.any():
            ax.plot(t[failed], np.zeros(failed.sum()), "|", color="tab:red", ms=10, transform=ax.get_xaxis_transform(),
                    label="not converged")
    _legend(axes.figure, axes, title)
    axes[-1].set_xlabel("time (s)")
    return axes


def plot_cycles(curves, title: str | None = None, ax=None) -> Panels:
    """The knee angles over a normalised cycle: the mean cycle with both bands, the cycles behind it.

    Parameters
    ----------
    curves : CycleCurves, a PosteriorResult loaded from a folder with ``cycles_long.csv``, or the path of such a folder
        :func:`probskin.quantities.curves.cycle_curves` of a posterior's draws.
    title : str, optional
    ax : sequence of 3 matplotlib Axes, optional
        Where to draw flexion, adduction and internal rotation. Default: a new :class:`~probskin.report.figures.Figure`,
        the panels side by side sharing their % axis.

    Returns
    -------
    Panels
        The three Axes drawn on: per angle a panel over % of the cycle: the mean cycle's posterior median (solid), its
        absolute band (light) and within-session band (darker), each cycle's median (thin,
        grey), and the mean foot off (dashed) when the cycles are gait cycles.

    Raises
    ------
    InputError
        If ``curves`` is none of those, a folder without ``cycles_long.csv``, or ``ax`` are
        not three Axes.
    """
    if not hasattr(curves, "quantiles"):
        folder = _result_with(curves, "cycle_curves", "cycle curves or a sample folder", "plot_cycles")
        curves = folder.cycle_curves
        if curves is None:
            raise InputError(f"Expected a sample folder with cycles_long.csv for plot_cycles, got {folder.path} "
                             "without it; sample it again to write the cycle curves.")
    mean = curves.mean
    gait = curves.labels[0] != "trial"
    colour = METHOD_COLOURS["posterior"]
    med, lo, hi = curves.band("absolute")
    _, s_lo, s_hi = curves.band("session")
    x = curves.percent
    ci = f"{curves.ci:.0%} " if np.isfinite(curves.ci) else ""
    n_cycles = mean if gait else 0
    axes = _panels(ax, 3, "plot_cycles", "flexion, adduction, internal rotation", figsize=(12, 3.9), nrows=1,
                   ncols=3, sharex=True)
    if not np.isfinite(med[mean]).any():  # no cycle with draws at every frame: say so, not empty axes
        for ax, angle in zip(axes, cv.ANGLE_NAMES):
            ax.text(0.5, 0.5, "no cycle has bands\nat every frame\n(quantities.csv says why)", ha="center",
                    va="center", transform=ax.transAxes, color="tab:gray")
            ax.set_title(ANGLE_LABELS[angle].replace(" (deg)", ""))
            ax.set_xlabel("% gait cycle" if gait else "% of the trial")
            ax.set_xlim(0, 100)
            ax.set_yticks([])
        if title:
            axes.figure.suptitle(_text(title))
        return axes
    for j, (ax, angle) in enumerate(zip(axes, cv.ANGLE_NAMES)):
        for k in range(mean if gait else 0):
            ax.plot(x, med[k, :, j], color="tab:gray", lw=0.7, alpha=0.6,
                    label=f"each cycle's median ({n_cycles})" if k == 0 else None)
        ax.fill_between(x, lo[mean, :, j], hi[mean, :, j], color=colour, alpha=0.18, lw=0,
                        label=f"{ci}absolute band")
        ax.fill_between(x, s_lo[mean, :, j], s_hi[mean, :, j], color=colour, alpha=0.4, lw=0,
                        label=f"{ci}within-session band")
        ax.plot(x, med[mean, :, j], color=colour, lw=1.8, label="mean cycle, posterior median" if gait else
                "posterior median")
        off = curves.foot_off_percent[mean]
        if np.isfinite(off):
            ax.axvline(off, color="black", lw=0.8, ls="--", label=f"foot off ({off:.0f} %)")
        ax.set_title(ANGLE_LABELS[angle].replace(" (deg)", ""))
        ax.set_xlabel("% gait cycle" if gait else "% of the trial")
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("angle (deg)")
    _legend(axes.figure, axes, title, ncols=5)
    return axes


__all__ = ["plot_angles", "plot_cycles", "plot_residuals"]
