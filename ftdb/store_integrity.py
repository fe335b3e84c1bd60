"""Integrity of store files: the checks a read makes before it trusts a file's bytes.

A store key is content-addressed (``<sha[:2]>/<sha>.parquet``, sha the SHA-256 of the file's
bytes), so a file is checked against its own name. Three modes:

- ``full`` (the default): every byte is hashed and compared with the address the first time a
  process opens the file; the result is kept per process, keyed on what the file system says
  about the file (local: device, inode, size, mtime; object storage: size and ETag), so a file
  rewritten or replaced is hashed again. The first read of a file costs one pass over it.
- ``quick`` (dashboard pages, listings): size (when the catalog knows it) and a readable
  Parquet footer. Catches missing and truncated files, not flipped bytes.
- ``off``: no check (benchmarks of the raw read path).

A failed check raises :class:`StoreIntegrityError` (:class:`StoreFileMissing` for an absent
file) naming the key; callers that know the record add it (``ftdb.runs.maneuver_data``).
"""

from __future__ import annotations

import hashlib
import re
import threading
from collections import OrderedDict
from typing import Any, BinaryIO

VERIFY_MODES = ("full", "quick", "off")
_KEY_RE = re.compile(r"(?:^|/)([0-9a-f]{2})/([0-9a-f]{64})\.parquet$")
_CHUNK = 1 << 20
_CACHE_MAX = 200_000


class StoreIntegrityError(Exception):
    """A store file that cannot be trusted: missing, damaged (hash is not its address) or
    unreadable (size or Parquet framing wrong). ``key`` names it; ``problem`` is one of
    ``missing``, ``damaged``, ``unreadable``."""

    def __init__(self, key: str, problem: str, detail: str) -> None:
        self.key = key
        self.problem = problem
        self.detail = detail
        super().__init__(f"store file {key} is {problem}: {detail}")


class StoreFileMissing(StoreIntegrityError, FileNotFoundError):
    """A store file the catalog points to is absent."""

    def __init__(self, key: str) -> None:
        StoreIntegrityError.__init__(
            self,
            key,
            "missing",
            "not in the store (`ftdb store verify --all` lists what it affects)",
        )


def check_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`VERIFY_MODES`, else ValueError in one line."""
    if mode not in VERIFY_MODES:
        raise ValueError(f"store verify mode {mode!r}: use one of {', '.join(VERIFY_MODES)}")
    return mode


def address_of(key: str) -> str | None:
    """The SHA-256 a content-addressed key names, or None for a key of another form."""
    m = _KEY_RE.search(key)
    if m is None or not m.group(2).startswith(m.group(1)):
        return None
    return m.group(2)


def sha256_of(fh: BinaryIO) -> tuple[str, int]:
    """(SHA-256, size) of a binary file object read from where it stands to its end."""
    digest = hashlib.sha256()
    size = 0
    while piece := fh.read(_CHUNK):
        digest.update(piece)
        size += len(piece)
    return digest.hexdigest(), size


def check_hash(key: str, sha: str) -> None:
    """StoreIntegrityError unless ``sha`` is the address ``key`` names (keys of another form
    are not checked)."""
    want = address_of(key)
    if want is not None and sha != want:
        raise StoreIntegrityError(
            key, "damaged", f"its bytes hash to {sha[:16]}..., not to its address {want[:16]}..."
        )


def check_size(key: str, size: int, expect: int | None) -> None:
    """StoreIntegrityError unless the file has the size the catalog recorded (when known)."""
    if expect is not None and size != expect:
        raise StoreIntegrityError(key, "unreadable", f"{size} bytes, the catalog says {expect}")


class VerifiedCache:
    """Per process: the files whose bytes were hashed and matched their address, keyed on a
    signature of the file (see the module docstring). Thread-safe, bounded (LRU)."""

    def __init__(self, max_entries: int = _CACHE_MAX) -> None:
        self._lock = threading.Lock()
        self._seen: OrderedDict[str, tuple[Any, ...]] = OrderedDict()
        self._max = max_entries

    def ok(self, path: str, signature: tuple[Any, ...]) -> bool:
        with self._lock:
            sig = self._seen.get(path)
            if sig is None:
                return False
            if sig != signature:
                del self._seen[path]
                return False
            self._seen.move_to_end(path)
            return True

    def add(self, path: str, signature: tuple[Any, ...]) -> None:
        with self._lock:
            self._seen[path] = signature
            self._seen.move_to_end(path)
            while len(self._seen) > self._max:
                self._seen.popitem(last=False)

    def forget(self, path: str) -> None:
        with self._lock:
            self._seen.pop(path, None)

    def clear(self) -> None:
        with self._lock:
            self._seen.clear()


VERIFIED = VerifiedCache()
"""The process-wide cache of verified files (``VERIFIED.clear()`` forces re-hashing)."""


def signature(info: dict[str, Any]) -> tuple[Any, ...]:
    """What identifies one version of a file in an fsspec ``info`` dict: size plus the ETag
    (object storage) or inode and modification time (local and others)."""
    size = info.get("size")
    etag = info.get("ETag") or info.get("etag")
    if etag:
        return (size, str(etag))
    return (size, info.get("ino"), info.get("mtime") or info.get("created"))
