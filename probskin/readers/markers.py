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

    Raises
    ------
    ValueError
        If the file is missing, a folder, not a regular file (a named pipe), or of an unknown
        type.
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
