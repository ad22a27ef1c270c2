"""The ISB soft-tissue-artefact open data: skin markers with the bone's true pose.

The format is that of Cereatti et al. (2017): per sample, subject and trial, and per segment
(``R_thigh``, ``L_shank``, ``pelvis`` …),

- ``gRa``: the bone's orientation in the global (lab) frame, one row-major 3 × 3 matrix per
  frame (n × 9), whose columns are the bone's axes;
- ``gta``: the bone frame's origin in the lab, mm (n × 3);
- ``mrk/Mxx``: each skin marker **in the bone frame**, mm (n × 3): the soft-tissue artefact
  is the motion of these points;
- ``ALs/NAME``: bone-fixed anatomical landmarks in the bone frame, mm, where the sample gives
  them (``LE``, ``ME``, ``LM``, ``MM``, ``HJC``, ``GT`` …);
- ``evt``: event frames, where given.

Samples come as XML (``dataSample_<LAB>_<task>.xml``) or as the MATLAB export of the same
tree (``.mat``). :func:`read_sta` reads either into a :class:`STASample`, which gives

- the skin markers in the lab (:meth:`STASample.markers`, a :class:`MarkerTrial` labelled
  ``thigh_M01`` …, ``shank_M01`` …), the input probskin sees;
- the bone-fixed landmarks in the lab (:meth:`STASample.landmarks_lab`), and from them the
  true knee angles in probskin's convention (:meth:`STASample.truth_angles`): per frame the
  frames of :mod:`probskin.conventions` built from the true landmarks, the shank's through
  the femoral knee centre of that frame, or, with ``tibia_fixed=True``, through the knee
  centre of a reference frame fixed in the tibia;
- a lab's statics (:meth:`STASample.static`): chosen frames of the skin markers with landmark
  markers at the true landmarks of those frames, as if the landmarks had been palpated
  exactly while the posture was held; with :meth:`STASample.knee_model` they calibrate as any
  lab's statics do (``Calibration.from_static``), and :func:`write_lab` writes them as TRC
  files with a model file, for the command line.

Samples without landmarks (bone pins with technical frames only, prosthesis frames) get them
placed on the bone frame's axes (:func:`nominal_landmarks`), from segment dimensions the
caller gives: the epicondyles at ± half the epicondylar width along z about the thigh's
origin, the hip centre along y; the malleoli likewise about the ankle centre, which is the
shank frame's origin when it lies far from the thigh's (Cappozzo et al. 1995 put it between
the malleoli) and one shank length below it otherwise.

References
----------
Cereatti A, Bonci T, Akbarshahi M, et al. (2017). Standardization proposal of soft tissue
artefact description for data sharing in human motion measurements. J Biomech 62:5-13.
doi:10.1016/j.jbiomech.2017.02.004
Cappozzo A, Catani F, Della Croce U, Leardini A (1995). Position and orientation in space of
bones during movement: anatomical frame definition and determination. Clin Biomech 10:171-178.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.config.model import CalibrationSource, KneeModel
from probskin.errors import InputError
from probskin.frozen import FrozenDict, readonly
from probskin.messages import clip
from probskin.readers.files import check_regular_file
from probskin.readers.sta_files import MAX_FILE_BYTES, load_tree, matrix, parse_rate, sample_events, text_fields  # noqa: F401
from probskin.readers.sta_lab import write_lab
from probskin.readers.trial import MarkerTrial, check_rate

#: The data set's landmark names and probskin's (model-file) names for those it uses.
LANDMARK_NAMES = FrozenDict({
    "LE": "lateral_epicondyle", "ME": "medial_epicondyle",
    "LM": "lateral_malleolus", "MM": "medial_malleolus",
    "HJC": "hip_centre", "GT": "greater_trochanter",
})
#: The segment each probskin landmark is fixed to.
LANDMARK_SEGMENT = FrozenDict({
    "lateral_epicondyle": "thigh", "medial_epicondyle": "thigh", "hip_centre": "thigh",
    "greater_trochanter": "thigh", "lateral_malleolus": "shank", "medial_malleolus": "shank",
})
#: Marker labels given to the landmarks in the statics :meth:`STASample.static` makes.
LANDMARK_LABELS = FrozenDict({name: short for short, name in LANDMARK_NAMES.items()})
#: Segment tags of the format: a side prefix and a segment name.
_SEGMENT_TAG = re.compile(r"^(?:(?P<side>[RL])_)?(?P<segment>thigh|shank|pelvis)$")
#: The bone frames' origins of thigh and shank are further apart than this (m) when the shank's
#: is at the ankle (Cappozzo 1995) rather than at the knee.
ANKLE_ORIGIN_DISTANCE_M = 0.15
#: Largest departure of a ``gRa`` matrix from a rotation (‖RᵀR − I‖, max entry) accepted.
MAX_ORTHOGONALITY_ERROR = 1e-3


@dataclass(frozen=True)
class BoneSegment:
    """One segment of a sample: the bone's pose, the skin markers and the landmarks on it.

    Attributes
    ----------
    name : {"thigh", "shank", "pelvis"}
    R_lab_bone : ndarray, shape (n_frames, 3, 3)
        The bone frame's orientation; columns are its axes in the lab.
    origin_lab_m : ndarray, shape (n_frames, 3), m
        The bone frame's origin in the lab.
    markers_bone_m : Mapping[str, ndarray of shape (n_frames, 3)], m
        Skin markers in the bone frame, by the file's labels (``M01`` …); NaN = gap.
    landmarks_bone_m : Mapping[str, ndarray of shape (3,)], m
        Bone-fixed landmarks in the bone frame, by the file's names (``LE``, ``HJC`` …).
    warning : str
        The segment's ``warning`` field ("" for none).
    """

    name: str
    R_lab_bone: np.ndarray
    origin_lab_m: np.ndarray
    markers_bone_m: Mapping[str, np.ndarray]
    landmarks_bone_m: Mapping[str, np.ndarray]
    warning: str = ""

    def __post_init__(self):
        for key in ("R_lab_bone", "origin_lab_m"):
            object.__setattr__(self, key, readonly(getattr(self, key)))
        for key in ("markers_bone_m", "landmarks_bone_m"):
            object.__setattr__(self, key, FrozenDict({k: readonly(v) for k, v in getattr(self, key).items()}))

    @property
    def n_frames(self) -> int:
        return self.R_lab_bone.shape[0]

    def to_lab(self, points_bone_m: np.ndarray) -> np.ndarray:
        """Points of the bone frame in the lab, frame by frame.

        Parameters
        ----------
        points_bone_m : ndarray, shape (3,) or (n_frames, 3), m

        Returns
        -------
        ndarray, shape (n_frames, 3), m
        """
        p = np.broadcast_to(np.asarray(points_bone_m, float), self.origin_lab_m.shape)
        return np.einsum("nij,nj->ni", self.R_lab_bone, p) + self.origin_lab_m

    def markers_lab(self) -> np.ndarray:
        """The skin markers in the lab, shape (n_frames, n_markers, 3), m, in label order."""
        local = np.stack(list(self.markers_bone_m.values()), axis=1)
        return np.einsum("nij,nmj->nmi", self.R_lab_bone, local) + self.origin_lab_m[:, None, :]


@dataclass(frozen=True)
class STASample:
    """One trial of the ISB STA open data.

    Attributes
    ----------
    source : str
        The file read.
    lab, task : str
        From the file name ``dataSample_<LAB>_<task>``; empty if it has another form.
    side : {"right", "left"}
        From the segments' prefix (``R_`` or ``L_``).
    rate_hz : float
    segments : Mapping[str, BoneSegment]
        ``"thigh"``, ``"shank"`` and, where given, ``"pelvis"``.
    events : Mapping[str, tuple of int]
        The ``evt`` fields as given (frame indices, in the file's own numbering).
    info : Mapping[str, str]
        The data set's and the subject's ``info`` fields (``subject.age`` …), as text.
    subject, trial : str
        Which ``subjNN`` and ``trialNN`` were read.
    """

    source: str
    lab: str
    task: str
    side: str
    rate_hz: float
    segments: Mapping[str, BoneSegment]
    events: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    info: Mapping[str, str] = field(default_factory=dict)
    subject: str = "subj01"
    trial: str = "trial01"

    def __post_init__(self):
        for key in ("segments", "events", "info"):
            object.__setattr__(self, key, FrozenDict(dict(getattr(self, key))))

    @property
    def name(self) -> str:
        """``LAB_task``, or the file's stem."""
        return f"{self.lab}_{self.task}" if self.lab else Path(self.source).stem

    @property
    def n_frames(self) -> int:
        return self.segments["thigh"].n_frames

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.rate_hz

    @property
    def has_landmarks(self) -> bool:
        """Whether the sample gives the landmarks probskin's frames need (both epicondyles, both
        malleoli and a hip centre or trochanter)."""
        return _landmarks_complete(self.given_landmarks())

    def cluster_labels(self, segment: str) -> tuple[str, ...]:
        """Marker labels of a segment's cluster in :meth:`markers` (``"thigh_M01"`` …)."""
        return tuple(f"{segment}_{label}" for label in self.segments[segment].markers_bone_m)

    def markers(self) -> MarkerTrial:
        """The thigh and shank skin markers in the lab: what a motion-capture system records.

        Returns
        -------
        MarkerTrial
            Labels ``thigh_Mxx`` then ``shank_Mxx``, positions in m, frame numbers from 1.
        """
        labels = [*self.cluster_labels("thigh"), *self.cluster_labels("shank")]
        positions = np.concatenate([self.segments[s].markers_lab() for s in cv.SEGMENTS], axis=1)
        return MarkerTrial.from_arrays(labels, positions, self.rate_hz, source=self.source)

    def given_landmarks(self) -> dict[str, np.ndarray]:
        """The sample's own landmarks probskin uses, by probskin name, in their bone frame (m)."""
        out = {}
        for seg in cv.SEGMENTS:
            for short, point in self.segments[seg].landmarks_bone_m.items():
                name = LANDMARK_NAMES.get(short)
                if name is not None and LANDMARK_SEGMENT[name] == seg:
                    out[name] = np.array(point)
        return out

    def landmarks(self, placed: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The landmarks to build frames from, in their bone frame (m): the sample's own, or ``placed``.

        Parameters
        ----------
        placed : mapping of probskin landmark name to ndarray (3,), m, optional
            Landmarks in the bone frame (:func:`nominal_landmarks`), used where given instead
            of the sample's.

        Raises
        ------
        InputError
            If neither gives both epicondyles, both malleoli and a hip centre or trochanter.
        """
        lm = {**self.given_landmarks(), **{k: np.asarray(v, float) for k, v in (placed or {}).items()}}
        if not _landmarks_complete(lm):
            missing = [n for n in (*cv.DISTAL_THIGH_LANDMARKS, *cv.SHANK_LANDMARKS) if n not in lm]
            if not any(n in lm for n in cv.PROXIMAL_THIGH_LANDMARKS):
                missing.append("hip_centre or greater_trochanter")
            raise InputError(
                f"Expected the landmarks probskin's frames need in {self.source}, got none for {', '.join(missing)}; "
                "place them in the bone frame with probskin.readers.sta_data.nominal_landmarks and pass them as landmarks=."
            )
        proximal = "hip_centre" if "hip_centre" in lm else "greater_trochanter"
        return {k: lm[k] for k in (*cv.DISTAL_THIGH_LANDMARKS, *cv.SHANK_LANDMARKS, proximal)}

    def landmarks_lab(self, placed: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The landmarks of :meth:`landmarks` in the lab, frame by frame: name -> (n_frames, 3), m."""
        return {k: self.segments[LANDMARK_SEGMENT[k]].to_lab(v) for k, v in self.landmarks(placed).items()}

    def truth_frames(self, placed: Mapping[str, np.ndarray] | None = None, tibia_fixed: bool = False,
                     reference_frame: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The true anatomical frames of thigh and shank, by probskin's recipes.

        Parameters
        ----------
        placed : mapping, optional
            As :meth:`landmarks`.
        tibia_fixed : bool
            False (probskin's convention): the shank frame of each frame passes through that
            frame's femoral knee centre, as a calibration's does at its posture. True: through
            the femoral knee centre of ``reference_frame``, fixed in the tibia, so the frame is
            the tibia's own.
        reference_frame : int
            0-based frame whose knee centre is fixed in the tibia when ``tibia_fixed``.

        Returns
        -------
        R_lab_thigh, R_lab_shank : ndarray, shape (n_frames, 3, 3)
        """
        lm = self.landmarks_lab(placed)
        proximal = next(k for k in cv.PROXIMAL_THIGH_LANDMARKS if k in lm)
        R_th, kjc = cv.thigh_frame(lm[proximal], lm["lateral_epicondyle"], lm["medial_epicondyle"], self.side)
        if tibia_fixed:
            if not 0 <= reference_frame < self.n_frames:
                raise InputError(f"Expected a reference frame in 0-{self.n_frames - 1}, got {reference_frame}.")
            shank = self.segments["shank"]
            local = shank.R_lab_bone[reference_frame].T @ (kjc[reference_frame] - shank.origin_lab_m[reference_frame])
            kjc = shank.to_lab(local)
        R_sh, _ = cv.shank_frame(kjc, lm["lateral_malleolus"], lm["medial_malleolus"], self.side)
        return R_th, R_sh

    def truth_angles(self, placed: Mapping[str, np.ndarray] | None = None, tibia_fixed: bool = False,
                     reference_frame: int = 0) -> np.ndarray:
        """The true knee angles (Grood & Suntay, probskin's signs) of every frame.

        Parameters
        ----------
        placed, tibia_fixed, reference_frame
            As :meth:`truth_frames`.

        Returns
        -------
        ndarray, shape (n_frames, 3), rad
            Flexion, adduction, internal rotation.
        """
        R_th, R_sh = self.truth_frames(placed, tibia_fixed, reference_frame)
        return np.stack(cv.knee_angles_from_matrix(np.swapaxes(R_th, -1, -2) @ R_sh, self.side), axis=-1)

    def static(self, frames: Sequence[int], placed: Mapping[str, np.ndarray] | None = None) -> MarkerTrial:
        """A static posture made of chosen frames: the skin markers plus landmark markers at the
        true landmarks of those frames (labels :data:`LANDMARK_LABELS`).

        Parameters
        ----------
        frames : sequence of int
            0-based frames of the sample (consecutive frames make a held posture's window).
        placed : mapping, optional
            As :meth:`landmarks`.

        Returns
        -------
        MarkerTrial
            Frame numbers are the chosen frames + 1, so a calibration names where it came from.
        """
        idx = np.asarray(list(frames), int)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= self.n_frames:
            raise InputError(f"Expected frames of {self.name} in 0-{self.n_frames - 1}, got {list(frames)}.")
        trial = self.markers()
        lm = self.landmarks_lab(placed)
        labels = [*trial.labels, *(LANDMARK_LABELS[k] for k in lm)]
        positions = np.concatenate([trial.positions_m[idx], np.stack([lm[k][idx] for k in lm], axis=1)], axis=1)
        return MarkerTrial(tuple(labels), self.rate_hz, positions, idx / self.rate_hz, idx + 1,
                           source=f"{self.source} frames {idx[0] + 1}-{idx[-1] + 1}")

    def knee_model(self, placed: Mapping[str, np.ndarray] | None = None,
                   calibrations: Mapping[str, CalibrationSource] | None = None) -> KneeModel:
        """The knee model of :meth:`markers` and :meth:`static`: landmark and cluster labels.

        Parameters
        ----------
        placed : mapping, optional
            As :meth:`landmarks` (only which proximal landmark is used matters here).
        calibrations : mapping of str to CalibrationSource, optional
            For a model written to a file (:func:`write_lab`); calibrating in memory passes the
            statics to ``Calibration.from_static`` directly.
        """
        names = self.landmarks(placed)
        return KneeModel(
            side=self.side, landmarks={k: LANDMARK_LABELS[k] for k in names},
            segments={s: self.cluster_labels(s) for s in cv.SEGMENTS}, calibrations=calibrations or {},
        )


def _landmarks_complete(lm: Mapping[str, np.ndarray]) -> bool:
    return all(n in lm for n in (*cv.DISTAL_THIGH_LANDMARKS, *cv.SHANK_LANDMARKS)) and any(
        n in lm for n in cv.PROXIMAL_THIGH_LANDMARKS)


# ----------------------------------------------------------------------------------------------
# reading (the files themselves: probskin.readers.sta_files)


#: Largest coordinate of a position in a sample (mm): beyond it, a value is not a position, and
#: squaring it (a landmark's distance) would overflow.
MAX_POSITION_MM = 1e9


def _struct(tree: dict, key: str, where: str, what: str) -> dict:
    """The structure ``tree[key]`` (markers or landmarks by name), or one sentence naming the field."""
    value = tree.get(key, {})
    if isinstance(value, str) and not value:
        return {}
    if not isinstance(value, dict):
        shape = getattr(value, "shape", None)
        got = f"a matrix of shape {shape}" if shape is not None else f"{type(value).__name__}"
        raise InputError(f"Expected {where}/{key} to be a structure of {what}, got {got}; each marker or landmark is "
                         "a field of its own in the data set's format.")
    return value


def _positions_m(value, where: str, columns: int) -> np.ndarray:
    """A field of positions in mm (:func:`~probskin.readers.sta_files.matrix`), in m, read-only."""
    arr = matrix(value, where, columns)
    big = np.abs(arr) > MAX_POSITION_MM
    if big.any():
        raise InputError(f"Expected positions of at most {MAX_POSITION_MM:.0e} mm in {where}, got "
                         f"{arr[big][0]:.3g} mm in row {int(np.flatnonzero(big.any(axis=1))[0]) + 1}; check that the "
                         "file is an STA sample.")
    out = arr / cv.MM_PER_M
    out.flags.writeable = False
    return out


def _rotations(value, where: str) -> np.ndarray:
    """The ``gRa`` field as (n, 3, 3) rotation matrices, checked block by block (no copy of the whole)."""
    flat = matrix(value, where, 9)
    flat.flags.writeable = False
    R = flat.reshape(-1, 3, 3)
    err, reflected = 0.0, False
    for start in range(0, R.shape[0], 1 << 16):
        block = R[start:start + (1 << 16)]
        block = block[np.isfinite(block).all(axis=(1, 2))]
        if not block.size:
            continue
        if np.abs(block).max() > 1e100:  # its square would overflow: no rotation, refused unsquared
            err = math.inf
            continue
        err = max(err, float(np.abs(np.swapaxes(block, 1, 2) @ block - np.eye(3)).max()))
        reflected = reflected or bool((np.linalg.det(block) < 0).any())
    if err > MAX_ORTHOGONALITY_ERROR or reflected:
        raise InputError(f"Expected rotation matrices in {where}, got matrices {err:.2g} from orthogonal or "
                         "reflections; check that the file is an STA sample.")
    R.flags.writeable = False
    return R


def _segment(name: str, tree: dict, where: str, raw: bool) -> BoneSegment:
    for key in ("gRa", "gta"):
        if key not in tree:
            raise InputError(f"Expected a bone pose ({key}) for {where}, got none; this sample gives no bone "
                             "poses and cannot be read as markers with truth.")
    R = _rotations(tree["gRa"], f"{where}/gRa")
    origin = _positions_m(tree["gta"], f"{where}/gta", 3)
    n = R.shape[0]
    if origin.shape[0] != n:
        raise InputError(f"Expected as many origins as orientations in {where}, got {origin.shape[0]} and {n}.")
    key = "mrk_raw" if raw and "mrk_raw" in tree else "mrk"
    markers = {}
    for label, value in _struct(tree, key, where, "markers (M01, M02 …, each n × 3, mm)").items():
        arr = _positions_m(value, f"{where}/{key}/{label}", 3)
        if arr.shape[0] != n:
            raise InputError(f"Expected {n} frames of marker {label} in {where}, got {arr.shape[0]}.")
        markers[label] = arr
    landmarks = {}
    for label, value in _struct(tree, "ALs", where, "landmarks (LE, ME …, each 3 values, mm)").items():
        landmarks[label] = _positions_m(value, f"{where}/ALs/{label}", 1).ravel()
    warning = tree.get("warning", "")
    warning = "" if not isinstance(warning, str) or warning.lower() in ("none", "") else warning
    return BoneSegment(name, R, origin, markers, landmarks, warning)


def _info(tree: dict) -> dict:
    """The ``info`` structure of a tree (none if it is not one)."""
    info = tree.get("info")
    return info if isinstance(info, dict) else {}


def read_sta(path: str | os.PathLike, subject: str = "subj01", trial: str = "trial01",
             rate_hz: float | None = None, raw: bool = False) -> STASample:
    """Read one trial of an ISB STA open-data sample (XML, or its MATLAB export).

    Parameters
    ----------
    path : str or path-like
        ``dataSample_<LAB>_<task>.xml`` or ``.mat``.
    subject, trial : str
        Which subject and trial of the file (``subj01``, ``trial01`` …).
    rate_hz : float, optional
        The sampling rate, Hz, where the file's ``sampling_frequency`` does not give it.
    raw : bool
        Read the unfilled marker trajectories (``mrk_raw``, with gaps as NaN) where the file
        has them, instead of the gap-filled ``mrk``.

    Returns
    -------
    STASample

    Raises
    ------
    InputError
        If the file is missing or not a sample, the subject or trial is absent, a thigh or
        shank lacks its bone pose (samples that give angles only) or markers, or arrays
        disagree in length.
    """
    path = Path(path)
    check_regular_file(path, "an STA open-data sample (.xml or .mat)", "give one dataSample file")
    tree = load_tree(path)
    if subject not in tree or not isinstance(tree[subject], dict):
        subjects = [k for k in tree if k.startswith("subj")]
        raise InputError(f"Expected subject {clip(repr(subject))} in {path}, got "
                         f"{clip(', '.join(subjects)) or 'no subjects'}.")
    subj = tree[subject]
    if trial not in subj or not isinstance(subj[trial], dict):
        trials = [k for k in subj if k.startswith("trial")]
        raise InputError(f"Expected trial {clip(repr(trial))} of {subject} in {path}, got "
                         f"{clip(', '.join(trials)) or 'no trials'}.")
    data = subj[trial]
    segments, sides = {}, set()
    for tag, value in data.items():
        match = _SEGMENT_TAG.match(tag)
        if match is None or not isinstance(value, dict):
            continue
        name = match["segment"]
        if name != "pelvis":
            sides.add(match["side"])
        segments[name] = _segment(name, value, f"{path.name}:{subject}/{trial}/{tag}", raw)
    for name in cv.SEGMENTS:
        if name not in segments:
            raise InputError(f"Expected a thigh and a shank in {path}:{subject}/{trial}, got "
                             f"{clip(', '.join(segments)) or 'no segments'}.")
        if len(segments[name].markers_bone_m) < 3:
            raise InputError(f"Expected 3 or more skin markers on the {name} in {path}:{subject}/{trial}, got "
                             f"{len(segments[name].markers_bone_m)}; this sample cannot be estimated.")
    if len(sides) != 1 or None in sides:
        raise InputError(f"Expected thigh and shank of one side (R_ or L_) in {path}, got tags "
                         f"{clip(', '.join(t for t in data if _SEGMENT_TAG.match(t)))}.")
    n = {s.n_frames for s in segments.values()}
    if len(n) != 1:
        raise InputError(f"Expected the same number of frames in every segment of {path}, got {sorted(n)}.")
    info = {**text_fields(_info(tree)), **text_fields(_info(subj), "subject.")}
    if rate_hz is None:
        rate_text = next((v for k, v in _info(tree).items() if k.lower() == "sampling_frequency"), None)
        if rate_text is None:
            raise InputError(f"Expected a sampling_frequency in the info of {path}, got none; pass rate_hz=.")
        rate_hz = parse_rate(rate_text, f"the sampling_frequency of {path}")
    else:
        rate_hz = check_rate(float(rate_hz), "rate_hz")
    match = re.match(r"^dataSample_(?P<lab>[A-Za-z0-9]+)_(?P<task>.+)$", path.stem)
    return STASample(
        source=str(path), lab=match["lab"] if match else "", task=match["task"] if match else "",
        side="right" if sides == {"R"} else "left", rate_hz=rate_hz, segments=segments,
        events=sample_events(data.get("evt")), info=info, subject=subject, trial=trial,
    )


# ----------------------------------------------------------------------------------------------
# landmarks where a sample gives none


def shank_origin_at_ankle(sample: STASample) -> bool:
    """Whether the shank's bone frame has its origin at the ankle (Cappozzo 1995) rather than
    the knee: its median distance from the thigh's exceeds :data:`ANKLE_ORIGIN_DISTANCE_M`."""
    d = np.linalg.norm(sample.segments["thigh"].origin_lab_m - sample.segments["shank"].origin_lab_m, axis=1)
    return bool(np.nanmedian(d) > ANKLE_ORIGIN_DISTANCE_M)


def nominal_landmarks(sample: STASample, thigh_length_m: float, shank_length_m: float,
                      epicondylar_width_m: float, malleolar_width_m: float) -> dict[str, np.ndarray]:
    """Landmarks on the bone frames' axes, for samples that give none.

    The thigh's origin is taken as the knee centre: the epicondyles at ± half the width along
    its z axis (lateral = the side's own direction), the hip centre at ``thigh_length_m`` along
    y. The ankle centre is the shank's origin if that lies at the ankle
    (:func:`shank_origin_at_ankle`), else ``shank_length_m`` below it along y; the malleoli
    at ± half their width along z about it.

    Parameters
    ----------
    sample : STASample
    thigh_length_m, shank_length_m, epicondylar_width_m, malleolar_width_m : float, m

    Returns
    -------
    dict of probskin landmark name to ndarray (3,), m, in the landmark's bone frame
    """
    for name, value, (lo, hi) in (("a thigh length", thigh_length_m, (0.2, 0.7)),
                                  ("a shank length", shank_length_m, (0.2, 0.7)),
                                  ("an epicondylar width", epicondylar_width_m, (0.04, 0.16)),
                                  ("a malleolar width", malleolar_width_m, (0.03, 0.12))):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
            raise InputError(f"Expected {name} of {lo:g}-{hi:g} m, got {value!r}.")
    s = cv.side_sign(sample.side)
    z = np.array([0.0, 0.0, 1.0])
    ankle = np.zeros(3) if shank_origin_at_ankle(sample) else np.array([0.0, -shank_length_m, 0.0])
    return {
        "lateral_epicondyle": s * z * epicondylar_width_m / 2, "medial_epicondyle": -s * z * epicondylar_width_m / 2,
        "hip_centre": np.array([0.0, thigh_length_m, 0.0]),
        "lateral_malleolus": ankle + s * z * malleolar_width_m / 2, "medial_malleolus": ankle - s * z * malleolar_width_m / 2,
    }


__all__ = ["BoneSegment", "STASample", "read_sta", "nominal_landmarks", "shank_origin_at_ankle", "write_lab",
           "parse_rate", "LANDMARK_NAMES", "LANDMARK_LABELS"]
