"""Per-channel checks and statistics, accumulated over chunks.

Named checks (each a :class:`CheckResult` with figures):

``nan_inf``
    Inf samples (fail) and missing samples (NaN). A channel sampled slower than its group
    (blank rows between its samples, stride k) expects ``n / k`` samples; missing ones are
    counted against that.
``frozen``
    Longest run of identical consecutive values [s]; warn above ``frozen_s`` (or when the
    whole record is constant) for channels that are not discrete.
``spikes``
    Isolated outliers against a local robust model of the signal (``ingest.quality.spikes``:
    residual from a local line through the neighbours' medians over ``spike_k`` local robust
    scales, the channel's noise and resolution floor; wrapping angles such as psi unwrapped).
    Spikes across chunk borders are found too; figures list their rows and times.
``range``
    Samples outside the physical range of the canonical channel (``limits.RANGES``, or the
    profile's ``range``).
``unit_plausibility``
    When the range check fails, whether the values would fit after a usual unit mix-up
    (deg vs rad, hPa vs Pa, degC vs K, kt vs m/s, ...): fail naming the likely mix-up.
``saturation``
    Flat samples (equal to their predecessor) at the channel's extreme value: a sensor or
    recorder limit. Warn above ``saturation_fraction`` of the samples.

Work per chunk is a few vectorised passes over the channel; percentiles use every 32nd sample.
:class:`ingest.quality.block.BlockChecks` gives these accumulators the same state with fewer
passes (ingest uses it); this class stays the reference.
"""

from __future__ import annotations

import math

import numpy as np

from ingest.quality.limits import DISCRETE, RANGES, UNIT_MIXUPS, WRAPPED
from ingest.quality.result import CheckResult, Thresholds
from ingest.quality.spikes import MIN_SAMPLES_FAIL, SpikeFinder

__all__ = ["ChannelChecks", "check_channel"]

_DECIMATE = 32  # sampled statistics (percentiles, step scale) use every 32nd sample


class ChannelChecks:
    """Accumulator of one channel's statistics and checks.

    ``canonical``: canonical name (selects range and discreteness), ``unit``: stored SI unit,
    ``value_range``: (min, max) overriding the built-in range.
    """

    def __init__(
        self,
        name: str,
        *,
        canonical: str | None = None,
        unit: str = "",
        value_range: tuple[float, float] | None = None,
        group: str | None = None,
        thresholds: Thresholds | None = None,
    ) -> None:
        self.name = name
        self.canonical = canonical
        self.unit = unit
        self.range = value_range or (RANGES.get(canonical) if canonical else None)
        self.group = group
        self.th = thresholds or Thresholds()
        self.discrete = canonical in DISCRETE
        self.wrap = canonical in WRAPPED
        self.n = 0
        self.n_valid = 0
        self.n_nan = 0
        self.n_inf = 0
        self.first_idx: int | None = None
        self.last_idx: int | None = None
        self.min_stride: int | None = None
        self.mean = 0.0
        self.m2 = 0.0
        self.vmin = math.inf
        self.vmax = -math.inf
        self.flat_max = 0
        self.flat_min = 0
        self.n_out = 0
        self.first_out: int | None = None
        self.p_lo = math.inf
        self.p_hi = -math.inf
        self.longest_run = 0  # identical-value steps in the longest run
        self.run = 0  # current trailing run
        self.prev: float | None = None
        self.spikes = SpikeFinder(unit, wrap=self.wrap, thresholds=self.th)

    # -- accumulation ---------------------------------------------------------------------
    def add_counts(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, int] | None:
        """First step of every update (also of :class:`~ingest.quality.block.BlockChecks`):
        count the chunk's samples, NaN and Inf, the stride of the valid samples, and merge the
        moments. Returns (finite values, their row indices in the record or None when every
        sample is finite, the chunk's first row), or None for a chunk without finite values."""
        n = int(x.size)
        if n == 0:
            return None
        offset = self.n
        self.n += n
        total = float(np.add.reduce(x))
        if math.isfinite(total):  # no NaN and no Inf: one pass instead of two
            v, gidx, n_fin = x, None, n
        else:  # (or a sum that overflowed: counted the long way, same results)
            idx = np.flatnonzero(np.isfinite(x))
            n_fin = int(idx.size)
            if n_fin < n:
                n_nan = int(np.count_nonzero(np.isnan(x)))
                self.n_nan += n_nan
                self.n_inf += n - n_fin - n_nan
                v = x.take(idx)
                gidx = idx + offset
                total = float(v.sum())
            else:
                v, gidx = x, None
        if n_fin == 0:
            return None
        # sampling stride of the valid samples (1 for a dense channel)
        if gidx is None:
            first, last, stride = offset, offset + n - 1, 1 if n > 1 else None
        else:
            first, last = int(gidx[0]), int(gidx[-1])
            steps = np.diff(gidx)
            stride = int(steps.min()) if steps.size else None
        if self.last_idx is not None:
            s0 = first - self.last_idx
            stride = s0 if stride is None else min(stride, s0)
        if stride is not None:
            self.min_stride = stride if self.min_stride is None else min(self.min_stride, stride)
        if self.first_idx is None:
            self.first_idx = first
        self.last_idx = last
        # moments (Chan et al. merge)
        m = total / n_fin
        # einsum, not np.dot: BLAS threads spin badly on a loaded machine
        m2 = max(float(np.einsum("i,i->", v, v)) - n_fin * m * m, 0.0)
        na = self.n_valid
        nb = n_fin
        delta = m - self.mean
        tot = na + nb
        self.mean += delta * nb / tot
        self.m2 += m2 + delta * delta * na * nb / tot
        self.n_valid = tot
        return v, gidx, offset

    def update(self, x: np.ndarray, t_ns: np.ndarray | None = None) -> None:
        """Add the next chunk of samples (1-D float array; NaN = no sample), with the
        chunk's times [int64 ns] when known (spike times)."""
        with np.errstate(over="ignore", invalid="ignore"):  # as BlockChecks.update
            self._update(np.asarray(x, dtype=np.float64), t_ns)

    def _update(self, x: np.ndarray, t_ns: np.ndarray | None = None) -> None:
        valid = self.add_counts(x)
        if valid is None:
            return
        v, gidx, offset = valid
        # extremes and flat samples at the extremes (saturation)
        cmax = float(v.max())
        cmin = float(v.min())
        if cmax >= self.vmax:
            flat = _flat_count(v, cmax)
            self.flat_max = flat if cmax > self.vmax else self.flat_max + flat
            self.vmax = cmax
        if cmin <= self.vmin:
            flat = _flat_count(v, cmin)
            self.flat_min = flat if cmin < self.vmin else self.flat_min + flat
            self.vmin = cmin
        self.add_range(v, cmin, cmax, gidx, offset)
        self.add_robust_extremes(v)
        # steps: frozen runs; spikes
        d = np.diff(v)
        self._runs(v, d)
        self.spikes.update(v, gidx, offset, t_ns, d)
        self.prev = float(v[-1])

    def add_range(
        self, v: np.ndarray, cmin: float, cmax: float, gidx: np.ndarray | None, offset: int
    ) -> None:
        """Samples outside the physical range, and the first one's row (``v``: the chunk's
        valid samples, ``cmin``/``cmax`` their extremes, ``gidx``/``offset`` their rows)."""
        if self.range is not None and (cmin < self.range[0] or cmax > self.range[1]):
            out = (v < self.range[0]) | (v > self.range[1])
            self.n_out += int(np.count_nonzero(out))
            if self.first_out is None:
                i = int(np.argmax(out))
                self.first_out = int(gidx[i]) if gidx is not None else offset + i

    def add_robust_extremes(self, v: np.ndarray) -> None:
        """1 % and 99 % points of a decimated sample (unit plausibility)."""
        sample = v[::_DECIMATE] if v.size >= 16 * _DECIMATE else v
        k1, k2 = int(0.01 * (sample.size - 1)), int(0.99 * (sample.size - 1))
        part = np.partition(sample, [k1, k2])
        self.p_lo = min(self.p_lo, float(part[k1]))
        self.p_hi = max(self.p_hi, float(part[k2]))

    def _runs(self, v: np.ndarray, d: np.ndarray) -> None:
        self.add_runs(v, np.flatnonzero(d == 0), d.size)  # step i joins v[i] and v[i+1]

    def add_runs(self, v: np.ndarray, z: np.ndarray, n_steps: int) -> None:
        """Longest and trailing run of identical values (frozen check) from the chunk's valid
        samples ``v``, the indices ``z`` of its zero steps and its number of steps."""
        eq_first = self.prev is not None and v[0] == self.prev
        if z.size == 0:
            lead = 0
            longest_inside = 0
            trail = 0
        else:
            breaks = np.flatnonzero(np.diff(z) != 1)
            starts = np.concatenate(([0], breaks + 1))
            ends = np.concatenate((breaks, [z.size - 1]))
            lengths = ends - starts + 1
            longest_inside = int(lengths.max())
            lead = int(lengths[0]) if z[0] == 0 else 0
            trail = int(lengths[-1]) if z[-1] == n_steps - 1 else 0
        if eq_first:
            carried = self.run + 1
            if lead == n_steps:  # the whole chunk continues the run
                self.run = carried + lead
                self.longest_run = max(self.longest_run, self.run)
                return
            self.longest_run = max(self.longest_run, carried + lead)
        self.longest_run = max(self.longest_run, longest_inside)
        self.run = trail if trail else 0
        if n_steps == 0 and not eq_first:
            self.run = 0

    # -- results --------------------------------------------------------------------------
    @property
    def std(self) -> float | None:
        """Standard deviation of the valid samples (None when fewer than two)."""
        return math.sqrt(self.m2 / (self.n_valid - 1)) if self.n_valid > 1 else None

    def stats(self) -> dict[str, float | int | None]:
        """Channel statistics for the catalog: n_samples, n_nan, min, max, mean, std."""
        ok = self.n_valid > 0
        return {
            "n_samples": self.n_valid,
            "n_nan": self.n - self.n_valid,
            "min": self.vmin if ok else None,
            "max": self.vmax if ok else None,
            "mean": self.mean if ok else None,
            "std": self.std,
        }

    @property
    def stride(self) -> int:
        """Rows between consecutive samples (1 when the channel has every row)."""
        return self.min_stride or 1

    def results(self, dt_nominal_s: float | None = None) -> list[CheckResult]:
        """The six named results; ``dt_nominal_s`` is the group's nominal step [s]."""
        th = self.th
        kw = {"channel": self.name, "group": self.group}
        out: list[CheckResult] = []
        expected = math.ceil(self.n / self.stride) if self.n else 0
        missing = max(expected - self.n_valid, 0)
        frac = missing / expected if expected else 1.0
        if self.n_inf or self.n_valid == 0 or frac > th.nan_fail_fraction:
            verdict = "fail"
        elif frac > th.nan_warn_fraction:
            verdict = "warn"
        else:
            verdict = "pass"
        out.append(
            CheckResult(
                "nan_inf",
                verdict,
                {
                    "n_rows": self.n,
                    "n_valid": self.n_valid,
                    "n_nan": self.n_nan,
                    "n_inf": self.n_inf,
                    "stride": self.stride,
                    "missing": missing,
                    "missing_fraction": frac,
                },
                f"{self.n_inf} Inf, {missing} missing of {expected} expected samples"
                if verdict != "pass"
                else "no missing samples",
                **kw,
            )
        )
        if self.n_valid == 0:
            return out
        step_s = (dt_nominal_s or 0.0) * self.stride
        run_s = self.longest_run * step_s if step_s else None
        constant = self.vmax == self.vmin
        if self.discrete:
            verdict, msg = "pass", "discrete channel: constant stretches expected"
        elif constant and self.n_valid > 1:
            verdict, msg = "warn", f"constant at {self.vmax:.6g} for the whole record"
        elif run_s is not None and run_s > th.frozen_s:
            verdict, msg = "warn", f"frozen for {run_s:.3g} s (identical values)"
        else:
            verdict, msg = "pass", "not frozen"
        out.append(
            CheckResult(
                "frozen",
                verdict,
                {"longest_run_samples": self.longest_run + 1, "longest_run_s": run_s},
                msg,
                **kw,
            )
        )
        out.append(self._spikes_result(kw))
        if self.range is not None:
            ofrac = self.n_out / self.n_valid
            verdict = (
                "pass" if not self.n_out else "fail" if ofrac > th.range_fail_fraction else "warn"
            )
            out.append(
                CheckResult(
                    "range",
                    verdict,
                    {
                        "min": self.vmin,
                        "max": self.vmax,
                        "range_min": self.range[0],
                        "range_max": self.range[1],
                        "n_outside": self.n_out,
                        "fraction": ofrac,
                        "first_row": self.first_out,
                    },
                    f"{self.n_out} samples outside [{self.range[0]:.6g}, {self.range[1]:.6g}] "
                    f"{self.unit} (min {self.vmin:.6g}, max {self.vmax:.6g})"
                    if self.n_out
                    else "within the physical range",
                    **kw,
                )
            )
            out.append(self._plausibility(ofrac, kw))
        lim = max(th.saturation_min_samples, th.saturation_fraction * self.n_valid)
        flat = max(self.flat_max, self.flat_min)
        at = self.vmax if self.flat_max >= self.flat_min else self.vmin
        verdict = "warn" if flat >= lim and not constant and not self.discrete else "pass"
        out.append(
            CheckResult(
                "saturation",
                verdict,
                {
                    "flat_at_max": self.flat_max,
                    "flat_at_min": self.flat_min,
                    "max": self.vmax,
                    "min": self.vmin,
                },
                f"{flat} flat samples at {at:.6g} {self.unit}: saturated?"
                if verdict == "warn"
                else "no saturation",
                **kw,
            )
        )
        return out

    def _spikes_result(self, kw: dict) -> CheckResult:
        """``spikes``: warn naming the first spikes' times; fail above ``spike_fail_fraction``
        of the samples (not for discrete channels)."""
        n, rows, times = self.spikes.finish()
        frac = n / self.n_valid
        fail = frac > self.th.spike_fail_fraction and not self.discrete
        few = fail and self.n_valid < MIN_SAMPLES_FAIL  # a fraction of a few samples: doubtful
        verdict = "pass" if not n else "fail" if fail and not few else "warn"
        known = [x for x in times[:5] if math.isfinite(x)]
        at = f"at {', '.join(f'{x:.6g}' for x in known)} s" if known else f"rows {rows[:5]}"
        more = f" and {n - 5} more" if n > 5 else ""
        return CheckResult(
            "spikes",
            verdict,
            {
                "n_spikes": n,
                "fraction": frac,
                "first_row": rows[0] if rows else None,
                "rows": rows,
                "times_s": [x if math.isfinite(x) else None for x in times],
            },
            (f"{n} spikes {at}{more}" if n else "no spikes")
            + (f" (only {self.n_valid} samples: not failed)" if few else ""),
            **kw,
        )

    def _plausibility(self, ofrac: float, kw: dict) -> CheckResult:
        assert self.range is not None
        lo, hi = self.range
        figures = {"p01": self.p_lo, "p99": self.p_hi, "unit": self.unit}
        if ofrac <= self.th.range_fail_fraction:
            return CheckResult(
                "unit_plausibility", "pass", figures, f"values plausible in {self.unit}", **kw
            )
        for label, factor, off in UNIT_MIXUPS.get(self.unit, ()):
            a, b = self.p_lo * factor + off, self.p_hi * factor + off
            if lo <= min(a, b) and max(a, b) <= hi:
                return CheckResult(
                    "unit_plausibility",
                    "fail",
                    {**figures, "likely": label},
                    f"values look like {label} (1-99% span {self.p_lo:.4g}..{self.p_hi:.4g})",
                    **kw,
                )
        return CheckResult(
            "unit_plausibility",
            "warn",
            figures,
            f"values outside the physical range and no usual unit mix-up explains them "
            f"(1-99% span {self.p_lo:.4g}..{self.p_hi:.4g} {self.unit})",
            **kw,
        )


def _flat_count(v: np.ndarray, ext: float) -> int:
    """Samples equal to ``ext`` whose predecessor is also ``ext``."""
    idx = np.flatnonzero(v == ext)
    if idx.size < 2:
        return 0
    return int(np.count_nonzero(np.diff(idx) == 1))


def check_channel(
    name: str,
    values: np.ndarray,
    *,
    dt_s: float | None = None,
    canonical: str | None = None,
    unit: str = "",
    value_range: tuple[float, float] | None = None,
    thresholds: Thresholds | None = None,
) -> list[CheckResult]:
    """All channel checks on a whole array (``dt_s``: the group's nominal step [s])."""
    acc = ChannelChecks(
        name, canonical=canonical, unit=unit, value_range=value_range, thresholds=thresholds
    )
    acc.update(values)
    return acc.results(dt_s)
