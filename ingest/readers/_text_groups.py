"""Delimited text: rate groups planned from the channels' presence patterns, and a group's
chunks from parse blocks."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import numpy as np

from ingest.readers._text_time import Block
from ingest.record import Chunk

BASE_FRACTION = 0.5


def present_rows(values: dict[str, np.ndarray], cols: list[str]) -> np.ndarray:
    """Rows where any of ``cols`` has a sample."""
    mask = ~np.isnan(values[cols[0]])
    for c in cols[1:]:
        mask |= ~np.isnan(values[c])
    return mask


def plan_groups(
    t: np.ndarray, values: dict[str, np.ndarray], chans: list[str], *, head: bool
) -> list[tuple[str, list[str], bool]]:
    """[(group name, channels, is_base)] from presence patterns.

    Base channels are present in more than half of the rows (``head``: of the rows from their
    first sample on; a channel absent from the head, or first seen too late in it to judge, is
    a base channel too); the others are grouped by their exact presence pattern, one group each.
    """
    n = int(t.shape[0])
    min_span = max(1, n // 20)
    base: list[str] = []
    unknown: list[str] = []
    sparse: dict[bytes, list[str]] = {}
    count: dict[str, int] = {}
    first: dict[str, np.ndarray] = {}
    for c in chans:
        mask = ~np.isnan(values[c])
        k = int(np.count_nonzero(mask))
        start = int(np.argmax(mask)) if head and k else 0
        if k == 0 or (head and n - start < min_span):
            unknown.append(c)
            continue
        if k > BASE_FRACTION * (n - start):
            base.append(c)
            continue
        key = hashlib.blake2b(np.packbits(mask).tobytes(), digest_size=16).digest()
        sparse.setdefault(key, []).append(c)
        count[c] = k
        first[c] = t[mask][:2]
    plan: list[tuple[str, list[str], bool]] = [("main", base + unknown, True)]
    # sparse groups named by their rate ("10Hz"), fastest first; "10Hz_2" for a second group
    # at the same rate (another phase)
    used: set[str] = {"main"}
    for k, cols in enumerate(sorted(sparse.values(), key=lambda cs: -count[cs[0]])):
        ft = first[cols[0]]
        name = f"sparse{k + 1}"
        if ft.shape[0] == 2 and ft[1] > ft[0]:
            name = f"{float(f'{1e9 / (ft[1] - ft[0]):.4g}'):g}Hz"
        stem, j = name, 2
        while name in used:
            name, j = f"{stem}_{j}", j + 1
        used.add(name)
        plan.append((name, cols, False))
    return plan


def group_chunks(
    blocks: Iterator[Block], cols: list[str], is_base: bool, max_rows: int
) -> Iterator[Chunk]:
    """Chunks of at most ``max_rows`` rows of one group (a sparse group: the rows where any of
    its channels has a sample) from parse blocks."""
    pending_t: list[np.ndarray] = []
    pending_v: dict[str, list[np.ndarray]] = {c: [] for c in cols}
    n_pending = 0
    row = 0

    def flush() -> Chunk:
        nonlocal pending_t, pending_v, n_pending, row
        t = np.concatenate(pending_t)
        vals = {c: np.concatenate(pending_v[c]) for c in cols}
        ch = Chunk(row, t, vals)
        row += t.shape[0]
        pending_t, pending_v, n_pending = [], {c: [] for c in cols}, 0
        return ch

    for t, vals in blocks:
        sel = slice(None) if is_base or not cols else present_rows(vals, cols)
        tt = t[sel]
        pending_t.append(tt)
        for c in cols:
            pending_v[c].append(vals[c][sel])
        n_pending += tt.shape[0]
        while n_pending >= max_rows:
            ch = flush()
            # split an oversize chunk
            if ch.n_rows > max_rows:
                head = Chunk(
                    ch.start_row,
                    ch.time[:max_rows],
                    {c: v[:max_rows] for c, v in ch.values.items()},
                )
                rest_t = ch.time[max_rows:]
                pending_t = [rest_t]
                pending_v = {c: [v[max_rows:]] for c, v in ch.values.items()}
                n_pending = rest_t.shape[0]
                row = ch.start_row + max_rows
                yield head
            else:
                yield ch
    if n_pending:
        yield flush()


def concat_blocks(blocks: list[Block], cols: list[str]) -> Block:
    t = np.concatenate([b[0] for b in blocks])
    return t, {c: np.concatenate([b[1][c] for b in blocks]) for c in cols}
