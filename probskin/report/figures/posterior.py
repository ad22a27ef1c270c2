"""Figures of a posterior's per-frame diagnostics: convergence (R-hat, ESS, τ, acceptance) and
what each frame's band is made of. ArviZ's plots of one frame are in :mod:`probskin.report.mcmc`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.report.figures.style import _COLOURS, Panels, _diagnostics, _legend, _panels


def plot_diagnostics(diagnostics, title: str | None = None, ax=None) -> Panels:
    """Per-frame convergence of a posterior: R-hat, bulk and tail ESS, τ and acceptance.

    Parameters
    ----------
    diagnostics : PosteriorResult, the path of a sample folder, or Mapping
        A posterior (made or loaded), or its ``diagnostics``: a ``diagnostics.json``
        read (``per_frame``, ``thresholds``, ``failed_frames``).
    title : str, optional
    ax : sequence of 4 matplotlib Axes, optional
        Where to draw R-hat, ESS, τ and acceptance. Default: a new :class:`~probskin.report.figures.Figure`, the
        panels sharing their frame axis.

    Returns
    -------
    Panels
        The four Axes drawn on. Dashed lines are the thresholds a frame must pass for its band to be reported; red
        ticks mark the frames that failed.

    Raises
    ------
    InputError
        If no frame was sampled (no ``per_frame`` diagnostics), ``diagnostics`` is none of the
        above, or ``ax`` are not four Axes.
    """
    diagnostics = _diagnostics(diagnostics, "plot_diagnostics")
    per_frame = diagnostics.get("per_frame")
    if not per_frame:
        raise InputError("Expected per-frame diagnostics, got none; no frame of this trial was sampled.")
    frames = np.asarray(per_frame["frame"], float)
    thr = diagnostics.get("thresholds", {})
    failed = np.isin(frames, [f["frame"] for f in diagnostics.get("failed_frames", [])])
    axes = _panels(ax, 4, "plot_diagnostics", "R-hat, ESS, τ, acceptance", figsize=(10, 9), sharex=True)
    for angle, colour in zip(cv.ANGLE_NAMES, _COLOURS):
        axes[0].plot(frames, per_frame[f"rhat_{angle}"], color=colour, lw=1.0, label=angle)
        axes[1].plot(frames, per_frame[f"ess_bulk_{angle}"], color=colour, lw=1.0)
        axes[1].plot(frames, per_frame[f"ess_tail_{angle}"], color=colour, lw=1.0, ls=":")
    axes[2].plot(frames, per_frame["tau_steps"], color="tab:gray", lw=1.0)
    axes[3].plot(frames, per_frame["acceptance"], color="tab:gray", lw=1.0)
    for ax, key in ((axes[0], "max_rhat"), (axes[1], "min_ess_bulk"), (axes[1], "min_ess_tail"),
                    (axes[3], "min_acceptance")):
        if key in thr:
            ax.axhline(thr[key], color="black", lw=0.8, ls="--")
    axes[0].set_ylabel("R-hat")
    axes[1].plot([], [], color="tab:gray", lw=1.0, label="bulk ESS")
    axes[1].plot([], [], color="tab:gray", lw=1.0, ls=":", label="tail ESS")
    axes[1].set_ylabel("effective sample size")
    axes[2].set_ylabel("τ (steps)")
    axes[3].set_ylabel("acceptance")
    for ax in axes:
        ax.grid(alpha=0.3)
        if failed.any():
            ax.plot(frames[failed], np.zeros(failed.sum()), "|", color="tab:red", ms=10,
                    transform=ax.get_xaxis_transform(), label="failed frame")
    _legend(axes.figure, axes, title, ncols=6)
    axes[-1].set_xlabel("frame")
    return axes


#: Colours of the band's parts (``diagnostics.json`` ``per_frame`` ``band_sd_<part>_<angle>``).
PART_COLOURS = {"markers": "tab:gray", "landmarks": "tab:purple", "shape": "tab:green"}


def band_parts(diagnostics: Mapping) -> list[str]:
    """The band's parts whose per-frame SDs ``diagnostics`` holds (``per_frame``
    ``band_sd_<part>_<angle>``), in :data:`PART_COLOURS` order; empty for none."""
    per_frame = diagnostics.get("per_frame") or {}
    return [p for p in PART_COLOURS if f"band_sd_{p}_{cv.ANGLE_NAMES[0]}" in per_frame]


def plot_band_parts(diagnostics, title: str | None = None, ax=None) -> Panels:
    """What each frame's band is made of: the SD of each of its parts, per knee angle.

    Parameters
    ----------
    diagnostics : PosteriorResult, the path of a sample folder, or Mapping
        A posterior (made or loaded), or its ``diagnostics``: a ``diagnostics.json``
        read (``per_frame`` with ``band_sd_<part>_<angle>``, deg).
    title : str, optional
    ax : sequence of 3 matplotlib Axes, optional
        Where to draw flexion, adduction and internal rotation. Default: a new :class:`~probskin.report.figures.Figure`,
        the panels sharing their frame axis.

    Returns
    -------
    Panels
        The three Axes drawn on, one per angle: each part's SD (markers, landmark error, shape discrepancy) and the
        root sum of their squares, deg, against the frame. The shape part grows away from the
        calibrated postures; the landmark part is a trial's shared offset.

    Raises
    ------
    InputError
        If the diagnostics hold no per-frame band parts (no frame sampled, or an older result),
        ``diagnostics`` is none of the above, or ``ax`` are not three Axes.
    """
    diagnostics = _diagnostics(diagnostics, "plot_band_parts")
    parts = band_parts(diagnostics)
    if not parts:
        raise InputError("Expected per-frame band parts in the diagnostics, got none; no frame was sampled, or the "
                         "result predates them: sample the trial again.")
    per_frame = diagnostics["per_frame"]
    frames = np.asarray(per_frame["frame"], float)
    axes = _panels(ax, 3, "plot_band_parts", "flexion, adduction, internal rotation", figsize=(10, 7), sharex=True)
    for ax, angle in zip(axes, cv.ANGLE_NAMES):
        sds = {p: np.asarray(per_frame[f"band_sd_{p}_{angle}"], float) for p in parts}
        ax.plot(frames, np.sqrt(sum(v**2 for v in sds.values())), color="black", lw=1.2, label="all parts")
        for part, sd in sds.items():
            ax.plot(frames, sd, color=PART_COLOURS[part], lw=1.0, label=part)
        ax.set_ylabel(f"{angle.replace('_', ' ')}\nSD (deg)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    _legend(axes.figure, axes, title, ncols=4)
    axes[-1].set_xlabel("frame")
    return axes


__all__ = ["PART_COLOURS", "band_parts", "plot_band_parts", "plot_diagnostics"]
