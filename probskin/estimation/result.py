"""The result of estimating one trial: poses, knee angles, λ, residuals, status, provenance.

:class:`EstimateResult` is the ``estimate`` result kind (:mod:`probskin.results`): its
:meth:`~EstimateResult.save` writes the folder (``angles.csv``, ``residuals.csv``,
``result.json``, optionally ``angles.mot``) and :meth:`~EstimateResult.load` reads it back.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar, Mapping

import numpy as np

from probskin import conventions as cv
from probskin.frozen import freeze_arrays, freeze_mappings
from probskin.results.layout import COUNT, FILES, NOTES, check_columns, read_record, read_table
from probskin.storage.names import MAX_NAME
from probskin.storage.schema import PROVENANCE, List, Num, Str, Table

#: The files of an estimate folder.
_ANGLES, _RESIDUALS, _RESULT, _MOT = FILES["estimate"]


@dataclass(frozen=True)
class EstimateResult:
    """Per-frame estimates of one trial by one method.

    Attributes
    ----------
    method : {"local", "lu", "proposed"}
    shape_kind : {"rigid", "linear", "bilinear"}
    calibrations : tuple of str
        Postures used, in order.
    delta : tuple of str
        Angles driving λ (empty for rigid shapes).
    side : {"right", "left"}
    frame_numbers : ndarray, shape (n_frames,), int
    time_s : ndarray, shape (n_frames,), s
    R_lab_thigh, R_lab_shank : ndarray, shape (n_frames, 3, 3)
        Anatomical frame orientations (NaN where the frame could not be estimated).
    t_thigh, t_shank : ndarray, shape (n_frames, 3), m
        Anatomical frame origins (the knee joint centre seen from each segment).
    angles : ndarray, shape (n_frames, 3), rad
        Flexion, adduction, internal rotation.
    lam : ndarray, shape (n_frames, n_lambda)
        Interpolation weights.
    rms_mm : ndarray, shape (n_frames, 2), mm
        Marker RMS residual of the thigh and the shank.
    knee_mismatch_mm : ndarray, shape (n_frames,), mm
        Distance between the knee centre seen from the thigh and from the shank (≈ 0 for lu
        and proposed, which constrain it).
    n_visible : ndarray, shape (n_frames, 2), int
        Markers seen per segment.
    status : ndarray of str, shape (n_frames,)
        ``converged``, ``converged_after_retry``, ``too_few_markers``, ``collinear_markers`` or
        ``failed: <reason>``.
    segment_weights : ndarray, shape (n_frames, 2), 1/m²
        The weights 1/ε_k of the thigh and shank markers in the global fit (lu, proposed; the
        sampler's likelihood keeps their ratio); NaN for local.
    provenance : Mapping[str, object]
        Versions, inputs and their hashes, options.
    notes : tuple of str
        What the user should know about the input, e.g. a cluster marker left out because it
        is a gap in every frame.
    path : Path or None
        The folder the result was read from (:meth:`load`); None for a result made in memory.

    A result read back from its folder has what the folder holds: the poses
    (``R_lab_*``, ``t_*``) and ``segment_weights`` are not saved, and are NaN.
    """

    method: str
    shape_kind: str
    calibrations: tuple[str, ...]
    delta: tuple[str, ...]
    side: str
    frame_numbers: np.ndarray
    time_s: np.ndarray
    R_lab_thigh: np.ndarray
    R_lab_shank: np.ndarray
    t_thigh: np.ndarray
    t_shank: np.ndarray
    angles: np.ndarray
    lam: np.ndarray
    rms_mm: np.ndarray
    knee_mismatch_mm: np.ndarray
    n_visible: np.ndarray
    status: np.ndarray
    segment_weights: np.ndarray
    provenance: Mapping[str, object] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    path: Path | None = field(default=None, compare=False)

    #: The result kind (:mod:`probskin.results`).
    kind: ClassVar[str] = "estimate"

    #: The per-frame fields (leading axis n_frames).
    PER_FRAME = ("frame_numbers", "time_s", "R_lab_thigh", "R_lab_shank", "t_thigh", "t_shank", "angles", "lam",
                 "rms_mm", "knee_mismatch_mm", "n_visible", "status", "segment_weights")

    def __post_init__(self):
        freeze_arrays(self, *self.PER_FRAME)
        freeze_mappings(self, "provenance")
        object.__setattr__(self, "notes", tuple(self.notes))

    def select(self, mask: np.ndarray) -> "EstimateResult":
        """The frames ``mask`` (bool or index array, shape (n_frames,)) as a new result."""
        return replace(self, **{name: getattr(self, name)[mask] for name in self.PER_FRAME})

    @property
    def n_frames(self) -> int:
        return self.angles.shape[0]

    @property
    def label(self) -> str:
        """``method (shape: postures)``, how reports name the result."""
        return f"{self.method} ({self.shape_kind}: {', '.join(self.calibrations)})"

    @property
    def ok(self) -> np.ndarray:
        """Frames with finite angles, shape (n_frames,) bool."""
        return np.all(np.isfinite(self.angles), axis=1)

    @property
    def angles_deg(self) -> np.ndarray:
        """Knee angles in degrees, shape (n_frames, 3)."""
        return np.rad2deg(self.angles)

    def angle(self, name: str) -> np.ndarray:
        """One knee angle by name (``conventions.ANGLE_NAMES``), rad, shape (n_frames,)."""
        return self.angles[:, cv.ANGLE_NAMES.index(name)]

    def columns(self) -> dict[str, np.ndarray]:
        """The DESIGN ``angles.csv`` columns: frame, time (s) and the three angles (degrees)."""
        deg = self.angles_deg
        return {
            "frame": self.frame_numbers,
            "time": self.time_s,
            **{name: deg[:, i] for i, name in enumerate(cv.ANGLE_NAMES)},
        }

    def residual_columns(self) -> dict[str, np.ndarray]:
        """Per-frame residuals, visibility, λ and solver status."""
        cols = {
            "frame": self.frame_numbers,
            "time": self.time_s,
            "thigh_rms_mm": self.rms_mm[:, 0],
            "shank_rms_mm": self.rms_mm[:, 1],
            "knee_mismatch_mm": self.knee_mismatch_mm,
            "thigh_markers": self.n_visible[:, 0],
            "shank_markers": self.n_visible[:, 1],
        }
        for i in range(self.lam.shape[1]):
            cols[f"lambda_{self.delta[i]}"] = self.lam[:, i]
        cols["status"] = self.status
        return cols

    def summary(self) -> dict:
        """Counts of frame outcomes and median residuals, for ``result.json`` and reports."""
        statuses, counts = np.unique(self.status, return_counts=True)
        ok = self.ok
        return {
            "method": self.method,
            "shape": self.shape_kind,
            "calibrations": list(self.calibrations),
            "delta": list(self.delta),
            "side": self.side,
            "n_frames": self.n_frames,
            "n_frames_estimated": int(ok.sum()),
            "status_counts": {str(s): int(c) for s, c in zip(statuses, counts)},
            "median_rms_mm": {
                seg: (float(np.median(self.rms_mm[ok, i])) if ok.any() else None)
                for i, seg in enumerate(cv.SEGMENTS)
            },
            "max_knee_mismatch_mm": float(np.max(self.knee_mismatch_mm[ok])) if ok.any() else None,
            "notes": list(self.notes),
        }

    def save(self, folder, formats=("csv",)) -> dict[str, str]:
        """Write ``angles.csv``, ``residuals.csv``, ``result.json`` (and ``angles.mot``) atomically.

        Parameters
        ----------
        folder : path
            Created if needed.
        formats : sequence of {"csv", "mot"}

        Returns
        -------
        dict of role to written path

        Raises
        ------
        InputError
            If ``folder`` holds another command's results (``sample``'s, ``compare``'s).
        """
        from probskin.results.layout import LAYOUT
        from probskin.storage.atomic import check_not_another_commands
        from probskin.storage.tables import write_csv, write_json, write_mot

        folder = Path(folder)
        check_not_another_commands(folder, "estimate")
        folder.mkdir(parents=True, exist_ok=True)
        paths = {"angles": folder / _ANGLES, "residuals": folder / _RESIDUALS, "result": folder / _RESULT}
        write_csv(paths["angles"], self.columns())
        write_csv(paths["residuals"], self.residual_columns())
        if "mot" in formats:
            paths["mot"] = folder / _MOT
            deg = self.angles_deg
            write_mot(
                paths["mot"], self.time_s,
                {f"knee_{name}": deg[:, i] for i, name in enumerate(cv.ANGLE_NAMES)},
                name=f"probskin {self.method}",
            )
        write_json(paths["result"], {"layout": LAYOUT, "summary": self.summary(), "provenance": self.provenance})
        return {k: str(v) for k, v in paths.items()}

    @classmethod
    def load(cls, folder, draws: bool = True) -> "EstimateResult":
        """Read back a folder :meth:`save` wrote (``result.json``, ``angles.csv``, ``residuals.csv``).

        Every file is read bounded and checked (:mod:`probskin.results.layout`) before use.

        Parameters
        ----------
        folder : path-like
        draws : bool
            Every result type's keyword (:func:`~probskin.results.read.load_result`); an
            estimate holds no draws, so it changes nothing here.

        Returns
        -------
        EstimateResult
            Angles (6 decimals of a degree), residuals, λ, markers seen and status as saved;
            poses and segment weights NaN (they are not saved); ``path`` the folder.

        Raises
        ------
        InputError
            If the folder is of an earlier layout (one sentence: run ``probskin estimate``
            again), or one of its files is missing, truncated or inconsistent.
        """
        folder = Path(folder)
        meta, angles, residuals = _read(folder)
        s = meta["summary"]
        n = int(s["n_frames"])
        delta = tuple(s.get("delta") or ())
        lam_columns = [c for c in residuals if c.startswith("lambda_")]  # one per δ, in order
        lam = (np.column_stack([np.asarray(residuals[c], float) for c in lam_columns]) if lam_columns
               else np.zeros((n, 0)))
        nan = lambda *shape: np.full((n, *shape), np.nan)  # noqa: E731
        rms = np.column_stack([np.asarray(residuals[f"{seg}_rms_mm"], float) for seg in cv.SEGMENTS])
        seen = np.column_stack([np.nan_to_num(np.asarray(residuals.get(f"{seg}_markers", np.zeros(n)), float))
                                for seg in cv.SEGMENTS]).astype(int)
        return cls(
            method=str(s["method"]), shape_kind=str(s["shape"]), calibrations=tuple(s["calibrations"]), delta=delta,
            side=str(s["side"]), frame_numbers=np.asarray(angles["frame"]).astype(int),
            time_s=np.asarray(angles["time"], float), R_lab_thigh=nan(3, 3), R_lab_shank=nan(3, 3), t_thigh=nan(3),
            t_shank=nan(3), angles=np.deg2rad(np.column_stack([np.asarray(angles[a], float) for a in cv.ANGLE_NAMES])),
            lam=lam, rms_mm=rms, knee_mismatch_mm=np.asarray(residuals["knee_mismatch_mm"], float), n_visible=seen,
            status=np.asarray(residuals["status"]).astype(str), segment_weights=nan(2),
            provenance=meta.get("provenance") or {}, notes=tuple(s.get("notes") or ()), path=folder)


#: Keys of ``result.json``'s summary that its writer always writes.
SUMMARY_KEYS = ("method", "shape", "calibrations", "side", "n_frames", "n_frames_estimated", "status_counts",
                "median_rms_mm")
#: Columns of the tables read back: the angles and the residuals.
ANGLES_COLUMNS = ("frame", "time", *cv.ANGLE_NAMES)
RESIDUALS_COLUMNS = ("frame", "time", "thigh_rms_mm", "shank_rms_mm", "knee_mismatch_mm", "status")
RESIDUAL_VALUES = ("time", "thigh_rms_mm", "shank_rms_mm", "knee_mismatch_mm")

_STATS = Table(values=Num(0, 1e9, null=True), max_keys=100)
#: ``result.json`` of an estimate folder (:meth:`EstimateResult.save`).
RESULT = Table({
    "layout": Num(0, 2**31, integer=True),
    "summary": Table({
        "method": Str(100), "shape": Str(100), "calibrations": List(Str(MAX_NAME), min_len=1, max_len=4),
        "side": Str(100), "n_frames": COUNT, "n_frames_estimated": COUNT,
        "status_counts": Table(values=COUNT, max_keys=100), "median_rms_mm": _STATS,
        "delta": List(Str(100), max_len=4), "max_knee_mismatch_mm": Num(0, 1e9, null=True), "notes": NOTES,
    }, required=SUMMARY_KEYS),
    "provenance": PROVENANCE,
}, required=("summary",))


def _read(folder: Path) -> tuple[Mapping, Mapping, Mapping]:
    """``result.json``, ``angles.csv`` and ``residuals.csv`` of ``folder``, checked."""
    meta = read_record(folder, _RESULT, RESULT, "estimate")
    n = meta["summary"]["n_frames"]
    angles = check_columns(folder, _ANGLES, read_table(folder, _ANGLES, n, ANGLES_COLUMNS), ANGLES_COLUMNS,
                           ANGLES_COLUMNS)
    residual_values = ("frame", *RESIDUAL_VALUES)
    residuals = check_columns(folder, _RESIDUALS, read_table(folder, _RESIDUALS, n, residual_values),
                              RESIDUALS_COLUMNS, residual_values)
    return meta, angles, residuals
