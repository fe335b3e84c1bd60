"""Delimited text: the large-file path, one parse shared by the rate groups."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._text_columns import ColumnSpec
from ingest.readers._text_groups import concat_blocks, group_chunks, plan_groups, present_rows
from ingest.readers._text_time import Block, Scan
from ingest.record import Chunk, ReaderError

Parse = Callable[[list[str], Scan], Iterator[Block]]


class OnePass:
    """The parse of a large file, shared by its groups.

    The groups are planned from the first ``head_rows`` rows. Iterating the base group parses
    the file once and keeps the sparse groups' samples on the way (up to ``stash_limit``
    values). A sparse group asked for first (the pipeline streams a group that
    feeds the others' derived channels first) makes that one parse happen then, with the base
    group's values spilled to an anonymous temporary file (``TMPDIR``; read back once, instead
    of parsing the text again). A group iterated again, or with the spill not possible (no
    space), gets a parse of its own. ``parse(columns, scan)`` is one parse of the file:
    (time [int64 ns, checked], {column: float64 values}) blocks of ``columns``.
    """

    def __init__(
        self,
        path: Path,
        spec: ColumnSpec,
        chans: list[str],
        parse: Parse,
        *,
        head_rows: int,
        stash_limit: int,
    ) -> None:
        self.path, self.spec, self.chans = path, spec, chans
        self.parse, self.stash_limit = parse, stash_limit
        self.scan = Scan()
        self._live: Iterator[Block] | None = parse(chans, self.scan)
        self._head: list[Block] = []
        for blk in self._live:
            self._head.append(blk)
            if self.scan.n_rows >= head_rows:
                break
        if self.scan.n_rows == 0:
            raise ReaderError(path, "no data rows", row=spec.layout.skip_lines + 1)
        t, values = concat_blocks(self._head, chans)
        cut = min(head_rows, t.shape[0])
        self.plan = plan_groups(t[:cut], {c: v[:cut] for c, v in values.items()}, chans, head=True)
        self.base = self.plan[0][1]
        self.sparse = [(g, cols) for g, cols, is_base in self.plan if not is_base]
        self.kept: dict[str, Block] | None = None  # sparse groups, once the file was read
        self._spill: tuple[Any, list[int]] | None = None  # base values of that parse

    def _take_live(self) -> Iterator[Block]:
        assert self._live is not None
        blocks = itertools.chain(self._head, self._live)
        self._live, self._head = None, []
        return blocks

    def base_chunks(self, max_rows: int) -> Iterator[Chunk]:
        if self._spill is not None:  # the parse is done (sparse samples kept or not)
            spill, self._spill = self._spill, None
            yield from group_chunks(self._spilled(*spill), self.base, True, max_rows)
            return
        blocks: Iterator[Block]
        if self._live is not None:
            blocks = self._take_live()
        else:
            cols = self.base if self.kept is not None else self.chans
            blocks = self.parse(cols, Scan())
        if self.kept is None and self.sparse:
            blocks = self._keeping_sparse(blocks)
        yield from group_chunks(blocks, self.base, True, max_rows)

    def _keeping_sparse(self, blocks: Iterator[Block]) -> Iterator[Block]:
        kept: dict[str, list[Block]] | None = {g: [] for g, _ in self.sparse}
        n_values = 0
        for t, vals in blocks:
            if kept is not None:
                for g, cols in self.sparse:
                    m = present_rows(vals, cols)
                    k = int(np.count_nonzero(m))
                    if k:
                        kept[g].append((t[m], {c: vals[c][m] for c in cols}))
                        n_values += k * (len(cols) + 2)
                if n_values > self.stash_limit:
                    kept = None  # too many: the sparse groups get a parse of their own
            yield t, vals
        if kept is not None:  # read to the end
            self.kept = {
                g: concat_blocks(kept[g], cols) if kept[g] else (np.empty(0, np.int64), {})
                for g, cols in self.sparse
            }

    def _parse_spilling_base(self) -> None:
        """The one parse, asked for by a sparse group: sparse samples kept, base values
        written to a temporary file (time, then each base column, per parse block)."""
        import tempfile

        spill = tempfile.TemporaryFile(prefix="ftdb-text-")  # noqa: SIM115 - _spilled closes it
        sizes: list[int] = []
        try:
            for t, vals in self._keeping_sparse(self._take_live()):
                spill.write(np.ascontiguousarray(t, dtype=np.int64).data)
                for c in self.base:
                    spill.write(np.ascontiguousarray(vals[c], dtype=np.float64).data)
                sizes.append(int(t.shape[0]))
        except OSError:  # no space for the spill: the groups parse on their own
            spill.close()
            self.kept = None
            return
        except BaseException:
            spill.close()
            raise
        self._spill = (spill, sizes)

    def _spilled(self, spill: Any, sizes: list[int]) -> Iterator[Block]:
        k = len(self.base) + 1
        try:
            spill.seek(0)
            for n in sizes:
                buf = bytearray(8 * k * n)
                view, got = memoryview(buf), 0
                while got < len(buf):
                    r = spill.readinto(view[got:])
                    if not r:
                        raise OSError("temporary spill file shorter than written")
                    got += r
                arr = np.frombuffer(buf, dtype=np.float64).reshape(k, n)
                yield arr[0].view(np.int64), dict(zip(self.base, arr[1:], strict=True))
        finally:
            spill.close()

    def sparse_chunks(self, group: str, cols: list[str], max_rows: int) -> Iterator[Chunk]:
        if self.kept is None and self._live is not None:
            self._parse_spilling_base()
        if self.kept is None:
            blocks = self.parse(cols, Scan())
            yield from group_chunks(blocks, cols, False, max_rows)
            return
        t, vals = self.kept[group]
        for start in range(0, int(t.shape[0]), max_rows):
            stop = start + max_rows
            yield Chunk(start, t[start:stop], {c: vals[c][start:stop] for c in cols})
