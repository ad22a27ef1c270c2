"""Write the C3D part of the conformance corpus (tests/data/conformance/c3d/) from the originals.

Usage::

    python tests/data/conformance/make_c3d_excerpts.py ORIGINALS_DIR [OUT_DIR]

``ORIGINALS_DIR`` holds the public files under their own names, taken from the repositories
(``git --git-dir=<fetched repo> show <commit>:<path> > <name>``; commits and paths in the
corpus README). Each original is checked against its git blob id before anything is written.

Files up to ~150 kB are copied whole. From the bigger ones the script writes an *excerpt*: a
byte-for-byte copy of the header block, the whole parameter section and the data of a run of
consecutive frames, so the excerpt keeps the file's processor type (Intel, DEC, MIPS), its
integer or float storage, its scale factors, labels, units and analog layout. What it changes,
and nothing else:

* header words 4 and 5 (first and last frame): the first and last kept frame;
* ``POINT:FRAMES`` (and ``POINT:LONG_FRAMES``, Qualisys's float copy), where present: the
  frames kept;
* ``TRIAL:ACTUAL_START_FIELD`` and ``TRIAL:ACTUAL_END_FIELD`` (Vicon's 32-bit first and last
  frame, two 16-bit words), where present: the first and last kept frame;
* the data section: only the kept frames' bytes (points and the analog samples that go with
  each frame), then zeros to a 512-byte block if the original ends on a block.

None of these files has an analog frame count (``ANALOG:FRAMES``); an excerpt's analog samples
follow from its point frames. Left as written: the header's events, ``POINT:DATA_START``,
force-plate zero ranges and the provenance of earlier crops (Qualisys's ``POINT:ORIGINAL_LAST_FRAME``
and ``PROCESSING:Cropped Measurement Start/End Frame``).

The bytes per frame are ``(4 * points + analog samples) * (2 or 4)``: 2 for integer files
(``POINT:SCALE``, or the header's scale where that is missing, > 0), 4 for float ones. The analog samples per frame are the header's word 3,
or ``ANALOG:USED`` times header word 10 where the two disagree (The MotionMonitor's header gives
16, its 16 channels at 7 samples a frame are 112); the script uses the one that fits the
original's data section and refuses a file where neither or both do.
"""

from __future__ import annotations

import hashlib
import struct
import sys
from pathlib import Path

BLOCK = 512
#: processor type (4th byte of the parameter section) -> byte order and name
PROCESSORS = {84: ("<", "Intel"), 85: ("<", "DEC"), 86: (">", "MIPS")}

#: name -> git blob id of the original (the README gives repository, commit and path)
WHOLE = {
    "pc_int.c3d": "5055e91314e1d1e28aa33846e243d68f73f732a8",
    "pc_real.c3d": "e86bad95e2bdc3304612cb823bbfdc420365b0fc",
    "DEC_INT.C3D": "16ad8957b173f7be99d73ffc5de15bcb325540d7",
    "standing.C3D": "ebf217c79098b218dfaa8c92dc1cad7da60c19c2",
    "Optotrak.c3d": "ae70551900c94c04015c02453d89931d9f61face",  # truncated as published: kept whole
}
#: name -> (git blob id, index of the first kept frame (0 = the file's first), frames kept)
EXCERPTS = {
    "Eb015pi.c3d": ("c2ab9da96cabcbcfc6504dc696d456d8a45df67e", 0, 150),  # gaps from frame 1
    "FP1.C3D": ("0a87240eddd94b67868941e6691ea6b4ecbb6522", 0, 60),
    "MotionMonitorC3D.c3d": ("980095ce8419ae00c2df3e0fc9851a4f2bfe8fdb", 0, 60),
    "1123x01EMG.c3d": ("051804ee731e49a030618612cd83631f12f382a6", 0, 1000),
    "Qualisys.c3d": ("b79cb7958228916984a9273c93434ee9cef42d64", 0, 20),  # first frame 705
    "Vicon.c3d": ("7b2fe14774ce96c5a33ad9b6c483d7bd7a0b99cc", 115, 20),  # frames 116-135: gaps from 119
}


def git_blob_id(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def parameters(raw: bytes, order: str) -> dict[tuple[str, str], tuple[int, int, int]]:
    """(GROUP, NAME) -> (offset of the parameter's data, data type, number of values)."""
    start = (raw[0] - 1) * BLOCK
    end = start + raw[start + 2] * BLOCK
    groups: dict[int, str] = {}
    found: list[tuple[int, str, int, int, int]] = []
    pos = start + 4
    while pos < end:
        n_chars, group_id = struct.unpack_from("bb", raw, pos)
        if n_chars == 0:
            break
        name = raw[pos + 2: pos + 2 + abs(n_chars)].decode("latin-1").upper()
        link = pos + 2 + abs(n_chars)
        (step,) = struct.unpack_from(order + "h", raw, link)
        if group_id < 0:
            groups[-group_id] = name
        else:
            kind, n_dims = struct.unpack_from("bB", raw, link + 2)
            dims = raw[link + 4: link + 4 + n_dims]
            count = 1
            for d in dims:
                count *= d
            found.append((group_id, name, link + 4 + n_dims, kind, count))
        if step == 0:
            break
        pos = link + step
    return {(groups.get(g, "?"), name): (at, kind, count) for g, name, at, kind, count in found}


def _value(raw, order, param):
    at, kind, count = param
    fmt = {2: "h", 4: "f", 1: "b"}[kind]
    return struct.unpack_from(order + fmt * count, raw, at)


def _write(out: bytearray, order: str, processor: str, param, values, name: str) -> None:
    at, kind, count = param
    if len(values) != count:
        raise ValueError(f"Expected {count} values in {name}, got {len(values)}")
    if kind == 2:
        struct.pack_into(order + "H" * count, out, at, *values)
    elif kind == 4 and processor != "DEC":
        struct.pack_into(order + "f" * count, out, at, *map(float, values))
    else:
        raise ValueError(f"Expected {name} as 16-bit integers or IEEE floats, got type {kind} on {processor}")


def cut(raw: bytes, first_index: int, n_keep: int) -> tuple[bytes, list[str]]:
    """The excerpt of frames ``first_index`` … ``first_index + n_keep - 1`` (0-based), and what changed."""
    order, processor = PROCESSORS[raw[(raw[0] - 1) * BLOCK + 3]]
    n_points, analog_word, first, last = struct.unpack_from(order + "4H", raw, 2)
    (data_block, samples_per_frame) = struct.unpack_from(order + "2H", raw, 16)
    params = parameters(raw, order)
    # POINT:SCALE, or the header's scale (words 7-8) in a file without it; a negative scale
    # means float storage. Only its sign is needed, the top bit of the float: byte 3 of an
    # Intel float, byte 0 of a MIPS one, byte 1 of a DEC (VAX) one.
    at = params[("POINT", "SCALE")][0] if ("POINT", "SCALE") in params else 12
    word = 4 if raw[at + {"Intel": 3, "MIPS": 0, "DEC": 1}[processor]] & 0x80 else 2
    n_frames = last - first + 1
    data_start = (data_block - 1) * BLOCK
    held = len(raw) - data_start
    analog_used = _value(raw, order, params[("ANALOG", "USED")])[0] if ("ANALOG", "USED") in params else 0
    fits = sorted({a for a in {analog_word, analog_used * samples_per_frame}
                   if n_frames * (4 * n_points + a) * word <= held < n_frames * (4 * n_points + a) * word + BLOCK})
    if len(fits) != 1:
        raise ValueError(f"Expected one analog layout that fits the data section, got {fits or 'none'}")
    frame_bytes = (4 * n_points + fits[0]) * word
    if not (0 <= first_index and 0 < n_keep and first_index + n_keep <= n_frames):
        raise ValueError(f"Expected frames within the file's {n_frames}, got {first_index} + {n_keep}")

    new_first, new_last = first + first_index, first + first_index + n_keep - 1
    out = bytearray(raw[:data_start])
    struct.pack_into(order + "2H", out, 6, new_first, new_last)
    changed = [f"header first/last frame {first}/{last} -> {new_first}/{new_last}"]
    for key, values in (
        (("POINT", "FRAMES"), [n_keep]),
        (("POINT", "LONG_FRAMES"), [n_keep]),
        (("TRIAL", "ACTUAL_START_FIELD"), [new_first & 0xFFFF, new_first >> 16]),
        (("TRIAL", "ACTUAL_END_FIELD"), [new_last & 0xFFFF, new_last >> 16]),
    ):
        if key in params:
            before = _value(raw, order, params[key])
            _write(out, order, processor, params[key], values, ":".join(key))
            changed.append(f"{':'.join(key)} {list(before)} -> {values}")
    begin = data_start + first_index * frame_bytes
    out += raw[begin: begin + n_keep * frame_bytes]
    if len(raw) % BLOCK == 0:
        out += bytes(-len(out) % BLOCK)
    changed.append(f"data: {n_keep} of {n_frames} frames ({frame_bytes} bytes each, {processor}, "
                   f"{'integer' if word == 2 else 'float'})")
    return bytes(out), changed


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not 1 <= len(argv) <= 2:
        print(__doc__.split("\n\n")[1])
        return 2
    source = Path(argv[0])
    out_dir = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent / "c3d"
    out_dir.mkdir(exist_ok=True)
    for name in sorted(WHOLE) + sorted(EXCERPTS):
        raw = (source / name).read_bytes()
        blob = WHOLE.get(name) or EXCERPTS[name][0]
        if git_blob_id(raw) != blob:
            raise SystemExit(f"Expected {source / name} to be git blob {blob}, got {git_blob_id(raw)}")
        if name in WHOLE:
            data, changed = raw, ["copied whole"]
        else:
            data, changed = cut(raw, *EXCERPTS[name][1:])
        (out_dir / name).write_bytes(data)
        print(f"{name}: {len(raw)} -> {len(data)} bytes; " + "; ".join(changed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
