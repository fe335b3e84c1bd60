"""Delimited text: time column to int64 ns (numeric, ISO 8601, IRIG and HH:MM:SS text)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import check_time_chunk
from ingest.readers._text_columns import ColumnSpec
from ingest.readers._text_sniff import HMS, IRIG, ISO
from ingest.record import ReaderError


def iso_fast(raw: np.ndarray) -> np.ndarray | None:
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


def text_time_to_ns(
    path: Path, spec: ColumnSpec, raw: np.ndarray, row0: int
) -> tuple[np.ndarray, Any]:
    """Parse a text time column -> (absolute-ish int64 ns, origin info)."""
    tname = spec.names[spec.time_index]
    line0 = spec.layout.skip_lines + 1 + row0
    if spec.time_kind == "iso" and not isinstance(raw, np.ndarray) and raw.null_count == 0:
        fast = iso_fast(raw)
        if fast is not None:
            return fast, "abs"
    if not isinstance(raw, np.ndarray):  # an Arrow array: slow path with row numbers
        raw = np.asarray(raw.to_pylist(), dtype=object)
    for i, v in enumerate(raw):
        if v is None or (isinstance(v, float) and math.isnan(v)) or v == "":
            raise ReaderError(path, "missing time value", channel=tname, row=line0 + i)
    if spec.time_kind == "iso":
        fast = iso_fast(raw)
        if fast is not None:
            return fast, "abs"
        try:
            vals = [str(v).replace("Z", "+00:00") for v in raw]
            dts = [datetime.fromisoformat(v) for v in vals]
        except ValueError as e:
            bad = next(i for i, v in enumerate(raw) if not ISO.match(str(v)))
            raise ReaderError(
                path, f"bad ISO time {raw[bad]!r}", channel=tname, row=line0 + bad
            ) from e
        dts = [d if d.tzinfo else d.replace(tzinfo=UTC) for d in dts]
        ns = np.array(
            [int(d.timestamp()) * 1_000_000_000 + d.microsecond * 1000 for d in dts], dtype=np.int64
        )
        return ns, "abs"
    pat = IRIG if spec.time_kind == "irig" else HMS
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
class Scan:
    """Running state of one parse: rows so far, time origin, last stamp, absolute start."""

    n_rows: int = 0
    origin: int | None = None  # first time value (ns, in the column's own reference)
    start_time: datetime | None = None
    last_t: int | None = None


Block = tuple[np.ndarray, dict[str, np.ndarray]]


def time_block(path: Path, spec: ColumnSpec, raw: np.ndarray, row0: int, scan: Scan) -> np.ndarray:
    tname = spec.names[spec.time_index]
    line0 = spec.layout.skip_lines + 1 + row0
    if spec.time_kind == "num":
        v = raw.astype(np.float64)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ReaderError(path, "missing time value", channel=tname, row=line0 + int(bad[0]))
        ns_abs = np.round(v * spec.time_ns_per_unit).astype(np.int64)
    else:
        ns_abs, kind = text_time_to_ns(path, spec, raw, row0)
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
