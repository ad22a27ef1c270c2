"""Figures and a self-contained HTML report of finished results; nothing here re-runs inference.

Result folders are read by their result types (:func:`probskin.results.load_result`): the
figures take those, the results made in memory, or a folder's path.

- :mod:`.figures`: knee angles with bands, MAP and baselines; residuals; per-frame
  convergence; the comparison of candidates; the seed paper's normalised view across subjects.
- :mod:`.mcmc`: ArviZ trace, rank and pair plots of one frame.
- :mod:`.html`: :func:`write_report`, one offline HTML page with the figures embedded.
- :mod:`.text`: the comparison table in words.
- :mod:`.truth`: results of a simulated trial scored against the simulator's bone truth.

Every figure function returns the Axes it drew on (:class:`probskin.report.figures.Panels`,
with ``.figure``): those of ``ax=``, or of a new :class:`probskin.report.figures.Figure`,
a matplotlib figure that Jupyter shows inline. See docs/report.md.
"""

from __future__ import annotations

from probskin.exports import lazy_exports

_EXPORTS = {
    "folder_kind": "probskin.results.layout",
    "plot_angles": "probskin.report.figures",
    "plot_residuals": "probskin.report.figures",
    "plot_diagnostics": "probskin.report.figures",
    "plot_band_parts": "probskin.report.figures",
    "plot_compare": "probskin.report.figures",
    "plot_normalised": "probskin.report.figures",
    "normalise_curve": "probskin.normalised",
    "plot_trace": "probskin.report.mcmc",
    "plot_rank": "probskin.report.mcmc",
    "plot_pair": "probskin.report.mcmc",
    "worst_frame": "probskin.report.mcmc",
    "describe_comparison": "probskin.report.text",
    "errors_against_truth": "probskin.report.truth",
    "method_colour": "probskin.report.figures",
    "write_report": "probskin.report.html",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
