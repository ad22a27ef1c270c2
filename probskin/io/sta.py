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
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.frozen import FrozenDict
from probskin.io.atomic import write_text
from probskin.io.files import check_regular_file
from probskin.io.model import CalibrationSource, KneeModel
from probskin.io.trial import MarkerTrial, check_rate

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
#: Largest XML or MATLAB file read (bytes): the data set's largest sample is under 3 MB.
MAX_FILE_BYTES = 200_000_000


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
            object.__setattr__(self, key, _readonly(getattr(self, key)))
        for key in ("markers_bone_m", "landmarks_bone_m"):
            object.__setattr__(self, key, FrozenDict({k: _readonly(v) for k, v in getattr(self, key).items()}))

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
        ValueError
            If neither gives both epicondyles, both malleoli and a hip centre or trochanter.
        """
        lm = {**self.given_landmarks(), **{k: np.asarray(v, float) for k, v in (placed or {}).items()}}
        if not _landmarks_complete(lm):
            missing = [n for n in (*cv.DISTAL_THIGH_LANDMARKS, *cv.SHANK_LANDMARKS) if n not in lm]
            if not any(n in lm for n in cv.PROXIMAL_THIGH_LANDMARKS):
                missing.append("hip_centre or greater_trochanter")
            raise ValueError(
                f"Expected the landmarks probskin's frames need in {self.source}, got none for {', '.join(missing)}; "
                "place them in the bone frame with probskin.io.sta.nominal_landmarks and pass them as landmarks=."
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
                raise ValueError(f"Expected a reference frame in 0-{self.n_frames - 1}, got {reference_frame}.")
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
            raise ValueError(f"Expected frames of {self.name} in 0-{self.n_frames - 1}, got {list(frames)}.")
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


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


def _landmarks_complete(lm: Mapping[str, np.ndarray]) -> bool:
    return all(n in lm for n in (*cv.DISTAL_THIGH_LANDMARKS, *cv.SHANK_LANDMARKS)) and any(
        n in lm for n in cv.PROXIMAL_THIGH_LANDMARKS)


# ----------------------------------------------------------------------------------------------
# reading


def _matrix_text(text: str, where: str) -> np.ndarray:
    """A MATLAB-style matrix ``[a b c;d e f]`` as a 2-D float array."""
    body = text.strip()
    if not (body.startswith("[") and body.endswith("]")):
        raise ValueError(f"Expected a matrix '[a b c; ...]' in {where}, got {body[:40]!r}.")
    rows = [row.replace(",", " ").split() for row in body[1:-1].split(";")]
    rows = [row for row in rows if row]
    widths = {len(row) for row in rows}
    if len(widths) > 1:
        raise ValueError(f"Expected rows of equal length in {where}, got lengths {sorted(widths)}.")
    try:
        return np.array([[float(v) for v in row] for row in rows], dtype=float).reshape(len(rows), -1)
    except ValueError:
        bad = next(v for row in rows for v in row if not _is_number(v))
        raise ValueError(f"Expected numbers in {where}, got {bad[:20]!r}.") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _xml_tree(element) -> dict | str:
    """An XML element as nested dicts; leaves as text."""
    if len(element) == 0:
        return (element.text or "").strip()
    return {child.tag: _xml_tree(child) for child in element}


def _mat_tree(value) -> dict | str | np.ndarray:
    """A ``scipy.io.loadmat(simplify_cells=True)`` tree with leaves as text or arrays."""
    if isinstance(value, dict):
        return {k: _mat_tree(v) for k, v in value.items() if not k.startswith("__")}
    if isinstance(value, str):
        return value.strip()
    return np.asarray(value)


def _load_tree(path: Path) -> dict:
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ValueError(f"Expected an STA sample under {MAX_FILE_BYTES // 1_000_000} MB at {path}, got "
                         f"{size // 1_000_000} MB; the data set's samples are a few MB.")
    if path.suffix.lower() == ".mat":
        import scipy.io

        try:
            data = scipy.io.loadmat(path, simplify_cells=True)
        except Exception as err:  # scipy raises several types for a file that is not MATLAB's
            raise ValueError(f"Expected a MATLAB file of the STA open data at {path}, got one scipy cannot read "
                             f"({err}).") from None
        tops = [k for k in data if not k.startswith("__")]
        if len(tops) != 1 or not isinstance(data[tops[0]], dict):
            raise ValueError(f"Expected one structure (the sample) in {path}, got variables {tops}.")
        return _mat_tree(data[tops[0]])
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ValueError(f"Expected an XML file of the STA open data at {path}, got invalid XML ({err}).") from None
    tree = _xml_tree(root)
    if not isinstance(tree, dict):
        raise ValueError(f"Expected a <data> tree with subjects in {path}, got an empty document.")
    return tree


def _array(value, where: str, columns: int) -> np.ndarray:
    arr = _matrix_text(value, where) if isinstance(value, str) else np.asarray(value, dtype=float)
    if columns == 1 and arr.size == 3:
        return arr.reshape(1, 3)
    arr = np.atleast_2d(arr)
    if arr.ndim != 2 or arr.shape[1] != columns:
        raise ValueError(f"Expected {columns} columns in {where}, got an array of shape {arr.shape}.")
    return arr


def _text_fields(tree: dict, prefix: str = "") -> dict[str, str]:
    """An ``info`` tree's leaves as text: XML gives text; the MATLAB export gives numbers
    (``age``, ``sampling_frequency``) as scalars, which are written out."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, str):
            out[f"{prefix}{key}"] = value
        elif isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "iuf":
            out[f"{prefix}{key}"] = str(value.item())
    return out


def parse_rate(text, where: str) -> float:
    """The sampling rate of a ``sampling_frequency`` field, Hz.

    A number alone, or a text whose *last* "N Hz" is the data's rate ("acquired at 50Hz and
    fluoroscopic data at 6Hz, thus … downsampled to 6Hz" reads 6).
    """
    if not isinstance(text, str):
        return check_rate(float(np.asarray(text).ravel()[0]), where)
    found = re.findall(r"(\d+(?:\.\d+)?)\s*hz", text, flags=re.IGNORECASE)
    if found:
        return check_rate(float(found[-1]), where)
    if _is_number(text):
        return check_rate(float(text), where)
    raise ValueError(f"Expected a sampling rate such as '120 Hz' in {where}, got {text[:60]!r}; "
                     "pass rate_hz= to read_sta.")


def _events(tree) -> dict[str, tuple[int, ...]]:
    if not isinstance(tree, dict):
        return {}
    out = {}
    for key, value in tree.items():
        values = np.atleast_1d(_matrix_text(value, key) if isinstance(value, str) and value.startswith("[")
                               else np.asarray(value, dtype=float) if not isinstance(value, str)
                               else np.array([float(v) for v in value.split()] if all(map(_is_number, value.split()))
                                             else []))
        out[key] = tuple(int(v) for v in values.ravel() if np.isfinite(v))
    return out


def _segment(name: str, tree: dict, where: str, raw: bool) -> BoneSegment:
    for key in ("gRa", "gta"):
        if key not in tree:
            raise ValueError(f"Expected a bone pose ({key}) for {where}, got none; this sample gives no bone "
                             "poses and cannot be read as markers with truth.")
    R = _array(tree["gRa"], f"{where}/gRa", 9).reshape(-1, 3, 3)
    origin = _array(tree["gta"], f"{where}/gta", 3) / cv.MM_PER_M
    n = R.shape[0]
    if origin.shape[0] != n:
        raise ValueError(f"Expected as many origins as orientations in {where}, got {origin.shape[0]} and {n}.")
    finite = np.all(np.isfinite(R), axis=(1, 2))
    err = np.abs(np.swapaxes(R[finite], 1, 2) @ R[finite] - np.eye(3)).max(initial=0.0)
    if err > MAX_ORTHOGONALITY_ERROR or np.any(np.linalg.det(R[finite]) < 0):
        raise ValueError(f"Expected rotation matrices in {where}/gRa, got matrices {err:.2g} from orthogonal or "
                         "reflections; check that the file is an STA sample.")
    key = "mrk_raw" if raw and "mrk_raw" in tree else "mrk"
    markers = {}
    for label, value in (tree.get(key) or {}).items():
        arr = _array(value, f"{where}/{key}/{label}", 3)
        if arr.shape[0] != n:
            raise ValueError(f"Expected {n} frames of marker {label} in {where}, got {arr.shape[0]}.")
        markers[label] = arr / cv.MM_PER_M
    landmarks = {}
    for label, value in (tree.get("ALs") or {}).items():
        arr = _array(value, f"{where}/ALs/{label}", 1).ravel()
        landmarks[label] = arr / cv.MM_PER_M
    warning = tree.get("warning", "")
    warning = "" if not isinstance(warning, str) or warning.lower() in ("none", "") else warning
    return BoneSegment(name, R, origin, markers, landmarks, warning)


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
    ValueError
        If the file is missing or not a sample, the subject or trial is absent, a thigh or
        shank lacks its bone pose (samples that give angles only) or markers, or arrays
        disagree in length.
    """
    path = Path(path)
    check_regular_file(path, "an STA open-data sample (.xml or .mat)", "give one dataSample file")
    tree = _load_tree(path)
    if subject not in tree or not isinstance(tree[subject], dict):
        subjects = [k for k in tree if k.startswith("subj")]
        raise ValueError(f"Expected subject {subject!r} in {path}, got {', '.join(subjects) or 'no subjects'}.")
    subj = tree[subject]
    if trial not in subj or not isinstance(subj[trial], dict):
        trials = [k for k in subj if k.startswith("trial")]
        raise ValueError(f"Expected trial {trial!r} of {subject} in {path}, got {', '.join(trials) or 'no trials'}.")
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
            raise ValueError(f"Expected a thigh and a shank in {path}:{subject}/{trial}, got "
                             f"{', '.join(segments) or 'no segments'}.")
        if len(segments[name].markers_bone_m) < 3:
            raise ValueError(f"Expected 3 or more skin markers on the {name} in {path}:{subject}/{trial}, got "
                             f"{len(segments[name].markers_bone_m)}; this sample cannot be estimated.")
    if len(sides) != 1 or None in sides:
        raise ValueError(f"Expected thigh and shank of one side (R_ or L_) in {path}, got tags "
                         f"{', '.join(t for t in data if _SEGMENT_TAG.match(t))}.")
    n = {s.n_frames for s in segments.values()}
    if len(n) != 1:
        raise ValueError(f"Expected the same number of frames in every segment of {path}, got {sorted(n)}.")
    info = {**_text_fields(tree.get("info") or {}), **_text_fields(subj.get("info") or {}, "subject.")}
    if rate_hz is None:
        rate_text = next((v for k, v in (tree.get("info") or {}).items() if k.lower() == "sampling_frequency"), None)
        if rate_text is None:
            raise ValueError(f"Expected a sampling_frequency in the info of {path}, got none; pass rate_hz=.")
        rate_hz = parse_rate(rate_text, f"the sampling_frequency of {path}")
    else:
        rate_hz = check_rate(float(rate_hz), "rate_hz")
    match = re.match(r"^dataSample_(?P<lab>[A-Za-z0-9]+)_(?P<task>.+)$", path.stem)
    return STASample(
        source=str(path), lab=match["lab"] if match else "", task=match["task"] if match else "",
        side="right" if sides == {"R"} else "left", rate_hz=rate_hz, segments=segments,
        events=_events(data.get("evt")), info=info, subject=subject, trial=trial,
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
            raise ValueError(f"Expected {name} of {lo:g}-{hi:g} m, got {value!r}.")
    s = cv.side_sign(sample.side)
    z = np.array([0.0, 0.0, 1.0])
    ankle = np.zeros(3) if shank_origin_at_ankle(sample) else np.array([0.0, -shank_length_m, 0.0])
    return {
        "lateral_epicondyle": s * z * epicondylar_width_m / 2, "medial_epicondyle": -s * z * epicondylar_width_m / 2,
        "hip_centre": np.array([0.0, thigh_length_m, 0.0]),
        "lateral_malleolus": ankle + s * z * malleolar_width_m / 2, "medial_malleolus": ankle - s * z * malleolar_width_m / 2,
    }


# ----------------------------------------------------------------------------------------------
# a lab's files, for the command line


def _check_consecutive(frames: np.ndarray, what: str) -> None:
    """Refuse frames that do not follow one another: a TRC file with a jump is not read back."""
    jumps = np.flatnonzero(np.diff(frames) != 1)
    if jumps.size:
        j = jumps[0]
        raise ValueError(f"Expected consecutive frames for {what}, got {frames[j]} then {frames[j + 1]}; a TRC file's "
                         "frames follow one another, so give a window, range(first, last + 1).")


def write_lab(sample: STASample, folder: str | os.PathLike, postures: Mapping[str, Sequence[int]],
              placed: Mapping[str, np.ndarray] | None = None, frames: Sequence[int] | None = None) -> dict[str, str]:
    """Write a sample as a lab's files: the trial, one static per posture, a model file and the truth.

    ``truth.csv`` has ``frame, time``, the true angles (deg, :meth:`STASample.truth_angles`) and
    the tibia-fixed ones (``flexion_tibia_fixed`` …), whose knee centre is that of the first
    posture's first frame.

    Parameters
    ----------
    sample : STASample
    folder : path-like
        Created if needed; files in it of the same names are replaced (each atomically).
    postures : mapping of posture name to 0-based frames
        The statics (:meth:`STASample.static`), each consecutive frames: a TRC file numbers its
        frames one after another.
    placed : mapping, optional
        As :meth:`STASample.landmarks`.
    frames : sequence of int, optional
        0-based consecutive frames of the trial written, a window (default all).

    Returns
    -------
    dict of str to str
        ``trial``, ``model``, ``truth`` and ``static_<name>`` paths.

    Raises
    ------
    ValueError
        If no posture is given, or a posture's or the trial's frames are outside the sample or
        not consecutive.
    """
    from probskin.io.model import write_model
    from probskin.io.tables import write_csv
    from probskin.io.trc import write_trc

    if not postures:
        raise ValueError(f"Expected one or more postures (name -> frames) for the statics of {sample.name}, got none.")
    keep = np.arange(sample.n_frames) if frames is None else np.asarray(list(frames), int)
    outside = keep[(keep < 0) | (keep >= sample.n_frames)]
    if keep.size == 0 or outside.size:
        got = "none" if keep.size == 0 else ", ".join(str(k) for k in outside[:5]) + (" …" if outside.size > 5 else "")
        raise ValueError(f"Expected trial frames of {sample.name} in 0-{sample.n_frames - 1}, got {got}.")
    _check_consecutive(keep, f"the trial of {sample.name}")
    statics = {name: sample.static(idx, placed) for name, idx in postures.items()}  # refused before writing
    for name, static in statics.items():
        _check_consecutive(static.frame_numbers - 1, f"posture {name!r} of {sample.name}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    sources = {}
    for name, static in statics.items():
        path = folder / f"static_{name}.trc"
        write_trc(path, static)
        sources[name] = CalibrationSource(name, path.resolve())
        out[f"static_{name}"] = str(path)
    trial = sample.markers()
    trial = MarkerTrial(trial.labels, trial.rate_hz, trial.positions_m[keep], trial.time_s[keep],
                        trial.frame_numbers[keep], trial.source)
    write_trc(folder / "trial.trc", trial)
    out["trial"] = str(folder / "trial.trc")
    model_path = folder / "model.toml"
    write_model(model_path, sample.knee_model(placed, sources))
    out["model"] = str(model_path)
    truth = np.rad2deg(sample.truth_angles(placed))[keep]
    reference = int(next(iter(statics.values())).frame_numbers[0]) - 1  # the first posture's first frame
    tibia = np.rad2deg(sample.truth_angles(placed, tibia_fixed=True, reference_frame=reference))[keep]
    columns = {"frame": trial.frame_numbers, "time": trial.time_s}
    columns.update({name: truth[:, i] for i, name in enumerate(cv.ANGLE_NAMES)})
    columns.update({f"{name}_tibia_fixed": tibia[:, i] for i, name in enumerate(cv.ANGLE_NAMES)})
    write_csv(folder / "truth.csv", columns)
    out["truth"] = str(folder / "truth.csv")
    write_text(folder / "SOURCE.txt", f"Made by probskin.io.sta.write_lab from {sample.source} "
               f"({sample.subject}/{sample.trial}); cite Cereatti et al. 2017, doi:10.1016/j.jbiomech.2017.02.004.\n")
    return out


__all__ = ["BoneSegment", "STASample", "read_sta", "nominal_landmarks", "shank_origin_at_ankle", "write_lab",
           "parse_rate", "LANDMARK_NAMES", "LANDMARK_LABELS"]
