"""Time-history store: Parquet files, one per record and sample-rate group, behind fsspec.

Layout of a file: column ``time`` is int64 nanoseconds since the record start; every other
column is float64 with field metadata ``unit`` (SI), ``source_name``, ``source_unit`` and
``derived``. Floats are written without dictionary encoding, with byte-stream-split and zstd;
row groups are small enough that a channel subset over a time window reads only the row groups
it overlaps (pyarrow row-group statistics on ``time``).

Files are content-addressed: the key is ``<sha[:2]>/<sha>.parquet`` where sha is the SHA-256 of
the file's bytes. A file is written to a temporary name, fsynced (local stores) and renamed
before any catalog row points at it; a crash leaves at most an orphan, removed by :meth:`gc`.
On object storage (``s3://bucket/prefix``) the temporary object is read back and its hash
checked before it is copied to its content address. A file written again with the same bytes
replaces the one there (a fresh modification time, so gc's grace period covers it again).

Reads check a file against its address (``ftdb.store_integrity``: ``full`` by default, once
per file per process; ``quick`` for pages that only show data).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import fsspec
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from fsspec.implementations.local import LocalFileSystem

from ftdb.store_integrity import (
    VERIFIED,
    StoreFileMissing,
    StoreIntegrityError,
    check_hash,
    check_mode,
    check_size,
    sha256_of,
    signature,
)
from ftdb.store_writer import (
    ROW_GROUP_ROWS,
    TIME,
    TMP_DIR,
    StoredFile,
    StoreWriter,
    local_signature,
)

__all__ = [
    "ROW_GROUP_ROWS",
    "TIME",
    "ChannelMeta",
    "GcPlan",
    "StoreFileMissing",
    "StoreIntegrityError",
    "StoreWriter",
    "StoredFile",
    "TimeHistoryStore",
    "arrow_array",
    "column_numpy",
    "make_schema",
    "make_table",
    "record_segments",
    "seconds_to_ns",
    "segments_of",
    "segments_within",
    "session_segments",
]

_TMP_DIR = TMP_DIR
#: A local file modified less than this long ago [s] is hashed at every read (see _open).
_FRESH_S = 2.0
#: Objects up to this size [bytes] are fetched whole, hashed and parsed from memory; larger
#: ones are hashed as a stream and then read.
_BUFFER_MAX = 256 << 20
_STREAM_BLOCK = 8 << 20


@dataclass(frozen=True)
class ChannelMeta:
    """Metadata kept in the Parquet schema for one channel."""

    unit: str = ""
    source_name: str = ""
    source_unit: str = ""
    derived: bool = False

    def as_metadata(self) -> dict[bytes, bytes]:
        return {
            b"unit": self.unit.encode(),
            b"source_name": self.source_name.encode(),
            b"source_unit": self.source_unit.encode(),
            b"derived": b"1" if self.derived else b"0",
        }

    @classmethod
    def from_field(cls, field: pa.Field) -> ChannelMeta:
        md = field.metadata or {}
        return cls(
            unit=md.get(b"unit", b"").decode(),
            source_name=md.get(b"source_name", b"").decode(),
            source_unit=md.get(b"source_unit", b"").decode(),
            derived=md.get(b"derived", b"0") == b"1",
        )


def make_schema(channels: Mapping[str, ChannelMeta], extra: Mapping[str, str] | None = None):
    """Arrow schema: int64 ``time`` [ns] then one float64 column per channel, with metadata."""
    fields = [pa.field(TIME, pa.int64(), nullable=False, metadata={b"unit": b"ns"})]
    for name, meta in channels.items():
        if name == TIME:
            raise ValueError("a channel may not be named 'time'")
        fields.append(pa.field(name, pa.float64(), metadata=meta.as_metadata()))
    md = {k.encode(): v.encode() for k, v in (extra or {}).items()}
    return pa.schema(fields, metadata=md or None)


def arrow_array(values: np.ndarray, dtype: type = np.float64) -> pa.Array:
    """A 1-D numpy array as an Arrow array of ``dtype`` (float64 or int64), zero-copy when it
    is contiguous and of that dtype; NaN stays a value (no nulls). Unlike ``pa.array`` this
    does not import pandas (about 0.3 s at the first call)."""
    arr = np.ascontiguousarray(values, dtype=dtype)
    if arr.ndim != 1:
        raise ValueError(f"expected a 1-D array, got shape {arr.shape}")
    typ = pa.float64() if arr.dtype == np.float64 else pa.from_numpy_dtype(arr.dtype)
    return pa.Array.from_buffers(typ, arr.shape[0], [None, pa.py_buffer(arr)])


def column_numpy(table: pa.Table, name: str) -> np.ndarray:
    """A numeric column of a table as one numpy array (zero-copy for one chunk without nulls;
    nulls become NaN), without pandas (``to_numpy`` imports it)."""
    col = table.column(name)
    typ = col.type
    if not (pa.types.is_integer(typ) or pa.types.is_floating(typ)):
        return col.to_numpy()
    kind = "f" if pa.types.is_floating(typ) else "i" if pa.types.is_signed_integer(typ) else "u"
    dtype = np.dtype(f"{kind}{typ.bit_width // 8}")
    parts = []
    for chunk in col.chunks:
        n, off = len(chunk), chunk.offset
        vals = np.frombuffer(chunk.buffers()[1], dtype=dtype, count=off + n)[off:]
        if chunk.null_count:
            bits = np.unpackbits(np.frombuffer(chunk.buffers()[0], np.uint8), bitorder="little")
            vals = vals.astype(np.float64)
            vals[~bits[off : off + n].astype(bool)] = np.nan
        parts.append(vals)
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts) if parts else np.empty(0, dtype)


def make_table(
    time_ns: np.ndarray,
    columns: Mapping[str, np.ndarray],
    meta: Mapping[str, ChannelMeta] | None = None,
    extra: Mapping[str, str] | None = None,
) -> pa.Table:
    """Build a store table from int64 nanosecond times and float columns."""
    meta = meta or {}
    schema = make_schema({n: meta.get(n, ChannelMeta()) for n in columns}, extra)
    arrays = [arrow_array(time_ns, np.int64)]
    arrays += [arrow_array(columns[n]) for n in columns]
    return pa.Table.from_arrays(arrays, schema=schema)


def seconds_to_ns(t: np.ndarray) -> np.ndarray:
    """Seconds (float) to int64 nanoseconds, rounded to the nearest nanosecond."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _mtime(info: Mapping[str, Any]) -> float | None:
    """Modification time [s since the epoch] of an fsspec ``info``/``find`` entry, if known."""
    for name in ("mtime", "LastModified", "last_modified", "created"):
        value = info.get(name)
        if value is None:
            continue
        if hasattr(value, "timestamp"):
            return float(value.timestamp())
        with contextlib.suppress(TypeError, ValueError):
            return float(value)
    return None


@dataclass(frozen=True)
class GcPlan:
    """What gc would remove, and the unreferenced files it keeps with the reason."""

    remove: list[str]
    kept: dict[str, str]


#: fsspec options per protocol: object stores list afresh (other processes write there too)
_STORAGE_OPTIONS = {"s3": {"use_listings_cache": False}, "s3a": {"use_listings_cache": False}}


class TimeHistoryStore:
    """The store at a URL or local folder (anything fsspec opens).

    ``verify`` is the default check of :meth:`read` (``full``, ``quick`` or ``off``; see
    ``ftdb.store_integrity``). Object storage takes its endpoint and credentials from the
    AWS SDK's settings (``AWS_ENDPOINT_URL_S3``, ``AWS_ACCESS_KEY_ID``, ...)."""

    def __init__(self, url: str, *, verify: str = "full") -> None:
        self.url = url
        self.verify = check_mode(verify)
        protocol = fsspec.core.split_protocol(url)[0] or "file"
        self.fs, root = fsspec.core.url_to_fs(url, **_STORAGE_OPTIONS.get(protocol, {}))
        self.root = root.rstrip("/")
        # a local folder: Arrow writes the files itself (see StoreWriter; needs os.preadv to
        # hash them behind the writer, which POSIX systems have)
        self.is_local = isinstance(self.fs, LocalFileSystem) and hasattr(os, "preadv")
        self.fs.makedirs(self.root, exist_ok=True)
        self.fs.makedirs(self._full(_TMP_DIR), exist_ok=True)

    def _full(self, key: str) -> str:
        return f"{self.root}/{key}"

    @contextlib.contextmanager
    def _open(self, key: str, verify: str | None = None, size: int | None = None):
        """The file, checked as ``verify`` says (default :attr:`verify`), as a file object
        for pyarrow; StoreIntegrityError (StoreFileMissing) when the check fails."""
        mode = self.verify if verify is None else check_mode(verify)
        full = self._full(key)
        if self.is_local:
            try:
                fh = open(full, "rb")  # noqa: SIM115 - closed below
            except FileNotFoundError:
                raise StoreFileMissing(key) from None
            try:
                st = os.fstat(fh.fileno())
                if mode != "off":
                    check_size(key, st.st_size, size)
                sig = local_signature(st)
                if mode == "full" and not VERIFIED.ok(full, sig):
                    check_hash(key, sha256_of(fh)[0])
                    # a file changed within the file system's clock tick of its last change
                    # keeps its mtime: only a file older than that is trusted by signature
                    if time.time() - st.st_mtime > _FRESH_S:
                        VERIFIED.add(full, sig)
                    fh.seek(0)
                yield fh
            finally:
                fh.close()
            return
        try:
            info = self.fs.info(full)
        except FileNotFoundError:
            raise StoreFileMissing(key) from None
        if mode != "off":
            check_size(key, int(info["size"]), size)
        sig = signature(info)
        if mode == "full" and not VERIFIED.ok(full, sig):
            if int(info["size"]) <= _BUFFER_MAX:
                data = self.fs.cat_file(full)  # the bytes hashed are the bytes parsed
                check_hash(key, hashlib.sha256(data).hexdigest())
                VERIFIED.add(full, sig)
                yield pa.BufferReader(data)
                return
            with self.fs.open(full, "rb", block_size=_STREAM_BLOCK) as fh:
                check_hash(key, sha256_of(fh)[0])  # a large object: streamed, then read
            VERIFIED.add(full, sig)
        with self.fs.open(full, "rb") as fh:
            yield fh

    def verify_file(self, key: str, *, quick: bool = False, size: int | None = None) -> int:
        """Check one file now (every byte unless ``quick``; the per-process cache is not
        trusted); its size in bytes. StoreIntegrityError (StoreFileMissing) when it fails."""
        VERIFIED.forget(self._full(key))
        with self._open(key, "quick" if quick else "full", size) as fh:
            try:
                pf = pq.ParquetFile(fh)
                _ = pf.metadata
            except (pa.ArrowException, OSError) as exc:
                raise StoreIntegrityError(key, "unreadable", f"Parquet: {exc}") from None
        return int(self.fs.info(self._full(key))["size"])

    def open_writer(self, schema: pa.Schema) -> StoreWriter:
        """A writer for a file of the given schema (see :func:`make_schema`)."""
        return StoreWriter(self, schema)

    def write(self, table: pa.Table) -> StoredFile:
        """Write a whole table as one file; returns its content address."""
        with self.open_writer(table.schema) as writer:
            writer.write(table)
        assert writer.result is not None
        return writer.result

    def exists(self, key: str) -> bool:
        return self.fs.exists(self._full(key))

    def schema(self, key: str) -> pa.Schema:
        """The file's Arrow schema with channel metadata (the footer only: not hashed)."""
        with self._open(key, "off") as fh:
            try:
                return pq.read_schema(fh)
            except (pa.ArrowException, OSError) as exc:
                raise StoreIntegrityError(key, "unreadable", f"Parquet: {exc}") from None

    def channel_meta(self, key: str) -> dict[str, ChannelMeta]:
        """Channel metadata (unit, source name, derived) of each column but time."""
        return {f.name: ChannelMeta.from_field(f) for f in self.schema(key) if f.name != TIME}

    def read(
        self,
        key: str,
        channels: Iterable[str] | None = None,
        t0_ns: int | None = None,
        t1_ns: int | None = None,
        *,
        verify: str | None = None,
        size: int | None = None,
    ) -> pa.Table:
        """Read a channel subset over [t0_ns, t1_ns] (inclusive), touching only the row groups
        that overlap the window, after the ``verify`` check (default :attr:`verify`; ``size``:
        the size the catalog recorded, checked when given)."""
        cols = None if channels is None else [TIME, *[c for c in channels if c != TIME]]
        with self._open(key, verify, size) as fh:
            try:
                pf = pq.ParquetFile(fh)
                groups = self._row_groups(pf, t0_ns, t1_ns)
                if not groups:
                    schema = pf.schema_arrow
                    empty = schema if cols is None else pa.schema([schema.field(c) for c in cols])
                    return empty.empty_table()
                table = pf.read_row_groups(groups, columns=cols)
            except (pa.ArrowException, OSError) as exc:
                raise StoreIntegrityError(key, "unreadable", f"Parquet: {exc}") from None
        if t0_ns is not None or t1_ns is not None:
            t = column_numpy(table, TIME)
            lo = 0 if t0_ns is None else int(np.searchsorted(t, t0_ns, side="left"))
            hi = len(t) if t1_ns is None else int(np.searchsorted(t, t1_ns, side="right"))
            table = table.slice(lo, hi - lo)
        return table

    @staticmethod
    def _row_groups(pf: pq.ParquetFile, t0: int | None, t1: int | None) -> list[int]:
        md = pf.metadata
        t_idx = pf.schema_arrow.get_field_index(TIME)
        out = []
        for i in range(md.num_row_groups):
            stats = md.row_group(i).column(t_idx).statistics
            if stats is None or not stats.has_min_max:
                out.append(i)
                continue
            if (t1 is not None and stats.min > t1) or (t0 is not None and stats.max < t0):
                continue
            out.append(i)
        return out

    def read_frame(
        self,
        key: str,
        channels: Iterable[str] | None = None,
        t0: float | None = None,
        t1: float | None = None,
        *,
        verify: str | None = None,
        size: int | None = None,
    ):
        """Read as a pandas DataFrame indexed by time in seconds; window bounds in seconds
        (checks as :meth:`read`)."""
        t0_ns = None if t0 is None else int(round(t0 * 1e9))
        t1_ns = None if t1 is None else int(round(t1 * 1e9))
        table = self.read(key, channels, t0_ns, t1_ns, verify=verify, size=size)
        df = table.to_pandas()
        df.index = df.pop(TIME).to_numpy() / 1e9
        df.index.name = "time"
        return df

    def listing(self) -> dict[str, float | None]:
        """Every file under the root: key -> modification time [s since the epoch] or None."""
        with contextlib.suppress(Exception):
            self.fs.invalidate_cache(self.root)
        out: dict[str, float | None] = {}
        for path, info in self.fs.find(self.root, detail=True).items():
            rel = path[len(self.root) :].lstrip("/") if path.startswith(self.root) else path
            out[rel] = _mtime(info)
        return out

    def keys(self) -> list[str]:
        """Every content-addressed file key in the store."""
        return sorted(
            k for k in self.listing() if k.endswith(".parquet") and not k.startswith(_TMP_DIR + "/")
        )

    def partials(self) -> list[str]:
        """Temporary files left by interrupted writes."""
        return sorted(k for k in self.listing() if k.startswith(_TMP_DIR + "/"))

    def delete(self, key: str) -> None:
        full = self._full(key)
        VERIFIED.forget(full)
        self.fs.rm(full)

    def modified(self, key: str) -> float | None:
        """A file's modification time [s since the epoch] now (None when unknown or absent)."""
        with contextlib.suppress(Exception):
            self.fs.invalidate_cache(self._full(key))
        try:
            return _mtime(self.fs.info(self._full(key)))
        except FileNotFoundError:
            return None

    def gc_plan(
        self,
        referenced: set[str],
        *,
        grace_s: float = 0.0,
        protect_since: float | None = None,
        now: float | None = None,
        listing: Mapping[str, float | None] | None = None,
    ) -> GcPlan:
        """The files gc removes: store files and partials no catalog row references, except
        those modified less than ``grace_s`` ago or at or after ``protect_since`` [s since the
        epoch: the start of the oldest running writer's lease]; a file of unknown age is kept
        when either protection applies. ``listing``: a :meth:`listing` taken before (gc lists
        the files before it reads leases and references: a file it sees was written under a
        lease it then sees, or belongs to a transaction that has ended)."""
        now = time.time() if now is None else now
        listing = self.listing() if listing is None else listing
        remove: list[str] = []
        kept: dict[str, str] = {}
        for key, mtime in sorted(listing.items()):
            partial = key.startswith(_TMP_DIR + "/")
            if key in referenced or not (partial or key.endswith(".parquet")):
                continue
            reason = self._protected(mtime, grace_s, protect_since, now)
            if reason:
                kept[key] = reason
            else:
                remove.append(key)
        return GcPlan(remove, kept)

    @staticmethod
    def _protected(
        mtime: float | None, grace_s: float, protect_since: float | None, now: float
    ) -> str | None:
        if protect_since is not None and (mtime is None or mtime >= protect_since):
            return "written while a writer held a lease"
        if grace_s > 0 and (mtime is None or now - mtime < grace_s):
            return f"younger than the grace period ({grace_s:g} s)"
        return None

    def gc(
        self,
        referenced: set[str],
        *,
        dry_run: bool = False,
        grace_s: float = 0.0,
        protect_since: float | None = None,
    ) -> list[str]:
        """Remove files no catalog row references, and partial files, but not those
        :meth:`gc_plan` protects (each is looked at again just before it goes); returns what
        was (or, ``dry_run``, would be) removed."""
        plan = self.gc_plan(referenced, grace_s=grace_s, protect_since=protect_since)
        return (
            plan.remove
            if dry_run
            else self.remove_unless_protected(
                plan.remove, grace_s=grace_s, protect_since=protect_since
            )
        )

    def remove_unless_protected(
        self, keys: Iterable[str], *, grace_s: float = 0.0, protect_since: float | None = None
    ) -> list[str]:
        """Delete ``keys`` (a :meth:`gc_plan`'s), each looked at again just before: one
        written again since (a fresh modification time) stays; returns what went."""
        removed = []
        for key in keys:
            mtime = self.modified(key)
            if mtime is None and not self.exists(key):
                continue
            if self._protected(mtime, grace_s, protect_since, time.time()):
                continue  # rewritten since it was listed (same bytes written again)
            self.delete(key)
            removed.append(key)
        return removed


# ------------------------------------------------------------------------------ segments

Segment = tuple[float, float]
"""(t_first, t_last) of a segment [s since the record start]."""


def segments_of(meta: Mapping[str, Any] | None, duration: float | None) -> list[Segment]:
    """A record's segments from its ``meta`` (``segments``: stretches of its fastest group
    between time jumps, written at ingest; one segment for a continuous record). A record
    without that key (ingested before segments were kept) is one segment ``[0, duration]``."""
    raw = (meta or {}).get("segments")
    if raw:
        return [(float(a), float(b)) for a, b in raw]
    return [(0.0, float(duration or 0.0))]


def segments_within(segments: Iterable[Segment], t0: float, t1: float) -> list[Segment]:
    """The parts of ``segments`` inside [t0, t1] s (a maneuver's window), in order."""
    return [(max(a, t0), min(b, t1)) for a, b in segments if a <= t1 and b >= t0]


def session_segments(
    session: Any, record_id: int, t0: float | None = None, t1: float | None = None
) -> list[Segment]:
    """The segments of a stored record (:func:`segments_of`), in an open session; with
    ``t0``/``t1`` [s] only their parts inside that window (:func:`segments_within`).
    CatalogError for an unknown record."""
    from ftdb.catalog import CatalogError
    from ftdb.models import Record

    rec = session.get(Record, record_id)
    if rec is None:
        raise CatalogError(f"no record {record_id}")
    segs = segments_of(rec.meta, rec.duration)
    if t0 is None and t1 is None:
        return segs
    return segments_within(segs, -math.inf if t0 is None else t0, math.inf if t1 is None else t1)


def record_segments(
    catalog: Any, record_id: int, t0: float | None = None, t1: float | None = None
) -> list[Segment]:
    """:func:`session_segments` in a session of its own."""
    with catalog.session() as s:
        return session_segments(s, record_id, t0, t1)
