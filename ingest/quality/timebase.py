"""Time-base checks of one rate group: monotonic, unique, sample-rate jitter, gaps.

:class:`TimeChecks` accumulates over chunks of int64 nanosecond times (``update``) and gives
the named results at ``results()``; :func:`check_time` does both for a whole array.
Checks: ``time_monotonic`` (fail on any decrease), ``time_unique`` (fail on repeated stamps),
``sample_jitter`` (std of the regular steps over the nominal step), ``gaps`` (steps longer than
``gap_factor`` nominal steps: count, longest, time lost; gaps longer than ``segment_gap_s``
are time jumps that split the group into segments, listed with their times).
"""

from __future__ import annotations

import numpy as np

from ingest.quality.result import CheckResult, Thresholds

__all__ = ["MAX_JUMPS", "TimeChecks", "check_time"]

MAX_JUMPS = 10_000  # time jumps kept (their segments); more fail the gaps check
MAX_SHOWN = 100  # segments listed in the gaps check's figures


class TimeChecks:
    """Accumulator of the time-base checks of one group."""

    def __init__(self, group: str | None = None, thresholds: Thresholds | None = None) -> None:
        self.group = group
        self.th = thresholds or Thresholds()
        self.n = 0
        self.first: int | None = None
        self.last: int | None = None
        self.dt_nominal: float | None = None  # ns
        self.n_decreasing = 0
        self.first_decrease: int | None = None  # 0-based sample index
        self.n_duplicate = 0
        self.n_regular = 0
        self.dev_sum = 0.0
        self.dev_sq = 0.0
        self.dev_max = 0.0
        self.n_gaps = 0
        self.gap_max = 0.0
        self.gap_lost = 0.0
        self.gap_max_within = 0.0  # longest gap that is not a time jump [ns]
        self.n_jumps = 0
        self.jump_time = 0.0  # ns between segments
        self.jumps: list[tuple[int, int]] = []  # (last time before, first time after) [ns]

    def update(self, t: np.ndarray) -> None:
        """Add the next chunk of times [int64 ns]."""
        t = np.asarray(t)
        if t.size == 0:
            return
        if self.last is not None:
            d = np.diff(t, prepend=np.int64(self.last))
            base = self.n - 1
        else:
            d = np.diff(t)
            base = 0
            self.first = int(t[0])
        if self.dt_nominal is None:
            pos = d[d > 0]
            if pos.size:
                self.dt_nominal = float(np.median(pos))
        prev_last = self.last
        self.n += int(t.size)
        self.last = int(t[-1])
        if d.size == 0:
            return
        neg = d < 0
        n_neg = int(np.count_nonzero(neg))
        if n_neg:
            if self.first_decrease is None:
                self.first_decrease = base + int(np.argmax(neg)) + 1
            self.n_decreasing += n_neg
        self.n_duplicate += int(np.count_nonzero(d == 0))
        if self.dt_nominal is None:
            return
        nom = self.dt_nominal
        df = d.astype(np.float64)
        gap = df > self.th.gap_factor * nom
        n_gap = int(np.count_nonzero(gap))
        if n_gap:
            g = df[gap]
            self.n_gaps += n_gap
            self.gap_max = max(self.gap_max, float(g.max()))
            jump = g > max(self.th.segment_gap_s * 1e9, self.th.gap_factor * nom)
            if not jump.all():
                self.gap_lost += float((g[~jump] - nom).sum())
                self.gap_max_within = max(self.gap_max_within, float(g[~jump].max()))
            if jump.any():
                self._add_jumps(t, np.flatnonzero(gap)[jump], g[jump], prev_last)
            reg = df[(df > 0) & ~gap] - nom
        else:
            reg = df[df > 0] - nom if self.n_duplicate or n_neg else df - nom
        if reg.size:
            self.n_regular += int(reg.size)
            self.dev_sum += float(reg.sum())
            self.dev_sq += float(np.einsum("i,i->", reg, reg))
            self.dev_max = max(self.dev_max, float(np.abs(reg).max()))

    def _add_jumps(
        self, t: np.ndarray, idx: np.ndarray, steps: np.ndarray, prev_last: int | None
    ) -> None:
        """Record the jumps of a chunk: ``idx`` into its steps (step k ends at t[k + 1] for
        a first chunk, at t[k] after a previous one whose last time is ``prev_last``)."""
        self.n_jumps += int(idx.size)
        self.jump_time += float(steps.sum())
        room = MAX_JUMPS - len(self.jumps)
        if room <= 0:
            return
        idx = idx[:room]
        after = t[idx] if prev_last is not None else t[idx + 1]
        before = after - steps[: idx.size].astype(np.int64)
        self.jumps.extend(zip(before.tolist(), after.tolist(), strict=True))

    def segments_ns(self) -> list[tuple[int, int]]:
        """(first, last) time [ns] of each segment between the time jumps, in order."""
        if self.first is None or self.last is None:
            return []
        starts = [self.first] + [b for _a, b in self.jumps]
        ends = [a for a, _b in self.jumps] + [self.last]
        return list(zip(starts, ends, strict=True))

    @property
    def duration_s(self) -> float:
        """Time from first to last sample [s]."""
        if self.first is None or self.last is None:
            return 0.0
        return (self.last - self.first) * 1e-9

    @property
    def rate_hz(self) -> float | None:
        """Nominal sample rate [Hz] (median step), None with fewer than two samples."""
        return None if not self.dt_nominal else 1e9 / self.dt_nominal

    def results(self) -> list[CheckResult]:
        """The four named time-base results."""
        th, g = self.th, self.group
        base = {"n_samples": self.n, "duration_s": self.duration_s, "rate_hz": self.rate_hz}
        out = [
            CheckResult(
                "time_monotonic",
                "fail" if self.n_decreasing else "pass",
                {**base, "n_decreasing": self.n_decreasing, "first_index": self.first_decrease},
                f"time decreases {self.n_decreasing} times (first at sample {self.first_decrease})"
                if self.n_decreasing
                else "time never decreases",
                group=g,
            ),
            CheckResult(
                "time_unique",
                "fail" if self.n_duplicate else "pass",
                {"n_duplicate": self.n_duplicate},
                f"{self.n_duplicate} repeated time stamps" if self.n_duplicate else "all unique",
                group=g,
            ),
        ]
        if self.dt_nominal is None or self.n_regular == 0:
            out.append(
                CheckResult("sample_jitter", "warn", base, "too few samples to judge", group=g)
            )
            out.append(CheckResult("gaps", "pass", {"n_gaps": 0}, "no gaps", group=g))
            return out
        nom = self.dt_nominal
        mean = self.dev_sum / self.n_regular
        std = float(np.sqrt(max(self.dev_sq / self.n_regular - mean * mean, 0.0)))
        rel = std / nom
        verdict = "fail" if rel > th.jitter_fail else "warn" if rel > th.jitter_warn else "pass"
        out.append(
            CheckResult(
                "sample_jitter",
                verdict,
                {
                    "dt_nominal_s": nom * 1e-9,
                    "dt_std_s": std * 1e-9,
                    "dt_max_dev_s": self.dev_max * 1e-9,
                    "relative_jitter": rel,
                },
                f"step std {rel:.2%} of the nominal {nom * 1e-9:.6g} s",
                group=g,
            )
        )
        out.append(self._gaps_result())
        return out

    def _gaps_result(self) -> CheckResult:
        """``gaps``: fail when more than ``gap_fail_fraction`` of the segments' time is lost
        in gaps (or past ``MAX_JUMPS`` jumps); time jumps alone warn, with their segments."""
        th = self.th
        covered = self.duration_s - self.jump_time * 1e-9
        lost_frac = self.gap_lost * 1e-9 / covered if covered > 0 else 0.0
        n_inner = self.n_gaps - self.n_jumps
        segs = [(a / 1e9, b / 1e9) for a, b in self.segments_ns()]
        figures = {
            "n_gaps": self.n_gaps,
            "longest_gap_s": self.gap_max * 1e-9,
            "longest_gap_within_segments_s": self.gap_max_within * 1e-9,
            "time_lost_s": self.gap_lost * 1e-9,
            "time_lost_fraction": lost_frac,
            "n_segments": self.n_jumps + 1,
            "time_between_segments_s": self.jump_time * 1e-9,
            "segments_s": [[a, b] for a, b in segs[:MAX_SHOWN]],
        }
        fail = lost_frac > th.gap_fail_fraction or self.n_jumps > MAX_JUMPS
        verdict = "pass" if not self.n_gaps else "fail" if fail else "warn"
        parts = []
        if self.n_jumps:
            shown = ", ".join(f"{a:.6g}-{b:.6g} s" for a, b in segs[:5])
            more = f" and {len(segs) - 5} more" if len(segs) > 5 else ""
            parts.append(
                f"{self.n_jumps + 1} segments between time jumps over {th.segment_gap_s:g} s: "
                f"{shown}{more}"
            )
        if n_inner:
            parts.append(
                f"{n_inner} gaps{' within the segments' if self.n_jumps else ''}, longest "
                f"{self.gap_max_within * 1e-9:.3g} s, {lost_frac:.2%} of the time lost"
            )
        msg = "; ".join(parts) if parts else "no gaps"
        if self.n_jumps > MAX_JUMPS:
            msg = f"time base jumps {self.n_jumps} times (more than {MAX_JUMPS}); " + msg
        return CheckResult("gaps", verdict, figures, msg, group=self.group)


def check_time(
    t_ns: np.ndarray, *, group: str | None = None, thresholds: Thresholds | None = None
) -> list[CheckResult]:
    """Time-base checks of a whole array of int64 nanosecond times."""
    acc = TimeChecks(group, thresholds)
    acc.update(t_ns)
    return acc.results()
