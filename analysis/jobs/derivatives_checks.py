"""Error bounds and fit diagnostics of a derivatives run (``analysis.jobs.derivatives``).

``bounds_and_diagnostics`` gives, for the run's result: both sets of standard errors (plain
Cramer-Rao / white-residual, and coloured-residual corrected), which one the estimates rows'
``std_error`` holds, and the fit diagnostics (``analysis.estimation.diagnostics``). The job
stores both bounds in each estimate's ``extra`` (``estimate_extra``) and ends the run as
``warn`` with the diagnostics' reasons when any check warns (``warnings``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from analysis.estimation.diagnostics import (
    Check,
    Diagnostics,
    bounds_check,
    correlation_check,
    diagnose_equation_error,
    diagnose_output_error,
    result_std_ratio_check,
    tic_check,
    whiteness_check,
)


def _filter_error(res, outputs: Sequence[str]) -> Diagnostics:
    """The checks a filter-error result supports (its innovations' fit, correlation, bounds,
    corrected / plain standard errors when it has them, noise only)."""
    checks: list[Check] = []
    quals = list(getattr(res, "quality", ()) or ())
    if quals:
        checks.append(whiteness_check({o: max(float(q.whiteness[j]) for q in quals)
                                       for j, o in enumerate(outputs)}))  # fmt: skip
        checks.append(tic_check({o: max(float(q.tic[j]) for q in quals)
                                 for j, o in enumerate(outputs)}))  # fmt: skip
    checks.append(correlation_check(res.names, res.correlation))
    checks.append(bounds_check(tuple(getattr(res, "at_bounds", ()) or ())))
    checks.append(result_std_ratio_check(res))
    return Diagnostics(tuple(checks))


def bounds_and_diagnostics(
    method: str,
    *,
    res: Any = None,
    regressions: Mapping[str, Any] | None = None,
    model: Any = None,
    maneuvers: Sequence[Any] | None = None,
    aircraft: Any = None,
) -> dict[str, Any]:
    """``std_errors_plain``, ``std_errors_corrected``, ``std_error_reported`` ('plain' or
    'corrected': what the estimates' ``std_error`` is) and ``diagnostics`` (JSON) of an
    estimator result (``res``) or of regression fits per equation (``regressions``)."""
    if regressions is not None:
        plain = {k: v for r in regressions.values() for k, v in r.std_dict_plain().items()}
        corrected = {k: v for r in regressions.values() if r.colored
                     for k, v in r.std_dict().items()}  # fmt: skip
        diag = diagnose_equation_error(dict(regressions))
        reported = "corrected" if corrected else "plain"
    else:
        plain = dict(res.std_errors)
        corrected = dict(getattr(res, "std_errors_corrected", None) or {})
        if method == "fem":
            diag = _filter_error(res, tuple(model.outputs) if model is not None else ())
        else:
            diag = diagnose_output_error(res, model=model, maneuvers=maneuvers,
                                         aircraft=aircraft)  # fmt: skip
        reported = "plain"
    return {
        "std_errors_plain": plain,
        "std_errors_corrected": corrected,
        "std_error_reported": reported,
        "diagnostics": diag.to_dict(),
    }


def estimate_extra(result: Mapping[str, Any], name: str) -> dict[str, Any]:
    """An estimate row's ``extra``: its plain and corrected standard errors (None when
    unknown) and which of them the row's ``std_error`` is."""

    def get(key: str) -> float | None:
        v = (result.get(key) or {}).get(name)
        return float(v) if v is not None and np.isfinite(v) else None

    return {
        "std_error_plain": get("std_errors_plain"),
        "std_error_corrected": get("std_errors_corrected"),
        "std_error_is": result.get("std_error_reported", "plain"),
    }


def warnings(result: Mapping[str, Any]) -> list[str]:
    """The reasons of the diagnostics that warn, one line each."""
    checks = ((result.get("diagnostics") or {}).get("checks")) or {}
    return [f"{k}: {c['reason']}" for k, c in checks.items() if c.get("status") == "warn"]
