"""Atomic writes: files and whole result folders appear complete or not at all.

Three helpers, one mechanism (write beside the destination, check, then rename):

- :func:`atomic_path` for one file (:mod:`probskin.storage.writes`, re-exported here): a temporary
  file in the destination folder, flushed to disk, optionally checked, then renamed onto the
  destination.
- :func:`atomic_folder` for a command's result folder: everything is written into a hidden
  staging folder inside it, then moved into place; a failure or an interrupt removes the
  staging folder (and the result folder, if this call created it).
- :func:`replace_folder` renames a finished folder onto another, replacing an older one.

Only files probskin wrote are replaced (:mod:`probskin.storage.manifest`): an output folder carries
a manifest (:data:`MANIFEST`) naming every file a command wrote there with its SHA-256, and
:func:`check_own_files` refuses, in one sentence naming it, a file in the way that no manifest
names with the hash it has (a user's own ``angles.csv`` in ``--out``, a note in a simulated
subject's folder). :func:`atomic_folder` checks before it moves anything and records what it
wrote; :func:`seal_files` records what a command wrote by other means (``demo``, ``batch``).
Every command's ``--out`` passes all these checks at once, before any work, in
:func:`probskin.storage.outputs.prepare_out`. The staging folders (and older results renamed
aside) carry a record of the process that made them, and only those are cleaned up.

A failed write (no space, a read-only file system, no permission, a folder where a file
should go) raises :class:`WriteError`, a ``ValueError`` whose one sentence names the
destination, never the temporary file.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from probskin.errors import InputError
from probskin.interrupts import check_interrupted
from probskin.messages import with_article
from probskin.provenance import file_sha256
from probskin.storage.manifest import (  # noqa: F401
    MANIFEST,
    TEMPORARY_RECORD,
    check_own_files,
    clean_temporaries,
    files_at,
    make_temporary,
    mark_temporary,
    owned,
    read_manifest,
    seal_files,
    write_manifest,  # (MANIFEST, check_own_files, seal_files: re-exported)
)
from probskin.storage.writes import (  # noqa: F401
    WriteError,
    atomic_path,
    check_free_space,
    nearest_existing,
    write_bytes,  # (re-exported: the writers' one home is io.writes)
    write_error,
    write_text,
)

#: Prefix of the staging folder of :func:`atomic_folder` (and of what it leaves to clean).
STAGE_PREFIX = ".probskin-stage-"

def replace_folder(tmp: str | os.PathLike, final: str | os.PathLike) -> None:
    """Rename the finished folder ``tmp`` onto ``final``, replacing an older ``final``.

    The older folder is first renamed aside (``.<name>.old-<hex>``), then removed, so
    ``final`` is at every instant either the old or the new folder, never a mixture.
    """
    tmp, final = Path(tmp), Path(final)
    old = None
    if final.exists() or final.is_symlink():
        nonce = uuid.uuid4().hex[:16]
        old = final.with_name(f".{final.name}.old-{nonce}")
        os.rename(final, old)
        if old.is_dir() and not old.is_symlink():
            try:  # so that a run killed before the removal leaves it to the next run's clean-up
                mark_temporary(old, nonce)
            except OSError:
                pass
    os.rename(tmp, final)
    if old is not None:
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)


def check_links(path: str | os.PathLike, what: str = "`out`", kind: str = "folder") -> None:
    """Refuse a path that is, or passes through, a symbolic link leading nowhere.

    A dangling link (its target does not exist) or a looping one (it leads back to itself)
    cannot be made a folder: ``mkdir`` would fail with "File exists", and following a
    dangling link would create its target somewhere the user did not name.

    Parameters
    ----------
    path : path-like
    what : str
        The option that named it, for the message.
    kind : {"folder", "file"}
        What ``path`` is to be.

    Raises
    ------
    WriteError
        Naming the link, and its target (dangling) or that it loops.
    """
    given = Path(path)
    path = Path(os.path.abspath(path))
    for link in (path, *path.parents):
        if link.exists():  # a working link exists; so does everything above it
            return
        if not link.is_symlink():
            continue
        try:
            os.stat(link)
            loops = False
        except OSError as err:
            loops = err.errno == errno.ELOOP
        try:
            target = os.readlink(link)
        except OSError:
            target = "?"
        shown = target if len(target) <= 80 else target[:79] + "…"
        what_it_is = ("a symbolic link that loops (it leads back to itself)" if loops
                      else f"a symbolic link to {shown}, which does not exist")
        fix = "remove or fix the link" if loops else f"create {shown}, remove the link"
        named = link if given.is_absolute() else os.path.relpath(link)  # as the user wrote it
        kind = kind if link == path else "folder"
        raise WriteError(f"Expected {what} to be a {kind} or the name of a new one, got {named}, {what_it_is}; "
                         f"{fix}, or choose another {what} {kind}.")


def check_writable_folder(path: str | os.PathLike, files: tuple[str, ...] = (), what: str = "`out`",
                          folders: tuple[str, ...] = ()) -> Path:
    """Check, without creating it, that a result folder can be made and written.

    A temporary folder is made (and removed) in ``path`` or, if it does not exist yet, in its
    nearest existing ancestor: this is a real test of permissions, read-only file systems
    and ``/proc``, even as root.

    Parameters
    ----------
    path : path-like
    files : tuple of str
        Names of files the command will write into the folder; none may be a folder already.
    folders : tuple of str
        Names of folders it will write there; none may be a file already.
    what : str
        How to call the folder in messages (the option that named it).

    Returns
    -------
    Path

    Raises
    ------
    WriteError
        Also for a dangling or looping symbolic link on the way (:func:`check_links`).
    """
    out = Path(path)
    check_links(out, what)
    base = nearest_existing(out)
    advice = f"choose another {what} folder or fix its permissions"
    if not base.is_dir():
        raise WriteError(f"Expected a writable output folder at {out}, got an error: {base} is not a directory "
                         f"(Not a directory); {advice}.")
    for name in files:
        if (out / name).is_dir():
            raise WriteError(f"Expected {out / name} to be a file the results can replace, got a folder; "
                             f"remove or rename it, or choose another {what} folder.")
    for name in folders:
        if (out / name).exists() and not (out / name).is_dir():
            raise WriteError(f"Expected {out / name} to be a folder the results can replace, got a file; "
                             f"remove or rename it, or choose another {what} folder.")
    if out.exists() and not out.is_dir():
        raise WriteError(f"Expected a writable output folder at {out}, got a file; choose another {what} folder.")
    try:
        probe = tempfile.mkdtemp(prefix=".probskin-probe-", dir=base)
        os.rmdir(probe)
    except OSError as err:
        raise WriteError(f"Expected a writable output folder at {out}, got an error: {err.strerror}; "
                         f"{advice}.") from None
    return out


#: Files that only one command's results hold: they say which command a folder's results are of
#: (``angles.csv`` and ``angles.mot`` are written by both estimate and sample, so they are neither's).
OWN_FILES = {"estimate": ("result.json", "residuals.csv"),
             "sample": ("posterior.nc", "diagnostics.json", "quantities.csv", "cycles_long.csv", "angles_long.csv"),
             "compare": ("compare.csv", "compare_angles.csv", "compare_pointwise.csv", "compare.json", "compare.png"),
             "contrast": ("contrast.csv", "contrast.json")}


def check_not_another_commands(folder: str | os.PathLike, command: str, what: str = "folder") -> None:
    """Refuse a folder that holds another command's results (:data:`OWN_FILES`).

    Saving into it would mix the two, and the folder would be read back (by ``report``) as
    neither. The results' ``save`` methods call this, and the CLI calls it on ``--out`` before
    any work (``what="--out folder"``).

    Raises
    ------
    InputError
        Naming the other command and its files.
    """
    folder = Path(folder)
    for other, names in OWN_FILES.items():
        found = [name for name in names if other != command and (folder / name).is_file()]
        if found:
            raise InputError(
                f"Expected {with_article(what)} without the results of another command, "
                f"got probskin {other}'s {', '.join(found)} in {folder}; choose another {what} for {command}, "
                "or remove them."
            )


@contextmanager
def atomic_folder(out: str | os.PathLike, stale: tuple[str, ...] = ()):
    """Write a command's results into ``out`` all at once, or not at all.

    Yields a staging folder inside ``out`` (``out`` and its parents are created); when the
    block succeeds each entry of the staging folder is moved onto ``out/<name>`` (files by
    rename, folders by :func:`replace_folder`), and the files named in ``stale`` that this run
    did not write are removed (an earlier run's optional outputs, e.g. ``angles.mot``, which
    would otherwise sit beside results they do not belong to), if probskin wrote them. Every
    file moved in is recorded in ``out``'s manifest (:data:`MANIFEST`). If the block raises (a
    failed write, bad input, Ctrl-C), the staging folder is removed, and so is ``out`` if this
    call created it.

    Raises
    ------
    WriteError
        If ``out`` cannot be created or an entry cannot be written or moved into place (the
        message names the destination, not the staging folder); an entry whose destination
        is a folder while it is a file (or the reverse) is refused before anything moves.
    ValueError
        If a file the results would replace is not one probskin wrote (:func:`check_own_files`),
        before anything moves.
    """
    out = Path(out)
    check_links(out, "output")
    created = nearest_existing(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        clean_stages(out)
        stage = make_temporary(out, STAGE_PREFIX)
    except OSError as err:
        raise write_error(out, err) from None
    created = None if created == Path(os.path.abspath(out)) else created

    def final(p) -> Path:
        try:
            return out / Path(p).relative_to(stage)
        except ValueError:
            return Path(p)

    def cleanup():
        shutil.rmtree(stage, ignore_errors=True)
        if created is not None:  # remove the folders this call made, if they are still empty
            path = Path(os.path.abspath(out))
            while path != created and path != path.parent:
                try:
                    path.rmdir()
                except OSError:
                    break
                path = path.parent

    try:
        try:
            yield stage
            check_interrupted()  # a SIGTERM or Ctrl-C whose exception Python lost (probskin.interrupts)
            entries = sorted(p for p in stage.iterdir() if p.name != TEMPORARY_RECORD)
            for entry in entries:
                dest = out / entry.name
                if dest.exists() and dest.is_dir() != entry.is_dir():
                    kind = "a folder" if dest.is_dir() else "a file"
                    raise WriteError(f"Expected {dest} to be free for the results, got {kind} in the way; "
                                     "remove or rename it, or choose another output folder.")
            written = {entry.name for entry in entries}
            check_own_files(out, written, "output folder")
            listed = read_manifest(out)
            stale = [n for n in stale if n not in written and (out / n).is_file() and owned(out, n)]
            files = {p.relative_to(stage).as_posix(): {file_sha256(p)} for entry in entries for p in files_at(entry)
                     if p.is_file() and not p.is_symlink()}
            kept = {name: hashes for name, hashes in listed.items() if (out / name).exists()
                    and PurePosixPath(name).parts[0] not in written and name not in stale}
            # listed before the move with both contents, so that an interrupted move leaves every
            # file probskin's, and after it with the new ones
            write_manifest(out, {**kept, **{name: hashes | listed.get(name, set()) for name, hashes in files.items()}})
            for entry in entries:
                if entry.is_dir():
                    replace_folder(entry, out / entry.name)
                else:
                    os.replace(entry, out / entry.name)
            for name in stale:
                (out / name).unlink()
            write_manifest(out, {**kept, **files})
            (stage / TEMPORARY_RECORD).unlink()
            os.rmdir(stage)
        except WriteError as err:
            text = str(err).replace(str(stage), str(out))
            raise WriteError(text) from None
        except OSError as err:
            raise write_error(final(err.filename) if err.filename else out, err) from None
    except BaseException:
        cleanup()
        raise


def clean_stages(out: str | os.PathLike) -> None:
    """Remove the staging folders (and older results renamed aside) that killed runs left in
    ``out``: only those whose record names a process that is gone
    (:func:`probskin.storage.manifest.clean_temporaries`); a folder of the user's that merely shares
    the prefix stays. Only meaningful on one machine: a temporary of another host is kept."""
    clean_temporaries(out)
