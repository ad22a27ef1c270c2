"""A read-only mapping that pickles (``types.MappingProxyType`` does not), so frozen results
can travel to worker processes and Dask workers."""

from __future__ import annotations

from collections.abc import Mapping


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
