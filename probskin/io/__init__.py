"""Input and output: marker trials (TRC, C3D), the model file, and atomic writes."""

from probskin.io.markers import MarkerTrial, read_markers

__all__ = ["MarkerTrial", "read_markers"]
