"""Finished result folders read back for reports: a thin dispatch over the result types.

:func:`load_folder` is :func:`probskin.results.read.load_result`: every folder is read by its
result type's ``load`` (:mod:`probskin.results`), which the figures accept as they accept the
results made in memory.
"""

from __future__ import annotations

from probskin.results.layout import FOLDER_KINDS, folder_kind, trial_key
from probskin.results.read import load_result as load_folder

__all__ = ["FOLDER_KINDS", "folder_kind", "load_folder", "trial_key"]
