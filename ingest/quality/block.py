"""Channel checks of all the channels of a chunk in one call, with fewer passes per channel.

:class:`BlockChecks` updates a list of :class:`ChannelChecks` accumulators from one chunk's
columns and leaves each accumulator in the state its own ``update`` would (the same
``results()`` and ``stats()``, tests/test_quality_block.py; the 1-99 % sample extremes are kept
only for channels with a range, the only ones that report them). What it saves per channel:

* the steps and the zero-step mask go into scratch buffers shared by all channels (no new
  arrays of the chunk's size);
* flat samples at the extremes (saturation) come from the zero steps already found for the
  frozen check (a flat sample at ``ext`` is a zero step from ``ext``), not from two more passes;
* spikes: the same :class:`ingest.quality.spikes.SpikeFinder` (its candidate search is skipped
  for a chunk without a step above 0.4 least thresholds).

The columns stay separate arrays: stacking them into one 2-D array costs a copy of the chunk
(about 30 ms for 220 channels of 65,536 rows) that column-wise reductions do not win back.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ingest.quality.channel import ChannelChecks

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

    def update(self, columns: Sequence[np.ndarray], t_ns: np.ndarray | None = None) -> None:
        """Add one chunk: ``columns[i]`` (1-D float, NaN = no sample) for ``channels[i]``,
        and the chunk's times [int64 ns] when known (spike times)."""
        if len(columns) != len(self.channels):
            raise ValueError(f"{len(columns)} columns for {len(self.channels)} channels")
        # values near the float limits overflow in sums and steps: counted, not warned about
        with np.errstate(over="ignore", invalid="ignore"):
            for acc, x in zip(self.channels, columns, strict=True):
                self._update(acc, np.asarray(x, dtype=np.float64), t_ns)

    def _scratch(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        if self._d.size < m:
            self._d = np.empty(m)
            self._eq = np.empty(m, dtype=bool)
        return self._d[:m], self._eq[:m]

    def _update(self, acc: ChannelChecks, x: np.ndarray, t_ns: np.ndarray | None) -> None:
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
        acc.spikes.update(v, gidx, offset, t_ns, d)
        acc.prev = float(v[-1])


def _flat_at(v: np.ndarray, z: np.ndarray, eq: np.ndarray, ext: float) -> int:
    """Samples equal to ``ext`` whose predecessor is ``ext`` (``z``, ``eq``: the zero steps of
    ``v`` as indices and as a mask; ``_flat_count`` without its passes)."""
    if z.size == 0:
        return 0
    if 8 * z.size > v.size:  # many zero steps: the mask costs less than the gather
        return int(np.count_nonzero((v[:-1] == ext) & eq))
    return int(np.count_nonzero(v.take(z) == ext))
