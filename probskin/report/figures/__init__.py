"""Figures of finished results (matplotlib), one module per concern.

- :mod:`.style`: what every figure shares: the angles' labels, one colour per method
  (:func:`method_colour`), the :class:`Figure` Jupyter shows inline, the :class:`Panels` a
  figure function returns, the truth's style.
- :mod:`.angles`: the knee angles over time with bands, MAP, baselines and truth; an
  estimate's residuals; a posterior's angles over its normalised gait cycles.
- :mod:`.posterior`: a posterior's per-frame convergence and the parts of its band.
- :mod:`.comparison`: the comparison of candidates (ELPD and their angles).
- :mod:`.study`: across subjects: the seed paper's normalised view, a study's key values as a
  forest plot and its normalised curves.

Every function takes finished results — in memory (``EstimateResult``, ``PosteriorResult``,
``CompareResult``) or read back from their folders (:func:`probskin.results.load_result`), which
expose the same ``columns()``, ``residual_columns()``, ``diagnostics``, ``table`` and
``angle_columns()`` — and draws on the Axes given as ``ax=`` (one per panel; the legend and
title go on the figure or subfigure that holds them), or else on a new :class:`Figure` (a
matplotlib figure) made without touching pyplot's global state, so a script or the command line
can make any number of them headless. Each returns the Axes it drew on, a :class:`Panels`
(``.figure`` is the figure), which shows itself as a PNG in Jupyter whatever pyplot's backend.
Each method has one colour in every figure (:func:`method_colour`). Nothing here runs an
estimator or a sampler.
"""

from probskin.report.figures.angles import plot_angles, plot_cycles, plot_residuals
from probskin.report.figures.comparison import candidate_colours, plot_compare
from probskin.report.figures.posterior import PART_COLOURS, band_parts, plot_band_parts, plot_diagnostics
from probskin.report.figures.study import (FOREST_QUANTITIES, STUDY_COLUMNS, plot_key_values_forest, plot_normalised,
                                           plot_study_curves)
from probskin.report.figures.style import ANGLE_LABELS, METHOD_COLOURS, TRUTH_STYLE, Figure, Panels, method_colour

__all__ = ["ANGLE_LABELS", "FOREST_QUANTITIES", "METHOD_COLOURS", "PART_COLOURS", "STUDY_COLUMNS", "TRUTH_STYLE",
           "Figure", "Panels", "band_parts", "candidate_colours", "method_colour", "plot_angles", "plot_band_parts",
           "plot_compare", "plot_cycles", "plot_diagnostics", "plot_key_values_forest", "plot_normalised",
           "plot_residuals", "plot_study_curves"]
