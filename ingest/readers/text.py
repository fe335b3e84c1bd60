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

Modules: ``_text_sniff`` (decoding, delimiter, header and units row), ``_text_columns``
(names, units, time column), ``_text_parse`` (the parse in blocks of rows), ``_text_time``
(time column to ns), ``_text_groups`` (rate-group planning, a group's chunks) and
``_text_stream`` (the large-file path); this module holds the size limits and the reader.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any

from ingest.readers._common import ensure_file, package_version
from ingest.readers._text_columns import TRAILING as TRAILING
from ingest.readers._text_columns import ColumnSpec, column_spec
from ingest.readers._text_groups import BASE_FRACTION as BASE_FRACTION
from ingest.readers._text_groups import concat_blocks, plan_groups, present_rows
from ingest.readers._text_parse import iter_raw as _iter_raw
from ingest.readers._text_sniff import COMMENT_PREFIXES as COMMENT_PREFIXES
from ingest.readers._text_sniff import (
    DELIMITERS,
    SNIFF_BYTES,
    decode,
    profile_delimiters,
    sniff,
    sniff_file,
    split_fields,
)
from ingest.readers._text_stream import OnePass
from ingest.readers._text_time import Block, Scan, time_block
from ingest.record import RateGroup, ReaderError, RecordData, SourceChannel

NAME = "csv"
LOAD_LIMIT_BYTES = 64 * 1024 * 1024  # above this, groups are lazy (streamed on demand)
BLOCK_BYTES = 4 * 1024 * 1024  # pyarrow block (one batch of rows)
SLICE_BLOCKS = 8  # a parse slice is this many blocks of text, parsed in parallel
STASH_LIMIT_VALUES = 8_000_000  # sparse samples kept from the scan pass (16 B each with time)
HEAD_ROWS = 20_000  # large files: the rate groups are planned from the first rows


def can_read(path: str | PathLike[str]) -> bool:
    """True for a delimited numeric text table (content sniffed, suffix not used)."""
    try:
        _raw, layout = sniff_file(Path(path))
        return layout is not None and bool(layout.sample)
    except Exception:  # noqa: BLE001 - can_read never raises
        return False


def _timed_blocks(path: Path, spec: ColumnSpec, columns: list[str], scan: Scan) -> Iterator[Block]:
    """One parse: (time [int64 ns, checked], {column: float64 values}) blocks of ``columns``."""
    tname = spec.names[spec.time_index]
    for row0, raw in _iter_raw(path, spec, BLOCK_BYTES, SLICE_BLOCKS, columns=columns):
        t = time_block(path, spec, raw[tname], row0, scan)
        scan.n_rows += int(t.shape[0])
        yield t, {c: raw[c] for c in columns}


def _rows_estimate(raw: bytes, size: int) -> int:
    """Rows of a file of ``size`` bytes from its first bytes (for progress only)."""
    lines = max(raw.count(b"\n"), raw.count(b"\r"), 1)
    return int(size * lines / max(len(raw), 1))


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a delimited text file; see the module docstring for the layouts understood."""
    p = ensure_file(path)
    raw, layout = sniff_file(p, profile_delimiters(profile))
    if layout is None:
        text = decode(raw)
        if text is None:
            raise ReaderError(p, "not a text table (binary content)", offset=0)
        wanted = profile_delimiters(profile)
        if wanted != DELIMITERS:
            other = sniff(p, raw, len(raw) < SNIFF_BYTES)
            if other is not None and (other.delimiter,) != wanted:
                raise ReaderError(
                    p,
                    f"wrong delimiter: the profile says {wanted[0]!r} but the file is "
                    f"separated by {other.delimiter!r}",
                    row=1,
                )
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if lines and all(len(split_fields(ln, d)) < 2 for ln in lines[:5] for d in DELIMITERS):
            raise ReaderError(p, "only one column found: delimiter not recognised", row=1)
        raise ReaderError(p, "not a numeric table (inconsistent rows or no numeric data)", row=1)
    spec = column_spec(p, layout, profile)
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
        scan = Scan()
    elif size <= LOAD_LIMIT_BYTES:
        scan = Scan()
        blocks = list(_timed_blocks(p, spec, chans, scan))
        if scan.n_rows == 0:
            raise ReaderError(p, "no data rows", row=spec.layout.skip_lines + 1)
        t, values = concat_blocks(blocks, chans)
        del blocks
        for gname, cols, is_base in plan_groups(t, values, chans, head=False):
            if not cols:  # e.g. no channel fills more than half of the rows: no base group
                continue
            sel = slice(None) if is_base else present_rows(values, cols)
            channels = {c: SourceChannel(c, values[c][sel], units[c]) for c in cols}
            meta = {"time_channel": tname, "rows_in_file": scan.n_rows}
            groups.append(RateGroup(gname, channels, time=t[sel], metadata=meta))
    else:
        parse = functools.partial(_timed_blocks, p, spec)
        one = OnePass(p, spec, chans, parse, head_rows=HEAD_ROWS, stash_limit=STASH_LIMIT_VALUES)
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
