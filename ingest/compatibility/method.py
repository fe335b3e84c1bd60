"""Which reconstruction a maneuver gets: output error, or filter error in turbulence.

``auto`` reuses the segmentation's verdict on the maneuver: its quality flags
(``ingest/segmentation/quality.py``) hold ``turbulence`` when the rates or the normal
acceleration at trim were rough (high-pass RMS above the flag's thresholds). The same flag
makes the demo's derivative runs use filter error (``analysis/jobs/derivatives.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from .config import CompatibilityConfig
from .errors import CompatibilityError
from .filter_error import run_filter_error
from .reconstruct import reconstruct, reconstruct_record
from .result import CompatibilityResult

__all__ = ["TURBULENCE_FLAG", "choose_method", "reconstruct_maneuver"]

TURBULENCE_FLAG = "turbulence"  # the segmentation quality flag (ingest.segmentation.quality)


def choose_method(
    method: str, flags: Iterable[str] | None, *, whole_record: bool = False
) -> tuple[str, str]:
    """(method, reason) for a check: ``output_error`` or ``filter_error``.

    ``method`` is the configured one (``auto`` picks filter error when ``flags``, the
    maneuver's segmentation quality flags, hold ``turbulence``). Whole-record fits (windows)
    are output error; asking for filter error there raises ``CompatibilityError``.
    """
    rough = TURBULENCE_FLAG in list(flags or ())
    if method == "output_error":
        return method, "output error (configured)"
    if method == "filter_error":
        if whole_record:
            raise CompatibilityError(
                "method filter_error checks maneuvers, not whole records (use output_error, "
                "or check the maneuvers)"
            )
        return method, "filter error (configured)"
    if method != "auto":
        raise CompatibilityError(f"unknown method {method!r}")
    if whole_record:
        return "output_error", "auto: whole-record fits use output error"
    if rough:
        return "filter_error", "auto: segmentation flagged turbulence on the maneuver"
    return "output_error", "auto: no turbulence flag on the maneuver"


def reconstruct_maneuver(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    *,
    config: CompatibilityConfig,
    method: str,
    window_s: float | None = None,
    prior_std_errors: Mapping[str, float] | None = None,
) -> tuple[CompatibilityResult, dict[str, object]]:
    """The check by ``method`` (``output_error``: ``reconstruct``, or ``reconstruct_record``
    with ``window_s``; ``filter_error``: the filter-error method) and the filter-error
    figures (turbulence sigma [m/s] and time constant [s]; empty for output error).
    ``prior_std_errors``: standard errors of the ``config.values`` priors (consider part)."""
    if method == "filter_error":
        return run_filter_error(t, channels, config=config, prior_std_errors=prior_std_errors)
    if window_s is not None:
        fit = reconstruct_record(
            t, channels, config=config, window_s=window_s, prior_std_errors=prior_std_errors
        )
        return fit, {}
    return reconstruct(t, channels, config=config, prior_std_errors=prior_std_errors), {}
