"""The marker trial: labels, sampling rate and positions in metres, NaN for gaps.

:class:`MarkerTrial` is the type every marker reader builds (:mod:`.trc`, :mod:`.c3d`); reading
a file by its extension is :func:`probskin.readers.markers.read_markers`.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np

from probskin.errors import InputError

#: Sampling rates a marker file may announce (Hz): below 1 Hz or above 100 kHz the header is
#: wrong (optical systems record at 50-2000 Hz), and such rates break the time column.
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 100_000.0
#: Frame numbers above this are not frame numbers (2**31 - 1: C3D and TRC writers count in
#: 32-bit integers or less).
MAX_FRAME_NUMBER = 2**31 - 1
#: Coordinates beyond this magnitude (m) are not positions (an exporter's sentinel, a corrupt
#: file) and are read as gaps; squares of anything below it stay far from overflow.
MAX_COORDINATE_M = 1e6


def check_rate(rate_hz: float, where: str) -> float:
    """The sampling rate if it is plausible, else a ``ValueError`` naming ``where``.

    Parameters
    ----------
    rate_hz : float
        Hz, as read from a file.
    where : str
        The file and field, e.g. ``"DataRate on line 3 of trial.trc"``.
    """
    if not (math.isfinite(rate_hz) and MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):
        raise InputError(
            f"Expected {where} to be a sampling rate between {MIN_RATE_HZ:g} and {MAX_RATE_HZ:g} Hz, "
            f"got {rate_hz!r}; correct the rate in the file."
        )
    return float(rate_hz)


def _rate_hz(value) -> float:
    """A sampling rate as a float, or a ``ValueError`` for one that is not a positive number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"Expected a sampling rate in Hz as a number, got {value!r}; write e.g. 100.0.")
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"Expected a positive sampling rate, got {value!r} Hz.")
    return float(value)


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
    notes : tuple of str
        What the reader accepted but a user should know (header counts taken from the data,
        unlabelled columns ignored), one sentence each; estimation passes them on.
    """

    labels: tuple[str, ...]
    rate_hz: float
    positions_m: np.ndarray
    time_s: np.ndarray
    frame_numbers: np.ndarray
    source: str = ""
    notes: tuple[str, ...] = ()
    _index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        labels = tuple(str(label) for label in self.labels)
        positions = np.array(self.positions_m, dtype=float)
        if positions.ndim != 3 or positions.shape[2] != 3 or positions.shape[1] != len(labels):
            raise InputError(
                f"Expected positions of shape (n_frames, {len(labels)}, 3) for {self.source or 'the trial'}, "
                f"got {positions.shape}."
            )
        seen = set()
        for label in labels:
            if label in seen:
                raise InputError(
                    f"Expected unique marker labels in {self.source or 'the trial'}, got {label!r} twice; "
                    "rename one of them."
                )
            seen.add(label)
        time = np.array(self.time_s, dtype=float).reshape(-1)
        frames = np.array(self.frame_numbers, dtype=int).reshape(-1)
        if time.shape[0] != positions.shape[0] or frames.shape[0] != positions.shape[0]:
            raise InputError(
                f"Expected {positions.shape[0]} time stamps and frame numbers, got {time.shape[0]} and {frames.shape[0]}."
            )
        rate = _rate_hz(self.rate_hz)
        if time.size and not np.all(np.isfinite(time)):
            raise InputError(f"Expected finite time stamps in {self.source or 'the trial'}, got NaN or inf; "
                             "derive them from the frame numbers and the rate (MarkerTrial.from_arrays).")
        if np.any(np.diff(time) <= 0) or np.any(np.diff(frames) <= 0):
            raise InputError(f"Expected time stamps and frame numbers that increase in {self.source or 'the trial'}, "
                             "got some that repeat or go back; sort the frames or drop the repeated ones.")
        for arr in (positions, time, frames):
            arr.flags.writeable = False
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "rate_hz", rate)
        object.__setattr__(self, "positions_m", positions)
        object.__setattr__(self, "time_s", time)
        object.__setattr__(self, "frame_numbers", frames)
        object.__setattr__(self, "notes", tuple(str(note) for note in self.notes))
        object.__setattr__(self, "_index", {label: i for i, label in enumerate(labels)})

    @classmethod
    def from_arrays(
        cls, labels, positions_m, rate_hz: float, *, first_frame: int = 1, source: str = "", notes=()
    ) -> "MarkerTrial":
        """Build a trial from arrays, with time and frame numbers derived from the rate."""
        rate_hz = _rate_hz(rate_hz)
        n = np.shape(positions_m)[0]
        frames = np.arange(first_frame, first_frame + n)
        return cls(tuple(labels), rate_hz, positions_m, (frames - 1) / rate_hz, frames, source, tuple(notes))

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
            key = label.strip().casefold()
            alike = [other for other in self.labels if other.strip().casefold() == key]
            close = difflib.get_close_matches(label, self.labels, n=3, cutoff=0.5)
            if alike:
                hint = f" (it has {alike[0]!r}, which differs only in letter case or spaces)"
            else:
                hint = f" (Closest labels: {', '.join(close)})" if close else ""
            raise InputError(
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
        InputError
            If a label is already in the trial or the positions have the wrong shape.
        """
        labels = tuple(str(label) for label in labels)
        clash = next((label for label in labels if label in self._index), None)
        if clash is not None:
            raise InputError(
                f"Expected new marker labels for {self.source or 'the trial'}, got {clash!r}, "
                "which it already has; rename the new marker."
            )
        positions = np.asarray(positions_m, dtype=float)
        if positions.shape != (self.n_frames, len(labels), 3):
            raise InputError(
                f"Expected positions of shape ({self.n_frames}, {len(labels)}, 3) for the new markers "
                f"of {self.source or 'the trial'}, got {positions.shape}."
            )
        return MarkerTrial(
            self.labels + labels, self.rate_hz, np.concatenate([self.positions_m, positions], axis=1),
            self.time_s, self.frame_numbers, self.source, self.notes,
        )

    def with_sentinels_as_gaps(self, noted=None) -> "MarkerTrial":
        """The trial with coordinates that are not positions read as gaps, and a note per marker.

        Two kinds: exactly (0, 0, 0), which several exporters (Vicon's and Motion Analysis's
        TRC export, C3D writers of invalid points) write for a missing marker, and any
        coordinate beyond :data:`MAX_COORDINATE_M`. A real marker is never at the lab origin
        to the last digit, and a cluster marker left at it moves the fitted pose by metres
        (or looks like a unit error).

        Parameters
        ----------
        noted : iterable of str, optional
            Labels to write notes for (default all); the others are cleaned silently.

        Returns
        -------
        MarkerTrial
            This trial if nothing changed, else a new one with the notes appended.
        """
        p = self.positions_m
        far = np.any(np.abs(np.nan_to_num(p)) > MAX_COORDINATE_M, axis=-1)
        zero = np.all(p == 0.0, axis=-1)
        if not (far.any() or zero.any()):
            return self
        where = self.source or "the trial"
        noted = self.labels if noted is None else [label for label in noted if label in self._index]
        notes = []
        for label in noted:
            j = self._index[label]
            if far[:, j].any():
                notes.append(f"marker {label!r} has coordinates beyond {MAX_COORDINATE_M:g} m in "
                             f"{int(far[:, j].sum())} frame(s) of {where}, read as gaps")
            if zero[:, j].any():
                notes.append(f"marker {label!r} is at exactly (0, 0, 0) in {int(zero[:, j].sum())} frame(s) of "
                             f"{where}, which exporters write for a missing marker, read as gaps")
        positions = np.where((far | zero)[..., None], np.nan, p)
        return MarkerTrial(self.labels, self.rate_hz, positions, self.time_s, self.frame_numbers, self.source,
                           self.notes + tuple(notes))

    def window(self, first: int, last: int) -> "MarkerTrial":
        """Frames ``first``..``last`` (1-based frame numbers as in the file, inclusive).

        Parameters
        ----------
        first, last : int
            Frame numbers, ``first <= last``, within the trial's.

        Returns
        -------
        MarkerTrial
            Its ``source`` names the window, e.g. ``"walk.trc[41:60]"``.

        Raises
        ------
        InputError
            If the window is not within the trial's frames, or holds none of them.

        Examples
        --------
        >>> from pathlib import Path
        >>> import probskin
        >>> from probskin.simulate import example_subject
        >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
        >>> trial = probskin.read_markers(subject / "flexion_4s.trc")
        >>> short = trial.window(41, 60)
        >>> short.n_frames, int(short.frame_numbers[0]), int(short.frame_numbers[-1])
        (20, 41, 60)
        >>> round(float(short.time_s[0]), 2)  # seconds, as in the file
        0.8
        >>> Path(short.source).name
        'flexion_4s.trc[41:60]'
        >>> trial.window(190, 210)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        probskin.errors.InputError: Expected a frame window within 1..200 of ...flexion_4s.trc, got [190, 210]; choose frames inside the trial.
        """
        lo, hi = int(self.frame_numbers[0]), int(self.frame_numbers[-1])
        if not (lo <= first <= last <= hi):
            raise InputError(
                f"Expected a frame window within {lo}..{hi} of {self.source or 'the trial'}, "
                f"got [{first}, {last}]; choose frames inside the trial."
            )
        sl = (self.frame_numbers >= first) & (self.frame_numbers <= last)  # by number: they need not be consecutive
        if not sl.any():
            raise InputError(f"Expected frames of {self.source or 'the trial'} in the window [{first}, {last}], got "
                             "none (its frames skip it); choose a wider window.")
        return MarkerTrial(
            self.labels, self.rate_hz, self.positions_m[sl], self.time_s[sl], self.frame_numbers[sl],
            f"{self.source}[{first}:{last}]", self.notes,
        )
