"""Crafted bad input files for tests/test_corpus.py, as an adversary would make them.

Run as a script, ``python tests/crafted.py DIR`` writes every crafted file into DIR (made if
it does not exist) and lists them; the tests import the generators. Each generator takes the
folder to write into and returns the path it wrote. Files are small (a crafted C3D is one
valid 18 kB file with a few bytes changed), so the tests stay fast.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import sys
from pathlib import Path

import numpy as np

GENERATORS = {}


def generator(func):
    """Register ``func(folder) -> Path`` under its name."""
    GENERATORS[func.__name__] = func
    return func


# ---- inputs
def small_c3d(folder: Path, name: str = "small.c3d", labels=None, positions_mm=None, rate_hz: float = 100.0) -> Path:
    """A valid float C3D written by ezc3d: ``labels`` and ``positions_mm`` (n_frames, n_points, 3),
    by default ten markers over 100 frames."""
    import ezc3d

    if labels is None:
        labels = [f"M{k}" for k in range(10)]
        positions_mm = np.random.default_rng(0).normal(500.0, 100.0, size=(100, 10, 3))
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, len(labels), len(positions_mm)))
    points[:3] = np.transpose(positions_mm, (2, 1, 0))
    c3d["data"]["points"] = points
    path = Path(folder) / name
    c3d.write(str(path))
    return path


def _record(data: bytes, group_id: int, name: bytes) -> int:
    """Byte offset of parameter ``name`` of group ``group_id`` (its name-length byte)."""
    for length in (len(name), 256 - len(name)):  # a negative length marks a locked parameter
        at = data.find(bytes([length, group_id]) + name, 512)
        if at > 0:
            return at
    raise LookupError(f"no parameter {name!r} in group {group_id}")


def _value_at(data: bytes, group_id: int, name: bytes) -> int:
    """Offset of the first data byte of a parameter (after type, dimension count and dimensions)."""
    at = _record(data, group_id, name) + 2 + len(name) + 2
    return at + 2 + data[at + 1]


def _patched(folder: Path, name: str, edit, source=None) -> Path:
    """Write ``name`` into ``folder``: the small C3D (or ``source``'s bytes) with ``edit(bytearray)`` applied."""
    folder = Path(folder)
    data = bytearray((source or small_c3d(folder, "valid.c3d")).read_bytes())
    edit(data)
    path = folder / name
    path.write_bytes(bytes(data))
    return path


def _labels_dims(dims: list[int], count: int | None = None):
    """An edit giving POINT:LABELS (group 1) the dimension count ``count`` (default len(dims))
    and the dimensions ``dims``, written over the bytes that follow (one record's bytes changed)."""
    def edit(data: bytearray) -> None:
        at = _record(data, 1, b"LABELS") + 2 + 6 + 2 + 1  # the dimension-count byte
        data[at] = len(dims) if count is None else count
        data[at + 1: at + 1 + len(dims)] = bytes(dims)
    return edit


@generator
def c3d_labels_255x255(folder):
    """POINT:LABELS declares 255 strings of 255 characters, 65 kB in an 18 kB file (ezc3d: a segfault)."""
    return _patched(folder, "labels_255x255.c3d", _labels_dims([255, 255]))


@generator
def c3d_labels_4_dims(folder):
    """POINT:LABELS with four dimensions of 255: 4.2 GB declared (ezc3d allocated over 2 GB)."""
    return _patched(folder, "labels_4_dims.c3d", _labels_dims([255] * 4))


@generator
def c3d_labels_7_dims(folder):
    """POINT:LABELS with seven dimensions of 255, the most the format allows."""
    return _patched(folder, "labels_7_dims.c3d", _labels_dims([255] * 7))


@generator
def c3d_labels_127_dims(folder):
    """POINT:LABELS whose dimension count is 127 (the format allows 7; ezc3d never returned)."""
    return _patched(folder, "labels_127_dims.c3d", _labels_dims([2, 10], count=127))


@generator
def c3d_first_frame_after_last(folder):
    """The header's first frame (word 4) is 200 and its last (word 5) 100."""
    def edit(data):
        data[6:10] = struct.pack("<2H", 200, 100)
    return _patched(folder, "first_after_last.c3d", edit)


def _rate(value: float):
    def edit(data):
        at = _value_at(data, 1, b"RATE")
        data[at: at + 4] = struct.pack("<f", value)
    return edit


@generator
def c3d_nan_rate(folder):
    """POINT:RATE is NaN (ezc3d: "vector::_M_default_append")."""
    return _patched(folder, "nan_rate.c3d", _rate(float("nan")))


@generator
def c3d_negative_rate(folder):
    """POINT:RATE is -100 Hz."""
    return _patched(folder, "negative_rate.c3d", _rate(-100.0))


@generator
def c3d_huge_point_count(folder):
    """POINT:USED is 32767 in an 18 kB file (each frame would need 524 kB)."""
    def edit(data):
        at = _value_at(data, 1, b"USED")
        data[at: at + 2] = struct.pack("<h", 32767)
    return _patched(folder, "huge_point_count.c3d", edit)


@generator
def c3d_negative_point_count(folder):
    """POINT:USED is -1, which ezc3d takes as 2**64 - 1 points."""
    def edit(data):
        at = _value_at(data, 1, b"USED")
        data[at: at + 2] = struct.pack("<h", -1)
    return _patched(folder, "negative_point_count.c3d", edit)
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


# ---- writes, signals and network
#: A study's body after its ``subjects`` line: one cheap method, one rigid model.
STUDY_BODY = 'trials = ["flexion_2s.trc"]\nmethods = ["lu"]\n\n[models]\nextended = ["extended"]\n'


def _study(folder: Path, name: str, subjects: str, trials: str | None = None) -> Path:
    body = STUDY_BODY if trials is None else STUDY_BODY.replace('["flexion_2s.trc"]', trials)
    path = Path(folder) / name
    path.write_text(f"subjects = {subjects}\n{body}", encoding="utf-8")
    return path


@generator
def study_glob_absolute(folder: Path) -> Path:
    """A study whose subject glob is absolute: it would scan the whole file system."""
    return _study(folder, "study_glob_absolute.toml", '["/**/model.toml"]')


@generator
def study_glob_parent(folder: Path) -> Path:
    """A study whose subject glob climbs above the study file's folder with ``..``."""
    return _study(folder, "study_glob_parent.toml", '["../*/model.toml"]')


@generator
def study_glob_home(folder: Path) -> Path:
    """A study whose subject glob starts at the home folder."""
    return _study(folder, "study_glob_home.toml", '["~/**/model.toml"]')


@generator
def study_trial_glob_parent(folder: Path) -> Path:
    """A study whose trial glob climbs above each subject's folder (the subject is the study's)."""
    return _study(folder, "study_trial_glob_parent.toml", '["model.toml"]', trials='["../**/*.trc"]')


@generator
def dangling_link(folder: Path, name: str = "dangling_out") -> Path:
    """A symbolic link to a folder that does not exist (as ``--out``), ``no-such-folder/out``
    beside it."""
    path = Path(folder) / name
    os.symlink(Path("no-such-folder") / "out", path)
    return path


@generator
def looping_link(folder: Path, name: str = "looping_out") -> Path:
    """A symbolic link to itself (as ``--out``): resolving it loops."""
    path = Path(folder) / name
    os.symlink(path.name, path)
    return path


@generator
def short_trial(folder: Path, source: Path | None = None, frames: int = 10) -> Path:
    """``flexion_2s.trc`` of a simulated subject cut to its first ``frames`` frames, in place
    (``source``: the subject's folder; default ``folder``): a sampling test in seconds."""
    from probskin.readers.trc import read_trc, write_trc
    from probskin.simulate import SimOptions, simulate_study

    if source is None and not (Path(folder) / "flexion_2s.trc").exists():
        source = simulate_study(Path(folder) / "short_trial_subject", 1, 7, SimOptions())[0]
    path = Path(source or folder) / "flexion_2s.trc"
    trial = read_trc(path)
    first = int(trial.frame_numbers[0])
    write_trc(path, trial.window(first, first + frames - 1))
    return path


#: Replies a fake Dask scheduler sends once it accepts a connection (``None``: nothing, ever).
SCHEDULER_REPLIES = {
    "silent": None,
    # a frame header saying 3 bytes of frames follow, then 3 bytes: too short for the frame count
    "short_frames": (3).to_bytes(8, "little") + b"abc",
    # a frame header of 2^64 - 1 bytes
    "huge_frames": b"\xff" * 64,
    # what a web server answers
    "http": b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n",
}


@generator
def scheduler_replies(folder: Path) -> Path:
    """The fake scheduler's replies, one ``scheduler_<name>.bin`` each (silent: empty)."""
    for name, reply in SCHEDULER_REPLIES.items():
        (Path(folder) / f"scheduler_{name}.bin").write_bytes(reply or b"")
    return Path(folder) / "scheduler_silent.bin"


# ---- sizes that were quadratic (the corpus checks what they get, benchmarks/bench_inputs.py their time)
#: The TOML bombs: a 50,000-part dotted key (14.7 GB in tomllib) and arrays 100,000 deep.
TOML_BOMBS = {"dotted.toml": "a" + ".a" * 49999 + " = 1\n", "deep.toml": "x = " + "[" * 100_000 + "]" * 100_000}


def virtual_chain_toml(n_virtual: int = 20_000) -> str:
    """Model-file tables of a chain of ``n_virtual`` virtual points, each on the one before, the
    first on RLE (appended to a model file)."""
    return "".join(f'\n[virtual.V{k}]\nmarker = "{"RLE" if k == 0 else f"V{k - 1}"}"\n' for k in range(n_virtual))


def many_labels_model(n_labels: int = 200_000, n_virtual: int = 20_000) -> dict:
    """A parsed model table with ``n_labels`` cluster labels (half per segment) and a chain of
    ``n_virtual`` virtual points, each built on the one before, the first on RLE."""
    labels = [f"M{k}" for k in range(n_labels)]
    return {"side": "right", "landmarks": {"lateral_epicondyle": "RLE", "medial_epicondyle": "RME",
                                           "lateral_malleolus": "RLM", "medial_malleolus": "RMM",
                                           "greater_trochanter": "RGT"},
            "segments": {"thigh": labels[:n_labels // 2], "shank": labels[n_labels // 2:]},
            "calibrations": {"extended": "static_extended.trc"},
            "virtual": {f"V{k}": {"marker": "RLE" if k == 0 else f"V{k - 1}"} for k in range(n_virtual)}}


# ---- issue 32: readers bounded before they allocate
def _sta_matrix(rows) -> str:
    return "[" + ";".join(" ".join(repr(float(v)) for v in row) for row in np.atleast_2d(rows)) + "]"


def _sta_segment(tag: str, n: int, rng, markers: int = 3, gRa: str | None = None, mrk: str | None = None,
                 als: str = "") -> str:
    rotations = np.tile(np.eye(3).ravel(), (n, 1))
    body = "".join(f"<M0{k}>{_sta_matrix(rng.normal(50.0, 10.0, (n, 3)))}</M0{k}>" for k in range(1, markers + 1))
    return (f"<{tag}><warning>none</warning><gRa>{_sta_matrix(rotations) if gRa is None else gRa}</gRa>"
            f"<gta>{_sta_matrix(rng.normal(500.0, 50.0, (n, 3)))}</gta><mrk>{body if mrk is None else mrk}</mrk>"
            f"{als}</{tag}>")


def sta_xml(folder: Path, name: str = "dataSample_CRAFTED_task.xml", n: int = 3, thigh: str | None = None,
            head: str = "", seed: int = 0) -> Path:
    """A small STA open-data sample (XML) of ``n`` frames, three markers per segment, or the thigh's XML given."""
    rng = np.random.default_rng(seed)
    thigh = _sta_segment("R_thigh", n, rng) if thigh is None else thigh
    path = Path(folder) / name
    path.write_text(f'<?xml version="1.0"?>{head}<data><info><sampling_frequency>100 Hz</sampling_frequency></info>'
                    f"<subj01><trial01>{thigh}{_sta_segment('R_shank', n, rng)}</trial01></subj01></data>",
                    encoding="utf-8")
    return path


@generator
def sta_nested_100000_deep(folder):
    """An STA sample whose thigh holds elements nested 100,000 deep (ElementTree's tree walk recursed)."""
    deep = "<a>" * 100_000 + "</a>" * 100_000
    return sta_xml(folder, "dataSample_DEEP_task.xml", thigh=f"<R_thigh>{deep}</R_thigh>")


@generator
def sta_entity_expansion(folder):
    """An STA sample whose DOCTYPE declares entities expanding a billion times (the 'billion laughs')."""
    entities = '<!ENTITY a0 "lol">' + "".join(f'<!ENTITY a{k} "{("&a" + str(k - 1) + ";") * 10}">' for k in range(1, 10))
    path = sta_xml(folder, "dataSample_LAUGHS_task.xml", head=f"<!DOCTYPE data [{entities}]>")
    path.write_text(path.read_text(encoding="utf-8").replace("<info>", "<info><other>&a9;</other>"), encoding="utf-8")
    return path


@generator
def sta_empty_matrix(folder):
    """An STA sample whose thigh's gRa is an empty matrix ``[]`` (a StopIteration traceback)."""
    return sta_xml(folder, "dataSample_EMPTY_task.xml",
                   thigh=_sta_segment("R_thigh", 3, np.random.default_rng(1), gRa="[]"))


@generator
def sta_infinite_marker(folder):
    """An STA sample whose first thigh marker has an infinite coordinate (RuntimeWarnings downstream)."""
    return sta_xml(folder, "dataSample_INF_task.xml", thigh=_sta_segment(
        "R_thigh", 3, np.random.default_rng(1), mrk="<M01>[1 2 inf;1 2 3;1 2 3]</M01><M02>[1 2 3;1 2 3;4 5 6]</M02>"
                                                   "<M03>[1 2 3;1 9 3;4 5 6]</M03>"))


def sta_xml_of_size(folder: Path, megabytes: float, name: str = "dataSample_BIG_task.xml") -> Path:
    """A well-formed STA sample of about ``megabytes`` MB: many frames of random poses and markers,
    written in pieces (the file is never held whole)."""
    per_frame = 2 * (9 + 3 + 9) * 19  # characters of a frame: gRa, gta and three markers per segment
    n = int(megabytes * 1e6 / per_frame)
    rng = np.random.default_rng(0)
    path = Path(folder) / name
    with open(path, "w", encoding="utf-8") as fh:
        fh.write('<?xml version="1.0"?><data><info><sampling_frequency>100 Hz</sampling_frequency></info>'
                 "<subj01><trial01>")
        for tag in ("R_thigh", "R_shank"):
            fh.write(f"<{tag}><gRa>")
            _write_rows(fh, lambda k: np.tile(np.eye(3).ravel(), (k, 1)) + rng.normal(0, 1e-6, (k, 9)), n)
            fh.write("</gRa><gta>")
            _write_rows(fh, lambda k: rng.normal(500.0, 50.0, (k, 3)), n)
            fh.write("</gta><mrk>")
            for m in range(1, 4):
                fh.write(f"<M0{m}>")
                _write_rows(fh, lambda k: rng.normal(50.0, 10.0, (k, 3)), n)
                fh.write(f"</M0{m}>")
            fh.write(f"</mrk></{tag}>")
        fh.write("</trial01></subj01></data>\n")
    return path


def sta_short_numbers(folder: Path, megabytes: float = 144.0, name: str = "dataSample_ZEROS_task.xml") -> Path:
    """An STA sample of about ``megabytes`` MB whose thigh markers are zeros written ``0 0 0;``: two
    characters a number (ElementTree and float lists took 2.8 GB for 144 MB)."""
    n = int(megabytes * 1e6 / (3 * 6))  # frames: three markers of "0 0 0;"
    rng = np.random.default_rng(0)
    path = Path(folder) / name
    with open(path, "w", encoding="utf-8") as fh:
        fh.write('<?xml version="1.0"?><data><info><sampling_frequency>100 Hz</sampling_frequency></info>'
                 f"<subj01><trial01><R_thigh><gRa>{_sta_matrix(np.eye(3).reshape(1, 9))}</gRa><gta>[0 0 0]</gta><mrk>")
        for m in range(1, 4):
            fh.write(f"<M0{m}>[")
            for start in range(0, n, 100_000):
                fh.write("0 0 0;" * min(100_000, n - start))
            fh.write(f"]</M0{m}>")
        fh.write(f"</mrk></R_thigh>{_sta_segment('R_shank', 1, rng)}</trial01></subj01></data>\n")
    return path


def sta_mat(folder: Path, name: str = "dataSample_CRAFTED_task.mat", edit=None) -> Path:
    """A small STA sample as its MATLAB export (scipy.io.savemat), ``edit(thigh)`` applied to the thigh's fields."""
    import scipy.io

    rng = np.random.default_rng(0)

    def segment():
        return {"warning": "none", "gRa": np.tile(np.eye(3).ravel(), (3, 1)), "gta": rng.normal(500.0, 50.0, (3, 3)),
                "mrk": {f"M0{k}": rng.normal(50.0, 10.0, (3, 3)) for k in (1, 2, 3)}}
    thigh = segment()
    if edit is not None:
        edit(thigh)
    path = Path(folder) / name
    scipy.io.savemat(path, {"data": {"info": {"sampling_frequency": "100 Hz"},
                                     "subj01": {"trial01": {"R_thigh": thigh, "R_shank": segment()}}}})
    return path


@generator
def sta_mat_markers_as_a_matrix(folder):
    """The MATLAB export with the thigh's markers stored as one n × 3 matrix, not a structure
    (numpy: 'The truth value of an array ... is ambiguous')."""
    return sta_mat(folder, "dataSample_MRK_task.mat", lambda t: t.update(mrk=np.ones((3, 3))))


@generator
def sta_mat_landmarks_as_a_matrix(folder):
    """The MATLAB export with the thigh's landmarks (ALs) stored as one matrix."""
    return sta_mat(folder, "dataSample_ALS_task.mat", lambda t: t.update(ALs=np.ones((2, 3))))


def _mat_tag(kind: int, data: bytes) -> bytes:
    return struct.pack("<II", kind, len(data)) + data + bytes(-len(data) % 8)


def _mat_header() -> bytes:
    return b"MATLAB 5.0 MAT-file, crafted by probskin's tests".ljust(116) + bytes(8) + struct.pack("<H", 0x0100) + b"IM"


def _mat_array_head(cls: int, dims, name: bytes) -> bytes:
    flags = _mat_tag(6, struct.pack("<II", cls, 0))
    return flags + _mat_tag(5, struct.pack(f"<{len(dims)}i", *dims)) + _mat_tag(1, name)


@generator
def sta_mat_zlib_bomb(folder, megabytes: int = 400):
    """A MATLAB file of about 400 kB whose one compressed double array inflates to ``megabytes`` MB
    of zeros (scipy allocates it whole)."""
    import zlib

    n = megabytes * 1_000_000 // 8
    data_tag = struct.pack("<II", 9, n * 8)
    head = _mat_array_head(6, (n, 1), b"data")
    matrix = struct.pack("<II", 14, len(head) + len(data_tag) + n * 8) + head + data_tag
    z = zlib.compressobj(9)
    parts = [z.compress(matrix)]
    zeros = bytes(1 << 22)
    for start in range(0, n * 8, len(zeros)):
        parts.append(z.compress(zeros[: min(len(zeros), n * 8 - start)]))
    parts.append(z.flush())
    body = b"".join(parts)
    path = Path(folder) / "dataSample_BOMB_task.mat"
    path.write_bytes(_mat_header() + struct.pack("<II", 15, len(body)) + body)
    return path


@generator
def sta_mat_nested_100000_deep(folder, depth: int = 100_000):
    """A MATLAB file of structures nested ``depth`` deep, each the one field of its parent."""
    inner = _mat_tag(14, _mat_array_head(6, (0, 0), b""))
    heads = []
    size = len(inner)
    for level in range(depth):  # from the innermost out: each level's content is its head and the level below
        name = b"data" if level == depth - 1 else b""
        head = _mat_array_head(2, (1, 1), name) + struct.pack("<II", (4 << 16) | 5, 32) + _mat_tag(1, b"a".ljust(32, b"\0"))
        heads.append(struct.pack("<II", 14, len(head) + size) + head)
        size += len(heads[-1])
    path = Path(folder) / "dataSample_NESTED_task.mat"
    with open(path, "wb") as fh:
        fh.write(_mat_header())
        for head in reversed(heads):
            fh.write(head)
        fh.write(inner)
    return path


@generator
def sta_mat_cell_of_a_billion(folder):
    """A MATLAB file of 300 bytes declaring a cell array of 10^9 elements (8 GB of pointers)."""
    path = Path(folder) / "dataSample_CELLS_task.mat"
    path.write_bytes(_mat_header() + _mat_tag(14, _mat_array_head(1, (1_000_000_000, 1), b"data")))
    return path


def _write_rows(fh, make, n: int, block: int = 20_000) -> None:
    fh.write("[")
    for start in range(0, n, block):
        rows = make(min(block, n - start))
        fh.write(";".join(" ".join(f"{v:.12e}" for v in row) for row in rows))
        fh.write(";" if start + block < n else "")
    fh.write("]")


# ---- issue 32: tables and events
def events_csv(folder: Path, rows, name: str = "events.csv", header: str = "side,event,time_s") -> Path:
    """An events CSV with ``rows`` (strings, one per line) under ``header``."""
    path = Path(folder) / name
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return path


@generator
def events_csv_field_of_200000_characters(folder, chars: int = 200_000):
    """An events CSV whose first side is 200,000 characters long (beyond the csv module's field limit)."""
    return events_csv(folder, ["x" * chars + ",foot_strike,0.1"], "events_long_field.csv")


@generator
def events_csv_field_of_20000_characters(folder):
    """An events CSV whose first event name is 20,000 characters long (a line within bounds, a field beyond)."""
    return events_csv(folder, ["right," + "y" * 20_000 + ",0.1"], "events_wide_field.csv")


@generator
def events_csv_of_300_mb(folder):
    """A 300 MB events CSV that takes no room on disk (sparse): its header, then zeros."""
    path = Path(folder) / "events_300mb.csv"
    with open(path, "wb") as fh:
        fh.write(b"side,event,time_s\n")
        fh.truncate(300 << 20)
    return path


@generator
def events_csv_of_20000_events(folder, n: int = 20_000):
    """20,000 foot strikes and offs, far more than the frames of any short trial."""
    return events_csv(folder, [f"right,{'foot_strike' if k % 2 == 0 else 'foot_off'},{k * 1e-3:.4f}" for k in range(n)],
                      "events_20000.csv")


@generator
def events_csv_in_latin1(folder):
    """An events CSV saved as Latin-1 by a spreadsheet: 'droite' is fine, but the é of 'côté' is byte 0xf4."""
    path = Path(folder) / "events_latin1.csv"
    path.write_bytes("side,event,time_s\nright,foot_strike,0.1\nright,foot_off,0.3 # côté\n".encode("latin-1"))
    return path


@generator
def events_csv_times_of_1e308(folder):
    """An events CSV whose times are 1e308 s (overflow warnings, and 309-digit numbers in quantities.csv)."""
    return events_csv(folder, ["right,foot_strike,1e308", "right,foot_off,1.5e308", "right,foot_strike,1.7e308"],
                      "events_1e308.csv")


def c3d_trial_with_events(folder: Path, trc: Path, times, labels=None, contexts=None, name: str = "walk.c3d",
                          used=None) -> Path:
    """``trc`` (a subject's trial) written as a C3D file with an EVENT group: ``times`` as given
    (any shape or type), ``labels`` and ``contexts`` (default: foot strike, foot off, foot strike
    of the right side), ``used`` (default: the number of labels)."""
    import ezc3d

    from probskin.readers.trc import read_trc

    trial = read_trc(trc)
    labels = ["Foot Strike", "Foot Off", "Foot Strike"] if labels is None else labels
    contexts = ["Right"] * len(labels) if contexts is None else contexts
    path = small_c3d(folder, name, list(trial.labels), np.asarray(trial.positions_m) * 1000.0, trial.rate_hz)
    c3d = ezc3d.c3d(str(path))
    c3d.add_parameter("EVENT", "USED", [len(labels) if used is None else used])
    c3d.add_parameter("EVENT", "CONTEXTS", contexts)
    c3d.add_parameter("EVENT", "LABELS", labels)
    c3d.add_parameter("EVENT", "TIMES", times)
    c3d.write(str(path))
    return path


def edit_quantities(path: Path, edit) -> Path:
    """Rewrite a ``quantities.csv`` with ``edit(lines)`` applied to its lines (it may return new ones)."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    new = edit(lines)
    Path(path).write_text("\n".join(lines if new is None else new) + "\n", encoding="utf-8")
    return Path(path)


def quantities_field_of_200000_characters(path: Path) -> Path:
    """``quantities.csv`` whose first row's events field is 200,000 characters long."""
    def edit(lines):
        lines[1] = lines[1] + "x" * 200_000
    return edit_quantities(path, edit)


def quantities_of_100000_cycle_rows(path: Path) -> Path:
    """``quantities.csv`` with 100,000 cycle rows (key values of 7,700 cycles: 3.4 GiB of draws)."""
    def edit(lines):
        row = lines[1]
        return [lines[0], *[row] * 100_000, *lines[1:]]
    return edit_quantities(path, edit)


def quantities_start_s_as_text(path: Path) -> Path:
    """``quantities.csv`` whose first cycle starts at 'abc' s."""
    def edit(lines):
        header = lines[0].split(",")
        fields = lines[1].split(",")
        fields[header.index("start_s")] = "abc"
        lines[1] = ",".join(fields)
    return edit_quantities(path, edit)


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
