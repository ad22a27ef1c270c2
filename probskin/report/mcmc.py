"""ArviZ 1.x plots of one frame's posterior: trace, rank and pair plots.

Each frame of a trial is its own posterior (``frame`` is a dimension of every variable), so
the plots select one frame with ``coords={"frame": f}``. The chains are emcee walkers, which
are not independent: their rank plots look worse than a well-mixed run is (see
docs/report.md). Every function draws a new :class:`probskin.report.figures.Figure`, already
released from pyplot, and returns its Axes (:class:`~probskin.report.figures.style.Panels`),
which Jupyter shows as the figure whatever the backend. They take no ``ax=``: arviz-plots
makes the figure of its own grid.
"""

from __future__ import annotations

import warnings

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError

#: Figure sizes (inches) of the three plots.
SIZES = {"trace": (11, 6.5), "rank": (11, 3.4), "pair": (8, 8)}


def worst_frame(diagnostics) -> int:
    """The sampled frame with the highest R-hat over the three angles: the one to inspect.

    Parameters
    ----------
    diagnostics : PosteriorResult, the path of a sample folder, or Mapping
        As :func:`probskin.report.figures.plot_diagnostics` takes.

    Raises
    ------
    InputError
        If no frame was sampled.
    """
    from probskin.report.figures.style import _diagnostics

    per_frame = _diagnostics(diagnostics, "worst_frame").get("per_frame")
    if not per_frame or not per_frame.get("frame"):
        raise InputError("Expected per-frame diagnostics, got none; no frame of this trial was sampled.")
    rhat = np.stack([np.asarray(per_frame[f"rhat_{a}"], float) for a in cv.ANGLE_NAMES])
    rhat = np.where(np.isfinite(rhat), rhat, np.inf)
    return int(per_frame["frame"][int(np.argmax(rhat.max(axis=0)))])


def check_frame(dt, frame: int) -> None:
    """Raise ``ValueError`` unless ``frame`` was sampled in the posterior ``dt``."""
    from probskin.messages import short_number

    frames = np.asarray(dt["posterior"]["frame"])
    if int(frame) not in set(frames.tolist()):
        raise InputError(
            f"Expected a sampled frame ({frames.min()}..{frames.max()}, gaps excepted), got {short_number(frame)}."
        )


def _tree(posterior, figure: str):
    """The DataTree of a posterior: ``posterior`` itself, or the ``datatree`` of a
    ``PosteriorResult`` (made or loaded) or the sample folder a path names."""
    from probskin.report.figures.style import _result_with

    if hasattr(posterior, "children"):  # an xarray DataTree
        return posterior
    tree = _result_with(posterior, "datatree", "a posterior (DataTree, PosteriorResult or sample folder)",
                        figure).datatree
    if tree is None:
        raise InputError(f"Expected a posterior with draws for {figure}, got none; no frame of this trial was sampled.")
    return tree


def _full_band(dt, var_names) -> dict:
    """The coordinate that picks the full band of the knee angles (their ``band`` dimension)."""
    if any("band" in dt["posterior"][name].dims for name in var_names):
        return {"band": "absolute"}
    return {}


def _figure(plot, dt, frame: int, kind: str, var_names):
    import matplotlib.pyplot as plt

    from probskin.report.figures.style import Figure, Panels

    dt = _tree(dt, f"plot_{kind}")
    check_frame(dt, frame)
    with warnings.catch_warnings():
        # arviz-plots 1.3's rank plot calls a deprecated xarray method internally
        warnings.filterwarnings("ignore", message="Dataset.to_array is deprecated", category=FutureWarning)
        pc = plot(dt, var_names=var_names, coords={"frame": int(frame), **_full_band(dt, var_names)}, backend="matplotlib",
                  figure_kwargs={"figsize": SIZES[kind], "layout": "constrained", "FigureClass": Figure})
    fig = pc.get_viz("figure")
    plt.close(fig)
    fig.suptitle(f"{kind} plot, frame {int(frame)}")
    return np.array(fig.axes, dtype=object).view(Panels)


def plot_trace(dt, frame: int):
    """Each walker's draws of the three knee angles at ``frame`` and their densities.

    Parameters
    ----------
    dt : xarray.DataTree, PosteriorResult, or the path of a sample folder
        A posterior: its draws (``PosteriorResult.datatree``), or a result or folder that
        holds them.
    frame : int
        A sampled frame number.

    Returns
    -------
    Panels
        The Axes of the new figure (``.figure``): a trace and a density per angle.
    """
    import arviz as az

    return _figure(az.plot_trace_dist, dt, frame, "trace", list(cv.ANGLE_NAMES))


def plot_rank(dt, frame: int):
    """Rank Δ-ECDF of each walker for the three knee angles at ``frame`` (flat ≈ well mixed).

    Each panel carries ArviZ's multi-chain uniformity test (``p``, corrected for the ranks'
    autocorrelation): ``p`` below its ``α`` flags walkers that disagree.

    ``dt`` and ``frame`` are as for :func:`plot_trace`; the Axes of the new figure, one per
    angle, are returned as a :class:`~probskin.report.figures.style.Panels` (``.figure``).
    """
    import arviz as az

    return _figure(az.plot_rank, dt, frame, "rank", list(cv.ANGLE_NAMES))


def plot_pair(dt, frame: int):
    """Pairwise draws of the knee angles (and λ, when the shape interpolates) at ``frame``.

    ``dt`` and ``frame`` are as for :func:`plot_trace`; the Axes of the new figure, one per
    pair of variables, are returned as a :class:`~probskin.report.figures.style.Panels`.
    """
    import arviz as az

    dt = _tree(dt, "plot_pair")
    names = list(cv.ANGLE_NAMES) + (["lambda"] if "lambda" in dt["posterior"].data_vars else [])
    return _figure(az.plot_pair, dt, frame, "pair", names)


__all__ = ["plot_pair", "plot_rank", "plot_trace", "worst_frame"]
