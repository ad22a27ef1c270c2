"""A pure-Python check of a C3D file's header and parameter section, before ezc3d reads it.

ezc3d trusts what a file declares. One changed byte made it crash the process (a
``POINT:LABELS`` of 255 × 255 characters in an 18 kB file: a segfault), allocate gigabytes
(four or seven dimensions of 255), read forever (a dimension count of 127, where the format
allows 7), or fail deep inside (a NaN ``POINT:RATE``: "vector::_M_default_append"). So
:func:`check_c3d` reads the 512-byte header and walks the parameter records as ezc3d does
(name length, group id, name, offset to the next record, type, dimension count, dimensions,
data, description), and refuses, in one sentence, a file whose declarations cannot be true
of it:

* the parameter section ends before its declared blocks, or the data section's first block
  lies past the end of the file (a truncated file);
* a record has an unknown type, more than 7 dimensions, a text parameter without one, data
  or a description that run past the parameter section, a negative description length, a
  group id of 0, or ends elsewhere than its offset says the next one begins;
* a parameter ezc3d reads the first value of (``POINT:USED``, ``FRAMES``, ``RATE``,
  ``SCALE``, ``ANALOG:USED``, ``RATE``, ``GEN_SCALE``, the ``ROTATION`` counts) holds none,
  or a count that is negative or not finite;
* the header's first frame lies after its last;
* ``POINT:RATE`` (or the header's rate ezc3d falls back on) is not a plausible sampling rate;
  ``ANALOG:RATE`` is negative or not finite;
* one frame as ezc3d will read it (points, analog samples) is larger than the whole data
  section, analog channels lack the ``ANALOG:SCALE``/``OFFSET`` values ezc3d indexes, or the
  rotations of one frame are larger than the file.

Every size is computed with Python integers from the bytes themselves and compared with the
file's size before anything of that size exists, so the check takes at most a few
milliseconds and the parameter section's 130 kB at most of memory. What passes is what ezc3d
can read with bounded memory: it reads frames until the end of the file.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import NamedTuple

from probskin.errors import InputError
from probskin.messages import short_number
from probskin.readers.trial import check_rate

_BLOCK = 512
#: Byte 2 of every C3D file.
_KEY = 0x50
_INTEL, _DEC, _MIPS = 84, 85, 86
#: The most dimensions a C3D parameter may have.
MAX_DIMENSIONS = 7
#: Parameter types: -1 text (one byte a character), 1 byte, 2 16-bit integer, 4 float.
_TYPES = {-1: 1, 1: 1, 2: 2, 4: 4}
#: A header last frame of 65535 means "see POINT:FRAMES" (long files).
_FRAME_OVERFLOW = 0xFFFF
#: Frames of nothing (no point and no analog sample) ezc3d may be asked to make.
_MAX_EMPTY_FRAMES = 0xFFFF


class _Parameter(NamedTuple):
    group_id: int
    name: str
    type: int  # -1, 1, 2 or 4
    dims: tuple[int, ...]
    data: bytes  # the values' bytes


def _float(raw: bytes, processor: int) -> float:
    """A 4-byte float as ezc3d reads it: IEEE little-endian, or DEC's F-float."""
    if processor == _DEC:
        raw = bytes([raw[2], raw[3], raw[0], raw[1] - 1 if raw[1] else 0])
    return struct.unpack("<f", raw)[0]


def _values(p: _Parameter, processor: int) -> list[float | int]:
    """The numbers of a numeric parameter (its data are small: they lie in the parameter section)."""
    size = _TYPES[p.type]
    chunks = [p.data[k: k + size] for k in range(0, len(p.data), size)]
    if p.type == 4:
        return [_float(c, processor) for c in chunks]
    return [struct.unpack("<b" if size == 1 else "<h", c)[0] for c in chunks]


class _Checker:
    """The checks of one file, whose messages name it."""

    def __init__(self, path: Path):
        self.path = path

    def refuse(self, expected: str, got: str, advice: str = "the file is damaged, re-export it") -> InputError:
        return InputError(f"Expected {expected} in {self.path}, got {got}; {advice}.")

    def truncated(self, need: int, what: str, size: int) -> InputError:
        return InputError(
            f"Expected {self.path} to hold {what} (through byte {need}, as its header says), got a file that "
            f"ends after {size} bytes; the file is truncated, copy or export it again."
        )

    # ------------------------------------------------------------------ the parameter records
    def records(self, section: bytes, processor: int) -> tuple[dict[int, str], list[_Parameter]]:
        """The groups (id -> name) and parameters of a parameter section, as ezc3d walks them."""
        groups: dict[int, str] = {}
        params: list[_Parameter] = []
        end = len(section)
        pos = 4
        while True:
            if pos + 2 > end:
                raise self.refuse("the parameter records to end before the data section",
                                  f"a record that begins at byte {pos} of the parameter section")
            n_char = struct.unpack("<b", section[pos: pos + 1])[0]
            if n_char == 0:
                break
            group_id = struct.unpack("<b", section[pos + 1: pos + 2])[0]
            name_end = pos + 2 + abs(n_char)
            if name_end + 2 > end:
                raise self.refuse("each parameter record to lie within the parameter section",
                                  f"a record at byte {pos} of it that runs past its end")
            name = section[pos + 2: name_end].decode("latin-1").strip().upper()
            if group_id == 0:
                raise self.refuse("a group id other than 0 for each record of the parameter section",
                                  f"0 for {name!r}")
            (offset,) = struct.unpack("<H", section[name_end: name_end + 2])
            following = name_end + offset if offset else 0
            cur = name_end + 2
            label = f"{groups.get(group_id, f'group {group_id}')}:{name}" if group_id > 0 else f"group {name}"
            if group_id > 0:
                p, cur = self.parameter(section, cur, group_id, name, label)
                params.append(p)
            else:
                groups[-group_id] = name
            cur = self.description(section, cur, label)
            if not following:
                break
            if following != cur:  # ezc3d refuses this too, as "Bad c3d formatting"
                raise self.refuse(f"{label} to end where its record says the next begins (byte {following} of "
                                  "the parameter section)", f"a record that ends at byte {cur}")
            pos = following
        return groups, params

    def parameter(self, section: bytes, cur: int, group_id: int, name: str, label: str) -> tuple[_Parameter, int]:
        end = len(section)
        if cur + 2 > end:
            raise self.refuse(f"{label} to lie within the parameter section", "a record that runs past its end")
        kind = struct.unpack("<b", section[cur: cur + 1])[0]
        if kind not in _TYPES:
            raise self.refuse(f"the type of {label} to be -1 (text), 1, 2 or 4 (bytes per value)", f"{kind}")
        n_dims = struct.unpack("<b", section[cur + 1: cur + 2])[0]
        if not 0 <= n_dims <= MAX_DIMENSIONS:
            raise self.refuse(f"at most {MAX_DIMENSIONS} dimensions for {label} (the C3D format's limit)",
                              f"a dimension count of {n_dims}")
        if kind == -1 and n_dims == 0:
            raise self.refuse(f"at least one dimension (the characters of a string) for the text parameter {label}",
                              "none")
        cur += 2
        if cur + n_dims > end:
            raise self.refuse(f"{label} to lie within the parameter section", "a record that runs past its end")
        dims = tuple(section[cur: cur + n_dims])
        cur += n_dims
        n_bytes = math.prod(dims) * _TYPES[kind]  # exact: at most 255**7 * 4
        room = end - cur - 1  # the description's length byte follows the data
        if n_bytes > room:
            shape = " × ".join(map(str, dims))
            raise self.refuse(
                f"the data of {label} to fit in the parameter section ({room} bytes remain)",
                f"dimensions {shape}, {short_number(n_bytes)} bytes",
            )
        return _Parameter(group_id, name, kind, dims, section[cur: cur + n_bytes]), cur + n_bytes

    def description(self, section: bytes, cur: int, label: str) -> int:
        if cur + 1 > len(section):
            raise self.refuse(f"{label} to lie within the parameter section", "a record that runs past its end")
        n_desc = struct.unpack("<b", section[cur: cur + 1])[0]
        if n_desc < 0:
            raise self.refuse(f"a description length of 0-127 for {label}", f"{n_desc}")
        cur += 1 + n_desc
        if cur > len(section):
            raise self.refuse(f"the description of {label} to lie within the parameter section",
                              "one that runs past its end")
        return cur


def _first(checker: _Checker, table: dict, processor: int, group: str, name: str, default):
    """The first value of GROUP:NAME (``default`` if absent); refused if present without values."""
    p = table.get((group, name))
    if p is None:
        return default
    if p.type == -1:
        raise checker.refuse(f"{group}:{name} to be a number", "text")
    values = _values(p, processor)
    if not values:
        raise checker.refuse(f"a value in {group}:{name}", "dimensions " + " × ".join(map(str, p.dims)))
    return values[0]


def _count(checker: _Checker, value, group: str, name: str) -> int:
    if not (math.isfinite(value) and value >= 0):
        raise checker.refuse(f"{group}:{name} to be a count of at least 0", short_number(value))
    return int(value)


def _n_values(table: dict, processor: int, group: str, name: str) -> int:
    """How many values GROUP:NAME and its continuations NAME2, NAME3… hold (as ezc3d joins them)."""
    total, k, key = 0, 2, name
    while (group, key) in table:
        p = table[(group, key)]
        total += math.prod(p.dims) if p.dims else 1
        key = f"{name}{k}"
        k += 1
    return total


def check_c3d(path: Path) -> None:
    """Refuse a C3D file whose header or parameters declare what the file cannot hold.

    Files that are not C3D at all (no key byte, no processor type) are left to ezc3d, which
    says what they are; a MIPS file likewise (ezc3d refuses it before reading further).

    Parameters
    ----------
    path : Path
        A regular file.

    Raises
    ------
    InputError
        One sentence naming the file and the field, for the cases listed in the module's
        docstring.
    """
    checker = _Checker(path)
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(_BLOCK)
        if len(head) < 20 or head[1] != _KEY:
            return  # not a C3D header: ezc3d says what it is
        if head[0] < 1:
            raise checker.refuse("the parameter section's first block (byte 1 of the header) to be at least 1",
                                 "0")
        start = (head[0] - 1) * _BLOCK
        f.seek(start)
        first4 = f.read(4)
        if len(first4) < 4:
            raise checker.truncated(start + 4, "its parameter section", size)
        processor, n_blocks = first4[3], first4[2]
        if processor not in (_INTEL, _DEC):
            return  # no processor type, or MIPS: ezc3d says so before it reads the parameters
        end = start + n_blocks * _BLOCK
        if size < end:
            raise checker.truncated(end, "its parameter section", size)
        (data_block,) = struct.unpack("<H", head[16:18])
        if data_block > 1 and size < (data_block - 1) * _BLOCK:
            raise checker.truncated((data_block - 1) * _BLOCK, "the start of its data section", size)
        # ezc3d reads records past the section's declared blocks (FP1.C3D's run one block on), up to
        # the data section: the records are bounded by that, or by the file
        stop = (data_block - 1) * _BLOCK if data_block > head[0] else size
        f.seek(start)
        section = f.read(max(min(stop, size, start + 255 * _BLOCK), end) - start)
    first, last = struct.unpack("<2H", head[6:10])
    header_rate = _float(head[20:24], processor)
    groups, params = checker.records(section, processor)
    table = {(groups.get(p.group_id, f"group {p.group_id}"), p.name): p for p in params}

    if last != _FRAME_OVERFLOW and first > last:
        raise checker.refuse("the header's first frame (word 4) to be at most its last frame (word 5)",
                             f"first frame {first} after last frame {last}",
                             "the header is damaged, re-export the file")
    frames_param = _count(checker, _first(checker, table, processor, "POINT", "FRAMES", 0), "POINT", "FRAMES")
    zero_based_first = first - 1 if first else 0
    zero_based_last = last - 1 if first and last else last
    n_frames = frames_param or zero_based_last - zero_based_first + 1
    n_points = _count(checker, _first(checker, table, processor, "POINT", "USED", 0), "POINT", "USED")
    n_analogs = _count(checker, _first(checker, table, processor, "ANALOG", "USED", 0), "ANALOG", "USED")
    scale = _first(checker, table, processor, "POINT", "SCALE", -1.0)
    if not math.isfinite(scale):
        raise checker.refuse("POINT:SCALE to be a finite number", short_number(scale))
    rate = _first(checker, table, processor, "POINT", "RATE", 0.0)
    where = f"POINT:RATE of {path}"
    if not math.isfinite(rate) or rate < 0:
        check_rate(rate, where)  # raises: NaN, infinite or negative
    if rate == 0 and n_points:  # ezc3d then takes the header's rate
        check_rate(header_rate, f"POINT:RATE (0, so the header's rate) of {path}")
    elif n_points:
        check_rate(rate, where)
    analog_rate = _first(checker, table, processor, "ANALOG", "RATE", 0.0)
    if not (math.isfinite(analog_rate) and analog_rate >= 0):
        raise checker.refuse("ANALOG:RATE to be a rate of at least 0 Hz", short_number(analog_rate))
    _first(checker, table, processor, "ANALOG", "GEN_SCALE", 1.0)
    per_frame = int(analog_rate / rate) if int(rate) != 0 else 1  # ezc3d's analog samples per point frame

    word = 4 if scale < 0 else 2
    data_start = (data_block - 1) * _BLOCK if data_block > 1 else size
    data_bytes = max(size - data_start, 0)
    frame_bytes = (4 * n_points + n_analogs * per_frame) * word
    reads = n_frames > 0 and (n_points or n_analogs)
    if reads and frame_bytes > data_bytes:
        raise checker.refuse(
            f"one frame of {n_points} point(s) (POINT:USED) and {n_analogs} analog channel(s) × {per_frame} "
            f"sample(s) (ANALOG:USED, ANALOG:RATE / POINT:RATE) to fit in the data section ({data_bytes} bytes)",
            f"a frame of {short_number(frame_bytes)} bytes", "the file's parameters are inconsistent, re-export it")
    if reads and frame_bytes == 0 and n_frames > _MAX_EMPTY_FRAMES:
        raise checker.refuse(f"at most {_MAX_EMPTY_FRAMES} frames without points or analog samples",
                             f"{short_number(n_frames)} (POINT:FRAMES)")
    if reads and n_analogs and per_frame:
        for name in ("SCALE", "OFFSET"):
            held = _n_values(table, processor, "ANALOG", name)
            if held < n_analogs and "SHADOW" not in groups.values():
                raise checker.refuse(f"a value of ANALOG:{name} for each of the {n_analogs} analog channels "
                                     "(ANALOG:USED)", f"{held}", "the file's parameters are inconsistent, re-export it")
    if "ROTATION" in groups.values():
        used = _count(checker, _first(checker, table, processor, "ROTATION", "USED", 0), "ROTATION", "USED")
        _first(checker, table, processor, "ROTATION", "DATA_START", 0)
        if ("ROTATION", "RATIO") in table:
            ratio = _first(checker, table, processor, "ROTATION", "RATIO", 0)
        else:
            rot_rate = _first(checker, table, processor, "ROTATION", "RATE", 0.0)
            ratio = rot_rate / header_rate if header_rate else math.inf
        ratio = _count(checker, ratio, "ROTATION", "RATIO") if used else 0
        if used * ratio * 17 * 4 > size:
            raise checker.refuse(f"the rotations of one frame ({used} × {ratio}, ROTATION:USED × RATIO) to fit in "
                                 f"the file ({size} bytes)", f"{short_number(used * ratio * 68)} bytes",
                                 "the file's parameters are inconsistent, re-export it")
