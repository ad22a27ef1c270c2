"""Events, cycles and key values of a trial's posterior draws (peaks, ranges of motion, timing)
with credible intervals: :mod:`.events`, :mod:`.cycles`, :mod:`.trajectory` (whole-trajectory
draws), :mod:`.values`, :mod:`.contrast`; the cycle-normalised curves with both bands,
:mod:`.curves`; and the files gait labs read (MOT, tidy CSV), :mod:`.export`."""

from probskin.quantities.curves import CycleCurves, cycle_curves
from probskin.quantities.cycles import Cycle, gait_cycles, normalise, trial_cycles, whole_trial
from probskin.quantities.events import detect_events, trial_events
from probskin.quantities.trajectory import posterior_draws, trajectory_draws
from probskin.quantities.values import KeyValues, key_values

__all__ = ["Cycle", "CycleCurves", "KeyValues", "cycle_curves", "detect_events", "gait_cycles", "key_values",
           "normalise", "posterior_draws", "trajectory_draws", "trial_cycles", "trial_events", "whole_trial"]
