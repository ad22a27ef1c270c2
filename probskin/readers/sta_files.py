"""Reading the files of the ISB STA open data (XML, or its MATLAB export), bounded before they allocate.

:func:`load_tree` turns a sample file into nested dicts whose leaves are text or float arrays,
for :func:`probskin.readers.sta_data.read_sta` to build the sample from; :func:`matrix` checks one field
of it. A sample may be crafted or damaged, so

- the file's size is checked first (:data:`MAX_FILE_BYTES`);
- XML is parsed by expat as a stream, with no document type declaration (so no entity is
  ever expanded) and elements nested at most :data:`MAX_DEPTH` deep; each matrix field
  (``[a b c; d e f]``) becomes a float array while it is read, in blocks, so its text never
  exists whole: reading takes the numbers as float64 (the data set's, of about 18 characters
  each, half the file's size) and one block of text, and a file whose numbers would take more
  than three times its size is refused;
- a MATLAB file's structure is walked before scipy reads it, inflating its compressed parts
  as a stream without keeping them: its content may be at most :data:`MAX_FILE_BYTES`
  uncompressed, nested at most :data:`MAX_DEPTH` deep, and no array may declare more
  elements than its bytes hold;
- a field must hold a matrix of the shape expected, finite numbers or NaN (a gap); the
  message names the field and the shape.
"""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path
from xml.parsers import expat

import numpy as np

from probskin.errors import InputError
from probskin.messages import clip
from probskin.readers.csvfile import is_number
from probskin.readers.trial import check_rate

__all__ = ["MAX_DEPTH", "MAX_FILE_BYTES", "load_tree", "matrix", "parse_rate", "sample_events", "text_fields"]

#: Largest sample read (bytes; for a MATLAB file, its content uncompressed): the data set's
#: largest sample is under 3 MB. Read, a sample takes at most three times its size (a MATLAB
#: file, three times its content) in memory.
MAX_FILE_BYTES = 200_000_000
#: Deepest nesting of elements (XML) or structures and cells (MATLAB); the data set nests 6 deep.
MAX_DEPTH = 32
#: Characters of text expat hands over at once (a matrix is parsed a block of whole rows at a time).
_BLOCK_CHARS = 1 << 20


def _refuse_xml(path: Path, got: str) -> InputError:
    return InputError(f"Expected an XML file of the STA open data at {path}, got {got}; check that the file is a "
                      "dataSample file of the data set.")


class _BadMatrix:
    """A field whose text is not a matrix: the phrase saying why, for :func:`matrix`'s message."""

    def __init__(self, phrase: str):
        self.phrase = phrase


class _Budget:
    """Bytes the numbers of one file may take, three times its size: a number of the data set
    takes about 18 characters, while ``0 0 0 …`` (2 each) would take four times the file as float64."""

    def __init__(self, path: Path, size: int):
        self.path, self.size, self.left = path, size, 3 * size

    def spend(self, n: int, line: int) -> None:
        self.left -= n
        if self.left < 0:
            raise InputError(f"Expected the numbers of an STA sample in {self.path} (about 18 characters each), got so "
                             f"many short ones that they would take more than three times the file's "
                             f"{self.size / 1e6:.3g} MB in memory (by line {line}); check that the file is an STA sample.")


class _Matrix:
    """A matrix field ``[a b c; d e f]`` parsed as its text arrives, in blocks of whole rows."""

    def __init__(self, budget: _Budget | None = None, line=lambda: 0):
        self.rest, self.blocks, self.width, self.bad, self.closed = [], [], None, None, False
        self.budget, self.line = budget, line

    def feed(self, data: str) -> None:
        if self.bad is not None:
            return
        if self.closed:
            if data.strip():
                self.bad = f"text after the closing ']' ({clip(data.strip(), 20)!r})"
            return
        if ";" not in data and "]" not in data:  # within a row: kept until it ends (no quadratic copying)
            self.rest.append(data)
            return
        text = "".join(self.rest) + data
        close = text.find("]")
        if close >= 0:
            self.closed = True
            if text[close + 1:].strip():
                self.bad = f"text after the closing ']' ({clip(text[close + 1:].strip(), 20)!r})"
                return
            text = text[:close] + ";"
        cut = text.rfind(";")
        self.rest = [text[cut + 1:]]
        self._parse(text[:cut].split(";"))

    def _parse(self, rows: list[str]) -> None:
        rows = [row.replace(",", " ") if "," in row else row for row in rows if row and not row.isspace()]
        if not rows:
            return
        try:
            block = np.loadtxt(rows, ndmin=2, comments=None)
        except ValueError:
            block = None
        widths = {len(row.split()) for row in rows} if block is None else {block.shape[1]}
        if self.width is not None:
            widths.add(self.width)
        if len(widths) > 1:
            self.bad = f"lengths {sorted(widths)}"
            return
        if block is None:
            bad = next((v for row in rows for v in row.split() if not is_number(v)), "")
            self.bad = f"{clip(bad, 20)!r}"
            return
        self.width = block.shape[1]
        if self.budget is not None:
            self.budget.spend(block.nbytes, self.line())
        self.blocks.append(block)

    def value(self):
        if self.bad is None and not self.closed:
            self.bad = "no closing ']'"
        if self.bad is not None:
            return _BadMatrix(self.bad)
        if not self.blocks:
            return np.zeros((0, 0))
        if len(self.blocks) == 1:
            return self.blocks.pop()
        out = np.empty((sum(b.shape[0] for b in self.blocks), self.width))
        row = 0
        while self.blocks:  # each block freed once copied: the matrix is never held twice
            block = self.blocks.pop(0)
            out[row:row + block.shape[0]] = block
            row += block.shape[0]
        return out


class _XMLTree:
    """Nested dicts of an XML file built by expat's callbacks, with text or :class:`_Matrix` leaves."""

    def __init__(self, path: Path, parser):
        self.path, self.parser = path, parser
        self.budget = _Budget(path, path.stat().st_size)
        self.stack = [("", {}, None)]  # (tag, children, leaf text parts or a _Matrix)
        self.names = []

    def start(self, tag, attrs):
        if len(self.stack) > MAX_DEPTH:
            raise _refuse_xml(self.path, f"elements nested more than {MAX_DEPTH} deep (from line "
                                         f"{self.parser.CurrentLineNumber}); an STA sample nests 6")
        parent = self.stack[-1]
        if parent[2] is not None:  # it had text before this child: mixed content, text ignored
            self.stack[-1] = (parent[0], parent[1], None)
        self.stack.append((tag, {}, None))
        self.names.append(tag)

    def text(self, data: str):
        tag, children, leaf = self.stack[-1]
        if children:
            return  # between children: indentation
        if leaf is None:
            if data.isspace():
                return
            under_info = "info" in self.names
            leaf = (_Matrix(self.budget, lambda: self.parser.CurrentLineNumber)
                    if data.lstrip().startswith("[") and not under_info else [])
            if isinstance(leaf, _Matrix):
                data = data.lstrip()[1:]
            self.stack[-1] = (tag, children, leaf)
        if isinstance(leaf, _Matrix):
            leaf.feed(data)
        else:
            leaf.append(data)

    def end(self, tag):
        tag, children, leaf = self.stack.pop()
        self.names.pop()
        if children:
            value = children
        elif isinstance(leaf, _Matrix):
            value = leaf.value()
        else:
            value = "".join(leaf or ()).strip()
        self.stack[-1][1][tag] = value

    def refuse_doctype(self, *args):
        raise _refuse_xml(self.path, f"a document type declaration (line {self.parser.CurrentLineNumber}), which an "
                                     "STA sample never has and which could expand entities")


def _xml(path: Path) -> dict | str:
    parser = expat.ParserCreate()
    tree = _XMLTree(path, parser)
    parser.buffer_text, parser.buffer_size = True, _BLOCK_CHARS
    parser.StartElementHandler, parser.EndElementHandler = tree.start, tree.end
    parser.CharacterDataHandler = tree.text
    parser.StartDoctypeDeclHandler = parser.EntityDeclHandler = tree.refuse_doctype
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        with open(path, "rb") as fh:
            parser.ParseFile(fh)
    except expat.ExpatError as err:
        raise _refuse_xml(path, f"invalid XML ({expat.ErrorString(err.code)}: line {err.lineno}, column "
                                f"{err.offset})") from None
    except OSError as err:
        raise InputError(f"Expected a readable STA sample at {path}, got an error ({err.strerror}); check the file's "
                         "permissions.") from None
    root = tree.stack[0][1]
    return next(iter(root.values())) if root else ""


# ------------------------------------------------------------------------------------- MATLAB
#: MAT-file v5 data types (the tag's first word) that matter here, and the array classes.
_MI_MATRIX, _MI_COMPRESSED = 14, 15
_MX_SPARSE = 5
_MAT_HEADER = 128


class _Content:
    """The content bytes of a MATLAB file as scipy will see them, counted against
    :data:`MAX_FILE_BYTES`: read from the file, or inflated from a compressed element as they are
    read, none kept."""

    def __init__(self, fh, path: Path, seen: list[int], compressed: int = 0):
        self.fh, self.path, self.seen = fh, path, seen
        self.left, self.z, self.buffer = compressed, zlib.decompressobj() if compressed else None, b""

    def _count(self, n: int) -> None:
        self.seen[0] += n
        if self.seen[0] > MAX_FILE_BYTES:
            raise InputError(f"Expected a MATLAB file of the STA open data at {self.path} holding at most "
                             f"{MAX_FILE_BYTES // 1_000_000} MB uncompressed, got more; the data set's samples hold "
                             "a few MB.")

    def read(self, n: int) -> bytes:
        if self.z is None:
            out = self.fh.read(n)
        else:
            while len(self.buffer) < n:
                if self.z.unconsumed_tail:
                    more = self.z.decompress(self.z.unconsumed_tail, 1 << 20)
                elif self.left > 0:
                    chunk = self.fh.read(min(self.left, 1 << 16))
                    if not chunk:
                        break
                    self.left -= len(chunk)
                    more = self.z.decompress(chunk, 1 << 20)
                else:
                    break
                if not more and not self.z.unconsumed_tail and self.z.eof:
                    break
                self.buffer += more
            out, self.buffer = self.buffer[:n], self.buffer[n:]
        self._count(len(out))
        return out

    def skip(self, n: int) -> None:
        while n > 0:
            got = len(self.read(min(n, 1 << 20)))
            if not got:
                return
            n -= got


def _walk(stream: _Content, endian: str, path: Path) -> None:
    """Walk the data elements of ``stream``, nested matrices with an explicit stack, checking
    their nesting and that no array declares more elements than its bytes hold."""
    stack = []  # bytes left in each enclosing miMATRIX
    while True:
        tag = stream.read(8)
        if len(tag) < 8:
            return
        first, second = struct.unpack(endian + "II", tag)
        small = first >> 16
        kind, n = (first & 0xFFFF, small) if small else (first, second)
        size = 8 if small else 8 + n + (-n % 8 if kind != _MI_COMPRESSED else 0)
        while stack and stack[-1] <= 0:
            stack.pop()
        if stack:
            stack[-1] -= size
        if small:
            continue
        if kind == _MI_COMPRESSED and not stack and stream.z is None:
            inner = _Content(stream.fh, path, stream.seen, compressed=n)
            _walk(inner, endian, path)
            stream.fh.seek(inner.left, 1)  # what the inflated stream did not need
            continue
        if kind != _MI_MATRIX:
            stream.skip(n + (-n % 8))
            continue
        if len(stack) >= MAX_DEPTH:
            raise InputError(f"Expected a MATLAB file of the STA open data at {path} with structures and cells nested "
                             f"at most {MAX_DEPTH} deep, got deeper; the data set's samples nest 6.")
        head = stream.read(24)  # the array flags (a miUINT32 element of 8 bytes), then the dimensions' tag
        if len(head) < 24:
            return
        flags, dims_tag = struct.unpack(endian + "I", head[8:12])[0], struct.unpack(endian + "II", head[16:24])
        dims_small = dims_tag[0] >> 16
        dims = head[20:24] if dims_small else stream.read(dims_tag[1] + (-dims_tag[1] % 8))[:dims_tag[1]]
        count = float(np.prod(np.frombuffer(dims[:len(dims) // 4 * 4], endian + "i4").astype(float)))
        if (flags & 0xFF) == _MX_SPARSE:
            raise InputError(f"Expected a MATLAB file of the STA open data at {path} holding full matrices, got a "
                             "sparse one; save the sample's arrays as full matrices.")
        if count > n:
            raise InputError(f"Expected each array of the MATLAB file {path} to hold the elements its dimensions "
                             f"declare, got one declaring {count:.3g} elements in {n} bytes; the file is damaged or "
                             "not a sample.")
        stack.append(n - 24 - (0 if dims_small else dims_tag[1] + (-dims_tag[1] % 8)))


def _check_mat(path: Path) -> None:
    """Refuse a MATLAB file that scipy would read into more than it holds (see the module's docstring)."""
    with open(path, "rb") as fh:
        header = fh.read(_MAT_HEADER)
        if len(header) < _MAT_HEADER or header[126:128] not in (b"IM", b"MI"):
            return  # not a MAT-file v5: scipy refuses it, or reads a small v4 file
        _walk(_Content(fh, path, [0]), "<" if header[126:128] == b"IM" else ">", path)


def _mat(path: Path) -> dict:
    import scipy.io

    _check_mat(path)
    try:
        data = scipy.io.loadmat(path, simplify_cells=True)
    except Exception as err:  # scipy raises several types for a file that is not MATLAB's  # noqa: BLE001
        raise InputError(f"Expected a MATLAB file of the STA open data at {path}, got one scipy cannot read "
                         f"({clip(str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__)}).") \
            from None
    tops = [k for k in data if not k.startswith("__")]
    if len(tops) != 1 or not isinstance(data[tops[0]], dict):
        raise InputError(f"Expected one structure (the sample) in {path}, got variables {clip(str(tops))}.")
    return _mat_tree(data[tops[0]])


def _mat_tree(root: dict) -> dict:
    """A ``loadmat(simplify_cells=True)`` tree with leaves as text or arrays, built without recursion."""
    out = {}
    todo = [(root, out)]
    while todo:
        source, target = todo.pop()
        for key, value in source.items():
            if key.startswith("__"):
                continue
            if isinstance(value, dict):
                target[key] = {}
                todo.append((value, target[key]))
            else:
                target[key] = value.strip() if isinstance(value, str) else np.asarray(value)
    return out


def load_tree(path: Path) -> dict:
    """A sample file as nested dicts: leaves text, or float arrays for matrix fields.

    Raises
    ------
    InputError
        If the file is larger than :data:`MAX_FILE_BYTES`, not XML (or MATLAB's), declares a
        document type, nests deeper than :data:`MAX_DEPTH`, or (MATLAB) holds more than its
        bytes declare or one variable that is not the sample's structure.
    """
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise InputError(f"Expected an STA sample of at most {MAX_FILE_BYTES // 1_000_000} MB at {path}, got "
                         f"{size // 1_000_000} MB; the data set's samples are a few MB.")
    tree = _mat(path) if path.suffix.lower() == ".mat" else _xml(path)
    if not isinstance(tree, dict):
        raise InputError(f"Expected a <data> tree with subjects in {path}, got an empty document.")
    return tree


# ------------------------------------------------------------------------------------- fields
def _describe(value) -> str:
    if isinstance(value, dict):
        return f"a structure of {len(value)} field(s)"
    if isinstance(value, np.ndarray):
        return f"an array of {value.dtype.kind == 'U' and 'text' or value.dtype} of shape {value.shape}"
    return f"{type(value).__name__} {clip(repr(value), 40)}"


def matrix(value, where: str, columns: int) -> np.ndarray:
    """A field as an (n, ``columns``) float array of finite numbers or NaN (a gap).

    ``columns=1`` is a point: three values, as a row or a column.

    Raises
    ------
    InputError
        Naming ``where`` and the shape expected: text that is not a matrix, an empty matrix,
        a structure, text or objects where numbers go, the wrong number of columns, or an
        infinite value.
    """
    if isinstance(value, str):  # a plain text field (no '[...]'), or MATLAB text
        value = _MatrixText(value)
    if isinstance(value, _BadMatrix):
        if value.phrase.startswith("lengths"):
            raise InputError(f"Expected rows of equal length in {where}, got {value.phrase}.")
        raise InputError(f"Expected numbers in {where}, got {value.phrase}.")
    shape = "3 values" if columns == 1 else f"n × {columns}"
    if not (isinstance(value, np.ndarray) and value.dtype.kind in "iufb"):
        raise InputError(f"Expected {where} to be a matrix of numbers ({shape}), got {_describe(value)}; check that "
                         "the file is an STA sample.")
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        raise InputError(f"Expected {where} to be a matrix of numbers ({shape}), got an empty matrix; check that the "
                         "file is an STA sample.")
    if columns == 1:
        if arr.size != 3:
            raise InputError(f"Expected {where} to be a point (3 values), got an array of shape {arr.shape}.")
        arr = arr.reshape(1, 3)
    arr = np.atleast_2d(arr)
    if arr.ndim != 2 or (columns > 1 and arr.shape[1] != columns):
        raise InputError(f"Expected {columns} columns in {where}, got an array of shape {arr.shape}.")
    if np.isinf(arr).any():
        row = int(np.flatnonzero(np.isinf(arr).any(axis=1))[0])
        raise InputError(f"Expected finite numbers (or NaN for a gap) in {where}, got an infinite value in row "
                         f"{row + 1}; check that the file is an STA sample.")
    return arr


def _MatrixText(text: str):
    """A matrix field given as text (MATLAB's, or XML under ``info``): parsed as the XML reader does."""
    body = text.strip()
    if not (body.startswith("[") and body.endswith("]")):
        return _BadMatrix(f"{clip(body, 40)!r}, not a matrix '[a b c; ...]'")
    parsed = _Matrix()
    parsed.feed(body[1:])
    return parsed.value()


def text_fields(tree: dict, prefix: str = "") -> dict[str, str]:
    """An ``info`` tree's leaves as text: XML gives text; the MATLAB export gives numbers
    (``age``, ``sampling_frequency``) as scalars, which are written out."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, str):
            out[f"{prefix}{key}"] = value
        elif isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "iuf":
            out[f"{prefix}{key}"] = str(value.item())
    return out


def parse_rate(text, where: str) -> float:
    """The sampling rate of a ``sampling_frequency`` field, Hz.

    A number alone, or a text whose *last* "N Hz" is the data's rate ("acquired at 50Hz and
    fluoroscopic data at 6Hz, thus … downsampled to 6Hz" reads 6).
    """
    if not isinstance(text, str):
        values = np.asarray(text).ravel() if isinstance(text, np.ndarray) else np.array([])
        if values.size != 1 or values.dtype.kind not in "iuf":
            raise InputError(f"Expected a sampling rate such as '120 Hz' in {where}, got {_describe(text)}; pass "
                             "rate_hz= to read_sta.")
        return check_rate(float(values[0]), where)
    found = re.findall(r"(\d+(?:\.\d+)?)\s*hz", text[:10_000], flags=re.IGNORECASE)
    if found:
        return check_rate(float(found[-1]), where)
    if is_number(text):
        return check_rate(float(text), where)
    raise InputError(f"Expected a sampling rate such as '120 Hz' in {where}, got {text[:60]!r}; "
                     "pass rate_hz= to read_sta.")


def sample_events(tree) -> dict[str, tuple[int, ...]]:
    """The ``evt`` fields as frame indices (whole numbers; others, and non-finite ones, dropped)."""
    if not isinstance(tree, dict):
        return {}
    out = {}
    for key, value in tree.items():
        if isinstance(value, str):
            words = value.split()
            value = np.array([float(v) for v in words], float) if all(map(is_number, words)) else np.array([])
        if not (isinstance(value, np.ndarray) and value.dtype.kind in "iuf"):
            out[key] = ()
            continue
        values = np.asarray(value, float).ravel()
        values = values[np.isfinite(values) & (np.abs(values) < 2**31)]
        out[key] = tuple(int(v) for v in values)
    return out
