"""The prior of what the markers cannot see: its values and the :class:`DiscrepancyPrior` type.

The rates of rigid cluster-to-bone motion per radian of knee angle are the literature's
(Akbarshahi 2010, Barré 2017, Fiorentino 2017, Benoit 2006), scaled by what bone-level truth
fits (the ISB STA open data, Cereatti 2017; ``benchmarks/bench_bonetruth.py``); the landmark
palpation SDs are Della Croce's. The model they enter is described in
:mod:`probskin.inference.discrepancy.draws`; what a prior leaves out of the band is stated by
:func:`band_statement`.

References
----------
Akbarshahi M et al. (2010). J Biomech 43:1292 (rigid cluster motion: thigh ~10°/18 mm,
shank ~7°/17 mm). Andersen MS et al. (2012). Gait Posture 35:606 (STA mostly rigid).
Barré A et al. (2017). J Biomech 62:21 (rotation-driven modes). Benoit DL et al. (2006). Gait
Posture 24:152; Fiorentino NM et al. (2017) (skin lags axial rotation). Della Croce U et al.
(1999) Med Biol Eng Comput 37:155, and (2005) Gait Posture 21:226 (palpation precision).
Rivest LP (2005). A correction for axis misalignment in the joint angle curves representing
knee movement in gait analysis. J Biomech 38:1604-1611.
Cereatti A et al. (2017). J Biomech 62:5-13 (the ISB STA open data the priors are fitted on).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import FrozenDict

#: The knee angles the rigid artefact is driven by (its GP inputs), and their positions.
INPUTS = ("flexion", "internal_rotation")
INPUT_INDEX = tuple(cv.ANGLE_NAMES.index(name) for name in INPUTS)

#: Cluster rotation per radian of knee angle, per segment (thigh, shank) × input (flexion,
#: internal rotation) × segment axis (x, y, z): rad/rad. Flexion: thigh ~10° and shank ~7° of
#: rigid cluster rotation over ~110° of flexion (Akbarshahi 2010), spread over three axes.
#: Rotation: the shank skin lags tibial axial rotation by 25–45 % (Fiorentino 2017, Benoit 2006:
#: 0.35 about the shank's long axis), other axes 1–2° per 25° (Barré 2017).
LITERATURE_ROTATION_RATE = (
    ((0.05, 0.05, 0.05), (0.04, 0.04, 0.04)),
    ((0.037, 0.037, 0.037), (0.06, 0.35, 0.06)),
)
#: Cluster translation per radian of knee angle, per segment × input, m/rad per axis: thigh
#: ~18 mm and shank ~17 mm over ~110° of flexion (Akbarshahi 2010); 1–3 mm over 25° of
#: rotation (Barré 2017).
LITERATURE_TRANSLATION_RATE = ((0.0055, 0.003), (0.005, 0.003))
#: The factors bone-level truth scales the literature's rotation rates by, about each segment axis
#: (x, y, z), and the translation rates by (as about z): the ISB STA open data's development labs,
#: fitted by ``python benchmarks/bench_bonetruth.py`` (docs/validation.md): maximum likelihood of the
#: MAP's angle errors, each trial's amplitude integrated over its posterior (2.52 × (1, 0.66, 1.02)),
#: then the per-axis calibration that makes bands fitted without a lab cover that lab as stated
#: (× 1.00 / 1.00 / 1.11; it may widen them only).
KNEE_RATE_SCALE = (2.523, 1.657, 2.868)
KNEE_TRANSLATION_SCALE = 2.868
ROTATION_RATE = tuple(tuple(tuple(f * v for f, v in zip(KNEE_RATE_SCALE, axis)) for axis in seg)
                      for seg in LITERATURE_ROTATION_RATE)
TRANSLATION_RATE = tuple(tuple(KNEE_TRANSLATION_SCALE * v for v in seg) for seg in LITERATURE_TRANSLATION_RATE)
#: Length scales of the artefact's dependence on flexion and internal rotation, rad: how far
#: the artefact stays close to linear. Flexion's is fitted on bone-level truth with the rates
#: (0.52-0.65 rad lab by lab left out, 0.24 without the fluoroscopy lab): how much larger the
#: error is with one posture than between two pins it, and real artefact bends more over the
#: flexion range than the project's simulator, where 1 rad had been chosen (30 subjects: 2 rad
#: gave 0.98 with one posture). Internal rotation's stays at the simulator's 1 rad: the samples
#: rotate by under 15°, which does not inform it.
LENGTH_SCALE = (0.555, 1.0)
#: Tissue lag, s: the artefact follows the knee angles this much later (an input uncertainty of the
#: discrepancy). Fitted with the rates on bone-level truth (22-48 ms lab by lab left out); the
#: literature's first-order lags are 0.05-0.15 s (docs/simulator.md), the value used before.
LAG_S = 0.032
#: Rigid cluster motion on the bone that the knee angles do not predict (muscle activity, impact,
#: the hip, the task), per segment (thigh, shank): SD of the rotation about each segment axis
#: (x, y, z), rad, and of the translation along each axis, m. It does not vanish at the calibrated
#: postures: in a real session the statics are held apart from the motion. Fitted with the rates on
#: bone-level truth (bench_bonetruth.py): the data put it on the shank only (0.14 deg about z, next
#: to none about x; up to 0.36 about x and 0.48 deg about z in the fits that leave a lab out); the
#: thigh's motion the scaled rates carry.
FLOOR_ROTATION = ((0.0, 0.00001, 0.0), (0.00006, 0.0, 0.00239))
FLOOR_TRANSLATION = (0.0, 0.0)
#: Time scale of that motion, s: each draw of it is a smooth random function of time with a
#: squared-exponential correlation of this length (random Fourier features, :func:`floor_draws`).
FLOOR_TIME_S = 0.3
#: The knee's own coupling of adduction and of internal rotation to flexion, the prior the landmark
#: offsets' posterior is conditioned with (:func:`probskin.inference.landmarks.landmark_weights`): mean and SD of the slope of a
#: straight line through the angle against flexion over a trial, rad/rad: the mean and SD over the
#: nine development trials of the ISB STA open data of the bone-level truth's slopes
#: (bench_bonetruth.py; docs/uncertainty.md). The passive knee couples little adduction to flexion;
#: the SD carries the spread between subjects, tasks and the labs' landmark definitions.
COUPLING_PRIOR = FrozenDict({"adduction": (-0.028, 0.097), "internal_rotation": (0.024, 0.124)})
#: The knee's functional flexion axis (SARA, :class:`probskin.kinematics.axis.FunctionalAxis`) of a
#: trial that flexes, seen in each segment's anatomical frame: its angle from the frame's z axis
#: about the segment's long (y) axis (``axial``) and about its anterior (x) axis (``frontal``), rad,
#: as mean and SD, the prior the landmark offsets' posterior weighs a trial's axis with
#: (:func:`probskin.inference.landmarks.axis_log_weights`). The SD is the spread between knees of the
#: bone-level truth's axis against the landmarks' (the development labs with landmarks of their
#: own: FOROIT and UNIBO), inflated as a predictive for a new knee, and the error of the axis found
#: from skin markers against the bone's (all labs whose trials move as a hinge), combined in
#: quadrature; learned by ``benchmarks/bench_bonetruth.py`` (docs/uncertainty.md). The shank's axial
#: angle is the tibial torsion between the malleoli and the knee's axis, which differs by tens of
#: degrees between knees, so it tells little about the malleoli's palpation.
AXIS_PRIOR = FrozenDict({"thigh_axial": (0.0264, 0.0799), "thigh_frontal": (-0.0282, 0.0917),
                         "shank_axial": (0.3608, 0.6511), "shank_frontal": (0.0421, 0.0459)})
#: Spread between trials of the artefact's amplitude (:mod:`probskin.inference.amplitude`): SD of
#: the log of each segment's scale of the rigid artefact, learned from the ISB STA open data's
#: calibration mismatches (bench_bonetruth.py, with a half-normal hyperprior; 0.05-0.35 in the fits
#: that leave a lab out, the least without the fluoroscopy lab; docs/validation.md).
AMPLITUDE_SD = 0.25
#: Degrees of freedom of the amplitude's Student-t hyperprior (on its log): heavy tails, so that a
#: trial whose postures show an artefact far beyond the labs' is not held to their spread.
AMPLITUDE_NU = 3.0
#: How large the postures' mismatch runs against the discrepancy prior's prediction of it, thigh and
#: shank (the same fit): the prior's rates are fitted to the angle errors between and beyond the
#: postures, the mismatch is the artefact at the postures (0.91-1.31 and 0.92-1.66 in the fits that
#: leave a lab out). Fitted as the sampler reads the mismatch (:class:`~probskin.inference.amplitude.MismatchEvidence`).
MISMATCH_RATIO = (0.890, 0.962)
#: Degrees of freedom of the Student-t a trial's axis angles are weighed with: knees − 1, as the
#: spread between knees was learned from two.
AXIS_NU = 1.0
#: Landmark palpation SD per coordinate, mm. Greater trochanter: 15-20 mm intra- and
#: inter-examiner (Della Croce 1999) -> 10 mm per coordinate (17 mm 3-D); epicondyles: 8 mm
#: within and 12 mm between raters for a knee landmark -> 6 mm per coordinate (10 mm 3-D);
#: malleoli, sharp subcutaneous points: 4 mm (assumed); a regressed hip centre: 10 mm (assumed,
#: as the trochanter).
LANDMARK_SD_MM = FrozenDict({
    "greater_trochanter": 10.0,
    "hip_centre": 10.0,
    "lateral_epicondyle": 6.0,
    "medial_epicondyle": 6.0,
    "lateral_malleolus": 4.0,
    "medial_malleolus": 4.0,
})
LANDMARK_NAMES = tuple(LANDMARK_SD_MM)


@dataclass(frozen=True)
class DiscrepancyPrior:
    """Prior of what the markers cannot see (the model: :mod:`probskin.inference.discrepancy.draws`).

    Attributes
    ----------
    rotation_rate : tuple, shape (2, 2, 3), rad/rad
        Segment (thigh, shank) × input (flexion, internal rotation) × axis (x, y, z).
    translation_rate : tuple, shape (2, 2), m/rad
        Segment × input, per axis.
    length_scale : tuple, shape (2,), rad
        Flexion, internal rotation.
    lag_s : float
        Tissue lag, s.
    landmark_sd_mm : Mapping[str, float]
        SD per coordinate of each landmark's palpation error, mm. A model file's
        ``[landmark_sd_mm]`` (carried by its calibrations) overrides these.
    shape : bool
        Include the cluster-to-bone discrepancy.
    landmarks : bool
        Include landmark error.
    floor_rotation : tuple, shape (2, 3), rad
        Segment × axis SD of the rigid cluster rotation the knee angles do not predict.
    floor_translation : tuple, shape (2,), m
        Segment SD, per axis, of the cluster translation the knee angles do not predict.
    floor_time_s : float
        Its correlation time, s.
    landmark_posterior : bool
        Condition the landmark offsets on the trial's coupling of adduction and internal
        rotation to flexion (:func:`probskin.inference.landmarks.landmark_weights`) instead of drawing them from their prior.
    coupling_prior : Mapping[str, tuple of (float, float)]
        ``"adduction"`` and ``"internal_rotation"``: mean and SD of the knee's own slope
        against flexion, rad/rad.
    axis_prior : Mapping[str, tuple of (float, float)]
        The keys of :data:`AXIS_PRIOR`: mean and SD of the functional axis's angles in the
        anatomical frames, rad.
    axis_nu : float
        Degrees of freedom of the Student-t they are weighed with.
    amplitude_sd : float
        Spread between trials of the log of each segment's artefact amplitude
        (:mod:`probskin.inference.amplitude`: the scale of its Student-t hyperprior); 0: one
        amplitude for every trial.
    amplitude_nu : float
        The hyperprior's degrees of freedom.
    mismatch_ratio : tuple of (float, float)
        Thigh and shank: the postures' mismatch against the prior's prediction of it.

    Raises
    ------
    InputError
        If a value is out of its range (an unknown landmark, a negative SD, a length scale or
        time scale that is not positive, a prior's SD that is not positive); its ``parameter``
        names the field.
    """

    rotation_rate: tuple = ROTATION_RATE
    translation_rate: tuple = TRANSLATION_RATE
    length_scale: tuple = LENGTH_SCALE
    lag_s: float = LAG_S
    landmark_sd_mm: Mapping[str, float] = field(default_factory=lambda: LANDMARK_SD_MM)
    shape: bool = True
    landmarks: bool = True
    floor_rotation: tuple = FLOOR_ROTATION
    floor_translation: tuple = FLOOR_TRANSLATION
    floor_time_s: float = FLOOR_TIME_S
    landmark_posterior: bool = True
    coupling_prior: Mapping[str, tuple] = field(default_factory=lambda: COUPLING_PRIOR)
    axis_prior: Mapping[str, tuple] = field(default_factory=lambda: AXIS_PRIOR)
    axis_nu: float = AXIS_NU
    amplitude_sd: float = AMPLITUDE_SD
    amplitude_nu: float = AMPLITUDE_NU
    mismatch_ratio: tuple = MISMATCH_RATIO

    def __post_init__(self):
        sd = dict(LANDMARK_SD_MM)
        for key, value in dict(self.landmark_sd_mm).items():
            if key not in LANDMARK_SD_MM:
                raise InputError(
                    f"Expected landmark SDs for {', '.join(LANDMARK_NAMES)}, got {key!r}; correct the name.",
                    parameter="landmark_sd_mm",
                )
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"Expected a non-negative landmark SD for {key} in mm, got {value!r}.",
                                 parameter="landmark_sd_mm")
            sd[key] = float(value)
        object.__setattr__(self, "landmark_sd_mm", FrozenDict(sd))
        scale = np.asarray(self.length_scale, float)
        if scale.shape != (len(INPUTS),) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise InputError(f"Expected two positive length scales (rad), got {self.length_scale!r}.",
                             parameter="length_scale")
        if not (np.isfinite(self.lag_s) and self.lag_s >= 0):
            raise InputError(f"Expected a non-negative tissue lag in s, got {self.lag_s!r}.", parameter="lag_s")
        for name, value, shape_ in (("floor_rotation", self.floor_rotation, (2, 3)),
                                    ("floor_translation", self.floor_translation, (2,))):
            arr = np.asarray(value, float)
            if arr.shape != shape_ or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise InputError(f"Expected {name} as non-negative SDs of shape {shape_}, got {value!r}.",
                                 parameter=name)
        if not (np.isfinite(self.floor_time_s) and self.floor_time_s > 0):
            raise InputError(f"Expected a positive floor time scale in s, got {self.floor_time_s!r}.",
                             parameter="floor_time_s")
        coupling = dict(self.coupling_prior)
        if set(coupling) != set(COUPLING_PRIOR) or not all(
                len(v) == 2 and np.all(np.isfinite(v)) and v[1] > 0 for v in coupling.values()):
            raise InputError(f"Expected a coupling prior (mean, SD > 0) for {', '.join(COUPLING_PRIOR)}, "
                             f"got {coupling!r}.", parameter="coupling_prior")
        object.__setattr__(self, "coupling_prior", FrozenDict({k: tuple(map(float, v)) for k, v in coupling.items()}))
        axis = dict(self.axis_prior)
        if set(axis) != set(AXIS_PRIOR) or not all(
                len(v) == 2 and np.all(np.isfinite(v)) and v[1] > 0 for v in axis.values()):
            raise InputError(f"Expected a functional-axis prior (mean, SD > 0) for {', '.join(AXIS_PRIOR)}, got {axis!r}.",
                             parameter="axis_prior")
        object.__setattr__(self, "axis_prior", FrozenDict({k: tuple(map(float, v)) for k, v in axis.items()}))
        if not (np.isfinite(self.axis_nu) and self.axis_nu > 0):
            raise InputError(f"Expected positive degrees of freedom of the functional-axis prior, got {self.axis_nu!r}.",
                             parameter="axis_nu")
        if not (np.isfinite(self.amplitude_sd) and self.amplitude_sd >= 0):
            raise InputError(f"Expected a non-negative spread of the artefact's amplitude, got {self.amplitude_sd!r}.",
                             parameter="amplitude_sd")
        if not self.amplitude_nu > 0:
            raise InputError(f"Expected positive degrees of freedom of the amplitude's hyperprior, got "
                             f"{self.amplitude_nu!r}.", parameter="amplitude_nu")
        ratio = np.asarray(self.mismatch_ratio, float)
        if ratio.shape != (2,) or not np.all(np.isfinite(ratio)) or np.any(ratio <= 0):
            raise InputError(f"Expected two positive mismatch ratios (thigh, shank), got {self.mismatch_ratio!r}.",
                             parameter="mismatch_ratio")
        object.__setattr__(self, "mismatch_ratio", tuple(map(float, ratio)))

    def to_dict(self) -> dict:
        """JSON-ready record of the prior (SI units, landmark SDs in mm)."""
        return {
            "shape": self.shape, "landmarks": self.landmarks,
            "rotation_rate_rad_per_rad": np.asarray(self.rotation_rate).tolist(),
            "translation_rate_m_per_rad": np.asarray(self.translation_rate).tolist(),
            "length_scale_rad": list(self.length_scale), "lag_s": self.lag_s,
            "landmark_sd_mm": dict(self.landmark_sd_mm),
            "floor_rotation_rad": np.asarray(self.floor_rotation).tolist(),
            "floor_translation_m": list(self.floor_translation), "floor_time_s": self.floor_time_s,
            "landmark_posterior": self.landmark_posterior,
            "coupling_prior": {k: list(v) for k, v in self.coupling_prior.items()},
            "axis_prior_rad": {k: list(v) for k, v in self.axis_prior.items()}, "axis_nu": self.axis_nu,
            "amplitude_sd": self.amplitude_sd, "amplitude_nu": self.amplitude_nu,
            "mismatch_ratio": list(self.mismatch_ratio),
        }

    @property
    def floor_sd(self) -> np.ndarray:
        """The floor's SD per segment, kind (rotation rad, translation m) and axis, shape (2, 2, 3)."""
        return np.stack([np.asarray(self.floor_rotation, float),
                         np.repeat(np.asarray(self.floor_translation, float)[:, None], 3, axis=1)], axis=1)

    @property
    def has_floor(self) -> bool:
        """Whether any floor SD is above zero."""
        return bool(self.floor_sd.any())


def band_statement(prior: DiscrepancyPrior | None, has_landmarks: bool = True) -> str:
    """One line saying what the bands include and what they do not."""
    parts = ["marker noise and non-rigid misfit"]
    if prior is not None and prior.shape:
        parts.append("rigid cluster-to-bone motion the shape model does not explain (growing away from the "
                     "calibrated postures, with tissue lag" + (", and a part the knee angles do not predict"
                                                              if prior.has_floor else "")
                     + "; sized on bone-level truth)")
    landmarks = prior is not None and prior.landmarks and has_landmarks
    if landmarks:
        parts.append("landmark palpation error shared by the whole trial" + (
            ", conditioned on the cross-talk the trial shows" if prior.landmark_posterior else ""))
    excluded = ["errors in the marker labels", "joint-axis definitions other than the model file's"]
    if not landmarks:
        excluded.insert(0, "landmark (calibration) error")
    if prior is None or not prior.shape:
        excluded.insert(0, "rigid soft-tissue artefact")
    return (f"Bands include {'; '.join(parts)}. Not included: {'; '.join(excluded)}. Bands are pointwise (per "
            "frame); the <angle>_curve_lower/_upper columns hold the simultaneous band over the whole curve.")
