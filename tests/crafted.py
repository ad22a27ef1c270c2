"""Crafted bad input files for tests/test_corpus.py, as an adversary would make them.

Run as a script, ``python tests/crafted.py DIR`` writes every crafted file into DIR (made if
it does not exist) and lists them; the tests import the generators. Each generator takes the
folder to write into and returns the path it wrote. Files are small, so the tests stay fast.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np

GENERATORS = {}


def generator(func):
    """Register ``func(folder) -> Path`` under its name."""
    GENERATORS[func.__name__] = func
    return func


# ---- report and resume
def nested_json(depth: int = 100_000) -> str:
    """A JSON array nested ``depth`` levels deep (Python's parser recurses once per level)."""
    return "[" * depth + "]" * depth


def edit_json(path: Path, edit) -> Path:
    """Rewrite the JSON file ``path`` with ``edit(record)`` applied (it may return a new record)."""
    record = json.loads(Path(path).read_text(encoding="utf-8"))
    new = edit(record)
    Path(path).write_text(json.dumps(record if new is None else new), encoding="utf-8")
    return Path(path)


@generator
def json_nested_100000_deep(folder):
    """A 200 kB JSON file of arrays nested 100,000 levels deep."""
    path = Path(folder) / "nested.json"
    path.write_text(nested_json(), encoding="utf-8")
    return path


@generator
def json_sparse_100_mb(folder):
    """A 100 MB JSON file that takes no room on disk (sparse): larger than any record read back."""
    path = Path(folder) / "huge.json"
    with open(path, "wb") as fh:
        fh.write(b"{")
        fh.truncate(100 << 20)
    return path


@generator
def unit_json_rows_as_text(folder):
    """A batch unit's record whose ``rows`` is a string, not a list of rows."""
    path = Path(folder) / "unit.json"
    path.write_text(json.dumps({"unit": "s/t/lu-m", "status": "ok", "key": "0" * 64, "seed": 1, "inputs": {},
                                "settings": {}, "seconds": 0.1, "warnings": [], "rows": "abc", "files": [],
                                "outputs": {}}), encoding="utf-8")
    return path


def synthetic_posterior(path: Path, n_frames: int = 4, n_chain: int = 4, n_draw: int = 25) -> Path:
    """A small ``posterior.nc`` laid out as probskin writes one (posterior, sample_stats,
    constant_data groups; knee angles with dims chain, draw, frame), for the generators below
    when no real one is given."""
    import xarray as xr

    rng = np.random.default_rng(0)
    frames = np.arange(1, n_frames + 1)
    coords = {"chain": np.arange(n_chain), "draw": np.arange(n_draw), "frame": frames}
    angles = {a: (("chain", "draw", "frame"), rng.normal(size=(n_chain, n_draw, n_frames)))
              for a in ("flexion", "adduction", "internal_rotation")}
    tree = xr.DataTree.from_dict({
        "posterior": xr.Dataset(angles, coords=coords),
        "sample_stats": xr.Dataset({"lp": (("chain", "draw", "frame"), rng.normal(size=(n_chain, n_draw, n_frames)))},
                                   coords=coords),
        "constant_data": xr.Dataset({"time": (("frame",), frames / 100.0)}, coords={"frame": frames}),
    })
    tree.attrs["probskin_shape"] = "rigid"
    tree.to_netcdf(path, engine="h5netcdf")
    return Path(path)


def _source(folder: Path, source) -> Path:
    return Path(source) if source is not None else synthetic_posterior(Path(folder) / "source.nc")


@generator
def posterior_declaring_2e9_values(folder, source=None, name: str = "declares_2e9.nc") -> Path:
    """A ``posterior.nc`` (its size barely changed) with a variable of 2e9 float64 values
    declared and never written: HDF5 stores no chunk of it, and a reader that trusts the
    declaration allocates 14.9 GiB."""
    import h5netcdf

    path = Path(folder) / name
    shutil.copyfile(_source(folder, source), path)
    with h5netcdf.File(path, "a") as f:
        group = f.groups["constant_data"]
        group.dimensions["big"] = 2_000_000_000
        group.create_variable("big", ("big",), np.float64, chunks=(1 << 20,), compression="gzip")
    return path


@generator
def posterior_renamed_dimension(folder, source=None, name: str = "renamed.nc") -> Path:
    """A ``posterior.nc`` whose posterior group calls its frame dimension ``frames``."""
    from probskin.inference.store import open_datatree

    tree = open_datatree(_source(folder, source))
    loaded = tree.load()
    tree.close()
    loaded["posterior"] = loaded["posterior"].to_dataset().rename({"frame": "frames"})
    path = Path(folder) / name
    loaded.to_netcdf(path, engine="h5netcdf")
    return path


@generator
def posterior_angles_as_text(folder, source=None, name: str = "strings.nc") -> Path:
    """A ``posterior.nc`` whose posterior/flexion holds strings, not numbers."""
    from probskin.inference.store import open_datatree

    tree = open_datatree(_source(folder, source))
    loaded = tree.load()
    tree.close()
    ds = loaded["posterior"].to_dataset()
    ds["flexion"] = ds["flexion"].astype(str)
    loaded["posterior"] = ds
    path = Path(folder) / name
    loaded.to_netcdf(path, engine="h5netcdf")
    return path


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python tests/crafted.py DIR", file=sys.stderr)
        return 2
    folder = Path(argv[0])
    folder.mkdir(parents=True, exist_ok=True)
    for name, make in GENERATORS.items():
        print(f"{name}: {make(folder)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
