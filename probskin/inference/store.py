"""Where a trial's draws go, block by block: arrays in memory, or straight into ``posterior.nc``.

The sampler hands each finished block of frames to a store and forgets it, so the memory
``probskin sample`` needs is bounded by a block, not by the trial. Both stores give the same
ArviZ DataTree (groups, variables, dims and coordinates of :mod:`.result`): the memory store
builds it at the end; the file store writes a netCDF-4 (HDF5) file whose variables are
created at full size before the first block and filled block by block, and the tree is then
read back from it lazily. netCDF rather than Zarr because it is one file, ArviZ and xarray
read it without extra packages, and every variable's size is known before sampling starts
(the frames to sample, the walkers and the draws kept per walker), so nothing has to grow.

What is stored (``keep``):

- ``"compact"`` (the default of ``probskin sample``): the knee angles, each one variable
  with a ``band`` dimension (:data:`BAND_KINDS`: the full band, the marker model alone and the
  within-session band), as 16-bit integers of 0.01° (decoded to float by xarray: the CF
  ``scale_factor`` convention), λ and the log posterior as float32, the observed markers
  and constants. About 9 kB per frame with 500 draws (a 300-frame trial: 2.8 MB).
- ``"full"``: also the pose parameters and the pointwise log-likelihood, float32: what
  exact leave-one-out from a saved file needs (about 45 kB per frame with 12 markers).
"""

from __future__ import annotations

import errno
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.results.layout import BAND_KINDS

__all__ = ["StoreLayout", "MemoryStore", "FileStore", "KEEPS", "ANGLE_QUANTUM_DEG", "BAND_KINDS", "MARKERS_SUFFIX",
           "SESSION_SUFFIX", "encoding", "kind_of", "check_netcdf", "open_datatree"]

KEEPS = ("compact", "full")
#: Resolution of the stored angles, deg: far below any band's Monte Carlo error (about 0.01
#: posterior SD with 500 draws, and posterior SDs are tenths of a degree or more).
ANGLE_QUANTUM_DEG = 0.01
_INT16_FILL = np.int16(-32768)
_GZIP = dict(compression="gzip", compression_opts=4, shuffle=True)
#: Suffixes of the sampler's block keys ``("posterior", "<angle><suffix>")`` of each band
#: kind, which the stores stack along ``band``.
MARKERS_SUFFIX = "_markers"
SESSION_SUFFIX = "_session"
_BLOCK_SUFFIXES = ("", MARKERS_SUFFIX, SESSION_SUFFIX)
_SAMPLE_GROUPS = ("posterior", "sample_stats", "log_likelihood")


def kind_of(group: str, name: str) -> str:
    """How variable ``name`` of ``group`` is stored: ``"angle"`` (the knee angles: 16-bit
    integers of :data:`ANGLE_QUANTUM_DEG`), ``"draw"`` (any other draw: float32) or
    ``"const"`` (observed data and constants: float64). The one rule for the file store and
    for saving a tree held in memory."""
    if group == "posterior" and name in cv.ANGLE_NAMES:
        return "angle"
    return "draw" if group in _SAMPLE_GROUPS else "const"


@dataclass(frozen=True)
class _Var:
    group: str
    name: str
    dims: tuple[str, ...]
    units: str = ""

    @property
    def kind(self) -> str:
        """:func:`kind_of` the variable."""
        return kind_of(self.group, self.name)


@dataclass(frozen=True)
class StoreLayout:
    """The shape of a trial's posterior: what is stored, with which dims and coordinates.

    Attributes
    ----------
    n_chain, n_draw : int
        Walkers and draws kept per walker.
    frames : ndarray of int, shape (n_frames,)
        Frame numbers of the sampled frames, in order.
    markers : tuple of str
        Cluster markers, thigh then shank.
    lambda_dims : tuple of str
        Names of λ's components (empty for a rigid shape).
    keep : {"compact", "full"}
    attrs : dict
        Root attributes.
    """

    n_chain: int
    n_draw: int
    frames: np.ndarray
    markers: tuple[str, ...]
    lambda_dims: tuple[str, ...]
    keep: str = "full"
    attrs: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.keep not in KEEPS:
            raise InputError(f"Expected the stored posterior to be one of {', '.join(KEEPS)}, got {self.keep!r}.")

    @property
    def n_frames(self) -> int:
        return int(len(self.frames))

    def variables(self) -> list[_Var]:
        s = ("chain", "draw", "frame")
        out = [_Var("posterior", n, s + ("band",), "deg") for n in cv.ANGLE_NAMES]
        if self.lambda_dims:
            out.append(_Var("posterior", "lambda", s + ("lambda_dim",)))
        if self.keep == "full":
            out += [_Var("posterior", "thigh_rotation", s + ("axis",), "rad (chart about the MAP)"),
                    _Var("posterior", "thigh_translation", s + ("axis",), "m"),
                    _Var("posterior", "shank_rotation", s + ("axis",), "rad (chart about the MAP)"),
                    _Var("log_likelihood", "markers", s + ("marker",), "nats")]
        out += [_Var("sample_stats", "lp", s, "nats"),
                _Var("observed_data", "markers", ("frame", "marker", "axis"), "m"),
                _Var("constant_data", "R_map_thigh", ("frame", "row", "col")),
                _Var("constant_data", "R_map_shank", ("frame", "row", "col")),
                _Var("constant_data", "map_angles", ("frame", "angle"), "deg"),
                _Var("constant_data", "time", ("frame",), "s"),
                _Var("constant_data", "weights", ("frame", "segment"), "1/m^2"),
                _Var("constant_data", "knee_centre_sensitivity", ("frame", "angle", "axis"), "rad/m")]
        return out

    def sizes(self) -> dict[str, int]:
        return {"chain": self.n_chain, "draw": self.n_draw, "frame": self.n_frames, "marker": len(self.markers),
                "axis": 3, "angle": 3, "row": 3, "col": 3, "segment": len(cv.SEGMENTS),
                "lambda_dim": len(self.lambda_dims), "band": len(BAND_KINDS)}

    def coords(self) -> dict[str, np.ndarray]:
        return {"chain": np.arange(self.n_chain), "draw": np.arange(self.n_draw),
                "frame": np.asarray(self.frames, np.int64), "marker": np.array(self.markers, dtype=object),
                "axis": np.array(["x", "y", "z"], dtype=object),
                "angle": np.array(cv.ANGLE_NAMES, dtype=object),
                "segment": np.array(cv.SEGMENTS, dtype=object),
                "lambda_dim": np.array(self.lambda_dims, dtype=object),
                "band": np.array(BAND_KINDS, dtype=object)}

    def shape(self, var: _Var) -> tuple[int, ...]:
        sizes = self.sizes()
        return tuple(sizes[d] for d in var.dims)

    def nbytes(self) -> int:
        """Size of the stored variables before compression (an upper bound of the file's)."""
        itemsize = {"angle": 2, "draw": 4, "const": 8}
        return int(sum(np.prod(self.shape(v)) * itemsize[v.kind] for v in self.variables())) + (1 << 20)


def encoding(var_kind: str) -> dict:
    """xarray ``to_netcdf`` encoding of a variable kind (:func:`kind_of`; the file store
    writes the same)."""
    if var_kind == "angle":
        return {"dtype": "int16", "scale_factor": np.float32(ANGLE_QUANTUM_DEG), "_FillValue": _INT16_FILL,
                "zlib": True, "complevel": 4, "shuffle": True}
    if var_kind == "draw":
        return {"dtype": "float32", "zlib": True, "complevel": 4, "shuffle": True}
    return {"zlib": True, "complevel": 4, "shuffle": True}


def _block_value(var: _Var, block: dict) -> np.ndarray:
    """``var``'s array in a block from the sampler: an angle's band kinds stacked along ``band``
    (the sampler hands them as ``<angle>``, ``<angle>_markers``, ``<angle>_session``)."""
    if var.kind == "angle":
        return np.stack([np.asarray(block[(var.group, f"{var.name}{suffix}")]) for suffix in _BLOCK_SUFFIXES], -1)
    return np.asarray(block[(var.group, var.name)])


def _frames_at(var: _Var, value: np.ndarray, start: int) -> tuple:
    """The index of a block's ``value`` of ``var`` at frame positions ``start …`` of the store."""
    index = [slice(None)] * value.ndim
    axis = var.dims.index("frame")
    index[axis] = slice(start, start + value.shape[axis])
    return tuple(index)


def check_netcdf(path) -> None:
    """Read a written netCDF file's structure back (a truncated file raises)."""
    import h5netcdf

    with h5netcdf.File(path, "r") as f:
        for group in f.groups.values():
            for var in group.variables.values():
                var.shape  # noqa: B018 - touching each variable reads its header


def open_datatree(path):
    """The ArviZ DataTree of a ``posterior.nc`` (:mod:`.result`), read lazily from the file.

    :meth:`probskin.results.sample.PosteriorResult.load` reads the folder around it (bands,
    diagnostics) into a ``PosteriorResult``; this is the draws alone. Close the tree (or
    ``load()`` it into memory first) when done with it.
    """
    import xarray as xr

    return xr.open_datatree(path, engine="h5netcdf")


def _pack_angles(values: np.ndarray) -> np.ndarray:
    q = np.round(np.asarray(values, float) / ANGLE_QUANTUM_DEG)
    return np.where(np.isfinite(q), np.clip(q, -32767, 32767), _INT16_FILL).astype(np.int16)


class MemoryStore:
    """Blocks gathered in memory; :meth:`close` gives the DataTree (library use and ``compare``)."""

    def __init__(self, layout: StoreLayout, sigma: np.ndarray):
        self.layout = layout
        self.sigma = np.asarray(sigma, float)
        self._arrays = {(v.group, v.name): np.full(layout.shape(v), np.nan) for v in layout.variables()}

    def write(self, start: int, block: dict) -> None:
        """Store a block's arrays (keyed ``(group, name)``, frame axis as in the layout; each
        angle's band kinds under their own keys, :func:`_block_value`) at frame positions
        ``start …``."""
        for v in self.layout.variables():
            value = _block_value(v, block)
            self._arrays[(v.group, v.name)][_frames_at(v, value, start)] = value

    def discard(self) -> None:
        """Forget what was written (nothing is on disk)."""
        self._arrays = {}

    def close(self):
        """The DataTree of everything written."""
        import xarray as xr

        lay = self.layout
        coords = lay.coords()
        groups = {}
        for v in lay.variables():
            ds = groups.setdefault(v.group, {})
            ds[v.name] = xr.Variable(v.dims, self._arrays[(v.group, v.name)], attrs={"units": v.units} if v.units else {})
        groups.setdefault("constant_data", {})["sigma"] = xr.Variable(("segment",), self.sigma, attrs={"units": "m"})
        tree = {"/": xr.Dataset(attrs=dict(lay.attrs))}
        for group, variables in groups.items():
            used = {d for var in variables.values() for d in var.dims}
            tree[f"/{group}"] = xr.Dataset(variables, coords={d: coords[d] for d in used if d in coords and
                                                              d not in ("row", "col")})
        self._arrays = {}
        return xr.DataTree.from_dict(tree)


class FileStore:
    """Blocks written straight into a netCDF-4 file created at full size.

    The file is written as ``<path>.partial`` and renamed onto ``path`` by :meth:`close`;
    :meth:`discard` removes it (an interrupt or an error leaves nothing).
    """

    def __init__(self, path: str | os.PathLike, layout: StoreLayout, sigma: np.ndarray, block_frames: int):
        import h5netcdf

        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.layout = layout
        self._file = None
        # HDF5 cannot always recover from a full disk mid-write (it may even crash), so the
        # space is checked before the first byte: the uncompressed size bounds the file's
        needed, free = layout.nbytes(), shutil.disk_usage(self.path.parent).free
        if free < needed:
            raise self._error(OSError(errno.ENOSPC, f"No space left on device ({needed / 1e6:.0f} MB needed, "
                                                    f"{free / 1e6:.0f} MB free)"))
        try:
            # no HDF5 file lock: worker processes forked while the file is open inherit its
            # descriptor, and an inherited lock would keep this process from reading it back
            self._file = h5netcdf.File(self.partial, "w", locking=False)
            self._create(layout, sigma, block_frames)
        except (OSError, RuntimeError) as err:
            self.discard()
            raise self._error(err) from None
        except BaseException:  # Ctrl-C while the variables are created leaves no file either
            self.discard()
            raise

    def _create(self, layout, sigma, block_frames):
        import h5py

        f = self._file
        f.attrs.update({k: v for k, v in layout.attrs.items()})
        sizes, coords = layout.sizes(), layout.coords()
        by_group: dict[str, list[_Var]] = {}
        for v in layout.variables():
            by_group.setdefault(v.group, []).append(v)
        self._vars = {}
        for group, variables in by_group.items():
            g = f.create_group(group)
            used = sorted({d for v in variables for d in v.dims} | ({"segment"} if group == "constant_data" else set()))
            g.dimensions = {d: sizes[d] for d in used}
            for d in used:
                if d in ("row", "col"):
                    continue
                c = coords[d]
                g.create_variable(d, (d,), data=c, dtype=h5py.string_dtype() if c.dtype == object else c.dtype)
            for v in variables:
                shape = layout.shape(v)
                chunks = tuple(min(n, block_frames) if d == "frame" else max(n, 1) for d, n in zip(v.dims, shape))
                if v.kind == "angle":
                    var = g.create_variable(v.name, v.dims, dtype="i2", chunks=chunks, fillvalue=_INT16_FILL, **_GZIP)
                    var.attrs["scale_factor"] = np.float32(ANGLE_QUANTUM_DEG)
                elif v.kind == "draw":
                    var = g.create_variable(v.name, v.dims, dtype="f4", chunks=chunks, fillvalue=np.float32(np.nan),
                                            **_GZIP)
                else:
                    var = g.create_variable(v.name, v.dims, dtype="f8", chunks=chunks, fillvalue=np.nan, **_GZIP)
                if v.units:
                    var.attrs["units"] = v.units
                self._vars[(v.group, v.name)] = (v, var)
            if group == "constant_data":
                g.create_variable("sigma", ("segment",), data=np.asarray(sigma, float)).attrs["units"] = "m"

    def write(self, start: int, block: dict) -> None:
        """As :meth:`MemoryStore.write`, into the file.

        Raises
        ------
        probskin.storage.atomic.WriteError
            If the disk refuses the block (the message names ``path``).
        """
        try:
            for v, var in self._vars.values():
                value = _block_value(v, block)
                var[_frames_at(v, value, start)] = _pack_angles(value) if v.kind == "angle" else value
            self._file.flush()
        except (OSError, RuntimeError) as err:
            raise self._error(err) from None

    def _error(self, err):
        from probskin.storage.atomic import write_error

        return write_error(self.path, err)

    def close(self):
        """Finish the file, check it, move it onto ``path`` and return its DataTree (read lazily)."""
        try:
            self._file.close()
            check_netcdf(self.partial)
            os.replace(self.partial, self.path)
        except (OSError, RuntimeError) as err:
            self.partial.unlink(missing_ok=True)
            raise self._error(err) from None
        return open_datatree(self.path)

    def discard(self) -> None:
        """Close and delete the unfinished file."""
        try:
            if self._file is not None:
                self._file.close()
        except (OSError, RuntimeError):
            pass
        finally:
            self.partial.unlink(missing_ok=True)
