"""A saved sample folder checked before it is used: ``diagnostics.json`` and ``posterior.nc``.

``report`` and :func:`probskin.inference.load_posterior` read folders that may have been
edited, damaged or crafted. :data:`DIAGNOSTICS` is the schema of ``diagnostics.json``
(:mod:`probskin.storage.schema`), and :func:`check_diagnostics` adds what a schema cannot say (the
per-frame lists are as long as the frames sampled). :func:`check_posterior_file` reads only
the *structure* of ``posterior.nc`` (each variable's shape, type and dimensions, each
attribute's size: HDF5 metadata, no data) and refuses, before xarray allocates anything, a
file that declares more data than its size can hold compressed (:data:`MAX_COMPRESSION`) or
than this machine's memory holds, whose frame dimension differs from the frames sampled, or
whose knee angles are not numbers with the dimensions ``chain, draw, frame, band``.

Every problem is a :class:`probskin.storage.schema.Problem` whose phrase names the file and the
field or variable; the callers put it in their own sentence.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.messages import short_number
from probskin.storage.schema import PROVENANCE, List, Num, Problem, Str, Table, check_file

#: Most frames a saved trial may have (an hour at 2 kHz is 7.2 million).
MAX_FRAMES = 10_000_000
#: Most kept draws per frame a saved posterior may declare.
MAX_DRAWS = 10_000_000
#: Deflate (gzip) compresses at most about 1032:1: a file cannot hold more data than this
#: many times its size (unwritten HDF5 chunks, which take no room at all, included).
MAX_COMPRESSION = 1032
#: Bytes a reader may allocate for one value of a variable-length string (its object).
_OBJECT_BYTES = 64

_COUNT = Num(0, MAX_FRAMES, integer=True)
_VALUES = List(Num(null=True, finite=False), max_len=MAX_FRAMES)

#: ``diagnostics.json`` of a sample folder (:func:`probskin.inference.result.assemble`).
DIAGNOSTICS = Table({
    "n_frames": _COUNT, "n_sampled": _COUNT, "n_ok": _COUNT, "n_failed": _COUNT,
    "ci": Num(0, 1, exclusive=True),
    "sigma_mm": List(Num(0, 1e6, null=True), max_len=2),
    "settings": Table({"tau": Num(0, 1e6, null=True), "likelihood": Str(50, null=True),
                       "nu": Num(0, 1e6, null=True), "draws": Num(1, MAX_DRAWS, integer=True, null=True),
                       "n_walkers": Num(1, 100_000, integer=True, null=True)}),
    "band_includes": Str(10_000),
    "band_parts_sd_deg": Table(values=List(Num(0, 1e6, null=True), min_len=3, max_len=3), max_keys=10),
    "landmark_posterior": Table(null=True),
    "artefact_amplitude": Table(null=True),
    "thresholds": Table(values=Num(null=True), max_keys=20),
    "failed_frames": List(Table({"frame": Num(-2**31, 2**31, integer=True), "reasons": List(Str(1000), max_len=20)},
                                required=("frame",)), max_len=MAX_FRAMES),
    "n_steps_per_block": List(Num(0, 2**62, integer=True), max_len=MAX_FRAMES),
    "per_frame": Table({"frame": List(Num(-2**31, 2**31, integer=True), max_len=MAX_FRAMES)}, values=_VALUES,
                       max_keys=100),
    "notes": List(Str(10_000), max_len=1000),
    "provenance": PROVENANCE,
}, required=("n_frames", "ci", "n_failed", "settings"))

#: Per-frame diagnostics every sampled frame has (the report draws them).
PER_FRAME_KEYS = ("frame", *(f"{kind}_{a}" for kind in ("rhat", "ess_bulk", "ess_tail") for a in cv.ANGLE_NAMES),
                  "tau_steps", "acceptance")


def check_diagnostics(diagnostics, name: str = "diagnostics.json") -> None:
    """``diagnostics.json`` against :data:`DIAGNOSTICS`, and its counts against each other.

    Raises
    ------
    Problem
        Naming the field: a wrong type, a number out of range, a per-frame list of another
        length than the frames sampled, more frames sampled than the trial has.
    """
    check_file(diagnostics, DIAGNOSTICS, name)
    n_frames = diagnostics["n_frames"]
    per = diagnostics.get("per_frame") or {}
    n_sampled = diagnostics.get("n_sampled", len(per.get("frame", ())))
    if n_sampled > n_frames:
        raise Problem(f"{name} with n_sampled = {n_sampled} frames of a trial of n_frames = {n_frames}")
    if per:
        missing = [k for k in PER_FRAME_KEYS if k not in per]
        if missing:
            raise Problem(f"{name}'s per_frame without {', '.join(map(repr, missing))}")
        for key, values in per.items():
            if len(values) != n_sampled:
                raise Problem(f"{name} with per_frame.{key} of {len(values)} values for {n_sampled} frames sampled")


# --------------------------------------------------------------------------- posterior.nc
def _size(n: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kB", 1e3)):
        if n >= scale:
            value = n / scale
            return f"{short_number(float(f'{value:.3g}'))} {unit}"
    return f"{int(n)} bytes"


def _elements(shape) -> int:
    return 0 if shape is None else math.prod(int(s) for s in shape)


def _declared(f) -> tuple[int, int, str, int]:
    """Bytes the HDF5 file ``f`` declares (stored, as a reader holds them) and its largest object."""
    import h5py

    stored = held = 0
    largest, largest_n = "", -1

    def count(name: str, shape, dtype) -> None:
        nonlocal stored, held, largest, largest_n
        n = _elements(shape)
        variable = dtype.kind == "O" or h5py.check_vlen_dtype(dtype) is not None
        itemsize = _OBJECT_BYTES if variable else max(int(dtype.itemsize), 1)
        stored += n * (16 if variable else itemsize)
        held += n * max(itemsize, 8)  # xarray decodes packed integers to floats
        if n > largest_n:
            largest, largest_n = name, n

    def attrs(name: str, obj) -> None:
        for key in obj.attrs.keys():
            aid = h5py.h5a.open(obj.id, key.encode("utf-8") if isinstance(key, str) else key)
            count(f"{name}@{key}" if name else f"@{key}", aid.shape, aid.dtype)

    attrs("", f)

    def visit(name, obj):
        attrs(name, obj)
        if isinstance(obj, h5py.Dataset):
            count(name, obj.shape, obj.dtype)

    f.visititems(visit)
    return stored, held, largest, largest_n


def check_posterior_file(path, n_sampled: int, frames=None, available: int | None = None) -> None:
    """Refuse a ``posterior.nc`` whose structure does not fit its folder, before reading its data.

    Parameters
    ----------
    path : path-like
    n_sampled : int
        Frames sampled (``diagnostics.json``): every ``frame`` dimension must have this size.
    frames : sequence of int, optional
        The frames sampled (``per_frame.frame``): the posterior's frame coordinate must hold them.
    available : int, optional
        Memory the reader may use, bytes (default: :func:`~.settings.available_memory`).

    Raises
    ------
    Problem
        Naming the variable or dimension: a file h5py cannot open; more data declared than
        :data:`MAX_COMPRESSION` times the file's size, or than half the memory available; no
        ``posterior`` group or knee angle, an angle with other dimensions than ``chain, draw,
        frame`` or not a number; a ``frame`` dimension of another size than ``n_sampled``; a
        frame coordinate that is not whole numbers, or differs from ``frames``.
    """
    import h5netcdf
    import h5py

    from probskin.inference.settings import available_memory

    path = Path(path)
    size = path.stat().st_size
    try:
        f = h5py.File(path, "r")
    except Exception as err:  # noqa: BLE001 - h5py raises many kinds on a damaged file
        raise Problem(f"a posterior.nc that cannot be read ({type(err).__name__})") from None
    try:
        with f:
            stored, held, largest, n = _declared(f)
    except Exception as err:  # noqa: BLE001
        raise Problem(f"a posterior.nc whose structure cannot be read ({type(err).__name__})") from None
    if stored > MAX_COMPRESSION * size + (1 << 20):
        raise Problem(f"a posterior.nc that declares {_size(stored)} of data in a file of {_size(size)} "
                      f"({largest}: {short_number(n)} values), more than any compression holds")
    budget = (available_memory() if available is None else int(available)) // 2
    if held > budget:
        raise Problem(f"a posterior.nc that declares {_size(held)} of data to read ({largest}: {short_number(n)} "
                      f"values), where this machine has {_size(2 * budget)} available")
    try:
        nc = h5netcdf.File(path, "r")
    except Exception as err:  # noqa: BLE001
        raise Problem(f"a posterior.nc that is not netCDF-4 ({type(err).__name__})") from None
    with nc:
        _check_structure(nc, n_sampled, frames)


def _numeric(var) -> bool:
    return np.dtype(var.dtype).kind in "iuf"


def _check_structure(nc, n_sampled: int, frames) -> None:
    if "posterior" not in nc.groups:
        raise Problem("a posterior.nc without its posterior group")
    post = nc.groups["posterior"]
    for name in cv.ANGLE_NAMES:
        if name not in post.variables:
            raise Problem(f"a posterior.nc without posterior/{name}")
        var = post.variables[name]
        if tuple(var.dimensions) != ("chain", "draw", "frame", "band"):
            raise Problem(f"a posterior.nc whose posterior/{name} has the dimensions "
                          f"{', '.join(map(str, var.dimensions))[:80]} instead of chain, draw, frame, band")
        if not _numeric(var):
            raise Problem(f"a posterior.nc whose posterior/{name} holds {np.dtype(var.dtype).name} values, not numbers")
    if "lambda" in post.variables:
        var = post.variables["lambda"]
        if tuple(var.dimensions) != ("chain", "draw", "frame", "lambda_dim") or not _numeric(var):
            raise Problem(f"a posterior.nc whose posterior/lambda is not numbers with the dimensions chain, draw, "
                          f"frame, lambda_dim (got {', '.join(map(str, var.dimensions))[:80]}, "
                          f"{np.dtype(var.dtype).name})")
    for gname, group in nc.groups.items():
        for vname, var in group.variables.items():
            for dim, length in zip(var.dimensions, var.shape):
                if dim == "frame" and length != n_sampled:
                    raise Problem(f"a posterior.nc whose {gname}/{vname} has {length} frames where diagnostics.json "
                                  f"says {n_sampled} were sampled")
        if "frame" in group.variables:
            coord = group.variables["frame"]
            if np.dtype(coord.dtype).kind not in "iu" or len(coord.dimensions) != 1:
                raise Problem(f"a posterior.nc whose {gname}/frame holds {np.dtype(coord.dtype).name} values, "
                              "not frame numbers")
    if "frame" not in post.variables:
        raise Problem("a posterior.nc without the frame numbers of its posterior group")
    if frames is not None:
        stored = np.asarray(post.variables["frame"][...]).astype(np.int64)
        if stored.tolist() != [int(f) for f in frames]:
            raise Problem("a posterior.nc whose frames differ from those of diagnostics.json's per_frame.frame")


__all__ = ["DIAGNOSTICS", "MAX_COMPRESSION", "MAX_DRAWS", "MAX_FRAMES", "check_diagnostics", "check_posterior_file"]
