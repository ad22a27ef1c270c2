"""Writing one file atomically: it appears complete or not at all, and a failure is one sentence.

:func:`atomic_path` yields a temporary file in the destination's folder, flushes it to disk,
optionally checks it, then renames it onto the destination; :func:`write_text` and
:func:`write_bytes` write through it. A failed write (no space, a read-only file system, no
permission, a folder where a file should go) raises :class:`WriteError`, a ``ValueError`` whose
one sentence names the destination, never the temporary file. The lowest layer of probskin's
writing: :mod:`probskin.storage.manifest` and :mod:`probskin.storage.atomic` are built on it.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

from probskin.errors import InputError

__all__ = ["WriteError", "atomic_path", "check_free_space", "nearest_existing", "write_bytes", "write_error",
           "write_text"]


#: What to do about each kind of write failure, by errno.
_ADVICE = {
    errno.ENOSPC: "free some space or choose another folder",
    errno.EDQUOT: "free some space or choose another folder",
    errno.EROFS: "the file system is read-only; choose another folder",
    errno.EACCES: "fix the folder's permissions or choose another folder",
    errno.EPERM: "fix the folder's permissions or choose another folder",
    errno.EISDIR: "remove or rename that folder, or choose another output folder",
    errno.ENOTDIR: "a file stands where a folder is needed; choose another output folder",
}


class WriteError(InputError):
    """A file or folder could not be written; the message names the destination."""


def write_error(path: str | os.PathLike, err: BaseException) -> WriteError:
    """The :class:`WriteError` for a failure ``err`` while writing ``path``.

    Parameters
    ----------
    path : path-like
        The destination the user asked for (not a temporary file).
    err : BaseException
        An ``OSError`` (its ``strerror`` is quoted) or any other exception of the writer.
    """
    if isinstance(err, WriteError):
        return err
    code = getattr(err, "errno", None)
    text = str(err).strip().splitlines()
    reason = (getattr(err, "strerror", None) or (text[0] if text else "") or type(err).__name__).rstrip(".")
    advice = _ADVICE.get(code, "check the disk and the folder's permissions")
    return WriteError(f"Expected to write {path}, got an error: {reason}; {advice}.")


def _megabytes(n: float) -> str:
    return f"{n / 1e6:.1f} MB" if n < 1e7 else f"{n / 1e6:.0f} MB"


def check_free_space(path: str | os.PathLike, needed: int) -> None:
    """Refuse, before the first byte, to write ``needed`` bytes at ``path`` on a disk without them.

    For the writers that cannot fail cleanly once the disk is full: HDF5 (h5py, h5netcdf) may
    crash the process on a full disk instead of raising. Python's own writes need no check
    (they raise ``OSError``, which :func:`write_error` turns into a sentence).

    Raises
    ------
    WriteError
        Naming ``path``, the space needed and the space free.
    """
    path = Path(path)
    try:
        free = shutil.disk_usage(nearest_existing(path.parent)).free
    except OSError:
        return  # no answer (an odd file system): the write itself will say
    if free < needed:
        raise write_error(path, OSError(errno.ENOSPC, f"No space left on device ({_megabytes(needed)} needed, "
                                                      f"{_megabytes(free)} free)"))


def write_bytes(path: str | os.PathLike, data: bytes | memoryview, *,
                check: Callable[[Path], None] | None = None) -> None:
    """Write ``data`` to ``path`` atomically, after :func:`check_free_space`; :class:`WriteError`
    if it cannot (``check`` as in :func:`atomic_path`, its ``RuntimeError`` and ``ValueError``
    counting as a failed write)."""
    check_free_space(path, len(data))
    with atomic_path(path, check=check, errors=(RuntimeError, ValueError)) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def _fsync(path: Path) -> None:
    """Flush a written file to disk, so that a full disk fails here rather than after the rename."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike, *, check: Callable[[Path], None] | None = None,
                errors: tuple[type[BaseException], ...] = ()):
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    Parameters
    ----------
    path : path-like
        The destination file.
    check : callable, optional
        ``check(tmp)`` runs after the block and before the rename, e.g. to reopen a netCDF
        file and read it back; any exception it raises counts as a failed write.
    errors : tuple of exception types
        Exceptions of the writer (besides ``OSError``) to report as a failed write, e.g.
        the HDF5 library's errors.

    Raises
    ------
    WriteError
        On an ``OSError`` (or one of ``errors``) while creating, writing, checking or renaming
        the file; nothing is left at ``path`` or beside it. Other exceptions, and
        ``KeyboardInterrupt``, propagate after the temporary file is removed.

    Examples
    --------
    >>> with atomic_path(folder / "posterior.nc", errors=(RuntimeError,)) as tmp:  # doctest: +SKIP
    ...     tree.to_netcdf(tmp, engine="h5netcdf")
    """
    path = Path(path)
    if path.is_dir():
        raise write_error(path, IsADirectoryError(errno.EISDIR, "a folder is in the way"))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise write_error(path, err) from None
    os.close(fd)
    tmp = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    try:
        try:
            yield tmp
            _fsync(tmp)
            if check is not None:
                check(tmp)
            os.chmod(tmp, 0o666 & ~umask)  # a normal file's permissions, not mkstemp's 0600
            os.replace(tmp, path)
        except (OSError, *errors) as err:
            raise write_error(path, err) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8); :class:`WriteError` if it cannot."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def nearest_existing(path: Path) -> Path:
    """``path`` or its nearest existing ancestor."""
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path
