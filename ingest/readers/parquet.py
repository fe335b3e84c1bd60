"""Apache Parquet reader (pyarrow), format name ``"parquet"``.

One Parquet file is one rate group (``"main"``). The time column is the profile's time name or
a usual name (``time``, ``t``, ``timestamp``): int64 nanoseconds (Arrow ``timestamp`` types
set ``start_time``), or float seconds (or the unit in the field metadata / profile). Every
other numeric column is a channel; its unit comes from field metadata ``unit`` (ftdb's store
convention) or ``units``; ``description``/``source_name`` metadata are kept. Row groups are
streamed (``iter_batches``), so large files stay within bounded memory.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import (
    arrow_values,
    check_time_chunk,
    check_unique,
    ensure_file,
    find_time_name,
    package_version,
    read_head,
    require_time_scale,
)
from ingest.readers._profile import profile_time
from ingest.record import Chunk, RateGroup, ReaderError, RecordData, SourceChannel

NAME = "parquet"
LOAD_LIMIT_VALUES = 50_000_000  # above this many values the group stays lazy (streamed)


def can_read(path: str | PathLike[str]) -> bool:
    """True when the file starts and ends with ``PAR1``."""
    try:
        if read_head(path, 4) != b"PAR1":
            return False
        with open(path, "rb") as f:
            f.seek(-4, 2)
            return f.read(4) == b"PAR1"
    except (OSError, ValueError):
        return False


def _meta(field: Any) -> dict[str, str]:
    md = field.metadata or {}
    return {k.decode("utf-8", "replace"): v.decode("utf-8", "replace") for k, v in md.items()}


def _corrupt(p: Path, e: Exception, channel: str | None, row: int) -> ReaderError:
    """One line for a data page pyarrow cannot decode (its messages span lines)."""
    text = " ".join(str(e).split())[:200]
    return ReaderError(p, f"corrupt Parquet data ({text})", channel=channel, row=row)


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a Parquet file as one rate group."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = ensure_file(path)
    if read_head(p, 4) != b"PAR1":
        raise ReaderError(p, "not a Parquet file (no PAR1 magic at the start)", offset=0)
    if not can_read(p):
        size = p.stat().st_size
        raise ReaderError(
            p, "truncated or corrupt Parquet file (no PAR1 footer magic at the end)", offset=size
        )
    try:
        pf = pq.ParquetFile(p)
    except (pa.ArrowException, OSError) as e:
        raise ReaderError(p, f"corrupt Parquet file: {' '.join(str(e).split())[:200]}") from None
    schema = pf.schema_arrow
    names = list(schema.names)
    check_unique(p, names)
    tspec = profile_time(profile)
    tname = find_time_name(names, tspec.name)
    if tname is None:
        raise ReaderError(p, "no time column (expected 'time', 't', 'timestamp' or a profile name)")
    tfield = schema.field(tname)
    tmeta = _meta(tfield)
    ttype = tfield.type
    if pa.types.is_timestamp(ttype):
        tkind, scale = "timestamp", 1.0
    elif pa.types.is_integer(ttype) or pa.types.is_floating(ttype):
        default = "ns" if pa.types.is_integer(ttype) else "s"
        unit = tspec.format or tmeta.get("unit") or tmeta.get("units") or default
        tkind, scale = "num", require_time_scale(p, unit, channel=tname)
    else:
        raise ReaderError(p, f"time column has type {ttype}, expected numeric", channel=tname)

    channels: dict[str, SourceChannel] = {}
    skipped: list[str] = []
    for f in schema:
        if f.name == tname:
            continue
        if not (
            pa.types.is_integer(f.type)
            or pa.types.is_floating(f.type)
            or pa.types.is_boolean(f.type)
        ):
            skipped.append(f.name)
            continue
        md = _meta(f)
        channels[f.name] = SourceChannel(
            f.name,
            None,
            md.get("unit") or md.get("units") or None,
            md.get("description"),
            {k: v for k, v in md.items() if k not in ("unit", "units", "description")},
        )
    file_md = {
        k.decode("utf-8", "replace"): v.decode("utf-8", "replace")
        for k, v in (schema.metadata or {}).items()
        if k != b"ARROW:schema"
    }
    metadata: dict[str, Any] = {"schema_metadata": file_md, "time_channel": tname}
    if skipped:
        metadata["skipped_columns"] = skipped
    version = package_version("pyarrow")
    n_rows = pf.metadata.num_rows
    if header_only:
        return RecordData(
            [RateGroup("main", channels, n_rows=n_rows, metadata={"time_channel": tname})],
            metadata,
            None,
            NAME,
            __name__,
            version,
            p,
        )
    if n_rows == 0:
        raise ReaderError(p, "no data rows")
    cols = [tname, *channels]
    try:
        first = pf.read_row_group(0, columns=[tname]).column(0)
    except (pa.ArrowException, OSError) as e:
        raise _corrupt(p, e, tname, 0) from None
    if first.null_count and first[0].as_py() is None:
        raise ReaderError(p, "missing time value", channel=tname, row=0)
    t0_raw: Any = 0  # numeric time: kept relative to the file's own zero
    start_time = None
    if tkind == "timestamp":
        arr = first.cast(pa.timestamp("ns", tz=ttype.tz))
        t0_ns = int(arr[0].value)
        start_time = datetime.fromtimestamp(t0_ns // 1_000_000_000, tz=UTC).replace(
            microsecond=(t0_ns % 1_000_000_000) // 1000
        )
        t0_raw = t0_ns

    def chunks(max_rows: int) -> Iterator[Chunk]:
        row = 0
        last: int | None = None
        batches = pf.iter_batches(batch_size=max_rows, columns=cols)
        while True:
            try:
                batch = next(batches)
            except StopIteration:
                return
            except (pa.ArrowException, OSError) as e:
                raise _corrupt(p, e, None, row) from None
            tcol = batch.column(0)
            if tcol.null_count:
                i = int(np.flatnonzero(np.isnan(arrow_values(tcol)))[0])
                raise ReaderError(p, "missing time value", channel=tname, row=row + i)
            if tkind == "timestamp":
                raw = arrow_values(tcol.cast(pa.timestamp("ns", tz=ttype.tz)).cast(pa.int64()))
                t = raw - np.int64(t0_raw)
            else:
                raw = arrow_values(tcol)
                if raw.dtype.kind in "iu" and scale == 1.0:
                    t = raw.astype(np.int64) - np.int64(t0_raw)
                else:
                    t = np.round((raw.astype(np.float64) - float(t0_raw)) * scale).astype(np.int64)
            check_time_chunk(p, t, last, channel=tname, row=row)
            if t.size:
                last = int(t[-1])
            vals = {}
            for name, col in zip(cols[1:], batch.columns[1:], strict=True):
                vals[name] = arrow_values(col)  # nulls -> NaN, booleans -> uint8
            yield Chunk(row, t, vals)
            row += t.shape[0]

    meta = {"time_channel": tname}
    if n_rows * (len(channels) + 1) <= LOAD_LIMIT_VALUES:
        group = RateGroup("main", channels, n_rows=n_rows, metadata=meta, loader=chunks).load()
    else:
        group = RateGroup("main", channels, n_rows=n_rows, metadata=meta, loader=chunks)
    return RecordData([group], metadata, start_time, NAME, __name__, version, p)
