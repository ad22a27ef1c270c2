"""probskin: knee angles from skin markers, corrected for the soft-tissue artefact, with bands.

The names a notebook needs are re-exported here and load lazily, so ``import probskin``
stays cheap and the command line starts fast. ``probskin.compare`` is the function that
compares shape models; its module is :mod:`probskin.comparison`.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "MarkerTrial": "probskin.readers.trial",
    "read_markers": "probskin.readers.markers",
    "KneeModel": "probskin.config.model",
    "load_model": "probskin.config.model",
    "fetch_example": "probskin.datasets.examples",
    "Calibration": "probskin.calibration",
    "calibrate": "probskin.calibration",
    "read_trial": "probskin.calibration",
    "ShapeModel": "probskin.shapes",
    "knee_angles": "probskin.kinematics",
    "estimate": "probskin.estimation",
    "sample": "probskin.inference",
    "SamplerSettings": "probskin.inference",
    "compare": "probskin.comparison",
    "load_posterior": "probskin.inference.result",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __dir__():
    """The lazy names too, so that tab completion in a notebook shows them."""
    return sorted(set(globals()) | set(_EXPORTS))


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'probskin' has no attribute {name!r}")
