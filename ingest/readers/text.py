"""Delimited text (CSV / TSV / whitespace ASCII) reader, format name ``"csv"``.

Layout understood:

* optional leading comment lines (``#``, ``%``, ``//``, ``;``), kept as ``metadata["comments"]``;
* delimiter sniffed among ``,`` ``\\t`` ``;`` ``|`` and runs of blanks;
* a header row of channel names, with units either in ``name [unit]`` / ``name (unit)`` form
  or in a second *units row*; or no header at all (a bare numeric matrix) whose column list
  comes from the profile (``profile.columns``);
* a time column: the profile's ``time`` name, else a usual name (``time``, ``t``, ...);
  numeric (unit from the header, units row or profile; seconds by default), ISO 8601 text
  (absolute: sets ``start_time``), or IRIG ``DDD:HH:MM:SS.ffffff`` / ``HH:MM:SS.fff`` text;
* blank cells mean "no sample". Channels present in more than half of the rows go to the
  base group (``"main"``, every row; their blanks become NaN); sparser channels are grouped by
  their exact presence pattern, one rate group each named by its rate (``"10Hz"`` for a 10 Hz
  channel in a 100 Hz file).

Parsing uses ``pyarrow.csv`` for delimited files, slice by slice (``SLICE_BLOCKS`` blocks of
text cut at a line end, each parsed on all cores), and pandas' C parser for blank-separated
files. Files up to ``LOAD_LIMIT_BYTES`` are parsed once and kept. Larger files stream with
bounded memory and are parsed once: the groups are planned from the first ``HEAD_ROWS`` rows
(a base channel is one present in more than half of the rows from its first sample on; a
channel absent from them is a base channel too; a later dropout stays NaN in its group, and a
sparse group holds the rows where any of its channels has a sample); iterating the base group
parses the file and keeps the sparse groups' samples on the way (up to
``STASH_LIMIT_VALUES``). A sparse group read before that, or not kept, gets a parse of its own.
In a large file a bad cell or a time error past the first rows is raised while the base group
is iterated, not by :func:`read`.
"""

from __future__ import annotations

import csv as _csv
import functools
import hashlib
import itertools
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import (
    check_time_chunk,
    check_unique,
    ensure_file,
    find_time_name,
    get_field,
    package_version,
    read_head,
    require_time_scale,
    split_name_unit,
)
from ingest.readers._profile import profile_columns, profile_time
from ingest.record import Chunk, RateGroup, ReaderError, RecordData, SourceChannel

NAME = "csv"
SNIFF_BYTES = 64 * 1024
LOAD_LIMIT_BYTES = 64 * 1024 * 1024  # above this, groups are lazy (streamed on demand)
BLOCK_BYTES = 4 * 1024 * 1024  # pyarrow block (one batch of rows)
SLICE_BLOCKS = 8  # a parse slice is this many blocks of text, parsed in parallel
STASH_LIMIT_VALUES = 8_000_000  # sparse samples kept from the scan pass (16 B each with time)
HEAD_ROWS = 20_000  # large files: the rate groups are planned from the first rows
COMMENT_PREFIXES = ("#", "%", "//", ";")
DELIMITERS = (",", "\t", ";", "|", " ")
BASE_FRACTION = 0.5
TRAILING = "__trailing_delimiter__"

_NUM = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)
_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(Z|[+-]\d{2}:?\d{2})?$")
_IRIG = re.compile(r"^(\d{1,3}):(\d{1,2}):(\d{1,2}):(\d{1,2}(\.\d+)?)$")
_HMS = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2}(\.\d+)?)$")


def _is_num(s: str) -> bool:
    return bool(_NUM.match(s.strip()))


# --------------------------------------------------------------------------- sniffing


def _decode(raw: bytes) -> str | None:
    if not raw or b"\x00" in raw:
        return None
    for enc in ("utf-8-sig", "latin-1"):
        try:
            text = raw.decode(enc)
        except UnicodeDecodeError:
            # a multi-byte character cut at the end of the sniff window
            try:
                text = raw[:-3].decode(enc)
            except UnicodeDecodeError:
                continue
        bad = sum(1 for c in text if ord(c) < 32 and c not in "\t\r\n\f")
        if bad == 0:
            return text
        return None
    return None


def _split(line: str, delim: str) -> list[str]:
    if delim == " ":
        return line.split()
    return [f.strip().strip('"') for f in next(_csv.reader([line], delimiter=delim))]


@dataclass
class _Layout:
    delimiter: str
    comments: list[str]
    header: list[str] | None
    units: list[str | None]
    skip_lines: int  # lines before the first data line
    header_line: int  # 1-based line of the header row (or of the first data row)
    sample: list[list[str]]  # first data rows split
    encoding: str = "utf-8"
    meta: dict[str, Any] = field(default_factory=dict)


def _lines(text: str, complete: bool) -> list[str]:
    lines = text.splitlines()
    if not complete and lines and not text.endswith(("\n", "\r")):
        lines = lines[:-1]  # cut by the sniff window
    return lines


def _delimiters(profile: Any) -> tuple[str, ...]:
    d = get_field(profile, "delimiter")
    if d is None:
        return DELIMITERS
    d = str(d)
    named = {
        "tab": "\t",
        "\\t": "\t",
        "space": " ",
        "whitespace": " ",
        "comma": ",",
        "semicolon": ";",
    }
    d = named.get(d.lower(), d)
    return (" ",) if d.isspace() and d != "\t" else (d,)


def _sniff(
    path: Path, raw: bytes, complete: bool, delimiters: tuple[str, ...] = DELIMITERS
) -> _Layout | None:
    text = _decode(raw)
    if text is None:
        return None
    lines = _lines(text, complete)
    comments: list[str] = []
    i = 0
    while i < len(lines) and (
        not lines[i].strip() or lines[i].lstrip().startswith(COMMENT_PREFIXES)
    ):
        if lines[i].strip():
            comments.append(lines[i].strip())
        i += 1
    body = [ln for ln in lines[i : i + 60]]
    if len(body) < 1:
        return None
    best: tuple[int, str] | None = None
    for d in delimiters:
        rows = [_split(ln, d) for ln in body if ln.strip()]
        counts = [len(r) for r in rows]
        if not counts or counts[0] < 2:
            continue
        consistent = sum(1 for c in counts if c == counts[0])
        if consistent < max(1, int(0.9 * len(counts))):
            continue
        score = counts[0] * 1000 + consistent
        if best is None or score > best[0]:
            best = (score, d)
    if best is None:
        return None
    delim = best[1]
    rows = [_split(ln, delim) for ln in body]
    first = rows[0]
    header: list[str] | None
    units: list[str | None]
    if all(_is_num(f) or _ISO.match(f) or _IRIG.match(f) or _HMS.match(f) for f in first if f):
        header = None
        units = [None] * len(first)
        data_start = 0
    else:
        header = first
        units = [None] * len(first)
        data_start = 1
        if len(rows) > 1:
            r2 = rows[1]

            def nonnum(r: list[str]) -> int:
                return sum(1 for f in r if f and not _is_num(f))

            r3_nonnum = nonnum(rows[2]) if len(rows) > 2 else 0
            if len(r2) == len(first) and nonnum(r2) > r3_nonnum:
                units = [u if u else None for u in r2]
                data_start = 2
    sample = [r for r in rows[data_start:] if r]
    if not sample and header is None:
        return None
    # a plausible table: some numeric data in the first rows
    if sample:
        cells = [f for r in sample[:20] for f in r if f]
        if not cells or sum(1 for f in cells if _is_num(f)) < 0.5 * len(cells):
            return None
    return _Layout(
        delimiter=delim,
        comments=comments,
        header=header,
        units=units,
        skip_lines=i + data_start,
        header_line=i + 1,
        sample=sample,
    )


_SNIFFED: dict[tuple[Any, ...], tuple[bytes, _Layout | None]] = {}


def _sniff_file(
    path: Path, delimiters: tuple[str, ...] = DELIMITERS
) -> tuple[bytes, _Layout | None]:
    """(head bytes, layout) of a file; the last answer is kept, so that detection
    (``can_read``) and ``read`` sniff a file once. Keyed by path, size, mtime and delimiters."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino, delimiters)
    hit = _SNIFFED.get(key)
    if hit is not None:
        return hit
    raw = read_head(path, SNIFF_BYTES)
    layout = _sniff(path, raw, len(raw) < SNIFF_BYTES, delimiters) if raw else None
    _SNIFFED.clear()
    _SNIFFED[key] = (raw, layout)
    return raw, layout


def can_read(path: str | PathLike[str]) -> bool:
    """True for a delimited numeric text table (content sniffed, suffix not used)."""
    try:
        _raw, layout = _sniff_file(Path(path))
        return layout is not None and bool(layout.sample)
    except Exception:  # noqa: BLE001 - can_read never raises
        return False


# --------------------------------------------------------------------------- columns


@dataclass
class _Spec:
    names: list[str]
    units: list[str | None]
    time_index: int
    time_kind: str  # "num", "iso", "irig", "hms"
    time_ns_per_unit: float
    layout: _Layout
    ignore: set[str] = field(default_factory=set)


def _spec(path: Path, layout: _Layout, profile: Any) -> _Spec:
    cols = profile_columns(profile)
    tspec = profile_time(profile)
    ncol = len(layout.sample[0]) if layout.sample else len(layout.header or [])
    if layout.header is None:
        if cols is None:
            raise ReaderError(
                path,
                "no header row (bare numeric matrix): the profile must give the column list",
                row=layout.skip_lines + 1,
            )
        if len(cols) != ncol:
            raise ReaderError(
                path,
                f"profile lists {len(cols)} columns but the file has {ncol} "
                f"(delimiter {layout.delimiter!r})",
                row=layout.skip_lines + 1,
            )
        names = [c.name for c in cols]
        units = [c.unit for c in cols]
    else:
        names, units = [], []
        for h, u in zip(layout.header, layout.units, strict=False):
            n, bu = split_name_unit(h)
            names.append(n)
            units.append(u if u is not None else bu)
        if cols is not None:  # units from the profile where the file has none
            by_name = {c.name: c.unit for c in cols}
            units = [
                u if u is not None else by_name.get(n) for n, u in zip(names, units, strict=True)
            ]
    ignore: set[str] = set()
    if (
        names
        and not names[-1]
        and layout.header is not None
        and all(len(r) == len(names) and not r[-1] for r in layout.sample)
    ):
        names[-1] = TRAILING  # every line ends with a delimiter: an empty last column
        ignore.add(TRAILING)
    for k, n in enumerate(names):
        if not n:
            raise ReaderError(path, f"empty column name in column {k + 1}", row=layout.header_line)
    check_unique(path, names)
    tname = find_time_name(names, tspec.name)
    if tname is None:
        if tspec.name is not None:
            raise ReaderError(path, f"time column {tspec.name!r} (from the profile) not found")
        raise ReaderError(path, "no time column (expected 'time', 't', ... or a profile time name)")
    ti = names.index(tname)
    sample_t = next((r[ti] for r in layout.sample if len(r) > ti and r[ti]), "")
    fmt = (tspec.format or "").lower() or None
    if fmt in ("iso", "iso8601") or (fmt is None and _ISO.match(sample_t)):
        kind, scale = "iso", 1.0
    elif fmt == "irig" or (fmt is None and _IRIG.match(sample_t)):
        kind, scale = "irig", 1.0
    elif fmt == "hms" or (fmt is None and _HMS.match(sample_t)):
        kind, scale = "hms", 1.0
    else:
        kind = "num"
        scale = require_time_scale(path, fmt or units[ti], channel=tname)
    return _Spec(names, units, ti, kind, scale, layout, ignore)


# --------------------------------------------------------------------------- parsing


def _locate_bad_cell(path: Path, spec: _Spec) -> ReaderError:
    """Slow scan for the first malformed row or non-numeric cell (error path only)."""
    ncol = len(spec.names)
    with open(path, encoding="utf-8-sig", errors="replace", newline="") as f:
        for lineno, line in enumerate(f, start=1):
            if lineno <= spec.layout.skip_lines or not line.strip():
                continue
            fields = _split(line.rstrip("\r\n"), spec.layout.delimiter)
            if len(fields) != ncol:
                more = "wrong delimiter or truncated row" if len(fields) < ncol else "extra fields"
                return ReaderError(
                    path, f"expected {ncol} fields, found {len(fields)} ({more})", row=lineno
                )
            for k, v in enumerate(fields):
                if k == spec.time_index and spec.time_kind != "num":
                    continue
                if v and not _is_num(v):
                    return ReaderError(
                        path,
                        f"text in numeric column: {v[:40]!r}",
                        channel=spec.names[k],
                        row=lineno,
                    )
    return ReaderError(path, "could not parse the table")


def _float_values(col: Any) -> np.ndarray:
    """A float64 Arrow array as numpy with NaN for nulls (no pandas round trip)."""
    n = len(col)
    validity, data = col.buffers()[:2]
    vals = np.frombuffer(data, dtype=np.float64, count=col.offset + n)[col.offset :]
    if col.null_count == 0:
        return vals
    vals = vals.copy()
    bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")
    vals[~bits[col.offset : col.offset + n].astype(bool)] = np.nan
    return vals


def _has_line_ends(buf: bytearray, end: int, n: int) -> bool:
    """True when ``buf[:end]`` holds at least ``n`` line ends (LF, or CR in CR-only files)."""
    for sep in (b"\n", b"\r"):
        pos, found = -1, 0
        while found < n:
            pos = buf.find(sep, pos + 1, end)
            if pos < 0:
                break
            found += 1
        if found >= n:
            return True
    return False


def _slices(path: Path, size: int, skip_lines: int) -> Iterator[memoryview]:
    """The file's bytes in slices of about ``size`` bytes, each ending at a line end; the first
    slice holds at least ``skip_lines + 1`` line ends (the lines pyarrow skips, then data)."""
    with open(path, "rb", buffering=0) as fh:
        rest = b""
        need = skip_lines + 1
        total = os.fstat(fh.fileno()).st_size
        while True:
            # no bigger than what is left (zero-filling 32 MB costs ~30 ms for a small file)
            buf = bytearray(len(rest) + max(1, min(size, total - fh.tell() + 1)))
            buf[: len(rest)] = rest
            end = len(rest)
            while end < len(buf):  # a raw read may return less than asked
                n = fh.readinto(memoryview(buf)[end:])
                if not n:
                    break
                end += n
            if end == len(rest):  # end of file
                if end:
                    yield memoryview(buf)[:end]
                return
            view = memoryview(buf)[:end]
            cut = max(buf.rfind(b"\n", 0, end), buf.rfind(b"\r", 0, end))
            if cut < 0 or (need and not _has_line_ends(buf, end, need)):
                rest = bytes(view)  # a line (or the header) longer than a slice: read on
                continue
            need = 0
            yield view[: cut + 1]
            rest = bytes(view[cut + 1 :])


def _iter_raw(
    path: Path,
    spec: _Spec,
    block_bytes: int,
    columns: list[str] | None = None,
) -> Iterator[tuple[int, dict[str, Any]]]:
    """Yield (start_row, {column: array}) blocks; time column raw (float64 or str).

    ``columns``: convert only these (and the time column); every column when None.
    """
    import pyarrow as pa

    names = spec.names
    tname = names[spec.time_index]
    start = 0
    if spec.layout.delimiter == " ":
        import pandas as pd

        dtypes: dict[str, Any] = {n: np.float64 for n in names}
        if spec.time_kind != "num":
            dtypes[tname] = str
        try:
            reader = pd.read_csv(
                path,
                sep=r"\s+",
                header=None,
                names=names,
                skiprows=spec.layout.skip_lines,
                dtype=dtypes,
                chunksize=max(1000, block_bytes // (16 * len(names))),
                engine="c",
            )
            for df in reader:
                out = {n: df[n].to_numpy() for n in names}
                yield start, out
                start += len(df)
        except (ValueError, pd.errors.ParserError):
            raise _locate_bad_cell(path, spec) from None
        return

    import pyarrow.csv as pcsv

    def convert_options(cols: list[str] | None) -> tuple[list[str], Any]:
        wanted = set(cols) if cols is not None else set(names)
        include = [n for n in names if n == tname or n in wanted]
        types = {n: pa.float64() for n in include}
        if spec.time_kind != "num":
            types[tname] = pa.string()
        opts = pcsv.ConvertOptions(
            column_types=types,
            include_columns=include,
            null_values=["", "NA", "NaN", "nan", "null", "NULL", "-"],
            strings_can_be_null=True,
        )
        return include, opts

    parse_opts = pcsv.ParseOptions(delimiter=spec.layout.delimiter)
    include, conv_opts = convert_options(columns)
    skip = spec.layout.skip_lines
    try:
        for view in _slices(path, block_bytes * SLICE_BLOCKS, skip):
            read_opts = pcsv.ReadOptions(
                skip_rows=skip,
                column_names=names,
                block_size=block_bytes,
                encoding="utf8",
                use_threads=True,
            )
            skip = 0
            table = pcsv.read_csv(
                pa.py_buffer(view),
                read_options=read_opts,
                parse_options=parse_opts,
                convert_options=conv_opts,
            )
            for batch in table.to_batches():
                out = {}
                for n, col in zip(include, batch.columns, strict=True):
                    if n == tname and spec.time_kind != "num":
                        out[n] = col  # text time stays an Arrow array (parsed vectorised)
                    else:
                        out[n] = _float_values(col)
                yield start, out
                start += batch.num_rows
    except pa.ArrowInvalid:
        raise _locate_bad_cell(path, spec) from None


def _iso_fast(raw: np.ndarray) -> np.ndarray | None:
    """ISO 8601 text -> int64 ns (UTC) with pyarrow; None when the column needs the slow path."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if len(raw) == 0:
        return None
    first = str(raw[0])
    zoned = first.endswith("Z") or bool(re.search(r"[+-]\d{2}:?\d{2}$", first))
    try:
        arr = raw if isinstance(raw, pa.Array) else pa.array(list(raw), type=pa.string())
        ts = pc.cast(arr, pa.timestamp("ns", tz="UTC") if zoned else pa.timestamp("ns"))
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        return None
    if ts.null_count:
        return None
    ns = ts.cast(pa.int64())
    return np.frombuffer(ns.buffers()[1], dtype=np.int64, count=ns.offset + len(ns))[ns.offset :]


def _text_time_to_ns(path: Path, spec: _Spec, raw: np.ndarray, row0: int) -> tuple[np.ndarray, Any]:
    """Parse a text time column -> (absolute-ish int64 ns, origin info)."""
    tname = spec.names[spec.time_index]
    line0 = spec.layout.skip_lines + 1 + row0
    if spec.time_kind == "iso" and not isinstance(raw, np.ndarray) and raw.null_count == 0:
        fast = _iso_fast(raw)
        if fast is not None:
            return fast, "abs"
    if not isinstance(raw, np.ndarray):  # an Arrow array: slow path with row numbers
        raw = np.asarray(raw.to_pylist(), dtype=object)
    for i, v in enumerate(raw):
        if v is None or (isinstance(v, float) and math.isnan(v)) or v == "":
            raise ReaderError(path, "missing time value", channel=tname, row=line0 + i)
    if spec.time_kind == "iso":
        fast = _iso_fast(raw)
        if fast is not None:
            return fast, "abs"
        try:
            vals = [str(v).replace("Z", "+00:00") for v in raw]
            dts = [datetime.fromisoformat(v) for v in vals]
        except ValueError as e:
            bad = next(i for i, v in enumerate(raw) if not _ISO.match(str(v)))
            raise ReaderError(
                path, f"bad ISO time {raw[bad]!r}", channel=tname, row=line0 + bad
            ) from e
        dts = [d if d.tzinfo else d.replace(tzinfo=UTC) for d in dts]
        ns = np.array(
            [int(d.timestamp()) * 1_000_000_000 + d.microsecond * 1000 for d in dts], dtype=np.int64
        )
        return ns, "abs"
    pat = _IRIG if spec.time_kind == "irig" else _HMS
    out = np.empty(len(raw), dtype=np.int64)
    for i, v in enumerate(raw):
        m = pat.match(str(v).strip())
        if not m:
            raise ReaderError(
                path, f"bad {spec.time_kind} time {v!r}", channel=tname, row=line0 + i
            )
        g = m.groups()
        if spec.time_kind == "irig":
            d, h, mi, s = int(g[0]), int(g[1]), int(g[2]), float(g[3])
        else:
            d, h, mi, s = 0, int(g[0]), int(g[1]), float(g[2])
        out[i] = (((d * 24 + h) * 60 + mi) * 60) * 1_000_000_000 + round(s * 1e9)
    return out, "rel"


@dataclass
class _Scan:
    """Running state of one parse: rows so far, time origin, last stamp, absolute start."""

    n_rows: int = 0
    origin: int | None = None  # first time value (ns, in the column's own reference)
    start_time: datetime | None = None
    last_t: int | None = None


Block = tuple[np.ndarray, dict[str, np.ndarray]]


def _time_block(path: Path, spec: _Spec, raw: np.ndarray, row0: int, scan: _Scan) -> np.ndarray:
    tname = spec.names[spec.time_index]
    line0 = spec.layout.skip_lines + 1 + row0
    if spec.time_kind == "num":
        v = raw.astype(np.float64)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ReaderError(path, "missing time value", channel=tname, row=line0 + int(bad[0]))
        ns_abs = np.round(v * spec.time_ns_per_unit).astype(np.int64)
    else:
        ns_abs, kind = _text_time_to_ns(path, spec, raw, row0)
        if kind == "abs" and scan.start_time is None and ns_abs.size:
            first = int(ns_abs[0])
            scan.start_time = datetime.fromtimestamp(first // 1_000_000_000, tz=UTC).replace(
                microsecond=(first % 1_000_000_000) // 1000
            )
    if scan.origin is None and ns_abs.size:
        # numeric time keeps the file's own zero; text time counts from the first stamp
        scan.origin = 0 if spec.time_kind == "num" else int(ns_abs[0])
    t = ns_abs - np.int64(scan.origin or 0)
    if t.size:
        check_time_chunk(path, t, scan.last_t, channel=tname, row=line0)
        scan.last_t = int(t[-1])
    return t


def _timed_blocks(path: Path, spec: _Spec, columns: list[str], scan: _Scan) -> Iterator[Block]:
    """One parse: (time [int64 ns, checked], {column: float64 values}) blocks of ``columns``."""
    tname = spec.names[spec.time_index]
    for row0, raw in _iter_raw(path, spec, BLOCK_BYTES, columns=columns):
        t = _time_block(path, spec, raw[tname], row0, scan)
        scan.n_rows += int(t.shape[0])
        yield t, {c: raw[c] for c in columns}


def _present(values: dict[str, np.ndarray], cols: list[str]) -> np.ndarray:
    """Rows where any of ``cols`` has a sample."""
    mask = ~np.isnan(values[cols[0]])
    for c in cols[1:]:
        mask |= ~np.isnan(values[c])
    return mask


def _plan(
    t: np.ndarray, values: dict[str, np.ndarray], chans: list[str], *, head: bool
) -> list[tuple[str, list[str], bool]]:
    """[(group name, channels, is_base)] from presence patterns.

    Base channels are present in more than half of the rows (``head``: of the rows from their
    first sample on; a channel absent from the head, or first seen too late in it to judge, is
    a base channel too); the others are grouped by their exact presence pattern, one group each.
    """
    n = int(t.shape[0])
    min_span = max(1, n // 20)
    base: list[str] = []
    unknown: list[str] = []
    sparse: dict[bytes, list[str]] = {}
    count: dict[str, int] = {}
    first: dict[str, np.ndarray] = {}
    for c in chans:
        mask = ~np.isnan(values[c])
        k = int(np.count_nonzero(mask))
        start = int(np.argmax(mask)) if head and k else 0
        if k == 0 or (head and n - start < min_span):
            unknown.append(c)
            continue
        if k > BASE_FRACTION * (n - start):
            base.append(c)
            continue
        key = hashlib.blake2b(np.packbits(mask).tobytes(), digest_size=16).digest()
        sparse.setdefault(key, []).append(c)
        count[c] = k
        first[c] = t[mask][:2]
    plan: list[tuple[str, list[str], bool]] = [("main", base + unknown, True)]
    # sparse groups named by their rate ("10Hz"), fastest first; "10Hz_2" for a second group
    # at the same rate (another phase)
    used: set[str] = {"main"}
    for k, cols in enumerate(sorted(sparse.values(), key=lambda cs: -count[cs[0]])):
        ft = first[cols[0]]
        name = f"sparse{k + 1}"
        if ft.shape[0] == 2 and ft[1] > ft[0]:
            name = f"{float(f'{1e9 / (ft[1] - ft[0]):.4g}'):g}Hz"
        stem, j = name, 2
        while name in used:
            name, j = f"{stem}_{j}", j + 1
        used.add(name)
        plan.append((name, cols, False))
    return plan


def _group_chunks(
    blocks: Iterator[Block], cols: list[str], is_base: bool, max_rows: int
) -> Iterator[Chunk]:
    """Chunks of at most ``max_rows`` rows of one group (a sparse group: the rows where any of
    its channels has a sample) from parse blocks."""
    pending_t: list[np.ndarray] = []
    pending_v: dict[str, list[np.ndarray]] = {c: [] for c in cols}
    n_pending = 0
    row = 0

    def flush() -> Chunk:
        nonlocal pending_t, pending_v, n_pending, row
        t = np.concatenate(pending_t)
        vals = {c: np.concatenate(pending_v[c]) for c in cols}
        ch = Chunk(row, t, vals)
        row += t.shape[0]
        pending_t, pending_v, n_pending = [], {c: [] for c in cols}, 0
        return ch

    for t, vals in blocks:
        sel = slice(None) if is_base or not cols else _present(vals, cols)
        tt = t[sel]
        pending_t.append(tt)
        for c in cols:
            pending_v[c].append(vals[c][sel])
        n_pending += tt.shape[0]
        while n_pending >= max_rows:
            ch = flush()
            # split an oversize chunk
            if ch.n_rows > max_rows:
                head = Chunk(
                    ch.start_row,
                    ch.time[:max_rows],
                    {c: v[:max_rows] for c, v in ch.values.items()},
                )
                rest_t = ch.time[max_rows:]
                pending_t = [rest_t]
                pending_v = {c: [v[max_rows:]] for c, v in ch.values.items()}
                n_pending = rest_t.shape[0]
                row = ch.start_row + max_rows
                yield head
            else:
                yield ch
    if n_pending:
        yield flush()


def _concat(blocks: list[Block], cols: list[str]) -> Block:
    t = np.concatenate([b[0] for b in blocks])
    return t, {c: np.concatenate([b[1][c] for b in blocks]) for c in cols}


class _OnePass:
    """The parse of a large file, shared by its groups.

    The groups are planned from the first ``HEAD_ROWS`` rows. Iterating the base group parses
    the file once and keeps the sparse groups' samples on the way (up to
    ``STASH_LIMIT_VALUES``). A sparse group asked for first (the pipeline streams a group that
    feeds the others' derived channels first) makes that one parse happen then, with the base
    group's values spilled to an anonymous temporary file (``TMPDIR``; read back once, instead
    of parsing the text again). A group iterated again, or with the spill not possible (no
    space), gets a parse of its own.
    """

    def __init__(self, path: Path, spec: _Spec, chans: list[str]) -> None:
        self.path, self.spec, self.chans = path, spec, chans
        self.scan = _Scan()
        self._live: Iterator[Block] | None = _timed_blocks(path, spec, chans, self.scan)
        self._head: list[Block] = []
        for blk in self._live:
            self._head.append(blk)
            if self.scan.n_rows >= HEAD_ROWS:
                break
        if self.scan.n_rows == 0:
            raise ReaderError(path, "no data rows", row=spec.layout.skip_lines + 1)
        t, values = _concat(self._head, chans)
        cut = min(HEAD_ROWS, t.shape[0])
        self.plan = _plan(t[:cut], {c: v[:cut] for c, v in values.items()}, chans, head=True)
        self.base = self.plan[0][1]
        self.sparse = [(g, cols) for g, cols, is_base in self.plan if not is_base]
        self.kept: dict[str, Block] | None = None  # sparse groups, once the file was read
        self._spill: tuple[Any, list[int]] | None = None  # base values of that parse

    def _take_live(self) -> Iterator[Block]:
        assert self._live is not None
        blocks = itertools.chain(self._head, self._live)
        self._live, self._head = None, []
        return blocks

    def base_chunks(self, max_rows: int) -> Iterator[Chunk]:
        if self._spill is not None:  # the parse is done (sparse samples kept or not)
            spill, self._spill = self._spill, None
            yield from _group_chunks(self._spilled(*spill), self.base, True, max_rows)
            return
        blocks: Iterator[Block]
        if self._live is not None:
            blocks = self._take_live()
        else:
            cols = self.base if self.kept is not None else self.chans
            blocks = _timed_blocks(self.path, self.spec, cols, _Scan())
        if self.kept is None and self.sparse:
            blocks = self._keeping_sparse(blocks)
        yield from _group_chunks(blocks, self.base, True, max_rows)

    def _keeping_sparse(self, blocks: Iterator[Block]) -> Iterator[Block]:
        kept: dict[str, list[Block]] | None = {g: [] for g, _ in self.sparse}
        n_values = 0
        for t, vals in blocks:
            if kept is not None:
                for g, cols in self.sparse:
                    m = _present(vals, cols)
                    k = int(np.count_nonzero(m))
                    if k:
                        kept[g].append((t[m], {c: vals[c][m] for c in cols}))
                        n_values += k * (len(cols) + 2)
                if n_values > STASH_LIMIT_VALUES:
                    kept = None  # too many: the sparse groups get a parse of their own
            yield t, vals
        if kept is not None:  # read to the end
            self.kept = {
                g: _concat(kept[g], cols) if kept[g] else (np.empty(0, np.int64), {})
                for g, cols in self.sparse
            }

    def _parse_spilling_base(self) -> None:
        """The one parse, asked for by a sparse group: sparse samples kept, base values
        written to a temporary file (time, then each base column, per parse block)."""
        import tempfile

        spill = tempfile.TemporaryFile(prefix="ftdb-text-")  # noqa: SIM115 - _spilled closes it
        sizes: list[int] = []
        try:
            for t, vals in self._keeping_sparse(self._take_live()):
                spill.write(np.ascontiguousarray(t, dtype=np.int64).data)
                for c in self.base:
                    spill.write(np.ascontiguousarray(vals[c], dtype=np.float64).data)
                sizes.append(int(t.shape[0]))
        except OSError:  # no space for the spill: the groups parse on their own
            spill.close()
            self.kept = None
            return
        except BaseException:
            spill.close()
            raise
        self._spill = (spill, sizes)

    def _spilled(self, spill: Any, sizes: list[int]) -> Iterator[Block]:
        k = len(self.base) + 1
        try:
            spill.seek(0)
            for n in sizes:
                buf = bytearray(8 * k * n)
                view, got = memoryview(buf), 0
                while got < len(buf):
                    r = spill.readinto(view[got:])
                    if not r:
                        raise OSError("temporary spill file shorter than written")
                    got += r
                arr = np.frombuffer(buf, dtype=np.float64).reshape(k, n)
                yield arr[0].view(np.int64), dict(zip(self.base, arr[1:], strict=True))
        finally:
            spill.close()

    def sparse_chunks(self, group: str, cols: list[str], max_rows: int) -> Iterator[Chunk]:
        if self.kept is None and self._live is not None:
            self._parse_spilling_base()
        if self.kept is None:
            blocks = _timed_blocks(self.path, self.spec, cols, _Scan())
            yield from _group_chunks(blocks, cols, False, max_rows)
            return
        t, vals = self.kept[group]
        for start in range(0, int(t.shape[0]), max_rows):
            stop = start + max_rows
            yield Chunk(start, t[start:stop], {c: vals[c][start:stop] for c in cols})


def _rows_estimate(raw: bytes, size: int) -> int:
    """Rows of a file of ``size`` bytes from its first bytes (for progress only)."""
    lines = max(raw.count(b"\n"), raw.count(b"\r"), 1)
    return int(size * lines / max(len(raw), 1))


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a delimited text file; see the module docstring for the layouts understood."""
    p = ensure_file(path)
    raw, layout = _sniff_file(p, _delimiters(profile))
    if layout is None:
        text = _decode(raw)
        if text is None:
            raise ReaderError(p, "not a text table (binary content)", offset=0)
        wanted = _delimiters(profile)
        if wanted != DELIMITERS:
            other = _sniff(p, raw, len(raw) < SNIFF_BYTES)
            if other is not None and (other.delimiter,) != wanted:
                raise ReaderError(
                    p,
                    f"wrong delimiter: the profile says {wanted[0]!r} but the file is "
                    f"separated by {other.delimiter!r}",
                    row=1,
                )
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if lines and all(len(_split(ln, d)) < 2 for ln in lines[:5] for d in DELIMITERS):
            raise ReaderError(p, "only one column found: delimiter not recognised", row=1)
        raise ReaderError(p, "not a numeric table (inconsistent rows or no numeric data)", row=1)
    spec = _spec(p, layout, profile)
    tname = spec.names[spec.time_index]
    chans = [n for n in spec.names if n != tname and n not in spec.ignore]
    units = dict(zip(spec.names, spec.units, strict=True))
    metadata: dict[str, Any] = {
        "delimiter": layout.delimiter,
        "comments": layout.comments,
        "time_channel": tname,
        "time_unit": units[tname],
        "header_lines": layout.skip_lines,
    }
    version = package_version("pyarrow")
    groups: list[RateGroup] = []
    size = p.stat().st_size
    if header_only:
        channels = {n: SourceChannel(n, None, units[n]) for n in chans}
        groups.append(RateGroup("main", channels, metadata={"time_channel": tname}))
        scan = _Scan()
    elif size <= LOAD_LIMIT_BYTES:
        scan = _Scan()
        blocks = list(_timed_blocks(p, spec, chans, scan))
        if scan.n_rows == 0:
            raise ReaderError(p, "no data rows", row=spec.layout.skip_lines + 1)
        t, values = _concat(blocks, chans)
        del blocks
        for gname, cols, is_base in _plan(t, values, chans, head=False):
            if not cols:  # e.g. no channel fills more than half of the rows: no base group
                continue
            sel = slice(None) if is_base else _present(values, cols)
            channels = {c: SourceChannel(c, values[c][sel], units[c]) for c in cols}
            meta = {"time_channel": tname, "rows_in_file": scan.n_rows}
            groups.append(RateGroup(gname, channels, time=t[sel], metadata=meta))
    else:
        one = _OnePass(p, spec, chans)
        scan = one.scan
        for gname, cols, is_base in one.plan:
            if not cols:
                continue
            channels = {c: SourceChannel(c, None, units[c]) for c in cols}
            if is_base:
                meta = {"time_channel": tname, "rows_estimate": _rows_estimate(raw, size)}
                groups.append(RateGroup(gname, channels, metadata=meta, loader=one.base_chunks))
            else:
                loader = functools.partial(one.sparse_chunks, gname, cols)
                meta = {"time_channel": tname}
                groups.append(RateGroup(gname, channels, metadata=meta, loader=loader))
    if scan.start_time is not None:
        metadata["time_origin"] = "absolute (ISO 8601)"
    elif spec.time_kind != "num" and scan.origin is not None:
        metadata["time_origin"] = f"first time stamp {scan.origin} ns ({spec.time_kind})"
    return RecordData(
        groups=groups,
        metadata=metadata,
        start_time=scan.start_time,
        format=NAME,
        reader=__name__,
        reader_version=version,
        path=p,
    )
