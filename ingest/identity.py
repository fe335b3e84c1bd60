"""File identity: the SHA-256 of the bytes, hashed while the file is read, and the
duplicate decision against the catalog."""

from __future__ import annotations

import hashlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any


def hash_file(path: str | Path, block: int = 1 << 22) -> tuple[str, int]:
    """SHA-256 (hex) and size [bytes] of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb", buffering=0) as fh:
        buf = bytearray(block)
        view = memoryview(buf)
        while True:
            n = fh.readinto(buf)
            if not n:
                break
            h.update(view[:n])
            size += n
    return h.hexdigest(), size


class Duplicate(Exception):  # noqa: N818 - control flow, not an error
    """The file is in the catalog already (and ``force`` is off): stop and skip it."""


class Identity:
    """The file's SHA-256, computed in a background thread while the file is read (hashlib
    releases the GIL), and the duplicate decision, taken as soon as the hash is known.

    :meth:`poll` (after every chunk) decides when the hash is ready; :meth:`decide` waits for
    it. Both raise :class:`Duplicate` for a file already ingested (without ``force``), so a
    duplicate stops the read early. ``decide`` runs before any store file is moved to its
    content address and before the catalog transaction, so nothing of a duplicate is kept.
    """

    def __init__(self, catalog: Any, path: Path, force: bool, pool: ThreadPoolExecutor) -> None:
        self._catalog = catalog
        self._force = force
        self._future = pool.submit(hash_file, path)
        self.resolved = False
        self.sha = ""
        self.size = 0
        self.prior: Any = None  # (id, version, format) of the newest record with this hash

    def resolve(self) -> None:
        """Wait for the hash and look the file up in the catalog (once)."""
        if self.resolved:
            return
        from sqlalchemy import select

        from ftdb.models import Record

        self.sha, self.size = self._future.result()
        with self._catalog.session() as s:
            self.prior = s.execute(
                select(Record.id, Record.version, Record.format)
                .where(Record.sha256 == self.sha)
                .order_by(Record.version.desc())
            ).first()
        self.resolved = True

    @property
    def duplicate(self) -> bool:
        """Known to be in the catalog already, and not to be ingested again."""
        return self.resolved and self.prior is not None and not self._force

    def poll(self) -> None:
        """Decide if the hash is ready (no waiting); raise Duplicate for a duplicate."""
        if not self.resolved and self._future.done():
            self.decide()

    def decide(self) -> None:
        """Wait for the hash and decide; raise Duplicate for a duplicate."""
        self.resolve()
        if self.duplicate:
            raise Duplicate()
