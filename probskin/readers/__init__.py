"""Readers of recordings: marker trials (TRC, C3D, MOT, CSV), gait events, marker sets and the
ISB soft-tissue-artefact data's files; :class:`MarkerTrial` is the type they all build."""

from probskin.readers.markers import read_markers
from probskin.readers.trial import MarkerTrial

__all__ = ["MarkerTrial", "read_markers"]
