"""MATLAB .mat v5/v6/v7 reader (``scipy.io.loadmat``), format name ``"mat"``.

Variables become channels, or the columns of one 2-D matrix named by the profile or by a label
variable (SIDPAC ``fdata``/``varlab``); see ``ingest.readers._matlab``. Scalar numeric and text
variables go to ``metadata["scalars"]``/``metadata["strings"]``. scipy loads whole variables,
so memory grows with the file (v5 files are at most 2 GB). v7.3 files are read by ``mat73``.
Compressed (v7) data that do not decompress are an error naming the variable and the byte
offset of its element.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import ensure_file, package_version
from ingest.readers._magic import is_mat5, mat_version
from ingest.readers._matlab import LABEL_NAMES, ColumnSource, assemble_groups
from ingest.record import ReaderError, RecordData

NAME = "mat"
_NUMERIC_CLASSES = {
    "double",
    "single",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "logical",
}


def can_read(path: str | PathLike[str]) -> bool:
    """True for a Level 5 MAT-file header (MATLAB v5 to v7; not v7.3)."""
    try:
        return is_mat5(path)
    except Exception:  # noqa: BLE001 - never raises
        return False


def _strings(v: Any) -> list[str] | None:
    if isinstance(v, str):
        return [v]
    if isinstance(v, np.ndarray):
        if v.dtype.kind == "U":
            return [str(s).strip() for s in v.reshape(-1)]
        if v.dtype == object and v.size and all(isinstance(s, str) for s in v.reshape(-1)):
            return [s.strip() for s in v.reshape(-1)]
    return None


def _collect(
    d: dict[str, Any],
    prefix: str,
    vectors: dict[str, ColumnSource],
    matrices: dict[str, np.ndarray],
    labels: dict[str, list[str]],
    scalars: dict[str, Any],
    depth: int = 0,
) -> None:
    for k, v in d.items():
        if k.startswith("__"):
            continue
        name = prefix + k
        if hasattr(v, "_fieldnames") and depth < 3:  # scalar struct
            _collect(
                {f: getattr(v, f) for f in v._fieldnames},
                name + ".",
                vectors,
                matrices,
                labels,
                scalars,
                depth + 1,
            )
            continue
        s = _strings(v)
        if s is not None:
            labels[name] = s
            continue
        if isinstance(v, bool | int | float | np.number):
            scalars[name] = v.item() if isinstance(v, np.number) else v
            continue
        if isinstance(v, np.ndarray) and v.dtype.kind in "iufb":
            if v.ndim == 0:
                scalars[name] = v.item()
            elif v.ndim == 1:
                vectors[name] = ColumnSource(v, None, v.shape[0])
            elif v.ndim == 2:
                matrices[name] = v


def _elements(data: bytes, order: str) -> Iterator[tuple[int, int, int]]:
    """``(offset, type, byte count)`` of each top-level data element after the 128-byte header;
    a last element cut by the end of the data is yielded too (its end lies past the data)."""
    size = len(data)
    off = 128
    while off < size:
        tag = data[off : off + 8]
        if len(tag) < 8:
            yield off, -1, 0
            return
        mtype = int.from_bytes(tag[:4], order)
        if mtype >> 16:  # small data element: 4-byte payload inside the tag
            off += 8
            continue
        nbytes = int.from_bytes(tag[4:], order)
        yield off, mtype, nbytes
        end = off + 8 + nbytes
        if mtype != 15:  # miCOMPRESSED is not padded
            end += (-nbytes) % 8
        off = end


def _byte_order(data: bytes) -> str:
    return "little" if data[126:128] == b"IM" else "big"


def truncation_offset(path: Path) -> int | None:
    """Byte offset of a top-level data element cut by the end of file, ``None`` if complete.

    Walks the 8-byte element tags (type, byte count) after the 128-byte header; uncompressed
    elements are padded to 8 bytes.
    """
    data = path.read_bytes()
    for off, mtype, nbytes in _elements(data, _byte_order(data)):
        if mtype < 0 or off + 8 + nbytes > len(data):
            return off
    return None


def corrupt_compressed(path: Path) -> tuple[int, str | None, str] | None:
    """``(byte offset, variable name or None, zlib's reason)`` of the first compressed
    variable whose data do not decompress; ``None`` when all do."""
    data = path.read_bytes()
    order = _byte_order(data)
    for off, mtype, nbytes in _elements(data, order):
        if mtype != 15:
            continue
        payload = data[off + 8 : off + 8 + nbytes]
        try:
            zlib.decompress(payload)
        except zlib.error as e:
            return off, _matrix_name(_head(payload), order), str(e).split(": ", 1)[-1]
    return None


def _head(payload: bytes, want: int = 256) -> bytes:
    """The first ``want`` decompressed bytes, or what precedes a zlib error before them."""
    z = zlib.decompressobj()
    out = b""
    try:
        for i in range(0, len(payload), 16):  # small pieces: keep what precedes an error
            out += z.decompress(payload[i : i + 16])
            if len(out) >= want:
                break
    except zlib.error:
        pass
    return out


def _matrix_name(buf: bytes, order: str) -> str | None:
    """The array name of a decompressed miMATRIX element's start (None when cut before it)."""
    pos = 8 + 16  # miMATRIX tag, array flags sub-element
    for _ in range(2):  # dimensions, then the name
        tag = buf[pos : pos + 8]
        if len(tag) < 8:
            return None
        mtype = int.from_bytes(tag[:4], order)
        if mtype >> 16:  # small sub-element: up to 4 bytes inside the tag
            n, start, nxt = mtype >> 16, pos + 4, pos + 8
        else:
            n = int.from_bytes(tag[4:], order)
            start, nxt = pos + 8, pos + 8 + n + (-n) % 8
        if _ == 1:
            name = buf[start : start + n]
            return name.decode("ascii", "replace") if len(name) == n and n else None
        pos = nxt
    return None


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a MATLAB v5/v7 .mat file."""
    import scipy.io as sio

    p = ensure_file(path)
    version = mat_version(p)
    if version is None:
        raise ReaderError(p, "not a MAT-file (no MATLAB 5.0 header)", offset=0)
    if version == "7.3":
        raise ReaderError(p, "MATLAB v7.3 file: read it with format 'mat73'", offset=0)
    cut = truncation_offset(p)
    if cut is not None:
        raise ReaderError(
            p, "corrupt or truncated MAT-file: variable cut by the end of file", offset=cut
        )
    try:
        if header_only:
            info = sio.whosmat(str(p))
            label_vars = [
                n for n, _, c in info if n.lower() in LABEL_NAMES and c in ("char", "cell")
            ]
            d = (
                sio.loadmat(
                    str(p), variable_names=label_vars, squeeze_me=True, struct_as_record=False
                )
                if label_vars
                else {}
            )
            vectors: dict[str, ColumnSource] = {}
            matrices: dict[str, Any] = {}
            for n, shape, cls in info:
                if cls not in _NUMERIC_CLASSES or len(shape) != 2:
                    continue
                if 1 in shape and max(shape) > 1:
                    vectors[n] = ColumnSource(None, None, max(shape))
                elif min(shape) > 1:
                    matrices[n] = _Shape(shape)
            labels = {k: s for k, v in d.items() if not k.startswith("__") and (s := _strings(v))}
            scalars: dict[str, Any] = {}
        else:
            d = sio.loadmat(str(p), squeeze_me=True, struct_as_record=False)
            vectors, matrices, labels, scalars = {}, {}, {}, {}
            _collect(d, "", vectors, matrices, labels, scalars)
    except zlib.error as e:
        bad = corrupt_compressed(p)
        if bad is None:
            raise ReaderError(p, f"corrupt compressed data (zlib: {e})") from None
        off, var, reason = bad
        raise ReaderError(
            p, f"corrupt compressed data (zlib: {reason})", channel=var, offset=off
        ) from None
    except (ValueError, TypeError, OSError, EOFError, NotImplementedError) as e:
        raise ReaderError(p, f"corrupt or truncated MAT-file: {type(e).__name__}: {e}") from None
    groups, meta = assemble_groups(
        p, vectors, matrices, labels, profile=profile, header_only=header_only
    )
    if not header_only:
        groups = [g.load() for g in groups]
    meta["mat_version"] = version
    meta["scalars"] = scalars
    meta["strings"] = {k: v for k, v in labels.items() if len(v) == 1}
    return RecordData(groups, meta, None, NAME, __name__, package_version("scipy"), Path(p))


class _Shape:
    """Stand-in for a matrix in header-only mode: only its shape is known."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = tuple(shape)
