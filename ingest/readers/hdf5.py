"""Generic HDF5 reader (h5py), format name ``"hdf5"``.

Two layouts, found anywhere in the file:

* **dataset per channel**: an HDF5 group holding a 1-D time dataset (``time``, ``t``, ... or
  the profile's time name) and sibling 1-D numeric datasets of the same length. Each such
  group is one rate group (named by its HDF5 path, ``"main"`` for the root). Units come from
  the dataset attributes ``unit``/``units``/``Unit``; ``description``/``long_name`` kept. Time
  unit from the time dataset's attribute (seconds by default; ``ns`` for int64 without unit).
* **compound table**: a 1-D dataset of compound dtype with a time field; each numeric field is
  a channel. Units from an attribute ``units`` (list aligned with the fields) or
  ``<field>_unit`` attributes.

A channel name found in more than one rate group is named ``<group>/<name>`` in each
(``slow/h``, ``table/h``). Datasets are sliced from disk on demand, so memory stays bounded.
"""

from __future__ import annotations

from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import (
    check_time_chunk,
    ensure_file,
    find_time_name,
    package_version,
    qualify_collisions,
    rate_group,
    require_time_scale,
    time_to_ns,
)
from ingest.readers._hdf5file import read_groups
from ingest.readers._magic import is_hdf5, is_mat73
from ingest.readers._profile import profile_time
from ingest.record import Chunk, RateGroup, ReaderError, RecordData, SourceChannel

NAME = "hdf5"
LOAD_LIMIT_VALUES = 50_000_000
UNIT_ATTRS = ("unit", "units", "Unit", "Units", "UNIT")


def can_read(path: str | PathLike[str]) -> bool:
    """True for an HDF5 signature (at 0 or a user-block offset) that is not a MATLAB v7.3 file."""
    try:
        return is_hdf5(path) and not is_mat73(path)
    except Exception:  # noqa: BLE001 - never raises
        return False


def _attr_str(obj: Any, names: tuple[str, ...]) -> str | None:
    for n in names:
        if n in obj.attrs:
            v = obj.attrs[n]
            if isinstance(v, bytes):
                v = v.decode("utf-8", "replace")
            if isinstance(v, np.ndarray) and v.size == 1:
                v = v.reshape(-1)[0]
                if isinstance(v, bytes):
                    v = v.decode("utf-8", "replace")
            return str(v) if v is not None else None
    return None


def _numeric(v: np.ndarray) -> np.ndarray:
    return v.astype(np.uint8) if v.dtype.kind == "b" else v


def _dataset_group(
    p: Path,
    gname: str,
    tds: Any,
    dsets: dict[str, Any],
    tunit: str,
    scale: float,
    header_only: bool,
) -> RateGroup:
    n = tds.shape[0]
    channels = {
        k: SourceChannel(
            k,
            None,
            _attr_str(d, UNIT_ATTRS),
            _attr_str(d, ("description", "long_name")),
            {"hdf5_path": d.name},
        )
        for k, d in dsets.items()
    }
    tname = tds.name.rsplit("/", 1)[-1]
    meta = {"time_channel": tname, "time_unit": tunit, "hdf5_path": tds.parent.name}

    def load(max_rows: int) -> Iterator[Chunk]:
        last = None
        for start in range(0, n, max_rows):
            stop = min(start + max_rows, n)
            traw = np.asarray(tds[start:stop])
            check_time_chunk(p, traw, last, channel=tname, row=start)
            if traw.size:
                last = traw[-1]
            yield Chunk(
                start,
                time_to_ns(traw, scale),
                {k: _numeric(np.asarray(d[start:stop])) for k, d in dsets.items()},
            )

    return rate_group(p, gname, channels, n_rows=n, metadata=meta, loader=load,
                      time_channel=tname, header_only=header_only)  # fmt: skip


def _table_group(
    p: Path, ds: Any, tname_pref: str | None, tfmt: str | None, header_only: bool
) -> RateGroup | None:
    fields = list(ds.dtype.names or ())
    tname = find_time_name(fields, tname_pref)
    if tname is None:
        return None
    units_attr = ds.attrs.get("units")
    units: dict[str, str | None] = {}
    if units_attr is not None and len(units_attr) == len(fields):
        for f_, u in zip(fields, units_attr, strict=True):
            units[f_] = u.decode() if isinstance(u, bytes) else (str(u) or None)
    for f_ in fields:
        u = _attr_str(ds, (f"{f_}_unit", f"{f_}_units", f"unit:{f_}"))
        if u is not None:
            units[f_] = u
    tunit = tfmt or units.get(tname) or ("ns" if ds.dtype[tname].kind in "iu" else "s")
    scale = require_time_scale(p, tunit, channel=tname)
    chans = [
        f_
        for f_ in fields
        if f_ != tname and ds.dtype[f_].kind in "iufb" and ds.dtype[f_].shape == ()
    ]
    channels = {
        c: SourceChannel(c, None, units.get(c), None, {"hdf5_path": ds.name}) for c in chans
    }
    n = ds.shape[0]
    meta = {"time_channel": tname, "time_unit": tunit, "hdf5_path": ds.name, "layout": "table"}

    def load(max_rows: int) -> Iterator[Chunk]:
        last = None
        for start in range(0, n, max_rows):
            rec = ds[start : min(start + max_rows, n)]
            traw = np.asarray(rec[tname])
            check_time_chunk(p, traw, last, channel=tname, row=start)
            if traw.size:
                last = traw[-1]
            yield Chunk(
                start, time_to_ns(traw, scale), {c: _numeric(np.asarray(rec[c])) for c in chans}
            )

    return rate_group(p, ds.name.strip("/") or "main", channels, n_rows=n, metadata=meta,
                      loader=load, time_channel=tname, header_only=header_only)  # fmt: skip


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read an HDF5 file: every group with a time dataset, every compound table."""
    p = ensure_file(path)
    if not is_hdf5(p):
        raise ReaderError(p, "not an HDF5 file (no signature)", offset=0)
    tspec = profile_time(profile)

    def collect(f: Any) -> tuple[list[RateGroup], dict[str, Any]]:
        import h5py

        groups: list[RateGroup] = []
        skipped: list[str] = []
        hgroups: list[Any] = [f]
        f.visititems(lambda n, o: hgroups.append(o) if isinstance(o, h5py.Group) else None)
        for hg in hgroups:
            dsets = {k: o for k, o in hg.items() if isinstance(o, h5py.Dataset)}
            for ds in dsets.values():
                if ds.dtype.names and ds.ndim == 1:
                    g = _table_group(p, ds, tspec.name, tspec.format, header_only)
                    if g is not None:
                        groups.append(g)
                    else:
                        skipped.append(ds.name)
            vec = {
                k: d
                for k, d in dsets.items()
                if d.ndim == 1 and d.dtype.names is None and d.dtype.kind in "iufb"
            }
            tname = find_time_name(vec, tspec.name)
            if tname is None:
                skipped.extend(d.name for d in vec.values())
                continue
            tds = vec.pop(tname)
            same = {k: d for k, d in vec.items() if d.shape[0] == tds.shape[0]}
            skipped.extend(d.name for k, d in vec.items() if k not in same)
            tunit = (
                tspec.format
                or _attr_str(tds, UNIT_ATTRS)
                or ("ns" if tds.dtype.kind in "iu" else "s")
            )
            scale = require_time_scale(p, tunit, channel=tname)
            gname = hg.name.strip("/") or "main"
            groups.append(_dataset_group(p, gname, tds, same, tunit, scale, header_only))
        if not groups:
            raise ReaderError(
                p, "no time dataset or table found (expected a 'time'/'t' dataset or field)"
            )
        groups = qualify_collisions(groups)
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        attrs = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in attrs.items()}
        meta: dict[str, Any] = {"attributes": attrs}
        if skipped:
            meta["skipped_datasets"] = skipped
        return groups, meta

    groups, meta = read_groups(
        p,
        collect,
        header_only=header_only,
        load_limit=LOAD_LIMIT_VALUES,
        corrupt="corrupt or truncated HDF5 file",
    )
    return RecordData(groups, meta, None, NAME, __name__, package_version("h5py"), Path(p))
