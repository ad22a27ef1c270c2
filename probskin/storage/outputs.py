"""The one gate of every command's output, before any work: nothing a user owns is replaced.

:func:`prepare_out` runs every check of :mod:`probskin.storage.atomic` on an output folder (it can
be written, no dangling or looping link leads to it, it holds no other command's results, and
every file in the way is one probskin wrote there); :func:`check_own_file` does the same for
a file named on its own (``report --out FILE.html``), whose folder carries no manifest. The
rules are in ``docs/errors.md`` (*Write protection*).
"""

from __future__ import annotations

import os
from pathlib import Path

from probskin.errors import InputError
from probskin.storage.atomic import (WriteError, check_links, check_not_another_commands, check_own_files,
                                     check_writable_folder, write_error)

__all__ = ["REPORT_SIGNATURE", "check_own_file", "prepare_out"]


def prepare_out(path: str | os.PathLike, files: tuple[str, ...] = (), folders: tuple[str, ...] = (),
                what: str = "`out`", command: str | None = None) -> Path:
    """Every check of an output folder, before any work: the one gate of every command's ``--out``.

    The folder (or its nearest existing parent) must be writable, with no dangling or looping
    link on the way (:func:`~probskin.storage.atomic.check_writable_folder`); with ``command``, it may not hold another
    command's results (:func:`~probskin.storage.atomic.check_not_another_commands`); and every file in the way of
    ``files`` and below ``folders`` must be one probskin wrote there (:func:`~probskin.storage.atomic.check_own_files`).
    Nothing is created.

    Parameters
    ----------
    path : path-like
    files, folders : tuple of str
        What the command writes into the folder: files, and folders it replaces whole.
    what : str
        The parameter that named the folder, in backticks (``"`out`"``, ``"`dest`"``), for the messages;
        the command line names its flag in its place.
    command : str, optional
        The command about to write there: a folder holding another command's results is refused.

    Returns
    -------
    Path
        The folder, resolved (nothing is created).

    Raises
    ------
    InputError
        :class:`~probskin.storage.atomic.WriteError` for an unwritable folder; a plain one naming a file in the way.
    """
    out = check_writable_folder(path, files, what=what, folders=folders)
    if command is not None:
        check_not_another_commands(out, command, f"{what} folder")
    check_own_files(out, (*files, *folders), f"{what} folder")
    return out


#: The first bytes of every report probskin writes (``report --out FILE.html`` replaces only those).
REPORT_SIGNATURE = b"<title>probskin report"


def check_own_file(path: str | os.PathLike, signature: bytes, what: str = "`out`") -> None:
    """Refuse to replace a file that probskin did not write: one whose first 4 kB lack ``signature``.

    For a file named on its own (``report --out FILE.html``), whose folder is the user's and
    carries no manifest. A missing file passes; so does a link to one of probskin's files (the
    link is replaced, never its target); a dangling or looping link does not.

    Raises
    ------
    InputError
        Naming the file.
    """
    path = Path(path)
    check_links(path, what, "file")
    if not path.exists():
        return
    if path.is_dir():
        raise WriteError(f"Expected {what} to name a file, got a folder {path}; add a file name.")
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as err:
        raise write_error(path, err) from None
    if signature not in head:
        raise InputError(f"Expected {what} to name a new file or one probskin wrote, got {path}, which probskin did "
                         f"not write; move or rename it, or choose another {what} file.")
