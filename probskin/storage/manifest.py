"""What probskin wrote in a folder: the manifest that proves it, and the temporaries it may remove.

Only files probskin wrote are replaced or removed, and only what it can prove it wrote:

- **The manifest** (:data:`MANIFEST`) of an output folder names each file a command wrote
  there (its path relative to the folder) with its SHA-256 as written. A file is probskin's
  (:func:`owned`) if the manifest of its folder, or of a folder above it up to the output
  folder, names it with the hash it has now. An entry without a hash proves nothing, and a
  manifest edited by hand (its ``digest``, the SHA-256 of its entries, no longer matches) is
  not read at all: every file it names then counts as the user's. A manifest written before
  manifests had a digest is read, its hashed entries only.
- **Temporaries** (a command's staging folder, a batch unit being written, an older result
  renamed aside while a new one replaces it) carry a record inside them,
  :data:`TEMPORARY_RECORD`, naming the process that made them and a nonce that is also in
  their name. :func:`clean_temporaries` removes only folders whose record matches their name
  and whose process is gone: a folder of the user's that merely shares the prefix
  (``.probskin-stage-notes/``) is never touched.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import socket
import uuid
from pathlib import Path, PurePosixPath
from typing import Iterable, Mapping

from probskin.errors import InputError
from probskin.messages import with_article
from probskin.provenance import file_sha256
from probskin.storage.writes import write_text

__all__ = ["JOURNAL", "MANIFEST", "TEMPORARY_RECORD", "check_own_files", "clean_temporaries", "files_at", "is_temporary",
           "journal", "make_temporary", "mark_temporary", "owned", "read_manifest", "seal_files", "write_manifest"]

#: The manifest of an output folder (see the module's docstring).
MANIFEST = ".probskin-manifest.json"
#: The record inside a temporary folder: ``{"written_by", "pid", "host", "nonce", "name"}``.
TEMPORARY_RECORD = ".probskin-temporary.json"
_SHA256 = re.compile(r"[0-9a-f]{64}")


def _digest(files: Mapping) -> str:
    return hashlib.sha256(json.dumps(files, sort_keys=True).encode()).hexdigest()


def read_manifest(folder: str | os.PathLike) -> dict[str, set[str]]:
    """``folder``'s manifest and journal (:func:`journal`): path -> the SHA-256s its file may
    have; empty if it has none, one probskin cannot read (read bounded:
    :func:`probskin.storage.schema.read_json`), or one whose digest says it was edited. Entries
    without a valid hash are left out, and so are journal lines whose digest does not match."""
    from probskin.storage.schema import read_json

    out = _journal_entries(Path(folder))
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return out
    try:  # bounded in size and nesting: a crafted manifest is unreadable, not a crash
        record = read_json(path, "it is ignored")
    except (OSError, ValueError):
        return out
    files = record.get("files") if isinstance(record, dict) else None
    if not isinstance(files, dict) or ("digest" in record and record["digest"] != _digest(files)):
        return out
    for name, value in files.items():
        hashes = {v for v in (value if isinstance(value, list) else [value]) if isinstance(v, str) and _SHA256.fullmatch(v)}
        if isinstance(name, str) and hashes:
            out.setdefault(name, set()).update(hashes)
    return out


#: A folder of append-only records beside the manifest, one file per process: what a command
#: that writes in place from several processes at once (``batch``'s units) has written so far,
#: so that a run killed before it could seal its files leaves them probskin's.
JOURNAL = ".probskin-journal"
#: The most bytes of journals read from one folder.
MAX_JOURNAL_BYTES = 64 << 20


def _line_digest(name: str, sha256: str) -> str:
    return hashlib.sha256(f"{name}\0{sha256}".encode()).hexdigest()


def journal(out: str | os.PathLike, paths: Iterable[str | os.PathLike]) -> None:
    """Append the SHA-256 of each existing file of ``paths`` (below ``out``) to this process's
    journal in ``out`` (:data:`JOURNAL`): read as manifest entries until :func:`seal_files`
    records them. Appending needs no lock: each process has its own file.

    Raises
    ------
    OSError
        If the journal cannot be written.
    """
    out = Path(out)
    lines = []
    for path in map(Path, paths):
        if path.is_file() and not path.is_symlink():
            name, sha = path.relative_to(out).as_posix(), file_sha256(path)
            lines.append(json.dumps({"path": name, "sha256": sha, "digest": _line_digest(name, sha)}) + "\n")
    if lines:
        (out / JOURNAL).mkdir(exist_ok=True)
        with open(out / JOURNAL / f"{socket.gethostname()}-{os.getpid()}.jsonl", "a", encoding="utf-8") as fh:
            fh.write("".join(lines))


def _journal_entries(folder: Path) -> dict[str, set[str]]:
    out, budget = {}, MAX_JOURNAL_BYTES
    try:
        files = sorted((folder / JOURNAL).glob("*.jsonl")) if (folder / JOURNAL).is_dir() else []
    except OSError:
        return out
    for path in files:
        try:
            with open(path, "rb") as fh:
                data = fh.read(max(budget, 0))
        except OSError:
            continue
        budget -= len(data)
        for line in data.splitlines():
            try:
                entry = json.loads(line) if len(line) < 8192 else None
            except ValueError:
                continue
            if (isinstance(entry, dict) and isinstance(entry.get("path"), str) and isinstance(entry.get("sha256"), str)
                    and _SHA256.fullmatch(entry["sha256"]) and entry.get("digest") == _line_digest(entry["path"],
                                                                                                 entry["sha256"])):
                out.setdefault(entry["path"], set()).add(entry["sha256"])
    return out


def write_manifest(folder: str | os.PathLike, entries: Mapping[str, Iterable[str]]) -> None:
    """Write ``folder``'s manifest (atomically): path -> SHA-256s, with its digest.

    Raises
    ------
    WriteError
        If it cannot be written.
    """
    files = {name: (sorted(hashes)[0] if len(set(hashes)) == 1 else sorted(set(hashes)))
             for name, hashes in sorted(entries.items()) if hashes}
    write_text(Path(folder) / MANIFEST,
               json.dumps({"written_by": "probskin", "files": files, "digest": _digest(files)}, indent=1) + "\n")


class _Manifests:
    """The manifests of a folder and of the folders below it, each read once."""

    def __init__(self, out: Path, top: Mapping[str, set[str]] | None = None):
        self.out, self.cache = out, {} if top is None else {out: top}

    def __call__(self, folder: Path) -> Mapping[str, set[str]]:
        if folder not in self.cache:
            self.cache[folder] = read_manifest(folder)
        return self.cache[folder]


def owned(out: str | os.PathLike, name: str, manifests=None, changed: bool = False) -> bool:
    """Whether the file ``out/name`` is one probskin wrote: a manifest of its folder or of one
    above it, up to ``out``, names it with its present SHA-256 (with ``changed``, with any: a
    damaged result of probskin's, to be written again). A valid manifest, a journal, or the
    record of a temporary, is probskin's itself."""
    out = Path(out)
    manifests = manifests or _Manifests(out)
    path = out / name
    parts = PurePosixPath(name).parts
    if parts[-1] == MANIFEST:
        return bool(manifests(path.parent)) or _is_empty_manifest(path)
    if parts[-1] == TEMPORARY_RECORD and _record_of(path.parent) is not None:
        return True
    if len(parts) > 1 and parts[-2] == JOURNAL:
        return True  # a journal is probskin's record, as the manifest is
    if any(_record_of(out.joinpath(*parts[:i])) is not None for i in range(1, len(parts))):
        return True  # inside a temporary probskin made (a killed run's staging folder)
    if not (path.is_file() and not path.is_symlink()):
        return False
    digest = None
    for i in range(len(parts) - 1, -1, -1):  # the nearest manifest first
        hashes = manifests(out.joinpath(*parts[:i])).get("/".join(parts[i:]))
        if hashes and changed:
            return True
        if hashes:
            digest = digest or file_sha256(path)
            if digest in hashes:
                return True
    return False


def _is_empty_manifest(path: Path) -> bool:
    """Whether ``path`` is a valid manifest that names nothing (one of a folder emptied since)."""
    try:
        record = json.loads(path.read_text(encoding="utf-8")) if path.stat().st_size < 1 << 16 else None
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and record.get("files") == {} and record.get("digest") == _digest({})


def files_at(path: Path) -> list[Path]:
    """The file at ``path``, or every file below the folder at ``path``."""
    if path.is_dir() and not path.is_symlink():
        return sorted(p for p in path.rglob("*") if not p.is_dir() or p.is_symlink())
    return [path] if path.exists() or path.is_symlink() else []


def check_own_files(out: str | os.PathLike, names: Iterable[str], what: str = "--out folder",
                    listed: Mapping[str, Iterable[str]] | None = None, changed: bool = False) -> None:
    """Refuse to go on if a file probskin would replace in ``out`` is not one it wrote there (:func:`owned`).

    Parameters
    ----------
    out : path-like
        The output folder (need not exist).
    names : iterable of str
        What the command writes into ``out``: files, and folders it replaces whole (every
        file below them counts; ``"."`` is ``out`` itself).
    what : str
        How to call the folder in the message.
    listed : mapping of str to SHA-256s, optional
        Another record of what probskin wrote in ``out`` than its manifest (a batch unit's
        ``unit.json``, written before units had manifests), by hash as the manifest's entries.
    changed : bool
        Count a file a manifest names as probskin's even if it changed since (:func:`owned`):
        a batch re-runs a unit whose result was damaged.

    Raises
    ------
    InputError
        Naming the first file in the way that is not probskin's, and how many more there are.
    """
    out = Path(out)
    manifests = _Manifests(out, None if listed is None else {**{k: set(v) for k, v in listed.items()},
                                                             **read_manifest(out)})
    foreign = [p for name in names for p in files_at(out / name)
               if not owned(out, p.relative_to(out).as_posix(), manifests, changed)]
    if foreign:
        more = f" (and {len(foreign) - 1} more)" if len(foreign) > 1 else ""
        raise InputError(
            f"Expected {with_article(what)} in which probskin replaces only files it wrote, "
            f"got {foreign[0]}{more}, which probskin did not write (or which was changed since); move or rename it, "
            f"or choose another {what}."
        )


def seal_files(out: str | os.PathLike, names: Iterable[str]) -> None:
    """Record in ``out``'s manifest the SHA-256 of every file at ``names`` (files, or folders:
    every file below them), as a command that writes in place has just written them: the next
    command replaces them, and refuses one added or edited since (:func:`check_own_files`).
    Entries of files that are gone are dropped.

    Raises
    ------
    WriteError
        If the manifest cannot be written.
    """
    out = Path(out)
    names = [name.rstrip("/") for name in names]
    listed = {name: hashes for name, hashes in read_manifest(out).items() if (out / name).exists()}
    for name in names:
        for p in files_at(out / name):
            if p.is_file() and not p.is_symlink() and p.name != MANIFEST:
                listed[p.relative_to(out).as_posix()] = {file_sha256(p)}
    write_manifest(out, listed)
    shutil.rmtree(out / JOURNAL, ignore_errors=True)  # all in the manifest now


# --------------------------------------------------------------------------- temporaries
def is_temporary(folder: str | os.PathLike) -> bool:
    """Whether ``folder`` is a temporary probskin made (it carries a valid record)."""
    return _record_of(Path(folder)) is not None


def _record_of(folder: Path) -> dict | None:
    """The record of the temporary ``folder`` if it carries a valid one (its name and nonce match)."""
    path = folder / TEMPORARY_RECORD
    try:
        if not path.is_file() or path.stat().st_size > 4096:
            return None
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (isinstance(record, dict) and record.get("written_by") == "probskin" and record.get("name") == folder.name
            and isinstance(record.get("pid"), int) and isinstance(record.get("nonce"), str)
            and re.fullmatch(r"[0-9a-f]{8,32}", record["nonce"]) and record["nonce"] in folder.name):
        return None
    return record


def mark_temporary(folder: str | os.PathLike, nonce: str) -> None:
    """Write the record of a temporary folder this process made (``nonce`` is in its name)."""
    folder = Path(folder)
    (folder / TEMPORARY_RECORD).write_text(json.dumps({
        "written_by": "probskin", "pid": os.getpid(), "host": socket.gethostname(), "nonce": nonce,
        "name": folder.name}) + "\n", encoding="utf-8")


def make_temporary(parent: str | os.PathLike, prefix: str) -> Path:
    """Make the folder ``parent/<prefix><pid>-<nonce>`` with its record (:func:`mark_temporary`).

    Raises
    ------
    OSError
        If it cannot be made.
    """
    while True:
        nonce = uuid.uuid4().hex[:16]
        folder = Path(parent) / f"{prefix}{os.getpid()}-{nonce}"
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        try:
            mark_temporary(folder, nonce)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return folder


def _alive(pid: int, host: str | None) -> bool:
    if host not in (None, socket.gethostname()):
        return True  # another host's process: this one cannot tell, so it is kept
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # another user's process: alive
    return True


def clean_temporaries(folder: str | os.PathLike, any_process: bool = False) -> None:
    """Remove the temporary folders killed runs left in ``folder``: those carrying a record whose
    process is gone (with ``any_process``, whatever process made them: the caller holds a lock
    that no live run shares). Folders without a valid record are never removed."""
    folder = Path(folder)
    try:
        entries = [p for p in folder.iterdir() if p.name.startswith(".") and p.is_dir() and not p.is_symlink()]
    except OSError:
        return
    for path in entries:
        record = _record_of(path)
        if record is not None and record["pid"] != os.getpid() and (
                any_process or not _alive(record["pid"], record.get("host"))):
            shutil.rmtree(path, ignore_errors=True)
