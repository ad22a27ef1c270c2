"""Soft-tissue artefact (STA): skin-marker displacement relative to the bone.

The displacement of skin marker j of segment k, in the bone frame, is driven by three
*features* x(θ) of the knee angles θ the tissue responds to:

    u_kj = R(ω_k(x)) (p_kj - c_k) + c_k + τ_k(x) - p_kj  +  D_kj x

- a rigid cluster motion (rotation vector ω_k = Ω_k x about the pivot c_k, translation
  τ_k = T_k x), the dominant part of STA (Andersen et al. 2012: four modes hold 95 % of the
  thigh STA), driven by joint angles (Bonci et al. 2014; Barré et al. 2017);
- a per-marker deformation D_kj x, a few mm on technical markers, more on skin markers over
  bony landmarks near the knee (Akbarshahi et al. 2010).

In the realistic mode the rigid part is multiplied by the subject's artefact amplitude a_k
(:class:`~probskin.simulate.amplitude.RigidAmplitude`): ω_k = a_k Ω_k x, τ_k = a_k T_k x, with
Ω_k, T_k drawn at the literature's size and a_k drawn from the fitted discrepancy prior's spread
about :data:`~probskin.simulate.parameters.RIGID_AMPLITUDE_SCALE`, so that the calibration
mismatch is as large as the prior fitted on bone-level truth predicts.

Modes:

- ``"realistic"``: x = (h(f), q(ρ), (h(f) - h(90°)) q(ρ)) with f the flexion, ρ the internal
  rotation minus its neutral value at 90° flexion, h a saturating function of flexion
  (1 at full flexion) and q = tanh-shaped rotation (±1 near full rotation). The angles are
  the true knee angles passed through a first-order low-pass filter (tissue lag, so the
  artefact grows with speed). The shank's rotation column holds the axial lag: the shank
  skin turns about the tibia's long axis by -k q(ρ), k = 0.3–0.5, so rigid fits underestimate
  rotation ranges (Fiorentino et al. 2017; Benoit et al. 2006).
- exact modes (no lag, no rigid part, x = (f, r, f r) with r the internal rotation):
  ``"zero"`` (u = 0), ``"linear_flexion"`` (u = D[:, 0] f), ``"linear_internal_rotation"``
  (u = D[:, 1] r), ``"bilinear"`` (u = D x): the displacement is then exactly affine or
  bilinear in the true knee angles, for exact-recovery tests of the shape models.

References
----------
The studies each amplitude is taken from are cited once, beside its range, in
:mod:`probskin.simulate.parameters` (:data:`~probskin.simulate.parameters.REFERENCES` gives them
in full).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation

from probskin.conventions import SEGMENTS
from probskin.frozen import FrozenDict, readonly
from probskin.simulate.amplitude import RigidAmplitude
from probskin.simulate.knee import RIGHT_ANGLE, KneeCoupling, RangeOfMotion, saturating
from probskin.simulate.parameters import RANGES, RIGID_AMPLITUDE_SCALE

STA_MODES = ("realistic", "zero", "linear_flexion", "linear_internal_rotation", "bilinear")
EXACT_MODES = STA_MODES[1:]
FEATURES = ("flexion", "rotation", "flexion_x_rotation")
#: Axis weights (x anterior, y long axis, z lateral) of the random directions of the
#: flexion-driven rigid rotation and translation: mostly axial / sagittal, and mostly
#: proximal-distal sliding (assumed).
_ROTATION_AXIS_WEIGHTS = np.array([0.5, 1.0, 1.0])
_TRANSLATION_AXIS_WEIGHTS = np.array([0.5, 1.0, 0.5])
#: Deformation range (a key of RANGES) of each skin-marker site.
DEFORMATION_RANGE = {
    "GT": "deformation_trochanter", "LE": "deformation_epicondyles", "ME": "deformation_epicondyles",
    "LM": "deformation_malleoli", "MM": "deformation_malleoli",
    "FH": "deformation_fibula_tuberosity", "TT": "deformation_fibula_tuberosity",
    **{f"TH{i}": "deformation_thigh_technical" for i in range(1, 5)},
    **{f"SH{i}": "deformation_shank_technical" for i in range(1, 5)},
}
#: Skin markers over the two epicondyles, and over the two malleoli, deform mostly together
#: (the skin over the joint slides as one sheet): their deformation directions are a
#: segment-wide shared direction plus this much of their own (assumed).
PAIRED_SITES = ("LE", "ME", "LM", "MM")
PAIRED_OWN = 0.5


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _direction(rng: np.random.Generator, weights=1.0) -> np.ndarray:
    return _unit(rng.normal(size=3) * weights)


@dataclass(frozen=True, eq=False)
class SegmentArtefact:
    """The STA of one segment's skin markers.

    Attributes
    ----------
    markers : tuple of str
        Skin-marker sites (simulator names, e.g. ``"TH1"``), in the order of ``deformation``.
    pivot : ndarray, shape (3,), m
        Centre of the rigid cluster rotation in the bone frame: the markers' centroid
        projected on the bone's long axis, so that axial rotation is the skin sleeve turning
        about the bone.
    rotation : ndarray, shape (3, 3), rad
        Row i: cluster rotation vector per unit of feature i, at amplitude 1.
    translation : ndarray, shape (3, 3), m
        Row i: cluster translation per unit of feature i, at amplitude 1.
    deformation : ndarray, shape (n_markers, 3, 3), m
        ``deformation[j, i]``: marker j's own displacement per unit of feature i.
    """

    markers: tuple[str, ...]
    pivot: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    deformation: np.ndarray

    def __post_init__(self):
        for name in ("pivot", "rotation", "translation", "deformation"):
            object.__setattr__(self, name, readonly(getattr(self, name)))
        object.__setattr__(self, "markers", tuple(self.markers))

    def displacement(self, local: np.ndarray, x: np.ndarray, amplitude: float = 1.0) -> np.ndarray:
        """Displacement of the markers in the bone frame.

        Parameters
        ----------
        local : ndarray, shape (n_markers, 3), m
            The markers' neutral sites in the bone frame (order of ``markers``).
        x : ndarray, shape (n_frames, 3)
            Features.
        amplitude : float
            Factor of the rigid part (rotation vector and translation); the deformation keeps its size.

        Returns
        -------
        ndarray, shape (n_frames, n_markers, 3), m
        """
        arm = local - self.pivot
        R = Rotation.from_rotvec(amplitude * (x @ self.rotation)).as_matrix()
        rigid = np.einsum("nij,mj->nmi", R, arm) - arm + amplitude * (x @ self.translation)[:, None, :]
        return rigid + np.einsum("ni,mik->nmk", x, self.deformation)

    def to_dict(self) -> dict:
        return {"markers": list(self.markers), "pivot_m": self.pivot.tolist(),
                "rotation_rad": self.rotation.tolist(), "translation_m": self.translation.tolist(),
                "deformation_m": self.deformation.tolist()}


@dataclass(frozen=True, eq=False)
class SoftTissueModel:
    """A subject's STA: features of the knee angles and each segment's artefact.

    Attributes
    ----------
    mode : str
        One of :data:`STA_MODES`.
    lag_s : float, s
        Time constant of the tissue's first-order lag (0 in exact modes).
    flexion_scale : float, rad
        Curvature of the realistic flexion feature h(f) = (1 - exp(-f/scale)) / (1 - exp(-f_full/scale)).
    full_flexion : float, rad
        Flexion where h = 1.
    rotation_scale : float, rad
        Curvature of the realistic rotation feature q(ρ) = tanh(ρ/scale) / tanh(ρ_full/scale).
    rotation_neutral : float, rad
        Internal rotation at 90° flexion without voluntary rotation (ρ = 0 there).
    rotation_full : float, rad
        ρ_full, the larger of the full internal and external voluntary rotations.
    segments : mapping of str to SegmentArtefact
        ``"thigh"`` and ``"shank"``.
    amplitude : RigidAmplitude or None
        The subject's factor of each segment's rigid part (realistic mode); None: 1 (exact modes).
    """

    mode: str
    lag_s: float
    flexion_scale: float
    full_flexion: float
    rotation_scale: float
    rotation_neutral: float
    rotation_full: float
    segments: Mapping[str, SegmentArtefact]
    amplitude: RigidAmplitude | None = None

    def __post_init__(self):
        object.__setattr__(self, "segments", FrozenDict(dict(self.segments)))

    @classmethod
    def random(cls, rng: np.random.Generator, mode: str, sites: Mapping[str, Mapping[str, np.ndarray]],
               rom: RangeOfMotion, knee: KneeCoupling) -> "SoftTissueModel":
        """Draw a subject's STA.

        Parameters
        ----------
        rng : numpy Generator
        mode : str
            One of :data:`STA_MODES`.
        sites : mapping
            Per segment, skin-marker name -> neutral site in the bone frame, shape (3,), m.
        rom : RangeOfMotion
        knee : KneeCoupling
        """
        common = dict(full_flexion=rom.flexion, rotation_neutral=knee.neutral_rotation,
                      rotation_full=max(rom.internal, rom.external))
        if mode != "realistic":
            return cls(mode=mode, lag_s=0.0, flexion_scale=0.0, rotation_scale=0.0, **common,
                       segments={seg: _exact_segment(rng, mode, sites[seg], rom) for seg in SEGMENTS})
        lag_s, flexion_scale, rotation_scale = (
            RANGES[key].draw(rng) for key in ("sta_lag", "sta_flexion_scale", "sta_rotation_scale"))
        q_full = rotation_scale * np.tanh(common["rotation_full"] / rotation_scale)
        segments = {seg: _realistic_segment(rng, seg, sites[seg], q_full) for seg in SEGMENTS}
        return cls(mode=mode, lag_s=lag_s, flexion_scale=flexion_scale, rotation_scale=rotation_scale,
                   **common, segments=segments, amplitude=RigidAmplitude.draw(rng, RIGID_AMPLITUDE_SCALE))

    def features(self, angles: np.ndarray) -> np.ndarray:
        """Features x(θ) of knee angles.

        Parameters
        ----------
        angles : ndarray, shape (n, 3), rad
            Flexion, adduction, internal rotation.

        Returns
        -------
        ndarray, shape (n, 3)
            Columns as in :data:`FEATURES`.
        """
        f, r = angles[:, 0], angles[:, 2]
        if self.mode != "realistic":
            return np.stack([f, r, f * r], axis=-1)
        h = saturating(f, self.flexion_scale, self.full_flexion)
        h_right = saturating(RIGHT_ANGLE, self.flexion_scale, self.full_flexion)
        q = np.tanh((r - self.rotation_neutral) / self.rotation_scale) / np.tanh(
            self.rotation_full / self.rotation_scale)
        return np.stack([h, q, (h - h_right) * q], axis=-1)

    def lagged(self, angles: np.ndarray, rate_hz: float) -> np.ndarray:
        """The angles the tissue responds to: a first-order low-pass filter, at rest at the first frame.

        Parameters
        ----------
        angles : ndarray, shape (n, 3), rad
        rate_hz : float

        Returns
        -------
        ndarray, shape (n, 3), rad
            Equal to ``angles`` when ``lag_s`` is 0.
        """
        if self.lag_s == 0.0:
            return angles
        alpha = -np.expm1(-1.0 / (rate_hz * self.lag_s))
        start = angles[:1]
        return lfilter([alpha], [1.0, alpha - 1.0], angles - start, axis=0) + start

    def displacement(self, segment: str, local: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """Bone-frame displacement of a segment's skin markers.

        Parameters
        ----------
        segment : {"thigh", "shank"}
        local : ndarray, shape (n_markers, 3), m
            Neutral sites, in the order of ``segments[segment].markers``.
        angles : ndarray, shape (n_frames, 3), rad
            The knee angles the tissue responds to (already lagged).

        Returns
        -------
        ndarray, shape (n_frames, n_markers, 3), m
        """
        amplitude = 1.0 if self.amplitude is None else self.amplitude[segment]
        return self.segments[segment].displacement(local, self.features(angles), amplitude)

    def to_dict(self) -> dict:
        return {"mode": self.mode, "features": list(FEATURES), "lag_s": self.lag_s,
                "flexion_scale_rad": self.flexion_scale, "full_flexion_rad": self.full_flexion,
                "rotation_scale_rad": self.rotation_scale,
                "rotation_neutral_rad": self.rotation_neutral,
                "rotation_full_rad": self.rotation_full,
                "segments": {seg: art.to_dict() for seg, art in self.segments.items()},
                "rigid_amplitude": None if self.amplitude is None else self.amplitude.to_dict()}


def _pivot(sites: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.array([0.0, np.mean([p[1] for p in sites.values()]), 0.0])


def _exact_segment(rng, mode: str, sites: Mapping[str, np.ndarray], rom: RangeOfMotion) -> SegmentArtefact:
    """Per-marker affine/bilinear displacements of realistic size over the calibration range."""
    span_f = rom.flexion - rom.extension
    span_r = rom.internal + rom.external
    terms = [("exact_flexion", span_f, mode in ("linear_flexion", "bilinear")),
             ("exact_rotation", span_r, mode in ("linear_internal_rotation", "bilinear")),
             ("exact_interaction", span_f * span_r, mode == "bilinear")]
    deformation = np.array([[RANGES[key].draw(rng) / span * _direction(rng) if used else np.zeros(3)
                             for key, span, used in terms] for _ in sites])
    return SegmentArtefact(tuple(sites), _pivot(sites), np.zeros((3, 3)), np.zeros((3, 3)), deformation)


def _realistic_segment(rng, segment: str, sites: Mapping[str, np.ndarray], q_full: float) -> SegmentArtefact:
    """Rigid cluster motion plus per-marker deformation, sizes from :data:`RANGES` (the rigid part at
    amplitude 1: the literature's size)."""
    def draw(key, weights=1.0):
        return RANGES[key].draw(rng) * _direction(rng, weights)

    rotation = np.array([draw(f"{segment}_rotation", _ROTATION_AXIS_WEIGHTS),
                         draw("rotation_driven_rotation"), draw("interaction_rotation")])
    translation = np.array([draw(f"{segment}_translation", _TRANSLATION_AXIS_WEIGHTS),
                            draw("rotation_driven_translation"), draw("interaction_translation")])
    if segment == "shank":
        axial = -RANGES["axial_lag"].draw(rng) * q_full
        change = RANGES["axial_lag_interaction"].draw(rng) * rng.choice([-1.0, 1.0])
        rotation[1, 1] += axial
        rotation[2, 1] += axial * change
    shared = [_direction(rng) for _ in FEATURES]
    deformation = []
    for name in sites:
        amplitude = RANGES[DEFORMATION_RANGE[name]].draw(rng)
        fraction = RANGES["deformation_rotation_fraction"].draw(rng)
        own = [_direction(rng) for _ in FEATURES]
        if name in PAIRED_SITES:
            own = [_unit(c + PAIRED_OWN * o) for c, o in zip(shared, own, strict=True)]
        deformation.append(amplitude * np.array([1.0, fraction, fraction])[:, None] * own)
    return SegmentArtefact(tuple(sites), _pivot(sites), rotation, translation, np.array(deformation))
