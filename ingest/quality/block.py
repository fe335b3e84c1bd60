"""Channel checks of all the channels of a chunk in one call, with fewer passes per channel.

:class:`BlockChecks` updates a list of :class:`ChannelChecks` accumulators from one chunk's
columns and leaves each accumulator in the state its own ``update`` would (the same
``results()`` and ``stats()``, tests/test_quality_block.py; the 1-99 % sample extremes are kept
only for channels with a range, the only ones that report them). What it saves per channel:

* the steps and the zero-step mask go into scratch buffers shared by all channels (no new
  arrays of the chunk's size);
* flat samples at the extremes (saturation) come from the zero steps already found for the
  frozen check (a flat sample at ``ext`` is a zero step from ``ext``), not from two more passes;
* spike candidates: a spike inside the chunk has a rising step above the threshold, so only a
  chunk whose ``d.max()`` exceeds it gets ``abs`` and the candidate search; at the chunk border
  the same holds for the border step.

The columns stay separate arrays: stacking them into one 2-D array costs a copy of the chunk
(about 30 ms for 220 channels of 65,536 rows) that column-wise reductions do not win back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ingest.quality.channel import _DECIMATE, ChannelChecks, _median, _wrap

__all__ = ["BlockChecks"]

_MAX = np.maximum.reduce  # = ndarray.max, without its Python wrapper
_MIN = np.minimum.reduce
_SUM = np.add.reduce  # = ndarray.sum


class BlockChecks:
    """Updates several channels' accumulators from the columns of one chunk at a time."""

    def __init__(self, channels: Sequence[ChannelChecks]) -> None:
        self.channels = list(channels)
        self._d = np.empty(0)  # steps
        self._eq = np.empty(0, dtype=bool)  # zero steps

    def update(self, columns: Sequence[np.ndarray]) -> None:
        """Add one chunk: ``columns[i]`` (1-D float, NaN = no sample) for ``channels[i]``."""
        if len(columns) != len(self.channels):
            raise ValueError(f"{len(columns)} columns for {len(self.channels)} channels")
        # values near the float limits overflow in sums and steps: counted, not warned about
        with np.errstate(over="ignore", invalid="ignore"):
            for acc, x in zip(self.channels, columns, strict=True):
                self._update(acc, np.asarray(x, dtype=np.float64))

    def _scratch(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        if self._d.size < m:
            self._d = np.empty(m)
            self._eq = np.empty(m, dtype=bool)
        return self._d[:m], self._eq[:m]

    def _update(self, acc: ChannelChecks, x: np.ndarray) -> None:
        """ChannelChecks.update, step for step, with the savings above."""
        valid = acc.add_counts(x)
        if valid is None:
            return
        v, gidx, offset = valid
        cmax = float(_MAX(v))
        cmin = float(_MIN(v))
        # steps and zero steps, in the scratch buffers
        d, eq = self._scratch(v.size - 1)
        np.subtract(v[1:], v[:-1], out=d)
        np.equal(d, 0.0, out=eq)
        z = eq.nonzero()[0]  # v[i + 1] == v[i] (finite values)
        # extremes and flat samples at the extremes (saturation)
        if cmax >= acc.vmax:
            flat = _flat_at(v, z, eq, cmax)
            acc.flat_max = flat if cmax > acc.vmax else acc.flat_max + flat
            acc.vmax = cmax
        if cmin <= acc.vmin:
            flat = _flat_at(v, z, eq, cmin)
            acc.flat_min = flat if cmin < acc.vmin else acc.flat_min + flat
            acc.vmin = cmin
        acc.add_range(v, cmin, cmax, gidx, offset)
        if acc.range is not None:  # robust extremes: reported for channels with a range only
            acc.add_robust_extremes(v)
        acc.add_runs(v, z, d.size)
        if acc.wrap:
            d = _wrap_fast(d)
        _spikes(acc, v, d, gidx, offset)
        acc.prev = float(v[-1])


def _flat_at(v: np.ndarray, z: np.ndarray, eq: np.ndarray, ext: float) -> int:
    """Samples equal to ``ext`` whose predecessor is ``ext`` (``z``, ``eq``: the zero steps of
    ``v`` as indices and as a mask; ``_flat_count`` without its passes)."""
    if z.size == 0:
        return 0
    if 8 * z.size > v.size:  # many zero steps: the mask costs less than the gather
        return int(np.count_nonzero((v[:-1] == ext) & eq))
    return int(np.count_nonzero(v.take(z) == ext))


def _wrap_fast(d: np.ndarray) -> np.ndarray:
    """``channel._wrap(d)`` bit for bit; ``remainder`` only where ``d + pi`` is not in [0, 2 pi)."""
    y = d + math.pi
    out = (y < 0.0) | (y >= 2 * math.pi)
    if out.any():
        y[out] = np.remainder(y[out], 2 * math.pi)
    y -= math.pi
    return y


def _spikes(
    acc: ChannelChecks, v: np.ndarray, d: np.ndarray, gidx: np.ndarray | None, offset: int
) -> None:
    """Spikes as ChannelChecks._spikes; ``abs`` and the search only when a step rises above the
    threshold (one of a spike's two steps does)."""
    if d.size >= 64:  # robust step scale from this chunk, else the last one
        sample = np.abs(d[::_DECIMATE] if d.size >= 16 * _DECIMATE else d)
        sample.partition(sample.size // 2)  # median as _median, in place (a new array)
        scale = 1.4826 * float(sample[sample.size // 2])
        if scale == 0.0:
            nz = sample[sample > 0]
            scale = _median(nz) if nz.size else 0.0
        acc.scale = scale
    thr = acc.th.spike_k * acc.scale if acc.scale else None
    hits: list[int] = []  # sample indices in v (negative: before this chunk)
    # across the chunk border: every candidate there has the border step on one side
    if (
        thr is not None
        and acc.tail.size
        and (acc.wrap or abs(float(v[0]) - float(acc.tail[-1])) > thr)
    ):
        w = np.concatenate((acc.tail, v[:2]))
        wd = _wrap(np.diff(w)) if acc.wrap else np.diff(w)
        for j in range(1, w.size - 1):
            if j < acc.tail.size - 1:
                continue  # already judged in the previous chunk
            a, b = wd[j - 1], wd[j]
            if abs(a) > thr and abs(b) > thr and np.sign(a) != np.sign(b):
                hits.append(j - acc.tail.size)
    # (border hits are at k <= 0, inside hits at k >= 1: no hit is counted twice)
    n_hits, first = len(hits), min(hits) if hits else None
    if thr is not None and d.size >= 2 and float(_MAX(d)) > thr:
        big = np.abs(d) > thr
        n_big = int(np.count_nonzero(big))
        if thr >= 0.0 and 8 * n_big > d.size:  # many candidates: masks, not index arrays
            # both steps big (so nonzero) with opposite signs; hit[i]: sample i + 1
            neg = d < 0.0
            hit = big[:-1] & big[1:] & (neg[:-1] != neg[1:])
            n_in = int(np.count_nonzero(hit))
            n_hits += n_in
            if first is None and n_in:
                first = int(np.argmax(hit)) + 1
        elif n_big >= 2:
            big_i = big.nonzero()[0]
            pair = big_i[:-1][np.diff(big_i) == 1]
            if pair.size:
                inside = pair[np.sign(d[pair]) != np.sign(d[pair + 1])]
                n_hits += int(inside.size)
                if first is None and inside.size:
                    first = int(inside[0]) + 1
    acc.n_spikes += n_hits
    if acc.first_spike is None and first is not None:
        if first < 0:
            acc.first_spike = acc.tail_idx[first]
        else:
            acc.first_spike = int(gidx[first]) if gidx is not None else offset + first
    acc.tail = v[-2:].copy() if v.size >= 2 else np.concatenate((acc.tail, v))[-2:]
    if gidx is not None:
        idx_new = gidx[-2:].tolist()
    else:
        idx_new = list(range(max(offset, offset + v.size - 2), offset + v.size))
    acc.tail_idx = (acc.tail_idx + idx_new)[-2:]
