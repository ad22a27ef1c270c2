"""The modal family's fixed values, and the sources of the ranges its subjects are drawn from.

:data:`SOURCES` names, for every range a modal subject is drawn from, the literature it follows
or that it is assumed (``docs/simulator-modal.md``).
"""

from __future__ import annotations

import numpy as np

from probskin.simulate.protocol import POSTURES

#: The motion trials and the held postures of a modal session; durations (s) of a static and a
#: seated trial; degree and millimetre in SI.
MODAL_TRIALS = ("flexion_4s", "rotation_4s", "combined_4s", "gait")
MODAL_POSTURES = tuple(POSTURES)
STATIC_DURATION_S = 1.0
SEATED_TRIAL_S = 4.0
DEG = np.pi / 180.0
MM = 1e-3
#: Landmark keys of the model file and their label stems.
LANDMARK_STEMS = {
    "greater_trochanter": "GT",
    "lateral_epicondyle": "LE",
    "medial_epicondyle": "ME",
    "lateral_malleolus": "LM",
    "medial_malleolus": "MM",
}
#: The bone each landmark stem is on.
LANDMARK_SEGMENT = {"GT": "thigh", "LE": "thigh", "ME": "thigh", "LM": "shank", "MM": "shank"}
#: Outward skin normal of each landmark in its bone frame (right-leg form): +z lateral.
LANDMARK_NORMAL = {"GT": 2, "LE": 2, "ME": 2, "LM": 2, "MM": 2}
#: Gait phase of the side's foot off (phase 0 is its foot strike): the end of stance.
FOOT_OFF_PHASE = 0.60
#: Foot markers of the gait trial (``foot_markers``): heel height above the floor in stance,
#: toe ahead of the heel, swing clearance (m); the swing's forward speed at lift-off and at
#: contact, in strides per swing duration (a cubic Hermite profile: never slower, so the foot
#: is farthest ahead of the pelvis at contact and farthest behind it at lift-off).
HEEL_HEIGHT, FOOT_LENGTH, HEEL_CLEARANCE, TOE_CLEARANCE = 0.03, 0.20, 0.06, 0.03
SWING_END_SPEED = 0.6
#: Sacrum marker behind and above the hip centres (m).
SACRUM_BEHIND, SACRUM_ABOVE = 0.10, 0.05
#: Seated hip centre in the lab (right leg), m; lab X forward, Y up, Z right.
SEATED_HIP = np.array([0.0, 0.50, 0.10])
#: The geometric mean over subjects of each plate's artefact amplitude ``m_k``: the factor of the
#: rigid modes drawn at the literature's size that makes the extended and flexed statics'
#: calibration mismatch what the fitted discrepancy prior predicts. Set by
#: ``python benchmarks/bench_sim_artefact.py --subjects 2000`` (its "m for r = 1" column); re-run it
#: when the prior's constants change.
RIGID_AMPLITUDE_SCALE = {"thigh": 0.873, "shank": 1.101}

#: Each drawn range (or fixed choice) and the source it follows, or "assumed".
SOURCES = {
    "lab/frames": "probskin.conventions (ISB-like segment frames; Grood & Suntay 1983 knee angles)",
    "thigh_length (GT-KJC) 0.38-0.46 m": "assumed (adult anthropometry)",
    "shank_length (KJC-AJC) 0.34-0.42 m": "assumed (adult anthropometry)",
    "epicondylar_width 80-100 mm": "assumed (adult anthropometry)",
    "malleolar_width 60-75 mm, LM 5-15 mm distal to MM": "assumed (adult anthropometry)",
    "tibial_torsion 15-30 deg external (malleolar vs epicondylar axis)": "assumed (typical adult tibial torsion)",
    "hip_centre 60-90 mm medial, 0-20 mm proximal of GT": "assumed",
    "flexion_axis_tilt +-4 deg (frontal, transverse)": "assumed; a functional flexion axis a few degrees off the "
    "transepicondylar axis (Churchill et al. 1998 Clin Orthop 356:111, qualitative)",
    "flexion_axis_offset 0-5 mm posterior, 0-5 mm distal": "assumed",
    "coupled_rotation S 5-12 deg, smoothstep over 20-40 deg, then +0-30 % per 90 deg": "assumed shape; "
    "internal tibial rotation coupled to flexion (Wilson et al. 2000 J Biomech 33:465, qualitative)",
    "coupled_adduction +-3 deg at 90 deg, quadratic; neutral varus +-3 deg": "assumed",
    "anterior_translation 3-8 mm at 120 deg, (u+u^2)/2": "assumed (tibio-femoral roll-back, order of magnitude)",
    "range: extension 0-6 deg, full flexion 110-130 deg, internal 12-25 deg, external 15-30 deg at 90 deg": "assumed",
    "rotation lock at extension 0.3-0.5 of the 90 deg range": "assumed (screw-home lock)",
    "plates: 4 markers, diagonal ~8-11 cm, stems 10-25 mm": "CAST (Cappozzo et al. 1995); sizes assumed",
    "thigh plate lateral (65-90 deg from anterior), 12-22 cm above knee": "assumed",
    "shank plate antero-lateral (30-60 deg), 10-22 cm below knee": "assumed",
    "thigh rigid STA at 120 deg knee flexion: 6-14 deg, 12-24 mm": "LITERATURE.md: fluoroscopy thigh ~10 deg / ~18 mm "
    "(Akbarshahi et al. 2010 J Biomech 43:1292)",
    "shank rigid STA at 120 deg knee flexion: 4-10 deg, 10-24 mm": "LITERATURE.md: shank ~7 deg / ~17 mm "
    "(Akbarshahi et al. 2010)",
    "thigh hip-driven STA at 90 deg hip flexion: 2-5 deg, 4-10 mm; shank none": "assumed magnitude; hip-angle "
    "dependence of thigh STA (Bonci et al. 2014 J Biomech 47:2354; Camomilla et al. 2013)",
    "rotation-driven STA at 25 deg: thigh 1-4 deg / 2-6 mm, shank 0.5-2 deg / 2-6 mm": "assumed; thigh modes "
    "driven mostly by flexion, shank moderately (Barre et al. 2017 J Biomech 62:21)",
    "shank axial follow fraction 0.65-0.85": "LITERATURE.md: skin follows 55-75 % of tibial axial rotation "
    "(Fiorentino 2017; Benoit et al. 2006); plates follow somewhat more (assumed)",
    "deformation (in-plane strain) 0-1.5 % at full flexion": "assumed; small for rigid plates (Andersen et al. "
    "2012 Gait Posture 35:606: residual after rigid modes 1.9-5.1 mm for skin markers)",
    "basis shapes: cubic with random non-negative weights (flexion, hip), odd cubic kappa 0-0.4 (rotation)": "assumed "
    "(nonlinear modal amplitudes; Dumas et al. 2014 J Biomech 47:476 modal form; Camomilla et al. 2013)",
    "hysteresis play half-width: flexion 1.5-4 deg, rotation 1-3 deg, hip 1-3 deg": "assumed",
    "tissue lag time constant 0.05-0.2 s": "assumed (brief)",
    "wobble: f_n thigh 8-14 Hz, shank 10-18 Hz, damping 0.3-0.6, rotational gain 0.2-0.5": "assumed; soft-tissue "
    "vibration frequencies of order 10-50 Hz (Wakeling & Nigg 2001 J Appl Physiol, order of magnitude only)",
    "palpation GT: systematic 10 mm, per-static 6 mm per tangential axis": "LITERATURE.md: GT intra/inter "
    "variability ~15-20 mm (Della Croce et al. 1999 Med Biol Eng Comput 37:155; 2005 Gait Posture 21:226); "
    "exact per-landmark figures not retrieved, split assumed",
    "palpation epicondyles: systematic 5.0 mm, per-static 4.5 mm per tangential axis": "from LITERATURE.md: "
    "knee ligament landmark 8 mm within, 12 mm between raters (mean distances; Int J Ind Ergon 1993 11:145): "
    "sigma_intra = 8/sqrt(pi), sigma_sys = sqrt(12^2/pi - sigma_intra^2)",
    "palpation malleoli: systematic 4.0 mm, per-static 3.0 mm per tangential axis": "assumed (sharper landmarks "
    "than the epicondyles)",
    "palpation normal to skin: 0.3 x tangential SD": "assumed (pointer pressed on the skin)",
    "seated thigh tilt +-3 deg per axis, drift <= 1 deg hip flexion at 0.05-0.3 Hz": "assumed",
    "static tremor 0.1-0.2 deg": "assumed",
    "gait: cycle 1.0-1.2 s, 2-3 cycles, knee 5 -> 15-22 -> 5 -> 58-66 deg, hip 25-35 to -15..-5 deg": "assumed "
    "(typical normal gait curves)",
    "noise_mm": "option (i.i.d. Gaussian per coordinate)",
    "foot off at 60 % of the gait cycle": "assumed (typical normal gait; Perry 1992)",
    "foot markers: planted in stance, cubic Hermite swing, heel 30 mm high, toe 200 mm ahead": "assumed "
    "(kinematic stand-ins for event detection, not attached to the tibia)",
}

#: Palpation SDs per tangential axis (m): (systematic, per-static).
PALPATION_SD = {"GT": (10.0 * MM, 6.0 * MM), "LE": (5.0 * MM, 4.5 * MM), "ME": (5.0 * MM, 4.5 * MM),
                "LM": (4.0 * MM, 3.0 * MM), "MM": (4.0 * MM, 3.0 * MM)}
PALPATION_NORMAL_RATIO = 0.3


def palpation_scale(stem: str, sd: float) -> np.ndarray:
    """SD per axis (3,) of a landmark's palpation offset in its bone frame, m: ``sd`` along the
    skin, :data:`PALPATION_NORMAL_RATIO` of it along the skin's normal."""
    scale = np.full(3, sd)
    scale[LANDMARK_NORMAL[stem]] = sd * PALPATION_NORMAL_RATIO
    return scale
