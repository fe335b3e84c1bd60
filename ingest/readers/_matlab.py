"""Turn MATLAB variables (from .mat v5 or v7.3) into rate groups; shared by both readers.

Two layouts:

* **variables as channels**: every numeric vector is a channel; vectors are grouped with the
  time vector of the same length (``time``/``t``, or ``t_<group>``/``time_<group>`` when there
  are several rates; the profile's time name wins). Fields of scalar structs are flattened to
  ``struct.field`` names.
* **matrix**: one 2-D matrix whose columns are channels, named by the profile's column list
  or by a label variable in the same file (SIDPAC: ``fdata`` with ``varlab``, labels such as
  ``"alpha (deg)"``; ``*`` markers and blanks around a label are dropped). Used when the
  profile gives columns or a label variable exists. Columns with a blank label (or a blank
  name in the profile's list: unused columns) are skipped and listed, 1-based, in
  ``metadata["skipped_columns"]``.

Arrays are given as "sources" (numpy arrays or h5py datasets, indexed ``[rows]`` or
``[rows, col]``) so that the v7.3 reader can stream slices from disk.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import (
    TIME_NAMES,
    check_time_chunk,
    check_unique,
    find_time_name,
    rate_group,
    require_time_scale,
    split_name_unit,
    time_to_ns,
)
from ingest.readers._profile import profile_columns, profile_time
from ingest.record import Chunk, RateGroup, ReaderError, SourceChannel

LABEL_NAMES = ("varlab", "labels", "varnames", "names", "channels", "chanlab")
MATRIX_NAMES = ("fdata", "data", "dat", "x")


@dataclass(frozen=True)
class ColumnSource:
    """A channel stored as ``array[:, col]`` (``col`` int) or the whole vector ``array[:]``."""

    array: Any
    col: int | None
    length: int

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` as a 1-D numpy array."""
        if self.col is None:
            return np.asarray(self.array[start:stop]).reshape(-1)
        return np.asarray(self.array[start:stop, self.col]).reshape(-1)


def label_name_unit(label: str) -> tuple[str, str | None]:
    """A column label as ``(name, unit)``: SIDPAC ``*`` markers and blanks around the name
    dropped (``"alpha (deg) *"`` -> ``("alpha", "deg")``); a blank label gives ``("", None)``."""
    name, unit = split_name_unit(label.strip().strip("*").strip())
    return name.strip("*").strip(), unit


def _time_key(name: str) -> str | None:
    """Group key for time-vector names: '' for time/t, suffix for t_<x>/time_<x>."""
    low = name.lower()
    if low in TIME_NAMES:
        return ""
    for prefix in ("time_", "t_"):
        if low.startswith(prefix) and len(low) > len(prefix):
            return name[len(prefix) :]
    return None


def _loader(
    path: Path, tsrc: ColumnSource, chans: Mapping[str, ColumnSource], tname: str, scale: float
) -> Callable[[int], Iterator[Chunk]]:
    def load(max_rows: int) -> Iterator[Chunk]:
        last: float | None = None
        for start in range(0, tsrc.length, max_rows):
            stop = min(start + max_rows, tsrc.length)
            traw = tsrc.read(start, stop).astype(np.float64)
            check_time_chunk(path, traw, last, channel=tname, row=start)
            last = float(traw[-1]) if traw.size else last
            t = time_to_ns(traw, scale)
            vals = {}
            for n, src in chans.items():
                v = src.read(start, stop)
                if v.dtype.kind == "b":
                    v = v.astype(np.uint8)
                elif v.dtype.kind not in "iuf":
                    raise ReaderError(path, f"non-numeric data (dtype {v.dtype})", channel=n)
                vals[n] = v
            yield Chunk(start, t, vals)

    return load


def assemble_groups(
    path: Path,
    vectors: Mapping[str, ColumnSource],
    matrices: Mapping[str, Any],
    labels: Mapping[str, list[str]],
    *,
    profile: Any,
    header_only: bool,
) -> tuple[list[RateGroup], dict[str, Any]]:
    """Rate groups (lazy: loaded by the caller if small) and layout metadata.

    ``vectors``: numeric vectors by name; ``matrices``: 2-D arrays (rows = samples) by name;
    ``labels``: string lists by variable name (candidate column labels).
    """
    cols = profile_columns(profile)
    tspec = profile_time(profile)
    meta: dict[str, Any] = {}
    # ---- matrix layout
    mat_name = None
    names_units: list[tuple[str, str | None]] | None = None
    if matrices:
        label_var = next((lv for lv in labels if lv.lower() in LABEL_NAMES), None)
        for cand in [*[m for m in matrices if m.lower() in MATRIX_NAMES], *matrices]:
            ncol = matrices[cand].shape[1]
            if cols is not None and len(cols) == ncol:
                mat_name = cand
                names_units = [(c.name, c.unit) for c in cols]
                meta["columns_from"] = "profile"
                break
            if label_var is not None and len(labels[label_var]) == ncol:
                mat_name = cand
                names_units = [label_name_unit(s) for s in labels[label_var]]
                meta["columns_from"] = f"label variable {label_var!r}"
                break
        if mat_name is None and cols is not None and not vectors:
            shapes = {m: a.shape for m, a in matrices.items()}
            raise ReaderError(
                path, f"profile lists {len(cols)} columns; no matrix has that many: {shapes}"
            )
    if mat_name is not None and names_units is not None:
        arr = matrices[mat_name]
        used = [(k, nm) for k, (nm, _) in enumerate(names_units) if nm]
        blank = [k + 1 for k, (nm, _) in enumerate(names_units) if not nm]
        if blank:
            meta["skipped_columns"] = blank  # 1-based: unused columns with blank labels
        names = [nm for _, nm in used]
        check_unique(path, names, f" in the columns of {mat_name!r}")
        units = dict(names_units)
        tname = find_time_name(names, tspec.name)
        if tname is None:
            raise ReaderError(path, f"no time column among the columns of {mat_name!r}")
        n = arr.shape[0]
        srcs = {nm: ColumnSource(arr, k, n) for k, nm in used}
        meta.update({"layout": "matrix", "matrix": mat_name})
        return [_group(path, "main", tname, srcs, units, tspec.format, header_only)], meta
    # ---- variables as channels
    if not vectors:
        if matrices:
            shapes = ", ".join(f"{m} ({a.shape[0]} x {a.shape[1]})" for m, a in matrices.items())
            raise ReaderError(
                path,
                f"no time vector, and no column names for the matrices {shapes}: give the "
                "profile's column list or a label variable (e.g. varlab)",
            )
        raise ReaderError(path, "no numeric vectors or matrices found")
    if tspec.name is not None:
        if tspec.name not in vectors:
            raise ReaderError(path, f"time variable {tspec.name!r} (from the profile) not found")
        time_vars = {tspec.name: ""}
    else:
        time_vars = {n: k for n in vectors if (k := _time_key(n)) is not None}
    if not time_vars:
        raise ReaderError(
            path,
            f"no time variable (expected 'time', 't' or 't_<group>'; found {len(vectors)} vectors)",
        )
    groups: list[RateGroup] = []
    assigned: set[str] = set(time_vars)
    by_len: dict[int, list[str]] = {}
    for tv in time_vars:
        by_len.setdefault(vectors[tv].length, []).append(tv)
    members: dict[str, list[str]] = {tv: [] for tv in time_vars}
    for n, src in vectors.items():
        if n in assigned:
            continue
        cands = by_len.get(src.length, [])
        if not cands:
            continue
        # prefer the time vector whose suffix matches the channel's suffix
        best = next((tv for tv in cands if time_vars[tv] and n.endswith(time_vars[tv])), cands[0])
        members[best].append(n)
        assigned.add(n)
    skipped = sorted(set(vectors) - assigned)
    if skipped:
        meta["skipped_variables"] = skipped
    units_attr = {n: None for n in vectors}
    for tv, chans in members.items():
        gname = "main" if time_vars[tv] == "" else time_vars[tv]
        srcs = {tv: vectors[tv], **{c: vectors[c] for c in chans}}
        groups.append(_group(path, gname, tv, srcs, units_attr, tspec.format, header_only))
    meta["layout"] = "variables"
    return groups, meta


def _group(
    path: Path,
    gname: str,
    tname: str,
    srcs: Mapping[str, ColumnSource],
    units: Mapping[str, str | None],
    time_format: str | None,
    header_only: bool,
) -> RateGroup:
    tunit = time_format or units.get(tname) or "s"
    scale = require_time_scale(path, tunit, channel=tname)
    chans = {n: s for n, s in srcs.items() if n != tname}
    channels = {n: SourceChannel(n, None, units.get(n)) for n in chans}
    tsrc = srcs[tname]
    return rate_group(
        path,
        gname,
        channels,
        n_rows=tsrc.length,
        metadata={"time_channel": tname, "time_unit": tunit},
        loader=_loader(path, tsrc, chans, tname, scale),
        time_channel=tname,
        header_only=header_only,
    )
