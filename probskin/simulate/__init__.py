"""A literature-based simulator of knee kinematics seen through skin markers.

It replays the seed's protocol (Moltedo & Sakka, section IV: seated subjects, 50 Hz, static
postures, flexion and rotation trials in 6, 4 and 2 s) on random subjects with a 6-DOF knee
and a soft-tissue artefact (STA) built on published figures: mostly rigid cluster motion
driven by the knee angles, a smaller deformation, tissue lag, and noise. Exact STA modes
(zero, affine, bilinear) serve exact-recovery tests. See ``docs/simulator.md``.

References
----------
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and
knee internal/external rotation (the seed paper).
Grood ES, Suntay WJ (1983). J Biomech Eng 105:136-144.
Akbarshahi M et al. (2010). J Biomech 43:1292.
Andersen MS et al. (2012). Gait Posture 35:606.
Benoit DL et al. (2006). Gait Posture 24:152.
Bonci T et al. (2014). J Biomech 47:2354.
Barré A et al. (2017). J Biomech 62:21.
Fiorentino NM et al. (2017).
Leardini A et al. (2005). Gait Posture 21:212.
"""

from probskin.simulate.protocol import POSTURES, TRIALS
from probskin.simulate.study import example_subject, remove_example_subjects, simulate_study, write_subject
from probskin.simulate.subject import Recording, SimOptions, Subject

__all__ = ["SimOptions", "Subject", "Recording", "write_subject", "simulate_study", "example_subject",
           "remove_example_subjects", "POSTURES", "TRIALS"]
