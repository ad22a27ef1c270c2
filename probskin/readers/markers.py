"""Reading a marker file by its extension: the formats' dispatch.

The readers themselves (:mod:`.trc`, :mod:`.c3d`) load on first use, so ezc3d is imported
only for a C3D file.
"""

from __future__ import annotations

import os
from pathlib import Path

from probskin.errors import InputError
from probskin.readers.files import check_regular_file
from probskin.readers.trial import MarkerTrial


def read_markers(path: str | os.PathLike) -> MarkerTrial:
    """Read a marker file by its extension: ``.trc`` or ``.c3d``.

    Parameters
    ----------
    path : str or path-like
        A ``.trc`` or ``.c3d`` file (the suffix in any case).

    Returns
    -------
    MarkerTrial
        Positions in metres, NaN for gaps.

    Raises
    ------
    InputError
        If the file is missing, a folder, not a regular file (a named pipe), or of an unknown
        type.

    Examples
    --------
    A simulated flexion trial: 4 s at 50 Hz of ten cluster markers.
    >>> import probskin
    >>> from probskin.simulate import example_subject
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> trial = probskin.read_markers(subject / "flexion_4s.trc")
    >>> trial.labels  # doctest: +NORMALIZE_WHITESPACE
    ('RTH1', 'RTH2', 'RTH3', 'RTH4', 'RFH', 'RTT', 'RSH1', 'RSH2', 'RSH3', 'RSH4')
    >>> trial.rate_hz, trial.n_frames
    (50.0, 200)
    >>> trial.positions_m.shape  # (n_frames, n_markers, 3), metres
    (200, 10, 3)
    """
    path = Path(path)
    check_regular_file(path, "a marker file", "give the trial's .trc or .c3d file")
    suffix = path.suffix.lower()
    if suffix == ".trc":
        from probskin.readers.trc import read_trc

        return read_trc(path)
    if suffix == ".c3d":
        from probskin.readers.c3d import read_c3d  # ezc3d loads only for a C3D file

        return read_c3d(path)
    raise InputError(
        f"Expected a .trc or .c3d marker file, got {path}; export the trial as TRC or C3D."
    )
