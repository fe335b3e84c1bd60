"""Writing one store file: Parquet batch by batch, hashed as it goes, then moved atomically
to its content address (``ftdb.store`` describes the layout).

A local folder is written by Arrow itself and hashed by reading the bytes back from the page
cache; any other fsspec store is written through a Python file object that hashes what goes
through it; on object storage the uploaded temporary object is then checked (size, hash of
every byte) before it is copied to its address.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

from ftdb.store_integrity import VERIFIED, StoreIntegrityError, sha256_of, signature

if TYPE_CHECKING:
    from ftdb.store import TimeHistoryStore

TIME = "time"
ROW_GROUP_ROWS = 65_536
TMP_DIR = "tmp"


@dataclass(frozen=True)
class StoredFile:
    """What the store wrote: its key, content hash, size and sample count."""

    path: str
    sha256: str
    size_bytes: int
    n_rows: int
    t_first_ns: int
    t_last_ns: int


def local_signature(st: os.stat_result) -> tuple[Any, ...]:
    """What identifies one version of a local file (device, inode, size, mtime)."""
    return ("local", st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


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
        self._tmp = f"{TMP_DIR}/{uuid.uuid4().hex}.parquet.partial"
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
        store, tmp = self._store, self._store._full(self._tmp)
        full = store._full(key)
        store.fs.makedirs(store._full(sha[:2]), exist_ok=True)
        if store.is_local:
            # replaces a file already there (same bytes, or a damaged copy): atomic on POSIX
            os.replace(tmp, full)
            st = os.stat(full)
            VERIFIED.add(full, local_signature(st))
        else:
            VERIFIED.add(full, _publish(store, tmp, full, key, sha, size))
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


def _publish(
    store: TimeHistoryStore, tmp: str, full: str, key: str, sha: str, size: int
) -> tuple[Any, ...]:
    """Object storage: check the uploaded temporary object (size, then every byte against
    the hash computed while writing), copy it to its address, drop it; the signature of
    the final object. StoreIntegrityError (temporary object removed) when it differs."""
    fs = store.fs
    try:
        got = int(fs.info(tmp)["size"])
        if got != size:
            raise StoreIntegrityError(key, "damaged", f"uploaded {got} bytes of {size}")
        with fs.open(tmp, "rb", block_size=8 << 20) as fh:
            back = sha256_of(fh)[0]
        if back != sha:
            raise StoreIntegrityError(key, "damaged", "the uploaded bytes differ from the written")
        fs.copy(tmp, full)
    finally:
        with contextlib.suppress(FileNotFoundError):
            fs.rm(tmp)
    info = fs.info(full)
    if int(info["size"]) != size:
        raise StoreIntegrityError(key, "damaged", f"copied {info['size']} bytes of {size}")
    return signature(info)
