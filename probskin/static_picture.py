"""What a picture of a calibrated static shows: its markers, the mapped landmarks, both frames.

:func:`static_picture` gathers, for one posture of a model, the mean position of every
marker of the static (virtual points included), which of them are the landmarks (and which
of those are virtual), the cluster markers of each segment, and the thigh's and shank's
anatomical frames. :class:`StaticPicture` is plain data (positions in m, lab frame) that
``probskin estimate`` and ``sample`` save as ``static.json`` beside their results, so that a
report draws the mapping without the model or the static at hand
(:func:`probskin.report.static.plot_static` draws it; ``probskin info MODEL --figure FILE.png``
too).
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import FrozenDict

#: The file a result folder keeps its static's picture in.
STATIC_FILE = "static.json"


@dataclass(frozen=True)
class StaticPicture:
    """One calibrated posture as drawn.

    Attributes
    ----------
    posture : str
        The posture's name in the model file.
    source : str
        The static's file (and window).
    side : {"right", "left"}
        The leg the static shows.
    markers : Mapping[str, ndarray of shape (3,)]
        Every marker seen in the static, virtual points included: mean position, m.
    landmarks : Mapping[str, str]
        Landmark name -> label.
    virtual : tuple of str
        Labels that are virtual points.
    segments : Mapping[str, tuple of str]
        Cluster markers of the thigh and the shank.
    frames : Mapping[str, ndarray of shape (3, 4)]
        Per segment, the frame's axes (columns x, y, z) and its origin (last column), m.
    ankle_centre : ndarray, shape (3,)
        Midpoint of the malleoli, m.
    """

    posture: str
    source: str
    side: str
    markers: Mapping[str, np.ndarray]
    landmarks: Mapping[str, str]
    virtual: tuple[str, ...]
    segments: Mapping[str, tuple[str, ...]]
    frames: Mapping[str, np.ndarray]
    ankle_centre: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready, positions in mm."""
        mm = lambda a: [round(float(v) * cv.MM_PER_M, 3) for v in np.ravel(a)]  # noqa: E731
        return {"posture": self.posture, "source": self.source, "side": self.side,
                "markers": {k: mm(v) for k, v in self.markers.items()}, "landmarks": dict(self.landmarks),
                "virtual": list(self.virtual), "segments": {k: list(v) for k, v in self.segments.items()},
                "frames": {k: {"axes": [float(x) for x in np.ravel(v[:, :3])], "origin_mm": mm(v[:, 3])}
                           for k, v in self.frames.items()},
                "ankle_centre_mm": mm(self.ankle_centre)}

    @classmethod
    def from_dict(cls, record: Mapping) -> "StaticPicture":
        """The picture of :meth:`to_dict`'s record.

        Raises
        ------
        InputError
            If the record lacks a field or holds no numbers where positions go.
        """
        try:
            m = lambda v: np.asarray(v, dtype=float).reshape(3) / cv.MM_PER_M  # noqa: E731
            frames = {k: np.column_stack([np.asarray(v["axes"], float).reshape(3, 3), m(v["origin_mm"])])
                      for k, v in record["frames"].items()}
            return cls(str(record["posture"]), str(record["source"]), str(record["side"]),
                       FrozenDict({str(k): m(v) for k, v in record["markers"].items()}),
                       FrozenDict({str(k): str(v) for k, v in record["landmarks"].items()}),
                       tuple(str(v) for v in record["virtual"]),
                       FrozenDict({str(k): tuple(map(str, v)) for k, v in record["segments"].items()}),
                       FrozenDict(frames), m(record["ankle_centre_mm"]))
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise InputError(f"Expected a static picture record (posture, markers, landmarks, frames …), got one "
                             f"that does not read ({type(err).__name__}); write it again.") from None

    def save(self, folder: str | os.PathLike) -> Path:
        """Write ``folder/static.json`` atomically; returns its path."""
        from probskin.storage.atomic import write_text

        path = Path(folder) / STATIC_FILE
        write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")
        return path

    @classmethod
    def load(cls, folder: str | os.PathLike) -> "StaticPicture | None":
        """The picture in ``folder/static.json``, or None where the folder has none.

        Raises
        ------
        InputError
            If the file is there but is no picture.
        """
        from probskin.storage.schema import read_json

        path = Path(folder) / STATIC_FILE
        if not path.is_file():
            return None
        return cls.from_dict(read_json(path, "the static is not drawn"))


def static_picture(model, calibration) -> StaticPicture:
    """The picture of one calibrated posture of ``model``.

    Parameters
    ----------
    model : KneeModel
    calibration : Calibration
        A posture of ``model`` (:func:`probskin.calibration.calibrate`); its static is read again
        for the markers that are neither landmarks nor cluster markers.

    Returns
    -------
    StaticPicture
    """
    from probskin.calibration.trials import read_trial

    source = model.calibration(calibration.name)
    trial = read_trial(source.file, model)
    if source.frames is not None:
        trial = trial.window(*source.frames)
    positions = np.asarray(trial.positions_m, dtype=float)
    positions = np.where(np.all(positions == 0.0, axis=-1, keepdims=True), np.nan, positions)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(positions, axis=0)
    markers = {label: mean[k] for k, label in enumerate(trial.labels) if np.all(np.isfinite(mean[k]))}
    R = {"thigh": np.asarray(calibration.R_lab_thigh), "shank": np.asarray(calibration.R_lab_shank)}
    kjc = np.asarray(calibration.kjc_lab)
    for key, local in calibration.landmarks_local.items():  # the calibration's average, where it differs
        segment = "shank" if key in cv.SHANK_LANDMARKS else "thigh"
        markers[model.landmarks[key]] = kjc + R[segment] @ np.asarray(local)
    ankle = 0.5 * (markers[model.landmarks["lateral_malleolus"]] + markers[model.landmarks["medial_malleolus"]])
    return StaticPicture(
        posture=calibration.name, source=str(calibration.source), side=model.side, markers=FrozenDict(markers),
        landmarks=FrozenDict(dict(model.landmark_labels)), virtual=tuple(v for v in model.virtual if v in markers),
        segments=FrozenDict({seg: tuple(model.segments[seg]) for seg in cv.SEGMENTS}),
        frames=FrozenDict({seg: np.column_stack([R[seg], kjc]) for seg in cv.SEGMENTS}), ankle_centre=ankle)


__all__ = ["STATIC_FILE", "StaticPicture", "static_picture"]
