"""Read-only containers of frozen results: :class:`FrozenDict`, a read-only mapping that
pickles (``types.MappingProxyType`` does not), so frozen results can travel to worker processes
and Dask workers, and :func:`readonly`, the read-only arrays they hold."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["FrozenDict", "readonly"]


def readonly(a) -> np.ndarray:
    """``a`` as a read-only float array: ``a`` itself when it is one already, else a read-only copy.

    ``a`` itself is returned (no copy, as of a large sample a reader froze) only when it is a
    float64 array that is not writeable and neither is any array it views: nothing can then
    change it. Anything else (a list, another dtype, a writeable array or a read-only view of
    one) is copied, so a caller that keeps and later changes its own array changes nothing here.

    Parameters
    ----------
    a : array_like

    Returns
    -------
    ndarray of float64
        With ``flags.writeable`` False; the shape of ``a``.

    Examples
    --------
    >>> x = np.arange(3.0)
    >>> y = readonly(x)
    >>> y.flags.writeable, y is x, readonly(y) is y
    (False, False, True)
    """
    root = a
    while isinstance(root, np.ndarray) and isinstance(root.base, np.ndarray):
        root = root.base
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and not a.flags.writeable and not root.flags.writeable:
        return a
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class FrozenDict(Mapping):
    """An immutable, picklable mapping; equal to any mapping with the same items."""

    __slots__ = ("_data",)

    def __init__(self, *args, **kwargs):
        object.__setattr__(self, "_data", dict(*args, **kwargs))

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def keys(self):
        return self._data.keys()

    def values(self):
        return self._data.values()

    def items(self):
        return self._data.items()

    def __repr__(self):
        return f"FrozenDict({self._data!r})"

    def __setattr__(self, name, value):
        raise AttributeError("FrozenDict is read-only")

    def __reduce__(self):
        return (FrozenDict, (self._data,))


def freeze_mappings(obj, *names: str) -> None:
    """Replace each field ``names`` of the frozen dataclass ``obj`` by a :class:`FrozenDict` of it.

    For ``__post_init__``: a result type's mappings become read-only and picklable, whatever
    mapping the caller passed.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Record:
    ...     meta: dict
    ...     def __post_init__(self):
    ...         freeze_mappings(self, "meta")
    >>> Record({"a": 1}).meta
    FrozenDict({'a': 1})
    """
    for name in names:
        object.__setattr__(obj, name, FrozenDict(dict(getattr(obj, name))))


def freeze_arrays(obj, *names: str, dtype=None) -> None:
    """Replace each field ``names`` of the frozen dataclass ``obj`` by a read-only copy of it.

    For ``__post_init__``: a result's arrays cannot be changed through the result, nor through
    the caller's own arrays it was made from. ``dtype`` (e.g. ``float``) converts them; by
    default each keeps its own (frame numbers stay integers, status flags booleans).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Record:
    ...     frames: np.ndarray
    ...     def __post_init__(self):
    ...         freeze_arrays(self, "frames")
    >>> mine = np.arange(3)
    >>> record = Record(mine)
    >>> mine[0] = 9
    >>> record.frames, record.frames.flags.writeable
    (array([0, 1, 2]), False)
    """
    for name in names:
        arr = np.array(getattr(obj, name), dtype)
        arr.flags.writeable = False
        object.__setattr__(obj, name, arr)
