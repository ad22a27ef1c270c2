"""Provenance recorded with every output: versions, input hashes, seed and options.

No time stamps: the same inputs and seed must give byte-identical outputs.
"""

from __future__ import annotations

import hashlib
import os
import platform
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Mapping

DEPENDENCIES = ("numpy", "scipy", "casadi", "emcee", "arviz", "xarray", "ezc3d")


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@lru_cache(maxsize=1)
def _versions() -> tuple:
    out = {"python": platform.python_version()}
    for name in ("probskin",) + DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return tuple(out.items())


def versions() -> dict[str, str]:
    """Versions of Python, probskin and its main dependencies (without importing them)."""
    return dict(_versions())


def recorded_path(source) -> str:
    """A path as provenance records it: relative to the working directory when it lies inside it.

    Trials are recorded as the user named them; calibration statics and model files are
    found through the model file, often as absolute paths. Recording every input the same
    way keeps a result folder's record readable and alike whether paths were typed relative
    or absolute. A frame window suffix (``"trial.trc[1:40]"``) is kept.
    """
    text = str(source)
    path, bracket, window = text.partition("[")
    if not os.path.isabs(path):
        return text
    try:
        relative = Path(os.path.normpath(path)).relative_to(Path.cwd())
    except ValueError:  # outside the working directory: absolute is the clearer record
        return text
    return relative.as_posix() + bracket + window


def provenance(inputs: Mapping[str, str] = (), seed: int | None = None, options: Mapping | None = None) -> dict:
    """A provenance record.

    Parameters
    ----------
    inputs : Mapping[str, str]
        Role -> file path (or a description for in-memory data); existing files are hashed.
    seed : int, optional
    options : Mapping, optional
        Settings that shaped the result.
    """
    files = {}
    for role, source in dict(inputs).items():
        path = Path(str(source).split("[")[0]) if source else None
        files[role] = {
            "path": recorded_path(source),
            "sha256": file_sha256(path) if path is not None and path.is_file() else None,
        }
    return {"versions": versions(), "inputs": files, "seed": seed, "options": dict(options or {})}
