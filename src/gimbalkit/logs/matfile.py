"""A strict reader of MATLAB level-5 MAT-files: numeric, logical and character arrays.

Why our own: ``scipy.io.loadmat`` is a C parser that one changed byte can crash (a
segmentation fault takes the whole process down), and it makes scipy a dependency of
replaying a file. This reader checks every length against the bytes that are really
there, so a damaged or hostile file gets a :class:`~gimbalkit.logs.recording.RecordingError`
(a :class:`~gimbalkit.errors.LogError`) naming the file, the byte offset and the variable,
never a crash.

Format (MathWorks, "MAT-File Format", level 5): a 128-byte header (116 bytes of text,
8 bytes of subsystem offset, a 2-byte version 0x0100 and the endian indicator ``IM``
read in the file's byte order), then data elements, each an 8-byte tag (``u32`` type,
``u32`` byte count) or a *small* element packing type and count into 4 bytes with 4 bytes
of data; elements are padded to 8 bytes. ``miCOMPRESSED`` (15) holds a zlib stream of
further elements, ``miMATRIX`` (14) one array: array flags (class in the low byte;
0x08 complex, 0x02 logical), dimensions (``int32``), name, then the real part (data
column-major, stored in any numeric type and converted to the class's).

Supported: real numeric classes (double, single, int8..uint64), logical, char (as str).
Other classes (cell, struct, object, sparse, complex) are skipped and listed in
:attr:`MatFile.skipped`; version 7.3 (HDF5) and level-4 files are refused with a message.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gimbalkit.errors import GimbalkitError
from gimbalkit.logs.recording import RecordingError

__all__ = ["MAX_ELEMENT_BYTES", "MatFile", "read_matfile"]

#: Largest decompressed element accepted, bytes (a zip bomb stops here).
MAX_ELEMENT_BYTES = 1 << 30

_MI = {
    1: "i1",
    2: "u1",
    3: "i2",
    4: "u2",
    5: "i4",
    6: "u4",
    7: "f4",
    9: "f8",
    12: "i8",
    13: "u8",
    16: "u1",
    17: "u2",
    18: "u4",
}
_MI_MATRIX, _MI_COMPRESSED = 14, 15
_MX = {6: "f8", 7: "f4", 8: "i1", 9: "u1", 10: "i2", 11: "u2", 12: "i4", 13: "u4", 14: "i8", 15: "u8"}
_MX_CHAR = 4
_MX_NAMES = {1: "cell", 2: "struct", 3: "object", 5: "sparse"}


@dataclass
class MatFile:
    """The variables of a MAT-file.

    Attributes
    ----------
    variables : dict of str to numpy.ndarray or str
        Numeric and logical arrays with their MATLAB shape (at least 2-D); char arrays
        as one str (rows joined by newlines).
    skipped : dict of str to str
        Variables not read, with why (their class).
    header : str
        The file's header text.
    """

    variables: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)
    header: str = ""


class _Fail(GimbalkitError):
    """A malformed spot: message and byte offset (relative to the buffer being parsed)."""

    def __init__(self, message: str, offset: int):
        super().__init__(message)
        self.offset = offset


def _tag(buf: bytes, pos: int, end: int, order: str) -> tuple[int, int, int, int]:
    """(type, count, data start, next element) of the element at ``pos``."""
    if pos + 8 > end:
        raise _Fail("element tag cut short", pos)
    first, second = struct.unpack_from(order + "II", buf, pos)
    if first >> 16:  # small element: count in the upper half, data in the next 4 bytes
        mtype, count = first & 0xFFFF, first >> 16
        if count > 4:
            raise _Fail(f"small element claims {count} bytes (at most 4)", pos)
        return mtype, count, pos + 4, pos + 8
    start = pos + 8
    if second > end - start:
        raise _Fail(f"element claims {second} bytes, {end - start} remain", pos)
    stop = start + second
    return first, second, start, stop if first == _MI_COMPRESSED else start + ((second + 7) & ~7)


def _numeric(buf: bytes, mtype: int, start: int, count: int, order: str, pos: int) -> np.ndarray:
    code = _MI.get(mtype)
    if code is None:
        raise _Fail(f"data of unknown type {mtype}", pos)
    dt = np.dtype(order + code)
    if count % dt.itemsize:
        raise _Fail(f"{count} bytes are not whole {dt.name} values", pos)
    return np.frombuffer(buf, dtype=dt, count=count // dt.itemsize, offset=start)


def _text(
    buf: bytes, mtype: int, start: int, count: int, order: str, dims: tuple, n: int, name: str, pos: int
) -> str:
    """A char array as one str, rows joined by newlines (miUTF8/miUTF16 data counts bytes,
    the other types one code per character)."""
    if mtype in (16, 17):
        codec = "utf-8" if mtype == 16 else ("utf-16-le" if order == "<" else "utf-16-be")
        try:
            text = bytes(buf[start : start + count]).decode(codec)
        except UnicodeDecodeError:
            raise _Fail(f"variable {name!r}: text is not valid {codec}", pos) from None
        codes = [ord(c) for c in text]
    else:
        codes = _numeric(buf, mtype, start, count, order, pos).tolist()
    if len(codes) != n:
        raise _Fail(f"variable {name!r}: {len(codes)} characters for dimensions {dims}", pos)
    grid = np.array(codes, dtype=np.int64).reshape(dims, order="F").reshape(dims[0], -1)
    return "\n".join("".join(map(chr, row)) for row in grid.tolist())


def _matrix(buf: bytes, start: int, end: int, order: str, out: MatFile) -> None:
    pos = start
    mtype, count, dstart, pos = _tag(buf, pos, end, order)
    if mtype != 6 or count < 8:
        raise _Fail("array flags missing", start)
    flags = struct.unpack_from(order + "I", buf, dstart)[0]
    mx, complex_, logical = flags & 0xFF, bool(flags & 0x0800), bool(flags & 0x0200)
    mtype, count, dstart, pos2 = _tag(buf, pos, end, order)
    if mtype != 5:
        raise _Fail("dimensions missing", pos)
    dims = tuple(int(d) for d in _numeric(buf, mtype, dstart, count, order, pos))
    if len(dims) < 2 or any(d < 0 for d in dims):
        raise _Fail(f"bad dimensions {dims}", pos)
    pos = pos2
    mtype, count, dstart, pos2 = _tag(buf, pos, end, order)
    if mtype not in (1, 2):
        raise _Fail("array name missing", pos)
    name = bytes(buf[dstart : dstart + count]).decode("latin-1")
    pos = pos2
    if mx in _MX_NAMES or complex_ or (mx not in _MX and mx != _MX_CHAR):
        out.skipped[name] = "complex" if complex_ else _MX_NAMES.get(mx, f"class {mx}")
        return
    mtype, count, dstart, pos2 = _tag(buf, pos, end, order)
    n = int(np.prod(dims, dtype=np.int64))
    if mx == _MX_CHAR:
        out.variables[name] = _text(buf, mtype, dstart, count, order, dims, n, name, pos)
        return
    data = _numeric(buf, mtype, dstart, count, order, pos)
    if data.size != n:
        raise _Fail(f"variable {name!r}: {data.size} values for dimensions {dims}", pos)
    arr = data.astype(np.dtype(_MX[mx]).newbyteorder("="), copy=True).reshape(dims, order="F")
    out.variables[name] = arr.astype(bool) if logical else arr


def _elements(buf: bytes, pos: int, end: int, order: str, out: MatFile, depth: int) -> None:
    while pos < end:
        if end - pos < 8 and not any(buf[pos:end]):
            return  # trailing padding
        mtype, count, start, nxt = _tag(buf, pos, end, order)
        if mtype == _MI_COMPRESSED:
            if depth:
                raise _Fail("compressed element inside a compressed element", pos)
            inner = zlib.decompressobj()
            try:
                data = inner.decompress(buf[start : start + count], MAX_ELEMENT_BYTES)
            except zlib.error as exc:
                raise _Fail(f"compressed element is corrupt ({exc})", pos) from None
            if inner.unconsumed_tail:
                raise _Fail(f"compressed element inflates beyond {MAX_ELEMENT_BYTES} bytes", pos)
            try:
                _elements(data, 0, len(data), order, out, depth + 1)
            except _Fail as exc:
                raise _Fail(f"{exc} (inside the compressed element)", pos) from None
        elif mtype == _MI_MATRIX:
            _matrix(buf, start, start + count, order, out)
        else:
            raise _Fail(f"unexpected top-level element of type {mtype}", pos)
        pos = nxt


def read_matfile(path) -> MatFile:
    """Read the numeric, logical and char variables of a level-5 MAT-file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    MatFile

    Raises
    ------
    RecordingError
        The file is missing or unreadable, is not a level-5 MAT-file, or is damaged;
        the message names the file and the byte offset.
    """
    path = Path(path)
    try:
        buf = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(buf) < 128:
        raise RecordingError(f"{path}: not a MAT-file ({len(buf)} bytes; the header alone is 128)")
    header = buf[:116].rstrip(b"\x00 ").decode("latin-1")
    if header.startswith("MATLAB 7.3"):
        raise RecordingError(
            f"{path}: MATLAB 7.3 (HDF5) files are not supported; save it with save(..., '-v7') in MATLAB"
        )
    if buf[126:128] == b"IM":
        order = "<"
    elif buf[126:128] == b"MI":
        order = ">"
    else:
        raise RecordingError(
            f"{path}: not a level-5 MAT-file (no endian indicator at byte 126; a "
            "level-4 file or another format)"
        )
    out = MatFile(header=header)
    try:
        _elements(buf, 128, len(buf), order, out, 0)
    except _Fail as exc:
        raise RecordingError(f"{path}: damaged MAT-file at byte {exc.offset}: {exc}") from None
    return out
