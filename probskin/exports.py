"""Lazy re-exports for package ``__init__`` files: names load when first used, and ``dir()`` lists them.

A package's ``__init__`` names what it offers in a mapping, name -> the module that defines
it, and takes its module-level ``__getattr__`` and ``__dir__`` from :func:`lazy_exports`, so
``import probskin`` stays cheap while tab completion in a notebook still shows every name.
"""

from __future__ import annotations

import importlib
from typing import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str], namespace: Mapping) -> tuple[Callable, Callable]:
    """A package's ``__getattr__`` and ``__dir__`` for names it re-exports lazily.

    Parameters
    ----------
    package : str
        The package's name (its ``__name__``), for the message of an unknown name.
    exports : mapping of str to str
        Each re-exported name -> the module that defines it.
    namespace : mapping
        The package's ``globals()``: what ``dir()`` lists besides the lazy names.

    Returns
    -------
    getattr, dir : callables
        To assign to the package's ``__getattr__`` and ``__dir__``.

    Examples
    --------
    >>> getattr_, dir_ = lazy_exports("pkg", {"sqrt": "math"}, {"__doc__": None})
    >>> getattr_("sqrt")(9.0)
    3.0
    >>> dir_()
    ['__doc__', 'sqrt']
    """

    def __getattr__(name):
        if name in exports:
            return getattr(importlib.import_module(exports[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
