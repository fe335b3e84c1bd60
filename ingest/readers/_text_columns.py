"""Delimited text: the column spec (names, units, time column and its kind) of a layout."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ingest.readers._common import (
    check_unique,
    find_time_name,
    require_time_scale,
    split_name_unit,
)
from ingest.readers._profile import profile_columns, profile_time
from ingest.readers._text_sniff import HMS, IRIG, ISO, Layout
from ingest.record import ReaderError

TRAILING = "__trailing_delimiter__"


@dataclass
class ColumnSpec:
    names: list[str]
    units: list[str | None]
    time_index: int
    time_kind: str  # "num", "iso", "irig", "hms"
    time_ns_per_unit: float
    layout: Layout
    ignore: set[str] = field(default_factory=set)


def column_spec(path: Path, layout: Layout, profile: Any) -> ColumnSpec:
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
    if fmt in ("iso", "iso8601") or (fmt is None and ISO.match(sample_t)):
        kind, scale = "iso", 1.0
    elif fmt == "irig" or (fmt is None and IRIG.match(sample_t)):
        kind, scale = "irig", 1.0
    elif fmt == "hms" or (fmt is None and HMS.match(sample_t)):
        kind, scale = "hms", 1.0
    else:
        kind = "num"
        scale = require_time_scale(path, fmt or units[ti], channel=tname)
    return ColumnSpec(names, units, ti, kind, scale, layout, ignore)
