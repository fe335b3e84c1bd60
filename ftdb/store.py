"""Time-history store: Parquet files, one per record and sample-rate group, behind fsspec.

Layout of a file: column ``time`` is int64 nanoseconds since the record start; every other
column is float64 with field metadata ``unit`` (SI), ``source_name``, ``source_unit`` and
``derived``. Floats are written without dictionary encoding, with byte-stream-split and zstd;
row groups are small enough that a channel subset over a time window reads only the row groups
it overlaps (pyarrow row-group statistics on ``time``).

Files are content-addressed: the key is ``<sha[:2]>/<sha>.parquet`` where sha is the SHA-256 of
the file's bytes. A file is written to a temporary name, fsynced (local stores) and renamed
before any catalog row points at it; a crash leaves at most an orphan, removed by :meth:`gc`.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import uuid
from collections.abc import Iterable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import fsspec
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from fsspec.implementations.local import LocalFileSystem

TIME = "time"
ROW_GROUP_ROWS = 65_536
_TMP_DIR = "tmp"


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


@dataclass(frozen=True)
class StoredFile:
    """What the store wrote: its key, content hash, size and sample count."""

    path: str
    sha256: str
    size_bytes: int
    n_rows: int
    t_first_ns: int
    t_last_ns: int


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


class _HashingFile:
    """A write-only file that hashes (SHA-256) and counts the bytes as they go through
    (stores that are not local folders: the Parquet writer writes through Python).

    The hash runs in a thread of its own (hashlib releases the GIL), so that it does not
    lengthen the Parquet writer's thread: the pieces written are kept (pyarrow hands over
    immutable bytes objects) and :meth:`hash_pending` (after each batch) hashes them, in write
    order, in the background; :meth:`hexdigest` waits for it. At most two batches' pieces
    are held at a time.
    """

    def __init__(self, fh) -> None:  # noqa: ANN001 - any binary file object
        self._fh = fh
        self._digest = hashlib.sha256()
        self._hasher = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ftdb-store-hash")
        self._pieces: list[bytes] = []
        self._pending: Future | None = None
        self.size = 0
        self.closed = False

    def write(self, data) -> int:  # noqa: ANN001 - bytes-like
        # anything but bytes may be a buffer reused after this call: copied first
        piece = data if isinstance(data, bytes) else bytes(data)
        self.size += len(piece)
        self._pieces.append(piece)
        return self._fh.write(piece)

    def _update(self, pieces: list[bytes]) -> None:
        for piece in pieces:
            self._digest.update(piece)

    def hash_pending(self) -> None:
        """Hash the pieces written so far in the background (after the previous ones)."""
        if not self._pieces:
            return
        if self._pending is not None:
            self._pending.result()
        self._pending = self._hasher.submit(self._update, self._pieces)
        self._pieces = []

    def hexdigest(self) -> str:
        """SHA-256 of everything written (waits for the hash thread)."""
        self.hash_pending()
        if self._pending is not None:
            self._pending.result()
            self._pending = None
        self._hasher.shutdown(wait=True)
        return self._digest.hexdigest()

    def discard(self) -> None:
        """Stop the hash thread (the file is being dropped)."""
        self._pieces = []
        self._hasher.shutdown(wait=True, cancel_futures=True)

    def tell(self) -> int:
        return self.size

    def flush(self) -> None:
        self._fh.flush()

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readable(self) -> bool:
        return False

    def close(self) -> None:
        # pyarrow closes the file it writes to; the writer fsyncs and closes the real one
        self.closed = True


class _FsspecSink:
    """Any fsspec store: Parquet written through a Python file object that hashes the bytes."""

    def __init__(self, store: TimeHistoryStore, tmp: str) -> None:
        self._fh = store.fs.open(store._full(tmp), "wb")
        self._hashing = _HashingFile(self._fh)
        self.where: Any = self._hashing

    def after_batch(self) -> None:
        self._hashing.hash_pending()

    def finish(self) -> tuple[str, int]:
        """(SHA-256, size) once the Parquet writer is closed; the data is fsynced (local)."""
        self._fh.flush()
        if hasattr(self._fh, "fileno"):
            with contextlib.suppress(OSError, ValueError, NotImplementedError):
                os.fsync(self._fh.fileno())
        self._fh.close()
        return self._hashing.hexdigest(), self._hashing.size

    def discard(self) -> None:
        try:
            self._fh.close()
        finally:
            self._hashing.discard()


class _LocalSink:
    """A local folder: Arrow writes the file itself (no Python, no GIL, per write), and the
    bytes are hashed behind it by reading them back from the page cache in a thread of its
    own, batch by batch. The data written so far is also sent to disk in the background
    (fdatasync, one at a time), so that the fsync before the rename has little left."""

    def __init__(self, store: TimeHistoryStore, tmp: str) -> None:
        self.where: Any = store._full(tmp)
        self._fd: int | None = None
        self._digest = hashlib.sha256()
        self._hashed = 0
        self._buf = bytearray(1 << 22)
        self._hasher = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ftdb-store-hash")
        self._syncer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ftdb-store-sync")
        self._hash: Future | None = None
        self._sync: Future | None = None

    def opened(self) -> None:
        """The Parquet writer has created the file: open it for reading back and syncing."""
        self._fd = os.open(self.where, os.O_RDWR)

    def _hash_to(self, end: int) -> None:
        assert self._fd is not None
        view = memoryview(self._buf)
        while self._hashed < end:
            n = os.preadv(self._fd, [view[: min(len(view), end - self._hashed)]], self._hashed)
            if n <= 0:
                raise OSError(f"store file {self.where} shorter than written ({self._hashed})")
            self._digest.update(view[:n])
            self._hashed += n

    def after_batch(self) -> None:
        assert self._fd is not None
        end = os.fstat(self._fd).st_size  # bytes before it are final: Parquet only appends
        if self._hash is not None:
            self._hash.result()
        self._hash = self._hasher.submit(self._hash_to, end)
        if hasattr(os, "fdatasync") and (self._sync is None or self._sync.done()):
            self._sync = self._syncer.submit(os.fdatasync, self._fd)

    def _stop(self) -> None:
        for fut in (self._hash, self._sync):
            if fut is not None:
                with contextlib.suppress(OSError):  # the final fsync reports real trouble
                    fut.result()
        self._hash = self._sync = None
        self._hasher.shutdown(wait=True)
        self._syncer.shutdown(wait=True)

    def finish(self) -> tuple[str, int]:
        assert self._fd is not None
        try:
            if self._hash is not None:
                self._hash.result()  # a failed read-back is an error, not a wrong hash
            self._stop()
            size = os.fstat(self._fd).st_size
            self._hash_to(size)
            os.fsync(self._fd)
        finally:
            os.close(self._fd)
            self._fd = None
        return self._digest.hexdigest(), size

    def discard(self) -> None:
        try:
            self._stop()
        finally:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None


class StoreWriter:
    """Write one store file batch by batch; the key is known only at :meth:`close`."""

    def __init__(self, store: TimeHistoryStore, schema: pa.Schema) -> None:
        self._store = store
        self._schema = schema
        self._tmp = f"{_TMP_DIR}/{uuid.uuid4().hex}.parquet.partial"
        self._sink: _LocalSink | _FsspecSink = (
            _LocalSink(store, self._tmp) if store.is_local else _FsspecSink(store, self._tmp)
        )
        float_cols = [f.name for f in schema if pa.types.is_floating(f.type)]
        try:
            self._writer = pq.ParquetWriter(
                self._sink.where,
                schema,
                compression="zstd",
                use_dictionary=False,
                column_encoding=dict.fromkeys(float_cols, "BYTE_STREAM_SPLIT") | {TIME: "PLAIN"},
                write_statistics=True,
            )
            if isinstance(self._sink, _LocalSink):
                self._sink.opened()
        except BaseException:
            self._sink.discard()
            raise
        self._rows = 0
        self._t_first: int | None = None
        self._t_last: int | None = None
        self.result: StoredFile | None = None

    def write(self, table: pa.Table | pa.RecordBatch) -> None:
        """Append rows (times must continue to increase)."""
        if table.num_rows == 0:
            return
        if not table.schema.equals(self._schema, check_metadata=False):
            table = table.select(self._schema.names).cast(self._schema)
        t = table.column(TIME)
        if self._t_first is None:
            self._t_first = int(t[0].as_py())
        self._t_last = int(t[-1].as_py())
        if isinstance(table, pa.RecordBatch):
            table = pa.Table.from_batches([table])
        self._writer.write_table(table, row_group_size=ROW_GROUP_ROWS)
        self._sink.after_batch()
        self._rows += table.num_rows

    def close(self) -> StoredFile:
        """Finish the file, hash it, fsync it and move it to its content address."""
        self._writer.close()
        sha, size = self._sink.finish()
        key = f"{sha[:2]}/{sha}.parquet"
        full = self._store._full(key)
        if self._store.fs.exists(full):
            self._store.fs.rm(self._store._full(self._tmp))
        else:
            self._store.fs.makedirs(self._store._full(sha[:2]), exist_ok=True)
            self._store.fs.mv(self._store._full(self._tmp), full)
        self.result = StoredFile(key, sha, size, self._rows, self._t_first or 0, self._t_last or 0)
        return self.result

    def abort(self) -> None:
        """Drop the partial file."""
        try:
            self._writer.close()
        finally:
            self._sink.discard()
            if self._store.fs.exists(self._store._full(self._tmp)):
                self._store.fs.rm(self._store._full(self._tmp))

    def __enter__(self) -> StoreWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class TimeHistoryStore:
    """The store at a URL or local folder (anything fsspec opens)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.fs, root = fsspec.core.url_to_fs(url)
        self.root = root.rstrip("/")
        # a local folder: Arrow writes the files itself (see StoreWriter; needs os.preadv to
        # hash them behind the writer, which POSIX systems have)
        self.is_local = isinstance(self.fs, LocalFileSystem) and hasattr(os, "preadv")
        self.fs.makedirs(self.root, exist_ok=True)
        self.fs.makedirs(self._full(_TMP_DIR), exist_ok=True)

    def _full(self, key: str) -> str:
        return f"{self.root}/{key}"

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
        """The file's Arrow schema with channel metadata."""
        with self.fs.open(self._full(key), "rb") as fh:
            return pq.read_schema(fh)

    def channel_meta(self, key: str) -> dict[str, ChannelMeta]:
        """Channel metadata (unit, source name, derived) of each column but time."""
        return {f.name: ChannelMeta.from_field(f) for f in self.schema(key) if f.name != TIME}

    def read(
        self,
        key: str,
        channels: Iterable[str] | None = None,
        t0_ns: int | None = None,
        t1_ns: int | None = None,
    ) -> pa.Table:
        """Read a channel subset over [t0_ns, t1_ns] (inclusive), touching only the row groups
        that overlap the window."""
        cols = None if channels is None else [TIME, *[c for c in channels if c != TIME]]
        with self.fs.open(self._full(key), "rb") as fh:
            pf = pq.ParquetFile(fh)
            groups = self._row_groups(pf, t0_ns, t1_ns)
            if not groups:
                schema = pf.schema_arrow
                empty = schema if cols is None else pa.schema([schema.field(c) for c in cols])
                return empty.empty_table()
            table = pf.read_row_groups(groups, columns=cols)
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
    ):
        """Read as a pandas DataFrame indexed by time in seconds; window bounds in seconds."""
        t0_ns = None if t0 is None else int(round(t0 * 1e9))
        t1_ns = None if t1 is None else int(round(t1 * 1e9))
        table = self.read(key, channels, t0_ns, t1_ns)
        df = table.to_pandas()
        df.index = df.pop(TIME).to_numpy() / 1e9
        df.index.name = "time"
        return df

    def keys(self) -> list[str]:
        """Every content-addressed file key in the store."""
        out = []
        for path in self.fs.find(self.root):
            rel = path[len(self.root) :].lstrip("/") if path.startswith(self.root) else path
            if rel.endswith(".parquet") and not rel.startswith(_TMP_DIR + "/"):
                out.append(rel)
        return sorted(out)

    def partials(self) -> list[str]:
        """Temporary files left by interrupted writes."""
        tmp = self._full(_TMP_DIR)
        if not self.fs.exists(tmp):
            return []
        return sorted(f"{_TMP_DIR}/{p.rsplit('/', 1)[-1]}" for p in self.fs.ls(tmp, detail=False))

    def delete(self, key: str) -> None:
        self.fs.rm(self._full(key))

    def gc(self, referenced: set[str], *, dry_run: bool = False) -> list[str]:
        """Remove files no catalog row references, and partial files; returns what was removed."""
        orphans = [k for k in self.keys() if k not in referenced] + self.partials()
        if not dry_run:
            for key in orphans:
                self.delete(key)
        return orphans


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
