"""Static calibration: from a quasi-static posture to local cluster coordinates.

For one posture (Moltedo & Sakka, section III): average the posture's frames, build both
anatomical frames from the landmarks (recipes in :mod:`probskin.conventions`), and express
each segment's cluster markers and the knee joint centre in that segment's frame.

- :mod:`~probskin.calibration.trials`: reading trials, with the model's low-pass filter and
  virtual points (:func:`read_trial`, :func:`read_session`, :func:`with_virtual_points`).
- :mod:`~probskin.calibration.static`: one posture, the :class:`Calibration` type.
- :mod:`~probskin.calibration.postures`: a model's postures together (:func:`calibrate`) and
  the flexion-axis correction (:func:`flexion_axis_correction`).
- :mod:`~probskin.calibration.stillness`: whether a posture was held still, and where in a
  recording it could be (:func:`stillest_window`).
- :mod:`~probskin.calibration.checks`: what a posture must pass (label sides, dimensions, angles).
"""

from probskin.calibration.checks import (
    EPICONDYLAR_WIDTH_M,
    MAX_PLAUSIBLE_ADDUCTION,
    MAX_PLAUSIBLE_ROTATION,
    MIN_PLAUSIBLE_FLEXION,
    SHANK_LENGTH_M,
    SIDE_PREFIXES,
    THIGH_LENGTH_M,
    USUAL_EPICONDYLAR_WIDTH_M,
    PlausibilityWarning,
    check_label_sides,
    other_side_label,
)
from probskin.calibration.postures import calibrate, flexion_axis_correction
from probskin.calibration.static import MAX_STATIC_NOISE_MM, Calibration
from probskin.calibration.stillness import (
    QUASI_STATIC_PERCENTILE,
    QUASI_STATIC_SPEED_MM_S,
    SPEED_BASELINE_S,
    STILL_WINDOW_S,
    QuasiStaticWarning,
    marker_speed,
    quasi_static_speed_mm_s,
    stillest_window,
)
from probskin.calibration.trials import read_session, read_trial, with_virtual_points
from probskin.sides import SideWarning

__all__ = [
    "Calibration", "calibrate", "check_label_sides", "flexion_axis_correction", "marker_speed", "other_side_label",
    "quasi_static_speed_mm_s", "read_session", "read_trial", "stillest_window", "with_virtual_points",
    "PlausibilityWarning", "QuasiStaticWarning", "SideWarning", "EPICONDYLAR_WIDTH_M", "MAX_PLAUSIBLE_ADDUCTION",
    "MAX_PLAUSIBLE_ROTATION", "MAX_STATIC_NOISE_MM", "MIN_PLAUSIBLE_FLEXION", "QUASI_STATIC_PERCENTILE",
    "QUASI_STATIC_SPEED_MM_S", "SHANK_LENGTH_M", "SIDE_PREFIXES", "SPEED_BASELINE_S", "STILL_WINDOW_S",
    "THIGH_LENGTH_M", "USUAL_EPICONDYLAR_WIDTH_M",
]
