"""What the markers cannot see: shape-model discrepancy and landmark uncertainty in the band.

Marker residuals reveal only the part of the soft-tissue artefact that deforms a cluster. The
errors that move the angles are rigid and systematic: (1) cluster-to-bone motion that the
shape model does not explain, zero at the calibrated postures and growing away from them;
(2) landmark (palpation) error, which tilts the anatomical frames of every frame of a trial
alike; (3) tissue lag. None of them changes the marker likelihood — a rigid motion of the
cluster relative to the bone moves every marker the way a change of bone pose would — so
their posterior given the markers is their prior, and they are drawn exactly, one draw per
posterior draw of the marker model, and propagated to the knee angles.

- :mod:`~probskin.inference.discrepancy.prior`: the prior's values and :class:`DiscrepancyPrior`.
- :mod:`~probskin.inference.discrepancy.draws`: the model, and its draws (:class:`Perturbations`).
- :mod:`~probskin.inference.discrepancy.propagation`: the draws' effect on the knee angles,
  and the band's parts.
"""

from probskin.inference.discrepancy.draws import (N_FOURIER, Perturbations, draw_perturbations, effective_distance,
                                                  floor_draws, has_landmarks, prior_landmark_offsets)
from probskin.inference.discrepancy.prior import (AMPLITUDE_NU, AMPLITUDE_SD, AXIS_NU, AXIS_PRIOR, COUPLING_PRIOR,
                                                  FLOOR_ROTATION, FLOOR_TIME_S, FLOOR_TRANSLATION, INPUT_INDEX, INPUTS,
                                                  KNEE_RATE_SCALE, KNEE_TRANSLATION_SCALE, LAG_S, LANDMARK_NAMES,
                                                  LANDMARK_SD_MM, LENGTH_SCALE, LITERATURE_ROTATION_RATE,
                                                  LITERATURE_TRANSLATION_RATE, MISMATCH_RATIO, ROTATION_RATE,
                                                  TRANSLATION_RATE, DiscrepancyPrior, band_statement)
from probskin.inference.discrepancy.propagation import BAND_PARTS, part_sds, parts_sentence, perturbed_angles

__all__ = ["BAND_PARTS", "DiscrepancyPrior", "Perturbations", "band_statement", "draw_perturbations",
           "effective_distance", "floor_draws", "has_landmarks", "part_sds", "parts_sentence", "perturbed_angles",
           "prior_landmark_offsets", "AMPLITUDE_NU", "AMPLITUDE_SD", "AXIS_NU", "AXIS_PRIOR", "COUPLING_PRIOR",
           "MISMATCH_RATIO", "FLOOR_ROTATION", "FLOOR_TRANSLATION", "FLOOR_TIME_S", "KNEE_RATE_SCALE",
           "KNEE_TRANSLATION_SCALE", "LANDMARK_SD_MM", "LITERATURE_ROTATION_RATE", "LITERATURE_TRANSLATION_RATE",
           "ROTATION_RATE", "TRANSLATION_RATE", "LENGTH_SCALE", "LAG_S", "INPUTS", "INPUT_INDEX", "LANDMARK_NAMES",
           "N_FOURIER"]
