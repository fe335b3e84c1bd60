"""The ``spikes`` check: isolated outliers judged against a local robust model of the signal.

A sample ``x[i]`` is a spike when its residual from a local line exceeds ``spike_k`` times a
robust scale (a Hampel filter on the residual of a local linear model):

* the local line passes through the medians of the ``SPIKE_HALF`` samples before and of the
  ``SPIKE_HALF`` samples after ``i`` (``x[i]`` itself left out), so a ramp is followed exactly
  and the sample is compared with what its neighbours on both sides say;
* the threshold is the largest of: ``spike_k`` times the local scale (1.4826 MAD of the
  neighbours' residuals from that line: large at input corners, steps and fast motion, where
  the line is a poor model), ``spike_k`` times the channel's noise (from the chunk's second
  differences: the larger of 1.4826 MAD / sqrt(6) and, from 500 differences on, the 95th
  percentile / (1.96 sqrt(6)), so heavy-tailed noise such as timing jitter is noise; spikes
  denser than about 1.5 % of the samples count as noise too), and the channel's resolution
  floor (``SPIKE_FLOOR`` per SI unit, or 3 quantisation steps when most differences are 0).

A step is not a spike (its residual is half the step, the local scale a third of it); neither
is a rate-limited corner (residual about 1.4 local scales), nor white noise (residual about one
noise sigma). One or two samples standing out of a steady or ramping signal are spikes.

Only candidates are judged in full: samples whose second difference exceeds the least
threshold (``spike_k`` times the noise, or the floor); a spike's is about twice its size.
Samples are judged once their ``SPIKE_HALF`` later neighbours are in (across chunk borders).
The first and last ``SPIKE_HALF`` samples of a channel are not judged: with neighbours on one
side only, a spike cannot be told from a step.
"""

from __future__ import annotations

import math

import numpy as np

from ingest.quality.result import Thresholds

__all__ = ["MAX_TIMES", "MIN_SAMPLES_FAIL", "SPIKE_FLOOR", "SPIKE_HALF", "SpikeFinder"]

SPIKE_HALF = 3  # neighbours on each side in the local model (the vectorised judge needs 3)
MAX_TIMES = 50  # spike times (and rows) listed in the figures
MIN_SAMPLES_FAIL = 200  # fewer valid samples: spikes warn (a fraction of a few is doubtful)
_DECIMATE = 32
_MAD = 1.4826
SPIKE_FLOOR: dict[str, float] = {
    "rad": 1e-4,  # 0.006 deg
    "rad/s": 1e-4,
    "m/s^2": 1e-3,
    "m/s": 0.01,
    "m": 0.05,
    "Pa": 0.5,
    "K": 0.01,
    "kg": 0.01,
}
"""Least spike size [SI unit of the channel]: below the resolution of flight-test sensors."""


def _median3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Element-wise median of three arrays."""
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


def _wrap(d: np.ndarray) -> np.ndarray:
    return np.remainder(d + math.pi, 2 * math.pi) - math.pi


class SpikeFinder:
    """Spike search over chunks of one channel's valid samples (with their rows and times)."""

    def __init__(
        self, unit: str = "", *, wrap: bool = False, thresholds: Thresholds | None = None
    ) -> None:
        self.th = thresholds or Thresholds()
        self.wrap = wrap
        self.floor = SPIKE_FLOOR.get(unit, 0.0)
        self.noise = 0.0  # robust noise sigma (last chunk of >= 66 samples, or the first)
        self.quantum = 0.0
        self.n_spikes = 0
        self.rows: list[int] = []
        self.times: list[float] = []
        self._v = np.empty(0)  # last 2 SPIKE_HALF samples: context, then not yet judged
        self._rows = np.empty(0, dtype=np.int64)  # their rows
        self._t = np.empty(0)  # and times [s]
        self._judged = 0  # samples of _v already judged
        self._started = False
        self._chunk: tuple = (0, None, 0, None)  # (kept samples, gidx, offset, t_ns)

    @property
    def first_row(self) -> int | None:
        """Row of the first spike (None without spikes)."""
        return self.rows[0] if self.rows else None

    def update(
        self,
        v: np.ndarray,
        gidx: np.ndarray | None,
        offset: int,
        t_ns: np.ndarray | None = None,
        d: np.ndarray | None = None,
    ) -> None:
        """Add a chunk: its finite values ``v``, their rows in the record (``gidx``, or None
        when the chunk has every row, from row ``offset``), the chunk's times [ns] or None,
        and ``np.diff(v)`` when the caller has it."""
        if v.size == 0:
            return
        if self.wrap:  # continue the unwrapped angle from the previous chunk
            prev = float(self._v[-1]) if self._v.size else float(v[0])
            v = prev + np.cumsum(_wrap(np.diff(v, prepend=prev)))
            d = None
        h = SPIKE_HALF
        n_old = self._v.size
        self._chunk = (n_old, gidx, offset, t_ns)
        self._scale(v)
        least = self._least()
        lo = self._judged if self._started else 0
        if n_old:  # the kept samples and the first of this chunk (windows across the border)
            w = np.concatenate((self._v, v[: 2 * h]))
            self._judge(w, lo, n_old + h if v.size > 2 * h else w.size - h, least, 0)
        if v.size > 2 * h:
            self._judge(v, h, v.size - h, least, n_old, np.diff(v) if d is None else d)
        n = n_old + v.size
        keep = min(n, 2 * h)
        self._rows, self._t = self._kept(n, keep)
        self._v = v[-keep:].copy() if v.size >= keep else np.concatenate((self._v, v))[-keep:]
        self._judged = max(0, keep - (n - max(n - h, lo)))
        self._chunk = (keep, None, 0, None)  # the kept samples only, until the next chunk
        self._started = True

    def finish(self) -> tuple[int, list[int], list[float]]:
        """(count, rows, times [s]) of the spikes found (the last SPIKE_HALF samples, without
        later neighbours, are not judged)."""
        return self.n_spikes, list(self.rows), list(self.times)

    def _kept(self, n: int, keep: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows and times [s] of the last ``keep`` of the window's ``n`` samples."""
        n_old, gidx, offset, t_ns = self._chunk
        j0 = n - keep - n_old  # first kept sample's index in the chunk (negative: older)
        old = max(0, -j0)
        j = np.arange(max(j0, 0), n - n_old)
        rows = gidx[j] if gidx is not None else offset + j
        times = t_ns[rows - offset] / 1e9 if t_ns is not None else np.full(j.size, np.nan)
        return (
            np.concatenate((self._rows[n_old - old :], rows)).astype(np.int64),
            np.concatenate((self._t[n_old - old :], times)),
        )

    def _row(self, i: int) -> int:
        """Record row of sample i of the current window (kept samples, then the chunk)."""
        n_old, gidx, offset, _t = self._chunk
        if i < n_old:
            return int(self._rows[i])
        j = i - n_old
        return int(gidx[j]) if gidx is not None else offset + j

    def _time(self, i: int) -> float:
        """Time [s] of sample i of the current window (NaN when the times are not known)."""
        n_old, _gidx, offset, t_ns = self._chunk
        if i < n_old:
            return float(self._t[i])
        if t_ns is None:
            return math.nan
        return float(t_ns[self._row(i) - offset]) / 1e9

    # -- internals ------------------------------------------------------------------------
    def _scale(self, v: np.ndarray) -> None:
        """Noise sigma and quantum from the chunk's second differences (of a long chunk every
        k-th, k <= 32, at least ~2000): the larger of 1.4826 MAD / sqrt(6) and, from 500
        differences on, their 95th percentile / (1.96 sqrt(6)): heavy-tailed noise (timing
        jitter) is noise, input corners (well under 5 % of the samples) are not."""
        if v.size < 8 or (v.size < 66 and self.noise > 0.0):
            return
        step = max(1, min(_DECIMATE, v.size // 2048))  # at least ~2000 differences kept
        m = (v.size - 3) // step + 1
        dd = np.abs(v[2::step][:m] - 2.0 * v[1::step][:m] + v[::step][:m])
        dd = dd[np.isfinite(dd)]
        if dd.size == 0:
            return
        k, k95 = dd.size // 2, int(0.95 * (dd.size - 1))
        part = np.partition(dd, (k, k95))
        med = float(part[k])
        noise = _MAD * med / math.sqrt(6.0)
        if dd.size >= 500:
            noise = max(noise, float(part[k95]) / (1.96 * math.sqrt(6.0)))
        nz = dd[dd > 0]  # quantised: most differences 0, many (5 %, 20) of a quantum or more
        self.quantum = float(nz.min()) if med == 0.0 and nz.size >= max(20, 0.05 * dd.size) else 0.0
        self.noise = noise

    def _least(self) -> float:
        """The least spike threshold: spike_k times the noise, or the resolution floor."""
        return max(self.th.spike_k * self.noise, self.floor, 3.0 * self.quantum)

    def _judge(
        self,
        w: np.ndarray,
        lo: int,
        hi: int,
        least: float,
        shift: int,
        d: np.ndarray | None = None,
    ) -> None:
        """Judge samples lo..hi-1 of ``w`` (those with SPIKE_HALF neighbours in it), whose
        sample i is sample ``i + shift`` of the window (kept samples, then the chunk).
        Candidates: second differences above ``least`` (a spike's is about twice its size)."""
        h = SPIKE_HALF
        lo, hi = max(lo, h), min(hi, w.size - h)
        if hi <= lo:
            return
        if d is None:
            d = np.diff(w)
        if float(d.max()) - float(d.min()) <= least:  # |second difference| <= max - min
            return
        dd = np.subtract(d[1:], d[:-1])
        np.abs(dd, out=dd)
        cand = np.flatnonzero(dd > least) + 1
        cand = cand[(cand >= lo) & (cand < hi)]
        if cand.size == 0:
            return
        for i in cand[self._spikes_inner(w, cand, least)].tolist():
            self.n_spikes += 1
            if len(self.rows) < MAX_TIMES:
                self.rows.append(self._row(i + shift))
                self.times.append(self._time(i + shift))

    def _spikes_inner(self, w: np.ndarray, c: np.ndarray, least: float) -> np.ndarray:
        """Mask of the candidates ``c`` (all with SPIKE_HALF neighbours on both sides) that
        are spikes."""
        h = SPIKE_HALF
        offs = np.concatenate((np.arange(-h, 0), np.arange(1, h + 1)))
        nb = w[c[:, None] + offs[None, :]]
        m_l = _median3(nb[:, 0], nb[:, 1], nb[:, 2])
        m_r = _median3(nb[:, 3], nb[:, 4], nb[:, 5])
        pred = 0.5 * (m_l + m_r)
        slope = (m_r - m_l) / (h + 1.0)
        res = np.abs(nb - (pred[:, None] + slope[:, None] * offs[None, :]))
        res.sort(axis=1)
        local = _MAD * 0.5 * (res[:, 2] + res[:, 3])  # median of the six
        r = w[c] - pred
        return np.abs(r) > np.maximum(self.th.spike_k * local, least)
