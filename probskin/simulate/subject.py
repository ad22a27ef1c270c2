"""A simulated subject: options, parameters, and the recording of postures and trials.

One recording (:meth:`Subject.record`) goes:

1. the protocol gives the drive (prescribed flexion, voluntary rotation) per frame, with a
   tiny sway in static postures;
2. the knee couples it (screw-home, ab/adduction, tibio-femoral translation) into the
   shank's pose relative to the thigh, :func:`probskin.kinematics.knee_rotation` plus the
   translation; the thigh is seated (hip at ~90°, thigh horizontal, its proximal axis along
   lab -X) and drifts by ~1–2° and a few mm;
3. the **true knee angles** are the recipe of :mod:`probskin.conventions` applied to the true
   bony landmarks (greater trochanter, epicondyles, malleoli; knee centre = mid-epicondyles)
   in every frame — what a perfect calibration measures; with palpation error, the same recipe
   applied to the palpated landmarks carried by the true bones gives the truth as those
   landmarks define it (``angles_palpated``): what compensating the artefact alone can reach;
4. the skin markers move with their bone plus the STA (:mod:`probskin.simulate.sta`),
   driven by the lagged true angles, plus i.i.d. Gaussian measurement noise.

Coordinates are computed for the right leg; a left leg is its mirror image in lab Z
(hip at negative Z), which gives the same knee angles.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from probskin import conventions as cv
from probskin.config.model import CalibrationSource, KneeModel
from probskin.errors import InputError
from probskin.kinematics import knee_angles, knee_rotation, transform_points
from probskin.readers.trial import MarkerTrial
from probskin.simulate import protocol
from probskin.simulate.geometry import LANDMARK_POINTS, SHANK_LANDMARKS, THIGH_LANDMARKS, Geometry, skin_markers
from probskin.simulate.knee import KneeCoupling, RangeOfMotion
from probskin.simulate.parameters import RANGES, REFERENCES
from probskin.simulate.sta import EXACT_MODES, STA_MODES, SoftTissueModel

LANDMARK_OPTIONS = ("palpated", "skin")
#: Seated thigh: its x (anterior) along lab +Y, its y (proximal) along lab -X, z along +Z.
SEATED_THIGH = Rotation.from_euler("z", 90.0, degrees=True)
#: Knee centre of the seated right leg in the lab, m (a left leg's is mirrored in Z).
KNEE_CENTRE_LAB_M = np.array([0.45, 0.50, 0.15])
KNEE_CENTRE_LAB_M.flags.writeable = False
#: Thigh drift during motion trials: bound per rotation-vector component (rad) and per
#: translation component (m), each a sum of slow sinusoids (seed: "without moving the thigh").
THIGH_DRIFT = (np.deg2rad(1.0), 2e-3)
#: Sway during static postures: thigh (rad, m) and each of prescribed flexion and voluntary
#: rotation (rad); the knee angles move by at most ~0.5°.
STATIC_THIGH_SWAY = (np.deg2rad(0.2), 0.5e-3)
STATIC_KNEE_SWAY = np.deg2rad(0.3)
#: Palpation error SD per coordinate of each digitised landmark, mm (``SimOptions.palpation``):
#: greater trochanter 15-20 mm intra- and inter-examiner (Della Croce et al. 1999); a knee
#: landmark 8 mm within and 12 mm between raters, used for the epicondyles; malleoli assumed.
PALPATION_SD_MM = {"GT": 10.0, "LE": 6.0, "ME": 6.0, "LM": 4.0, "MM": 4.0}
#: Frequency band of drift and sway, Hz.
_DRIFT_BAND_HZ = (0.05, 0.5)


def _slow_wander(rng: np.random.Generator, time_s: np.ndarray, bound: float, size: int) -> np.ndarray:
    """Sum of three slow sinusoids per column, bounded by ``bound``; shape (n_frames, size)."""
    freq = rng.uniform(*_DRIFT_BAND_HZ, size=(3, size))
    phase = rng.uniform(0.0, 2 * np.pi, size=(3, size))
    weight = rng.dirichlet(np.ones(3), size=size).T
    return bound * np.einsum("ks,nks->ns", weight, np.sin(2 * np.pi * freq * time_s[:, None, None] + phase))


@dataclass(frozen=True)
class SimOptions:
    """What to simulate.

    Attributes
    ----------
    side : {"right", "left"}
    landmarks : {"palpated", "skin"}
        ``"palpated"``: pointer-digitised bony points, present in static trials only
        (CAST). ``"skin"``: skin markers on the landmarks, in every trial and in the
        clusters (the seed's protocol).
    sta : {"realistic", "zero", "linear_flexion", "linear_internal_rotation", "bilinear"}
        See :mod:`probskin.simulate.sta`.
    noise_mm : float
        Standard deviation of the i.i.d. Gaussian measurement noise per coordinate, mm.
    rate_hz : float
        Sampling rate (the seed recorded at 50 Hz).
    knee_translation : bool
        Tibio-femoral translation.
    screw_home : bool
        The internal rotation the tibia gains as the knee flexes (8–15°). Without it a
        flexion trial is pure flexion: no tibial rotation at all, so no rotation-driven
        artefact either (the case where a flexion-only shape model has nothing to miss).
    palpation : bool
        Palpation error of the pointer-digitised landmarks (``landmarks="palpated"`` only):
        each landmark is digitised off its bony point by an isotropic Gaussian offset in the
        bone frame, drawn once per subject and shared by every static (the examiner's
        systematic error), SD per coordinate from :data:`PALPATION_SD_MM`.

    Notes
    -----
    The exact STA modes (all but ``"realistic"``) force ``knee_translation=False`` and
    ``landmarks="palpated"``, so that the knee centre is fixed in both bones and the recipe
    shank frame is bone-fixed; the stored fields show the values used.
    """

    side: str = "right"
    landmarks: str = "palpated"
    sta: str = "realistic"
    noise_mm: float = 0.3
    rate_hz: float = 50.0
    knee_translation: bool = True
    screw_home: bool = True
    palpation: bool = False

    def __post_init__(self):
        cv.side_sign(self.side)
        if self.landmarks not in LANDMARK_OPTIONS:
            raise InputError(f"Expected landmarks 'palpated' or 'skin', got {self.landmarks!r}.")
        if self.sta not in STA_MODES:
            raise InputError(f"Expected sta one of {', '.join(STA_MODES)}, got {self.sta!r}.")
        if not (np.isfinite(self.noise_mm) and self.noise_mm >= 0):
            raise InputError(f"Expected a non-negative noise_mm, got {self.noise_mm!r}.")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"Expected a positive rate_hz, got {self.rate_hz!r}.")
        if self.sta in EXACT_MODES:
            object.__setattr__(self, "knee_translation", False)
            object.__setattr__(self, "landmarks", "palpated")


@dataclass(frozen=True, eq=False)
class Recording:
    """One simulated recording.

    Attributes
    ----------
    trial : MarkerTrial
        The markers, with noise.
    angles : ndarray, shape (n_frames, 3), rad
        True knee angles (flexion, adduction, internal rotation) of the bony landmarks.
    angles_palpated : ndarray, shape (n_frames, 3), rad
        The knee angles of the true bone poses in the anatomical frames the palpated landmarks
        define (each landmark off its bony point by the subject's palpation offset, carried by its
        bone): the truth an estimator free of soft-tissue artefact reaches with this subject's
        calibrations. Equal to ``angles`` without palpation error.
    sta_m : ndarray, shape (n_frames, n_markers, 3), m
        Each marker's STA displacement in its bone frame (trial label order; zero for
        palpated landmarks), without noise.
    R_lab_thigh, R_lab_shank : ndarray, shape (n_frames, 3, 3)
        True anatomical frames (the recipes applied to the true bony landmarks).
    kjc_lab : ndarray, shape (n_frames, 3), m
        True knee joint centre (mid-epicondyles), the origin of both frames.
    """

    trial: MarkerTrial
    angles: np.ndarray
    angles_palpated: np.ndarray
    sta_m: np.ndarray
    R_lab_thigh: np.ndarray
    R_lab_shank: np.ndarray
    kjc_lab: np.ndarray

    def __post_init__(self):
        for name in ("angles", "angles_palpated", "sta_m", "R_lab_thigh", "R_lab_shank", "kjc_lab"):
            getattr(self, name).flags.writeable = False


@dataclass(frozen=True, eq=False)
class Subject:
    """All per-subject parameters of the simulation.

    Attributes
    ----------
    options : SimOptions
    geometry : Geometry
        Bony landmarks and marker sites in the bone frames.
    rom : RangeOfMotion
        Posture extremes.
    knee : KneeCoupling
        Screw-home, ab/adduction and tibio-femoral translation.
    thigh_tilt : ndarray, shape (3,), rad
        Rotation vector of the seated thigh's tilt from horizontal-forward (lab frame).
    sta : SoftTissueModel
    seed : mapping
        ``entropy`` and ``spawn_key`` of the generator the parameters were drawn from.
    palpation_m : mapping
        Landmark point -> its palpation offset in the bone frame, m (empty: none).
    """

    options: SimOptions
    geometry: Geometry
    rom: RangeOfMotion
    knee: KneeCoupling
    thigh_tilt: np.ndarray
    sta: SoftTissueModel
    seed: Mapping = dataclasses.field(default_factory=dict)
    palpation_m: Mapping = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        tilt = np.array(self.thigh_tilt, float)
        tilt.flags.writeable = False
        object.__setattr__(self, "thigh_tilt", tilt)

    @classmethod
    def random(cls, rng: np.random.Generator, options: SimOptions = SimOptions()) -> "Subject":
        """Draw a subject.

        Geometry, range of motion, knee coupling and thigh tilt are drawn first, in the same way
        for every option, so subjects drawn from equal generators share their anatomy;
        the STA is drawn last.
        """
        seq = rng.bit_generator.seed_seq
        seed = {"entropy": getattr(seq, "entropy", None), "spawn_key": list(getattr(seq, "spawn_key", ()))}
        geometry = Geometry.random(rng)
        rom = RangeOfMotion.random(rng)
        knee = KneeCoupling.random(rng, translation=options.knee_translation, screw_home=options.screw_home)
        tilt = RANGES["thigh_tilt"].draw(rng, 3)
        sites = {seg: {name: geometry.points(seg)[name] for name in skin_markers(seg, options.landmarks)}
                 for seg in cv.SEGMENTS}
        sta = SoftTissueModel.random(rng, options.sta, sites, rom, knee)
        palpation = {}
        if options.palpation and options.landmarks == "palpated":
            palpation = {p: rng.normal(0.0, sd / cv.MM_PER_M, 3) for p, sd in PALPATION_SD_MM.items()}
        return cls(options, geometry, rom, knee, tilt, sta, seed, palpation)

    # --- labels and the model file ---------------------------------------------------
    def label(self, point: str) -> str:
        """Marker label of a simulator point, e.g. ``"LE"`` -> ``"RLE"``."""
        return ("R" if self.options.side == "right" else "L") + point

    @property
    def landmark_labels(self) -> dict[str, str]:
        """Model-file landmark name -> marker label."""
        return {name: self.label(point) for name, point in LANDMARK_POINTS.items()}

    def cluster_labels(self, segment: str) -> tuple[str, ...]:
        """Labels of a segment's cluster markers (tracked in motion)."""
        return tuple(self.label(p) for p in self.sta.segments[segment].markers)

    def model(self, folder: Path) -> KneeModel:
        """The model file contents for this subject: calibrations ``folder/static_<posture>.trc`` in
        :data:`~probskin.simulate.protocol.POSTURES` order, ``path`` ``folder/model.toml``."""
        folder = Path(folder)
        return KneeModel(
            side=self.options.side,
            landmarks=self.landmark_labels,
            segments={seg: self.cluster_labels(seg) for seg in cv.SEGMENTS},
            calibrations={p: CalibrationSource(p, folder / f"static_{p}.trc") for p in protocol.POSTURES},
            path=folder / "model.toml",
        )

    # --- recordings ------------------------------------------------------------------
    def static(self, posture: str, rng: np.random.Generator) -> MarkerTrial:
        """A ~1 s quasi-static posture (one of :data:`~probskin.simulate.protocol.POSTURES`) with noise."""
        if posture not in protocol.POSTURES:
            raise InputError(f"Expected a posture among {', '.join(protocol.POSTURES)}, got {posture!r}.")
        return self.record(posture, rng).trial

    def motion(self, trial: str, rng: np.random.Generator) -> tuple[MarkerTrial, np.ndarray]:
        """A motion trial (one of :data:`~probskin.simulate.protocol.TRIALS`) and its true knee angles.

        Returns
        -------
        trial : MarkerTrial
        angles : ndarray, shape (n_frames, 3), rad
            Flexion, adduction, internal rotation of the true bony landmarks.
        """
        if trial not in protocol.TRIALS:
            raise InputError(f"Expected a trial among {', '.join(protocol.TRIALS)}, got {trial!r}.")
        rec = self.record(trial, rng)
        return rec.trial, rec.angles

    def record(self, name: str, rng: np.random.Generator) -> Recording:
        """Simulate a static posture or a motion trial.

        Parameters
        ----------
        name : str
            A posture of :data:`~probskin.simulate.protocol.POSTURES` or a trial of
            :data:`~probskin.simulate.protocol.TRIALS`.
        rng : numpy Generator
            Draws the sway or drift, then the noise.

        Returns
        -------
        Recording
        """
        opts = self.options
        is_static = name in protocol.POSTURES
        if not (is_static or name in protocol.TRIALS):
            raise InputError(
                f"Expected a posture ({', '.join(protocol.POSTURES)}) or a trial "
                f"({', '.join(protocol.TRIALS)}), got {name!r}."
            )
        n = protocol.n_frames(name, opts.rate_hz)
        time_s = np.arange(n) / opts.rate_hz
        if is_static:
            flexion, rotation = protocol.posture_drive(self.rom, name)
            sway = _slow_wander(rng, time_s, STATIC_KNEE_SWAY, 2)
            flexion, rotation = flexion + sway[:, 0], rotation + sway[:, 1]
            drift = STATIC_THIGH_SWAY
        else:
            flexion, rotation = protocol.trial_drive(self.rom, name, n)
            drift = THIGH_DRIFT
        R_thigh = (Rotation.from_rotvec(_slow_wander(rng, time_s, drift[0], 3))
                   * Rotation.from_rotvec(self.thigh_tilt) * SEATED_THIGH).as_matrix()
        o_thigh = KNEE_CENTRE_LAB_M + _slow_wander(rng, time_s, drift[1], 3)
        R_shank = R_thigh @ knee_rotation(self.knee.angles(flexion, rotation), "right")
        o_shank = o_thigh + np.einsum("nij,nj->ni", R_shank, self.knee.translation(flexion))
        poses = {"thigh": (R_thigh, o_thigh), "shank": (R_shank, o_shank)}
        mirror = np.array([1.0, 1.0, cv.side_sign(opts.side)])

        def to_lab(segment, local):
            return transform_points(*poses[segment], local) * mirror

        segment_of = {**dict.fromkeys(THIGH_LANDMARKS, "thigh"), **dict.fromkeys(SHANK_LANDMARKS, "shank")}

        def landmark(point, offset=0.0):
            seg = segment_of[point]
            return to_lab(seg, (self.geometry.points(seg)[point] + offset)[None])[:, 0]

        def recipe(points):
            R_thigh_lab, kjc_lab = cv.thigh_frame(points["GT"], points["LE"], points["ME"], opts.side)
            R_shank_lab, _ = cv.shank_frame(kjc_lab, points["LM"], points["MM"], opts.side)
            return R_thigh_lab, R_shank_lab, kjc_lab

        bony = {p: landmark(p) for p in segment_of}
        palpated = {p: landmark(p, self.palpation_m.get(p, 0.0)) for p in segment_of} if self.palpation_m else bony
        R_lab_thigh, R_lab_shank, kjc = recipe(bony)
        angles = knee_angles(R_lab_thigh, R_lab_shank, opts.side)
        angles_palpated = knee_angles(*recipe(palpated)[:2], opts.side) if self.palpation_m else angles.copy()

        points, positions, sta = [], [], []
        if is_static and opts.landmarks == "palpated":
            points += list(bony)
            positions.append(np.stack([palpated[p] for p in bony], axis=1))
            sta.append(np.zeros((n, len(bony), 3)))
        for seg, (local, u) in self._displacements(self.sta.lagged(angles, opts.rate_hz)).items():
            points += list(self.sta.segments[seg].markers)
            positions.append(to_lab(seg, local + u))
            sta.append(u * mirror)
        positions = np.concatenate(positions, axis=1)
        positions = positions + rng.normal(0.0, opts.noise_mm / cv.MM_PER_M, positions.shape)
        trial = MarkerTrial.from_arrays([self.label(p) for p in points], positions, opts.rate_hz,
                                        source=f"simulated {name}")
        return Recording(trial, angles, angles_palpated, np.concatenate(sta, axis=1), R_lab_thigh, R_lab_shank, kjc)

    def _displacements(self, angles: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per segment: neutral sites (m, 3) and STA displacement (n, m, 3), right-leg form."""
        out = {}
        for seg in cv.SEGMENTS:
            local = np.array([self.geometry.points(seg)[p] for p in self.sta.segments[seg].markers])
            out[seg] = local, self.sta.displacement(seg, local, angles)
        return out

    def quasi_static_sta(self, angles: np.ndarray) -> np.ndarray:
        """STA of the cluster markers held still at given knee angles (no lag).

        Parameters
        ----------
        angles : ndarray, shape (n_frames, 3), rad

        Returns
        -------
        ndarray, shape (n_frames, n_cluster_markers, 3), m
            Bone-frame displacements of the thigh then the shank cluster markers, in
            :meth:`cluster_labels` order. The difference from a recording's ``sta_m`` is the
            tissue lag's share of the artefact.
        """
        mirror = np.array([1.0, 1.0, cv.side_sign(self.options.side)])
        return np.concatenate([u for _, u in self._displacements(angles).values()], axis=1) * mirror

    # --- provenance ------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Every parameter, SI units (m, rad, s), JSON-ready; with the ranges and their sources."""
        postures = {}
        for p in protocol.POSTURES:
            f, r = protocol.posture_drive(self.rom, p)
            postures[p] = {"prescribed_flexion_rad": f, "voluntary_rotation_rad": r}
        return {
            "units": "SI (m, rad, s); bone-frame coordinates of the right-leg form (x anterior, "
                     "y proximal, z lateral); a left leg is their mirror image z -> -z",
            "options": dataclasses.asdict(self.options),
            "seed": dict(self.seed),
            "labels": {"landmarks": self.landmark_labels,
                       "segments": {seg: list(self.cluster_labels(seg)) for seg in cv.SEGMENTS}},
            "geometry": self.geometry.to_dict(),
            "range_of_motion_rad": dataclasses.asdict(self.rom),
            "knee": dataclasses.asdict(self.knee),
            "posture_drives": postures,
            "trial_frames": {t: protocol.n_frames(t, self.options.rate_hz) for t in protocol.TRIALS},
            "thigh_tilt_rad": self.thigh_tilt.tolist(),
            "palpation_m": {p: np.asarray(v).tolist() for p, v in self.palpation_m.items()},
            "seated": {"knee_centre_lab_m": KNEE_CENTRE_LAB_M.tolist(),
                       "thigh_drift_bound": {"rotation_rad": THIGH_DRIFT[0], "translation_m": THIGH_DRIFT[1]},
                       "static_thigh_sway_bound": {"rotation_rad": STATIC_THIGH_SWAY[0],
                                                   "translation_m": STATIC_THIGH_SWAY[1]},
                       "static_knee_sway_bound_rad": STATIC_KNEE_SWAY},
            "sta": self.sta.to_dict(),
            "parameter_ranges": {k: r.to_dict() for k, r in RANGES.items()},
            "references": REFERENCES,
        }
