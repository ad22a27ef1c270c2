"""Every per-subject parameter the simulator draws: its range, unit, meaning and source.

Each parameter is drawn uniformly from its :class:`Range`. Ranges are written in the units
of the literature (mm, degrees) and :meth:`Range.draw` returns SI values (m, rad, s). The
table is the single place the numbers live: :mod:`probskin.simulate` draws from it,
``subject.json`` copies it, and ``docs/simulator.md`` lists it.

References
----------
Akbarshahi M et al. (2010). J Biomech 43:1292.
Andersen MS et al. (2012). Gait Posture 35:606.
Barré A et al. (2017). J Biomech 62:21.
Benoit DL et al. (2006). Gait Posture 24:152.
Bonci T et al. (2014). J Biomech 47:2354.
Fiorentino NM et al. (2017). Skin lags axial rotation at the hip.
Leardini A, Chiari L, Della Croce U, Cappozzo A (2005). Gait Posture 21:212.
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and
knee internal/external rotation (the seed paper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.conventions import MM_PER_M

_TO_SI = {"mm": 1.0 / MM_PER_M, "m": 1.0, "deg": np.pi / 180.0, "rad": 1.0, "s": 1.0, "1": 1.0}

REFERENCES = {
    "Akbarshahi 2010": "Akbarshahi M et al. (2010). J Biomech 43:1292. Fluoroscopy of thigh and "
    "shank markers: rigid cluster motion thigh ~10 deg / ~18 mm, shank ~7 deg / ~17 mm, local "
    "deformation 4-16 mm, thigh markers near the knee up to 29.3 mm RMS.",
    "Andersen 2012": "Andersen MS et al. (2012). Gait Posture 35:606. Four rigid modes hold 95 % "
    "of the thigh STA; modelled residual 5.1 mm thigh, 1.9 mm shank.",
    "Barré 2017": "Barré A et al. (2017). J Biomech 62:21. Thigh STA modes correlate highly with "
    "knee flexion, shank modes moderately.",
    "Benoit 2006": "Benoit DL et al. (2006). Gait Posture 24:152. Bone-pin errors of skin-marker "
    "knee rotations up to 4.4 deg walking, 13.1 deg cutting.",
    "Bonci 2014": "Bonci T et al. (2014). J Biomech 47:2354. STA is reproduced by a model driven "
    "by joint angles.",
    "Fiorentino 2017": "Fiorentino NM et al. (2017). Skin lags axial rotation: hip internal/external "
    "rotation range underestimated by up to 21.8 deg.",
    "Leardini 2005": "Leardini A et al. (2005). Gait Posture 21:212. STA has the frequency content "
    "of bone motion and is largest on the thigh.",
    "Moltedo & Sakka": "Moltedo M, Sakka S. Seed paper, section IV: seated subjects, 50 Hz, "
    "four static postures, flexion and rotation trials in 6, 4 and 2 s.",
    "assumed": "Modelling assumption: typical adult values chosen for this simulator, not taken "
    "from a measured data set.",
}


@dataclass(frozen=True)
class Range:
    """A uniformly drawn parameter.

    Attributes
    ----------
    low, high : float
        Bounds in ``unit``.
    unit : {"mm", "m", "deg", "rad", "s", "1"}
    meaning : str
    source : str
        A key of :data:`REFERENCES`.
    """

    low: float
    high: float
    unit: str
    meaning: str
    source: str

    def draw(self, rng: np.random.Generator, size=None):
        """Draw from the range; returns SI units (m, rad, s), a float or an array of ``size``."""
        return rng.uniform(self.low, self.high, size) * _TO_SI[self.unit]

    def to_dict(self) -> dict:
        return {"low": self.low, "high": self.high, "unit": self.unit, "meaning": self.meaning,
                "source": self.source}


def _r(low, high, unit, meaning, source="assumed") -> Range:
    return Range(low, high, unit, meaning, source)


RANGES: dict[str, Range] = {
    # --- bone geometry, in the right-leg bone frames (x anterior, y proximal, z lateral) ---
    "femur_length": _r(0.40, 0.45, "m", "greater trochanter height above the knee centre"),
    "trochanter_lateral": _r(70, 90, "mm", "greater trochanter lateral offset"),
    "trochanter_posterior": _r(5, 15, "mm", "greater trochanter posterior offset"),
    "epicondylar_width": _r(85, 100, "mm", "distance between the femoral epicondyles"),
    "tibia_length": _r(0.36, 0.42, "m", "malleoli below the knee centre"),
    "malleolar_width": _r(60, 75, "mm", "distance between the malleoli"),
    "lateral_malleolus_posterior": _r(5, 15, "mm", "lateral malleolus posterior offset"),
    "medial_malleolus_proximal": _r(5, 15, "mm", "medial malleolus above the lateral one"),
    "fibular_head_distal": _r(20, 35, "mm", "fibular head below the knee centre"),
    "fibular_head_lateral": _r(40, 50, "mm", "fibular head lateral offset"),
    "fibular_head_posterior": _r(5, 15, "mm", "fibular head posterior offset"),
    "tuberosity_distal": _r(30, 50, "mm", "tibial tuberosity below the knee centre"),
    "tuberosity_anterior": _r(30, 40, "mm", "tibial tuberosity anterior offset"),
    "tuberosity_lateral": _r(0, 10, "mm", "tibial tuberosity lateral offset"),
    "thigh_marker_radius": _r(50, 80, "mm", "technical thigh markers' distance from the femur axis"),
    "thigh_marker_height_proximal": _r(240, 300, "mm", "height of RTH1, RTH2 above the knee centre"),
    "thigh_marker_height_distal": _r(120, 180, "mm", "height of RTH3, RTH4 above the knee centre"),
    "thigh_marker_angle_lateral": _r(0, 25, "deg", "RTH1, RTH3 angle from lateral towards anterior"),
    "thigh_marker_angle_anterior": _r(45, 70, "deg", "RTH2, RTH4 angle from lateral towards anterior"),
    "shank_marker_radius": _r(40, 60, "mm", "technical shank markers' distance from the tibia axis"),
    "shank_marker_depth_proximal": _r(100, 140, "mm", "depth of RSH1, RSH2 below the knee centre"),
    "shank_marker_depth_distal": _r(200, 260, "mm", "depth of RSH3, RSH4 below the knee centre"),
    "shank_marker_angle_lateral": _r(20, 45, "deg", "RSH1, RSH3 angle from lateral towards anterior"),
    "shank_marker_angle_anterior": _r(60, 85, "deg", "RSH2, RSH4 angle from lateral towards anterior"),
    # --- seated posture of the thigh in the lab ---
    "thigh_tilt": _r(-5, 5, "deg", "each component of the thigh's tilt from horizontal-forward"),
    # --- range of motion (the calibration postures), Moltedo & Sakka protocol ---
    "full_extension": _r(0, 8, "deg", "prescribed flexion of the extended posture"),
    "full_flexion": _r(105, 130, "deg", "prescribed flexion of the flexed posture"),
    "internal_range": _r(15, 30, "deg", "voluntary internal rotation at 90 deg flexion"),
    "external_range": _r(15, 30, "deg", "voluntary external rotation at 90 deg flexion"),
    "rotation_lock": _r(0.25, 0.40, "1", "rotation range at extension / at 90 deg (screw-home lock)"),
    # --- knee coupling (6 DOF): screw-home, ab/adduction, tibio-femoral translation ---
    "screw_home": _r(8, 15, "deg", "coupled internal rotation gained from 0 to 90 deg flexion"),
    "screw_home_scale": _r(20, 40, "deg", "flexion scale of the screw-home saturation"),
    "rotation_offset": _r(-3, 3, "deg", "internal rotation at 0 deg flexion"),
    "adduction_offset": _r(-2, 2, "deg", "adduction at 0 deg flexion"),
    "adduction_gain": _r(-4, 4, "deg", "adduction change from 0 to 90 deg flexion"),
    "anterior_translation": _r(2.5, 5.5, "mm", "anterior tibial translation at 90 deg (roll-back), "
                               "x (1 - cos flexion)"),
    "distal_translation": _r(1, 2, "mm", "tibial distraction, x sin flexion"),
    # --- realistic STA (mode "realistic") ---
    "sta_lag": _r(0.05, 0.15, "s", "time constant of the tissue's first-order lag behind the bone"),
    "sta_flexion_scale": _r(1.5, 3.0, "rad", "curvature of the STA's flexion feature "
                            "1 - exp(-f/scale)"),
    "sta_rotation_scale": _r(0.6, 1.0, "rad", "curvature of the STA's rotation feature "
                             "tanh(rho/scale)"),
    "thigh_rotation": _r(5, 10, "deg", "thigh cluster rigid rotation at full flexion",
                         "Akbarshahi 2010"),
    "thigh_translation": _r(10, 20, "mm", "thigh cluster rigid translation at full flexion",
                            "Akbarshahi 2010"),
    "shank_rotation": _r(3, 7, "deg", "shank cluster rigid rotation at full flexion",
                         "Akbarshahi 2010"),
    "shank_translation": _r(5, 12, "mm", "shank cluster rigid translation at full flexion",
                            "Akbarshahi 2010"),
    "axial_lag": _r(0.3, 0.5, "1", "shank cluster axial rotation / tibial internal rotation "
                    "(skin lags axial rotation)", "Fiorentino 2017"),
    "axial_lag_interaction": _r(0.3, 0.6, "1", "relative change of the axial lag from full "
                                "extension to full flexion (random sign): the flexion x rotation term"),
    "rotation_driven_rotation": _r(0.5, 2, "deg", "cluster rotation (random axis) at full tibial "
                                   "rotation, both segments", "Barré 2017"),
    "rotation_driven_translation": _r(1, 3, "mm", "cluster translation at full tibial rotation",
                                      "Barré 2017"),
    "interaction_rotation": _r(0, 1.5, "deg", "cluster rotation of the flexion x rotation term"),
    "interaction_translation": _r(0, 2, "mm", "cluster translation of the flexion x rotation term"),
    "deformation_thigh_technical": _r(2, 5, "mm", "non-rigid displacement of RTH1..4 at full "
                                      "flexion", "Andersen 2012"),
    "deformation_shank_technical": _r(1, 2.5, "mm", "non-rigid displacement of RSH1..4 at full "
                                      "flexion", "Andersen 2012"),
    "deformation_trochanter": _r(4, 10, "mm", "non-rigid displacement of the RGT skin marker",
                                 "Akbarshahi 2010"),
    "deformation_epicondyles": _r(10, 20, "mm", "non-rigid displacement of the RLE, RME skin "
                                  "markers (skin sliding over the condyles)", "Akbarshahi 2010"),
    "deformation_fibula_tuberosity": _r(3, 8, "mm", "non-rigid displacement of RFH, RTT",
                                        "Akbarshahi 2010"),
    "deformation_malleoli": _r(2, 6, "mm", "non-rigid displacement of the RLM, RMM skin markers",
                               "Akbarshahi 2010"),
    "deformation_rotation_fraction": _r(0.2, 0.4, "1", "rotation-driven / flexion-driven "
                                        "deformation, per marker", "Barré 2017"),
    # --- exact modes: per-marker affine / bilinear displacement amplitudes ---
    "exact_flexion": _r(10, 30, "mm", "displacement from full extension to full flexion",
                        "Akbarshahi 2010"),
    "exact_rotation": _r(10, 30, "mm", "displacement from full external to full internal "
                         "rotation at 90 deg", "Akbarshahi 2010"),
    "exact_interaction": _r(5, 15, "mm", "flexion x rotation displacement over the four corners",
                            "Akbarshahi 2010"),
}

#: The geometric mean over subjects of each segment's artefact amplitude ``m_k``
#: (:class:`probskin.simulate.amplitude.RigidAmplitude`): the factor of the rigid cluster motion
#: drawn at the literature's size above (``thigh_rotation`` … ``interaction_translation``,
#: ``axial_lag``) that makes the extended and flexed statics' calibration mismatch what the
#: discrepancy prior fitted on bone-level truth predicts. Set by
#: ``python benchmarks/bench_sim_artefact.py --subjects 2000`` (its "m for r = 1" column) against the
#: prior's constants of the time; re-run it when they change.
RIGID_AMPLITUDE_SCALE = {"thigh": 1.069, "shank": 1.655}
