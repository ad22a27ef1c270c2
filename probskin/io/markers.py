"""The marker trial: labels, sampling rate and positions in metres, NaN for gaps."""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class MarkerTrial:
    """Marker trajectories of one recording.

    Attributes
    ----------
    labels : tuple of str, length n_markers
    rate_hz : float
        Sampling rate, Hz.
    positions_m : ndarray, shape (n_frames, n_markers, 3), m, read-only
        NaN marks a gap.
    time_s : ndarray, shape (n_frames,), s, read-only
    frame_numbers : ndarray, shape (n_frames,), int, read-only
        1-based frame numbers as in the source file.
    source : str
        Path of the file read, or a description for data made in memory.
    """

    labels: tuple[str, ...]
    rate_hz: float
    positions_m: np.ndarray
    time_s: np.ndarray
    frame_numbers: np.ndarray
    source: str = ""
    _index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        labels = tuple(str(label) for label in self.labels)
        positions = np.array(self.positions_m, dtype=float)
        if positions.ndim != 3 or positions.shape[2] != 3 or positions.shape[1] != len(labels):
            raise ValueError(
                f"Expected positions of shape (n_frames, {len(labels)}, 3) for {self.source or 'the trial'}, "
                f"got {positions.shape}."
            )
        seen = set()
        for label in labels:
            if label in seen:
                raise ValueError(
                    f"Expected unique marker labels in {self.source or 'the trial'}, got {label!r} twice; "
                    "rename one of them."
                )
            seen.add(label)
        time = np.array(self.time_s, dtype=float).reshape(-1)
        frames = np.array(self.frame_numbers, dtype=int).reshape(-1)
        if time.shape[0] != positions.shape[0] or frames.shape[0] != positions.shape[0]:
            raise ValueError(
                f"Expected {positions.shape[0]} time stamps and frame numbers, got {time.shape[0]} and {frames.shape[0]}."
            )
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"Expected a positive sampling rate, got {self.rate_hz!r} Hz.")
        for arr in (positions, time, frames):
            arr.flags.writeable = False
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        object.__setattr__(self, "positions_m", positions)
        object.__setattr__(self, "time_s", time)
        object.__setattr__(self, "frame_numbers", frames)
        object.__setattr__(self, "_index", {label: i for i, label in enumerate(labels)})

    @classmethod
    def from_arrays(
        cls, labels, positions_m, rate_hz: float, *, first_frame: int = 1, source: str = ""
    ) -> "MarkerTrial":
        """Build a trial from arrays, with time and frame numbers derived from the rate."""
        n = np.shape(positions_m)[0]
        frames = np.arange(first_frame, first_frame + n)
        return cls(tuple(labels), rate_hz, positions_m, (frames - 1) / rate_hz, frames, source)

    @classmethod
    def from_trc(cls, path: str | os.PathLike) -> "MarkerTrial":
        """Read an OpenSim TRC file (see :mod:`probskin.io.trc`)."""
        from probskin.io.trc import read_trc

        return read_trc(path)

    @classmethod
    def from_c3d(cls, path: str | os.PathLike) -> "MarkerTrial":
        """Read a C3D file through ezc3d (see :mod:`probskin.io.c3d`)."""
        from probskin.io.c3d import read_c3d

        return read_c3d(path)

    def to_trc(self, path: str | os.PathLike, units: str = "mm") -> None:
        """Write the trial as an OpenSim TRC file, atomically."""
        from probskin.io.trc import write_trc

        write_trc(path, self, units=units)

    @property
    def n_frames(self) -> int:
        return self.positions_m.shape[0]

    @property
    def n_markers(self) -> int:
        return self.positions_m.shape[1]

    def index(self, label: str) -> int:
        """Column of ``label``; a ``ValueError`` names it and the closest existing labels."""
        try:
            return self._index[label]
        except KeyError:
            close = difflib.get_close_matches(label, self.labels, n=3, cutoff=0.5)
            hint = f" (Closest labels: {', '.join(close)})" if close else ""
            raise ValueError(
                f"Expected marker {label!r} in {self.source or 'the trial'}, but it has no such label{hint}; "
                "correct the label in the model file or in the trial."
            ) from None

    def marker(self, label: str) -> np.ndarray:
        """Trajectory of one marker, shape (n_frames, 3), m."""
        return self.positions_m[:, self.index(label)]

    def select(self, labels) -> np.ndarray:
        """Positions of several markers in the given order, shape (n_frames, len(labels), 3), m."""
        return self.positions_m[:, [self.index(label) for label in labels]]

    def with_markers(self, labels, positions_m) -> "MarkerTrial":
        """A new trial with extra marker columns appended (virtual points, for example).

        Parameters
        ----------
        labels : sequence of str, length k
            New labels, none already in the trial.
        positions_m : array_like, shape (n_frames, k, 3), m
            NaN marks a gap.

        Returns
        -------
        MarkerTrial
            Same rate, time, frame numbers and source; this trial is unchanged.

        Raises
        ------
        ValueError
            If a label is already in the trial or the positions have the wrong shape.
        """
        labels = tuple(str(label) for label in labels)
        clash = next((label for label in labels if label in self._index), None)
        if clash is not None:
            raise ValueError(
                f"Expected new marker labels for {self.source or 'the trial'}, got {clash!r}, "
                "which it already has; rename the new marker."
            )
        positions = np.asarray(positions_m, dtype=float)
        if positions.shape != (self.n_frames, len(labels), 3):
            raise ValueError(
                f"Expected positions of shape ({self.n_frames}, {len(labels)}, 3) for the new markers "
                f"of {self.source or 'the trial'}, got {positions.shape}."
            )
        return MarkerTrial(
            self.labels + labels, self.rate_hz, np.concatenate([self.positions_m, positions], axis=1),
            self.time_s, self.frame_numbers, self.source,
        )

    def window(self, first: int, last: int) -> "MarkerTrial":
        """Frames ``first``..``last`` (1-based frame numbers as in the file, inclusive)."""
        lo, hi = int(self.frame_numbers[0]), int(self.frame_numbers[-1])
        if not (lo <= first <= last <= hi):
            raise ValueError(
                f"Expected a frame window within {lo}..{hi} of {self.source or 'the trial'}, "
                f"got [{first}, {last}]; choose frames inside the trial."
            )
        sl = slice(first - lo, last - lo + 1)
        return MarkerTrial(
            self.labels, self.rate_hz, self.positions_m[sl], self.time_s[sl], self.frame_numbers[sl],
            f"{self.source}[{first}:{last}]",
        )


def read_markers(path: str | os.PathLike) -> MarkerTrial:
    """Read a marker file by its extension: ``.trc`` or ``.c3d``.

    Raises
    ------
    ValueError
        If the file is missing, a folder, or of an unknown type.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"Expected a marker file at {path}, got a folder; give the trial's .trc or .c3d file.")
    if not path.is_file():
        raise ValueError(f"Expected a marker file at {path}, got no such file; check the path.")
    suffix = path.suffix.lower()
    if suffix == ".trc":
        return MarkerTrial.from_trc(path)
    if suffix == ".c3d":
        return MarkerTrial.from_c3d(path)
    raise ValueError(
        f"Expected a .trc or .c3d marker file, got {path}; export the trial as TRC or C3D."
    )
