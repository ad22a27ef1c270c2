"""Result folders: one frozen type per result kind, each with ``save(folder)`` and ``load(folder)``.

========  =====================================================  ===========================
kind      type                                                   written by
========  =====================================================  ===========================
estimate  :class:`probskin.estimation.result.EstimateResult`      ``probskin estimate``
sample    :class:`probskin.results.sample.PosteriorResult`        ``probskin sample``
compare   :class:`probskin.results.compare.CompareResult`         ``probskin compare``
contrast  :class:`probskin.results.contrast.ContrastResult`       ``probskin contrast``
batch     :class:`probskin.results.batch.BatchResult`             ``probskin batch``
========  =====================================================  ===========================

Nothing else opens the files of a result folder (``tests/test_results_layout.py`` checks
it). :mod:`.layout` holds what the kinds share: the file names, the layout version (2) and
the bounded readers. :func:`load_result` reads a folder of any kind. Names load lazily.
"""

from __future__ import annotations

from probskin.exports import lazy_exports

_EXPORTS = {
    "LAYOUT": "probskin.results.layout",
    "folder_kind": "probskin.results.layout",
    "load_result": "probskin.results.read",
    "PosteriorResult": "probskin.results.sample",
    "CompareResult": "probskin.results.compare",
    "ContrastResult": "probskin.results.contrast",
    "BatchResult": "probskin.results.batch",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
