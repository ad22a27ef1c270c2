"""probskin: knee angles from skin markers, corrected for the soft-tissue artefact, with bands.

The names a notebook needs are re-exported here and load lazily, so ``import probskin``
stays cheap and the command line starts fast. ``probskin.compare`` is the function that
compares shape models; its module is :mod:`probskin.comparison`.
"""

from __future__ import annotations

from probskin.exports import lazy_exports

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

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
