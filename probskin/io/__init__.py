"""Input and output: marker trials (TRC, C3D), the model file, and atomic writes."""

from probskin.io.read import read_markers
from probskin.io.trial import MarkerTrial

__all__ = ["MarkerTrial", "read_markers"]
