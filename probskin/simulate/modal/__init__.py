"""A second, structurally different STA simulator family: modal cluster artefact on CAST plates.

It exists only as an out-of-sample test of probskin's uncertainty bands; none of its parameters
was chosen by looking at probskin's estimators or sampler (``docs/simulator-modal.md``).

- :mod:`~probskin.simulate.modal.subject`: :class:`ModalSubject` and :class:`ModalOptions`, a
  subject's drawn parameters and its recordings.
- :mod:`~probskin.simulate.modal.anatomy`: the bones and how the knee moves.
- :mod:`~probskin.simulate.modal.artefact`: the modal soft-tissue artefact of one plate.
- :mod:`~probskin.simulate.modal.sources`: the family's fixed values and the sources of its ranges.
- :mod:`~probskin.simulate.modal.check`: the amplitude check of the docs; run
  ``python -m probskin.simulate.modal``.
"""

from probskin.simulate.modal.artefact import BASIS_NAMES, FLEXION_REF, HIP_REF, MODE_NAMES, ROTATION_REF
from probskin.simulate.modal.check import amplitude_check
from probskin.simulate.modal.sources import (DEG, FOOT_LENGTH, FOOT_OFF_PHASE, HEEL_CLEARANCE, HEEL_HEIGHT,
                                             LANDMARK_STEMS, MM, MODAL_POSTURES, MODAL_TRIALS, PALPATION_NORMAL_RATIO,
                                             PALPATION_SD, RIGID_AMPLITUDE_SCALE, SACRUM_ABOVE, SACRUM_BEHIND,
                                             SEATED_HIP, SEATED_TRIAL_S, SOURCES, STATIC_DURATION_S, SWING_END_SPEED,
                                             TOE_CLEARANCE)
from probskin.simulate.modal.subject import ModalOptions, ModalSubject

__all__ = [
    "ModalOptions", "ModalSubject", "amplitude_check", "BASIS_NAMES", "DEG", "FLEXION_REF", "FOOT_LENGTH",
    "FOOT_OFF_PHASE", "HEEL_CLEARANCE", "HEEL_HEIGHT", "HIP_REF", "LANDMARK_STEMS", "MM", "MODAL_POSTURES",
    "MODAL_TRIALS", "MODE_NAMES", "PALPATION_NORMAL_RATIO", "PALPATION_SD", "RIGID_AMPLITUDE_SCALE", "ROTATION_REF",
    "SACRUM_ABOVE", "SACRUM_BEHIND", "SEATED_HIP", "SEATED_TRIAL_S", "SOURCES", "STATIC_DURATION_S",
    "SWING_END_SPEED", "TOE_CLEARANCE",
]
