"""probskin's cache folder: one per user, with one subfolder per use.

``<platform cache>/probskin/<use>``: ``compiled`` for the compiled CasADi functions
(:mod:`probskin.estimation.compiled`, ``$PROBSKIN_CACHE`` replaces it) and ``examples`` for the
fetched example data (:mod:`probskin.datasets.examples`, ``$PROBSKIN_DATA`` replaces it). The platform
cache is ``$XDG_CACHE_HOME`` (when it is an absolute path) or ``~/.cache`` on Linux,
``~/Library/Caches`` on macOS and ``%LOCALAPPDATA%`` on Windows.

A light module (the standard library only).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["folder", "platform_cache"]


def platform_cache() -> Path:
    """The user's cache folder of the platform (not probskin's own subfolder of it)."""
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    xdg = os.environ.get("XDG_CACHE_HOME")  # the XDG specification ignores a relative path
    return Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"


def folder(use: str, env: str) -> Path:
    """The folder one use of the cache keeps its files in (it may not exist yet).

    Parameters
    ----------
    use : str
        The subfolder of probskin's cache: ``"compiled"``, ``"examples"``.
    env : str
        The environment variable that, when set and not empty, names the folder instead
        (``~`` is expanded).

    Returns
    -------
    pathlib.Path
        ``$env``, else ``<platform cache>/probskin/<use>``.

    Examples
    --------
    >>> os.environ["PROBSKIN_DATA"] = "/data/probskin"
    >>> folder("examples", "PROBSKIN_DATA").as_posix()
    '/data/probskin'
    >>> del os.environ["PROBSKIN_DATA"]
    """
    if os.environ.get(env):
        return Path(os.environ[env]).expanduser()
    return platform_cache() / "probskin" / use
