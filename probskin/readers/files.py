"""Checks on a file a reader is given, before it opens it."""

from __future__ import annotations

import errno
import stat
from pathlib import Path

from probskin.errors import InputError


def check_regular_file(path: Path, kind: str, advice: str, copy: str = "the recording") -> None:
    """Refuse a path that is not a regular, readable file, in one sentence naming it.

    Parameters
    ----------
    path : Path
    kind : str
        What the file should be, with its article, e.g. ``"a TRC file"``.
    advice : str
        What to do when the path is a folder (e.g. ``"give the trial's file"``).
    copy : str
        What to copy to a file when the path is a pipe or device (``"the model"``).

    Raises
    ------
    InputError
        If the path does not exist, is a broken link or a link loop, a folder, or not a
        regular file (a named pipe, a device or a socket: reading one could block forever).
    """
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        if path.is_symlink():
            raise InputError(
                f"Expected {kind} at {path}, got a symbolic link to nothing; point the link at the recording."
            ) from None
        raise InputError(f"Expected {kind} at {path}, got no such file; check the path.") from None
    except OSError as err:  # a link loop, a name too long, a folder without search permission
        if err.errno == errno.ELOOP:
            raise InputError(
                f"Expected {kind} at {path}, got a symbolic link loop ({err.strerror}), which never "
                "reaches a file; point the link at the file."
            ) from None
        raise InputError(
            f"Expected {kind} at {path}, got an error ({err.strerror}); check the path."
        ) from None
    if stat.S_ISDIR(mode):
        raise InputError(f"Expected {kind} at {path}, got a folder; {advice}.")
    if not stat.S_ISREG(mode):
        what = "a named pipe" if stat.S_ISFIFO(mode) else "a device or socket"
        raise InputError(
            f"Expected {kind} at {path}, got {what}, not a regular file; copy {copy} to a file first."
        )
