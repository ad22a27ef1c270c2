"""The figure of a comparison of candidates: ELPD ± SE and their posterior median angles.

References
----------
Vehtari A, Gelman A, Gabry J (2017). Practical Bayesian model evaluation using leave-one-out
cross-validation and WAIC. Stat Comput 27:1413-1432.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.report.figures.style import (ANGLE_LABELS, SHAPE_METHODS, TRUTH_STYLE, Figure, Panels, _colours, _panels,
                                           _result_with, _text, _truth)
from probskin.report.text import compare_band_note


def candidate_colours(table: Sequence[Mapping]) -> dict[str, str]:
    """Colours of comparison candidates: each takes its shape model's method colour.

    A candidate of one posture is Lu's rigid model, two are the proposed linear model and
    four the bilinear one (:data:`SHAPE_METHODS`); a second candidate of the same shape
    takes another colour.

    Parameters
    ----------
    table : sequence of Mapping
        Comparison rows with ``candidate`` and ``postures``.

    Returns
    -------
    dict of str to str
        Candidate name -> matplotlib colour.
    """
    shapes = {1: "rigid", 2: "linear", 4: "bilinear"}
    labels = [SHAPE_METHODS.get(shapes.get(len(row.get("postures", ()))), row["candidate"]) for row in table]
    return dict(zip((row["candidate"] for row in table), _colours(labels)))


def plot_compare(result, title: str | None = None, truth=None, ax=None) -> Panels:
    """ELPD ± SE per candidate, and the candidates' posterior median angles over time.

    Parameters
    ----------
    result : CompareResult, or the path of a compare folder
        Its ``table`` (best first) and ``angle_columns()`` (``compare_angles.csv``; also a
        ``CompareResult`` loaded from a folder).
    title : str, optional
    truth : path or Mapping[str, array_like], optional
        The trial's true angles, drawn in the right panels as in :func:`plot_angles`.
    ax : sequence of 4 matplotlib Axes, optional
        Where to draw the ELPD, then flexion, adduction and internal rotation; the title and
        the note on the bands go on the figure that holds them. Default: a new
        :class:`~probskin.report.figures.Figure`, the ELPD left of the three angles.

    Returns
    -------
    Panels
        The four Axes drawn on. Left: each candidate's ELPD with its standard error (black) and, for the others, the
        difference to the best with its standard error ``dse`` (grey, drawn from the best's
        ELPD), both in the legend; numbers are written beside the points because on a trial's
        scale the bars are often narrower than the markers. Right: the three angles, each
        candidate's posterior median with its credible band (when ``result`` has
        ``posteriors``), coloured by the candidate's shape model (:func:`candidate_colours`),
        and the truth if given. Below, with the posteriors, each candidate's band SD of
        internal rotation by part: why the best-scoring model need not have the narrowest band.

    Raises
    ------
    InputError
        If ``result`` is not a comparison, ``truth`` lacks an angle or a frame of it, or
        ``ax`` are not four Axes.
    """
    result = _result_with(result, "angle_columns", "a CompareResult or compare folder", "plot_compare")
    cols = result.angle_columns()
    true = _truth(truth, cols["frame"])
    table = list(result.table)
    names = [row["candidate"] for row in table]
    new = ax is None
    if new:
        fig = Figure(figsize=(12, 6.5), layout="constrained")
        grid = fig.add_gridspec(3, 2, width_ratios=(1, 1.6))
        ax = [fig.add_subplot(grid[:, 0]), *(fig.add_subplot(grid[i, 1]) for i in range(3))]
    axes = _panels(ax, 4, "plot_compare", "ELPD, flexion, adduction, internal rotation")
    ax = axes[0]
    best = table[0]["elpd"]
    y = -np.arange(len(table), dtype=float)
    for k, (yi, row) in enumerate(zip(y, table)):
        ax.errorbar(row["elpd"], yi, xerr=row["se"], fmt="o", color="black", capsize=4,
                    label="ELPD ± SE" if k == 0 else None)
        text = f"{row['elpd']:.0f} ± {row['se']:.0f}"
        if row["candidate"] != names[0]:
            ax.errorbar(best + row["elpd_diff"], yi - 0.25, xerr=row["dse"], fmt="^", color="tab:gray", capsize=4,
                        label="best's ELPD + Δ ± dse\n(the difference, paired)" if k == 1 else None)
            text += f"\nΔ {row['elpd_diff']:.0f} ± {row['dse']:.0f}"
        if row.get("n_refit"):
            text += f"\n{row['n_refit']} refitted"
        if row.get("n_high_khat"):
            text += f"\n{row['n_high_khat']} obs. with k̂ > 0.7"
        ax.annotate(text, (row["elpd"], yi), xytext=(8, 6), textcoords="offset points", fontsize=8)
    ax.axvline(best, color="black", lw=0.6, ls="--")
    ax.set_yticks(y, [_text(n) for n in names])
    ax.set_ylim(y[-1] - 0.8, 0.8)
    lo = min(row["elpd"] - row["se"] for row in table)
    ax.set_xlim(lo - 0.15 * (best - lo + 1), best + 0.6 * (best - lo + 1))
    ax.set_xlabel("ELPD (leave-one-out; higher is better)")
    ax.set_title("ELPD ± SE; Δ to the best ± dse", fontsize=10)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8, loc="lower right")
    t = np.asarray(cols["time"], float)
    colours = candidate_colours(table)
    posteriors = getattr(result, "posteriors", {})
    for i, (a, angle) in enumerate(zip(axes[1:], cv.ANGLE_NAMES)):
        for name in names:
            if name in posteriors:
                band = posteriors[name].columns()
                a.fill_between(np.asarray(band["time"], float), band[f"{angle}_lower"], band[f"{angle}_upper"],
                               color=colours[name], alpha=0.25, lw=0)
            a.plot(t, cols[f"{name}_{angle}"], color=colours[name], lw=1.3, label=_text(name))
        if true is not None:
            a.plot(t, true[angle], **TRUTH_STYLE)
        a.set_ylabel(ANGLE_LABELS[angle], fontsize=8)
        a.grid(alpha=0.3)
        if new and i < 2:  # the three share the time of the lowest
            a.tick_params(labelbottom=False)
    ci = next((p.ci for p in posteriors.values()), None)
    axes[1].legend(fontsize=8, title_fontsize=8, title="posterior median" + (f", {ci:.0%} band" if ci else ""))
    axes[-1].set_xlabel("time (s)")
    note = compare_band_note({name: posteriors[name].diagnostics for name in names if name in posteriors})
    if note:  # why the best-scoring candidate need not have the narrowest band
        axes.figure.supxlabel(textwrap.fill(_text(note), 170), fontsize=8, color="0.3")
    if title:
        axes.figure.suptitle(_text(title))
    return axes


__all__ = ["candidate_colours", "plot_compare"]
