"""Data-quality checks: pure, vectorised, chunk-wise accumulators with named verdicts.

``check_time(t_ns)`` and ``check_channel(name, x, dt_s=...)`` run on whole arrays;
:class:`TimeChecks` and :class:`ChannelChecks` accumulate chunk by chunk (``update``) and give
the same results at ``results()``; :class:`BlockChecks` updates all the channels of a chunk at
once (fewer passes, same results). Verdicts are ``pass``/``warn``/``fail`` (ftdb.vocab.VERDICTS).
"""

from ingest.quality.block import BlockChecks
from ingest.quality.channel import ChannelChecks, check_channel
from ingest.quality.limits import DISCRETE, RANGES, UNIT_MIXUPS
from ingest.quality.result import CheckResult, Thresholds, worst
from ingest.quality.timebase import TimeChecks, check_time

CHECK_NAMES: tuple[str, ...] = (
    "time_monotonic",
    "time_unique",
    "sample_jitter",
    "gaps",
    "nan_inf",
    "frozen",
    "spikes",
    "range",
    "unit_plausibility",
    "saturation",
)

__all__ = [
    "CHECK_NAMES",
    "BlockChecks",
    "DISCRETE",
    "RANGES",
    "UNIT_MIXUPS",
    "ChannelChecks",
    "CheckResult",
    "Thresholds",
    "TimeChecks",
    "check_channel",
    "check_time",
    "worst",
]
