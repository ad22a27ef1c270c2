"""Figures across subjects: the seed paper's normalised view, a study's key values as a forest
plot and a study's normalised curves.

References
----------
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and knee
internal/external rotation (section IV.B, Figs. 2 and 3: the normalised view).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.normalised import mean_sd, normalise_curve
from probskin.report.figures.style import (_COLOURS, EXTREME_NAMES, Figure, Panels, _legend, _panels, _result_with,
                                           _text, method_colour)


def plot_normalised(methods: Mapping[str, Sequence[object]], extremes: Sequence[tuple[float, float]],
                    angle: str = "flexion", n_points: int = 101, title: str | None = None, ax=None) -> Panels:
    """The seed's Fig. 2/3 view across subjects: one panel per method.

    Parameters
    ----------
    methods : Mapping[str, sequence of result or path]
        Method name -> one result per subject (anything with ``columns()``, e.g. estimates or
        posteriors of each subject's flexion trial, or their folders), in the order of
        ``extremes``.
    extremes : sequence of (float, float)
        Per subject, ``angle`` at the calibrated postures that map to 0 and 1, deg (flexion:
        extended, flexed; internal rotation: external, internal).
    angle : {"flexion", "adduction", "internal_rotation"}
    n_points : int
        Points of the normalised time grid.
    title : str, optional
    ax : sequence of matplotlib Axes, optional
        Where to draw, one per method in the order of ``methods``. Default: a new
        :class:`~probskin.report.figures.Figure`, the panels side by side sharing their angle axis.

    Returns
    -------
    Panels
        The Axes drawn on, one per method. Dotted lines: each subject; solid line with circles: the mean; thin solid lines:
        mean ± SD (with two or more subjects). Horizontal lines at 0 and 1 are the calibrated
        extremes; an estimator free of the artefact's offset reaches them at the ends and the
        turning point.

    Raises
    ------
    InputError
        If a method has not one result per subject, a result is neither an estimate nor a
        posterior (nor their folder), ``ax`` are not one Axes per method, or see
        :func:`probskin.normalised.normalise_curve`.
    """
    if angle not in cv.ANGLE_NAMES:
        raise InputError(f"Expected angle to be one of {', '.join(cv.ANGLE_NAMES)}, got {angle!r}.")
    extremes = list(extremes)
    axes = _panels(ax, len(methods), "plot_normalised", "one per method", figsize=(5.2 * len(methods), 4.6), nrows=1,
                   ncols=len(methods), sharey=True)
    low, high = EXTREME_NAMES.get(angle, ("extreme 0", "extreme 1"))
    for ax, (name, results) in zip(axes, methods.items()):
        results = list(results)
        if len(results) != len(extremes):
            raise InputError(f"Expected one result per subject ({len(extremes)}) for {name!r}, got {len(results)}.")
        curves = []
        for result, (zero, one) in zip(results, extremes):
            cols = _result_with(result, "columns", "estimates or posteriors, or their folders",
                                "plot_normalised").columns()
            u, y = normalise_curve(cols["time"], cols[angle], zero, one, n_points)
            curves.append(y)
            ax.plot(u, y, color="tab:gray", lw=0.8, ls=":")
        mean, sd = mean_sd(np.array(curves))
        colour = method_colour(name) or "tab:blue"
        ax.plot(u, mean, color=colour, lw=1.8, marker="o", ms=4, markevery=max(n_points // 10, 1),
                label=f"mean of {len(curves)}")
        if len(curves) > 1:
            ax.plot(u, mean + sd, color=colour, lw=0.9, label="mean ± SD")
            ax.plot(u, mean - sd, color=colour, lw=0.9)
        for level in (0.0, 1.0):
            ax.axhline(level, color="black", lw=0.6, ls="--")
        ax.set_xticks([0, 0.5, 1], ["0\nstart", "0.5\nturning point", "1\nend"])
        ax.set_title(_text(name))
        ax.set_xlabel("normalised time")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[0].set_ylabel(f"normalised {angle.replace('_', ' ')} (0 = {low}, 1 = {high})")
    if title:
        axes.figure.suptitle(_text(title))
    return axes


#: Key values drawn by default in the forest plot of a study, in panel order (those present).
FOREST_QUANTITIES = ("peak_flexion_swing", "peak_flexion_stance", "rom_flexion", "rom_adduction",
                     "rom_internal_rotation")


def plot_key_values_forest(study, quantities: Sequence[str] = FOREST_QUANTITIES, ax=None) -> Panels:
    """Key values across a study's subjects: one row per sample unit, its median and interval.

    Parameters
    ----------
    study : BatchResult, or the path of a folder written by ``batch``
        Its ``key_values`` (``key_values.csv`` columns: unit, subject, trial, model, quantity,
        median, lower, upper, quantity_unit, …), the ``mean`` row of each unit's ``quantities.csv``.
    quantities : sequence of str
        The panels, those of them the table has (default :data:`FOREST_QUANTITIES`).
    ax : sequence of matplotlib Axes, optional
        Where to draw, one per panel (each of ``quantities`` the table has, in that order).
        Default: a new :class:`~probskin.report.figures.Figure`, the panels side by side sharing the units' rows.

    Returns
    -------
    Panels
        The Axes drawn on: small multiples, one per key value, a dot at each unit's posterior median and a line
        over its credible interval, the units in the table's order from the top.

    Raises
    ------
    InputError
        If ``study`` is neither a batch folder nor its path, no unit has one of ``quantities``,
        or ``ax`` are not one Axes per panel.
    """
    study = _result_with(study, "key_values", "a batch folder", "plot_key_values_forest")
    table = study.key_values
    names = np.asarray(table.get("quantity", ()), dtype=str)
    panels = [q for q in quantities if q in set(names)]
    if not panels:
        raise InputError(f"Expected key values {', '.join(quantities)} in the key_values.csv of {study.path}, got "
                         "none; the study has no sample units with quantities.csv.")
    units = list(dict.fromkeys(np.asarray(table["unit"], dtype=str)[np.isin(names, panels)]))
    ci = study.study.get("ci")
    shared = ax is None
    axes = _panels(ax, len(panels), "plot_key_values_forest", ", ".join(panels),
                   figsize=(2.9 * len(panels) + 2.6, 1.0 + 0.32 * len(units)), nrows=1, ncols=len(panels), sharey=True)
    y = np.arange(len(units))[::-1]
    trials = np.asarray(table.get("trial", [""] * len(names)), dtype=str)
    colours = dict(zip(dict.fromkeys(trials), _COLOURS * len(trials)))  # one colour per trial
    for ax, quantity in zip(axes, panels):
        for i, unit in enumerate(units):
            row = np.flatnonzero((names == quantity) & (np.asarray(table["unit"], dtype=str) == unit))
            if not row.size:
                continue
            m, lo, hi = (float(np.asarray(table[k], float)[row[0]]) for k in ("median", "lower", "upper"))
            colour = colours[trials[row[0]]]
            ax.plot([lo, hi], [y[i], y[i]], color=colour, lw=1.6, label=_text(trials[row[0]]) or None)
            ax.plot(m, y[i], "o", color=colour, ms=4.5)
        unit_of = np.asarray(table["quantity_unit"], dtype=str)[names == quantity][0]
        ax.set_title(_text(quantity.replace("_", " ")), fontsize=10)
        ax.set_xlabel(_text(unit_of))
        ax.grid(alpha=0.3, axis="x")
    for k, ax in enumerate(axes if not shared else axes[:1]):  # shared rows take their ticks from the first
        ax.set_yticks(y, [_text(u) for u in units] if k == 0 else [""] * len(y), fontsize=8)
        ax.set_ylim(-0.7, len(units) - 0.3)
    mass = f"{float(ci):.0%} " if isinstance(ci, (int, float)) else ""
    title = f"key values per unit: posterior median and {mass}credible interval of the mean cycle"
    if len(colours) > 1:
        _legend(axes.figure, axes, title, ncols=6)
    else:
        axes.figure.suptitle(_text(title), fontsize=11)
    return axes


#: Panels per row of :func:`plot_study_curves` (more wrap to the next row).
STUDY_COLUMNS = 3


def plot_study_curves(study, curve: str, trial: str, ax=None) -> Panels:
    """A study's normalised curves of one trial (the seed's Fig. 2/3 view from ``batch``).

    Parameters
    ----------
    study : BatchResult, or the path of a folder written by ``batch``
        Its ``curves`` (``curves.csv`` columns: curve, trial, model, method, angle, time,
        mean, sd, n) and ``curves_subjects`` (``curves_subjects.csv`` columns: curve, trial,
        model, method, angle, subject, time, value; may be empty).
    curve, trial : str
        Which curve and trial to draw: one panel per (method, model).
    ax : sequence of matplotlib Axes, optional
        Where to draw, one per (method, model) of the curve and trial, in the order of
        ``curves.csv`` (one if it has none). Default: a new :class:`~probskin.report.figures.Figure`, a grid of at
        most :data:`STUDY_COLUMNS` panels a row sharing their axes.

    Returns
    -------
    Panels
        The Axes drawn on, one per (method, model). Dotted: each
        subject; solid with circles: the mean; thin: mean ± SD; dashed: the calibrated
        extremes 0 and 1.

    Raises
    ------
    InputError
        If ``study`` is neither a batch folder nor its path, or ``ax`` are not one Axes per
        (method, model).
    """
    study = _result_with(study, "curves_subjects", "a batch folder", "plot_study_curves")
    curves, subjects = study.curves, study.curves_subjects
    pick = (np.asarray(curves["curve"]) == curve) & (np.asarray(curves["trial"]) == trial)
    combos = list(dict.fromkeys(zip(np.asarray(curves["method"])[pick], np.asarray(curves["model"])[pick])))
    n_cols = min(max(len(combos), 1), STUDY_COLUMNS)  # a grid, not a strip too wide to read
    n_rows = -(-max(len(combos), 1) // n_cols)
    grid = None
    if ax is None:
        fig = Figure(figsize=(4.6 * n_cols, 3.7 * n_rows + 0.4), layout="constrained")
        grid = fig.subplots(n_rows, n_cols, sharex=True, sharey=True, squeeze=False)
        for extra in grid.ravel()[max(len(combos), 1):]:  # the last row's empty places
            extra.set_visible(False)
        ax = grid.ravel()[:max(len(combos), 1)]
    axes = _panels(ax, max(len(combos), 1), "plot_study_curves", "one per method and model")
    angle = str(np.asarray(curves["angle"])[pick][0]) if pick.any() else ""
    for ax, (method, model) in zip(axes, combos):
        sel = pick & (np.asarray(curves["method"]) == method) & (np.asarray(curves["model"]) == model)
        u, mean, sd = (np.asarray(curves[k], float)[sel] for k in ("time", "mean", "sd"))
        if subjects:
            s_sel = ((np.asarray(subjects["curve"]) == curve) & (np.asarray(subjects["trial"]) == trial)
                     & (np.asarray(subjects["method"]) == method) & (np.asarray(subjects["model"]) == model))
            for subject in dict.fromkeys(np.asarray(subjects["subject"])[s_sel]):
                one = s_sel & (np.asarray(subjects["subject"]) == subject)
                ax.plot(np.asarray(subjects["time"], float)[one], np.asarray(subjects["value"], float)[one],
                        color="tab:gray", lw=0.8, ls=":")
        n = int(np.nanmax(np.asarray(curves["n"], float)[sel])) if sel.any() else 0
        colour = method_colour(method) or "tab:blue"
        ax.plot(u, mean, color=colour, lw=1.8, marker="o", ms=4, markevery=10, label=f"mean of {n}")
        ax.plot(u, mean + sd, color=colour, lw=0.9, label="mean ± SD")
        ax.plot(u, mean - sd, color=colour, lw=0.9)
        for level in (0.0, 1.0):
            ax.axhline(level, color="black", lw=0.6, ls="--")
        ax.set_xticks([0, 0.5, 1], ["0\nstart", "0.5\nturning point", "1\nend"])
        ax.set_title(_text(f"{method} ({model})"))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    if grid is None:  # the caller's own axes: each labelled
        lowest, left = axes, axes
    else:  # the lowest panel of each column shows its time axis, the first of each row its angle
        lowest = [grid[max(i for i in range(n_rows) if grid[i, j].get_visible()), j] for j in range(n_cols)]
        left = grid[:, 0]
    for ax in lowest:
        ax.tick_params(labelbottom=True)
        ax.set_xlabel("normalised time")
    for ax in left:
        ax.set_ylabel(f"normalised {angle.replace('_', ' ')}")
    axes.figure.suptitle(_text(f"{curve}: {trial}"))
    return axes


__all__ = ["FOREST_QUANTITIES", "STUDY_COLUMNS", "plot_key_values_forest", "plot_normalised", "plot_study_curves"]
