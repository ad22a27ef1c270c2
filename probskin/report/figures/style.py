"""What every figure shares: the angles' labels, one colour per method, the :class:`Figure` that
Jupyter shows inline, the :class:`Panels` every figure function returns, the Axes it draws on
(``ax=`` or a new figure's), the legend above the panels, and how a figure takes its input (a
result in memory or the path of its folder, the truth of a simulated trial).
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence

import matplotlib.axes
import matplotlib.figure
import numpy as np

from probskin.errors import InputError

#: Axis labels of the knee angles (degrees; flexion, adduction and internal rotation positive).
ANGLE_LABELS = {
    "flexion": "flexion (deg)",
    "adduction": "adduction (deg)",
    "internal_rotation": "internal rotation (deg)",
}
#: Names of the calibrated postures at 0 and 1 of the normalised view, per angle.
EXTREME_NAMES = {"flexion": ("extended", "flexed"), "internal_rotation": ("external", "internal")}
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink")
#: One colour per method (and shape model) in every figure: a label such as "lu (rigid)" or
#: "proposed (bilinear: …)" is looked up by its method and shape, then by its method alone.
METHOD_COLOURS = {
    "local": "tab:orange",
    "lu": "tab:green",
    "proposed": "tab:blue",
    "proposed (linear)": "tab:blue",
    "proposed (bilinear)": "tab:purple",
    "posterior": "tab:blue",  # the posterior median of the proposed model
}
#: Shape model -> the method whose colour a comparison candidate of that shape takes.
SHAPE_METHODS = {"rigid": "lu", "linear": "proposed (linear)", "bilinear": "proposed (bilinear)"}
#: Colours of labels that name no method, in turn.
_OTHER_COLOURS = ("tab:red", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def method_colour(label: str) -> str | None:
    """The colour of a method's curves in every figure, or None for a label naming no method.

    Parameters
    ----------
    label : str
        A method name or a legend label that starts with one: "local", "lu (rigid)",
        "proposed (bilinear: flexed_internal, …)", "posterior median".

    Returns
    -------
    str or None
        A matplotlib colour.
    """
    method, _, rest = str(label).partition(" ")
    shape = rest.strip("()").partition(":")[0].partition(")")[0]
    return METHOD_COLOURS.get(f"{method} ({shape})") or METHOD_COLOURS.get(method)


def _colours(labels: Sequence[str]) -> list[str]:
    """Colours of curves drawn together: each method's own, others (and repeats) in turn."""
    out, used, others = [], set(), iter(_OTHER_COLOURS * len(labels))
    for label in labels:
        colour = method_colour(label)
        if colour is None or colour in used:
            colour = next(c for c in others if c not in used)
        used.add(colour)
        out.append(colour)
    return out


_BASELINE_STYLES = ("-.", ":", (0, (5, 2)), (0, (1, 1, 3, 1)))
#: Resolution of a figure shown in Jupyter, dots per inch (small enough to keep notebooks light).
NOTEBOOK_DPI = 60


class Figure(matplotlib.figure.Figure):
    """A matplotlib figure that Jupyter shows inline as a PNG, with or without pyplot.

    probskin's figures are made without pyplot (no global state, nothing to close), so the
    inline backend never sees them; this rich representation lets IPython draw them anyway.
    Where pyplot's inline backend is active, its own PNG formatter takes precedence.
    """

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=NOTEBOOK_DPI)
        return buf.getvalue()


class Panels(np.ndarray):
    """The Axes a figure function drew on: a 1-D numpy array of matplotlib Axes in panel order
    (as ``Figure.subplots`` returns them), with the figure that holds them.

    Jupyter shows it as that figure's PNG when the figure is a :class:`Figure` (one a figure
    function made); a figure of the caller's own shows as the caller's backend shows it.
    """

    @property
    def figure(self):
        """The figure (or subfigure) that holds the Axes: where the legend and title are."""
        return self.flat[0].figure

    def _repr_png_(self) -> bytes | None:
        show = getattr(self.flat[0].get_figure(root=True), "_repr_png_", None)
        return show() if show else None


def _panels(axes, n: int, figure: str, what: str, figsize=None, nrows: int | None = None, ncols: int = 1,
            **subplots) -> Panels:
    """The ``n`` Axes ``figure`` draws on (``what`` they show, for the message): ``axes`` as given,
    or, if None, the subplots of a new :class:`Figure` of ``figsize`` inches (``nrows`` × ``ncols``,
    a column of ``n`` by default; ``subplots`` go to ``Figure.subplots``).

    Raises
    ------
    InputError
        If ``axes`` are not ``n`` matplotlib Axes.
    """
    if axes is None:
        fig = Figure(figsize=figsize, layout="constrained")
        return fig.subplots(nrows or n, ncols, squeeze=False, **subplots).ravel().view(Panels)
    given = np.ravel(np.asarray(axes, dtype=object))
    if given.size != n or not all(isinstance(ax, matplotlib.axes.Axes) for ax in given):
        kinds = ", ".join(sorted({type(ax).__name__ for ax in given})) or "none"
        raise InputError(f"Expected `ax` to be {n} matplotlib Axes for {figure} ({what}), got {given.size} "
                         f"({kinds}).", parameter="ax")
    return given.view(Panels)


def _text(value) -> str:
    """Any value as literal figure text: names and titles from result folders may hold ``$``,
    which matplotlib would otherwise parse as mathtext (and fail on, for ``$\\foo$``)."""
    return str(value).replace("$", r"\$")


def _legend(fig, axes, title: str | None, ncols: int = 4) -> None:
    """One legend above the panels with every labelled line of ``axes`` (first label wins),
    headed by the figure's title."""
    entries = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    if entries:
        fig.legend(list(entries.values()), list(entries), loc="outside upper center", ncols=min(ncols, len(entries)),
                   fontsize=8, frameon=False, title=_text(title) if title else None, title_fontproperties={"size": 11})
    elif title:
        fig.suptitle(_text(title))


def _result_with(result, attribute: str, kinds: str, figure: str):
    """``result``, or the result folder a path names (:func:`~probskin.results.read.load_result`),
    if it has ``attribute`` (what every result of ``kinds`` has); else a ``ValueError`` saying in
    one sentence what ``figure`` takes."""
    got = f"an object of type {type(result).__name__}"
    if isinstance(result, (str, os.PathLike)):
        from probskin.results.read import load_result

        path, result = result, load_result(result)
        got = f"the {result.kind} folder {path}"
    if hasattr(result, attribute):
        return result
    raise InputError(f"Expected {kinds} for {figure}, got {got}; pass one of those.")


def _diagnostics(result, figure: str) -> Mapping:
    """The per-frame diagnostics of a posterior: ``result`` itself if it is a mapping (a
    ``diagnostics.json`` read, or ``PosteriorResult.diagnostics``), else its ``diagnostics``."""
    if isinstance(result, Mapping):
        return result
    return _result_with(result, "diagnostics", "a PosteriorResult, a sample folder or their diagnostics",
                        figure).diagnostics


#: How the true angles are drawn (``truth=``): thin, solid and black, apart from the MAP's dashes.
TRUTH_STYLE = {"color": "black", "lw": 0.9, "ls": "-", "label": "truth", "zorder": 5}


def _truth(truth, frames) -> dict[str, np.ndarray] | None:
    """The true angles at ``frames`` (:func:`probskin.report.truth.truth_at`), or None for no truth."""
    if truth is None:
        return None
    from probskin.report.truth import truth_at

    return truth_at(truth, frames)


__all__ = ["ANGLE_LABELS", "EXTREME_NAMES", "METHOD_COLOURS", "NOTEBOOK_DPI", "SHAPE_METHODS", "TRUTH_STYLE", "Figure",
           "Panels", "method_colour"]
