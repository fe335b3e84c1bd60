"""Pass / warn / fail verdict of a compatibility fit against configured limits."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

from .config import CompatibilityLimits
from .parameters import PARAMETERS
from .result import ChannelFit, LimitCheck, ParameterEstimate

__all__ = ["judge", "limit_of", "worst"]

_RANK = {"pass": 0, "warn": 1, "fail": 2}


def worst(verdicts: Iterable[str]) -> str:
    """The most severe of the verdicts (``pass`` when there are none)."""
    out = "pass"
    for v in verdicts:
        if _RANK[v] > _RANK[out]:
            out = v
    return out


def limit_of(name: str, limits: CompatibilityLimits) -> float | None:
    """The verdict limit of a sensor parameter (max |bias| or max |K - 1|), None if unjudged."""
    spec = PARAMETERS.get(name)
    if spec is None or spec.channel is None:
        return None
    if name.endswith("_bias"):
        return limits.max_bias.get(spec.channel)
    if name.endswith("_scale"):
        return limits.max_scale_error.get(spec.channel)
    return None


def _grade(
    value: float, sigma: float, limit: float, limits: CompatibilityLimits, consider: float = 0.0
) -> str:
    if abs(value) > limit:
        # over the limit by less than the fixed parameters' uncertainty can move it: unproven
        return "warn" if abs(value) - limit < limits.sigma_factor * consider else "fail"
    if abs(value) > limits.warn_fraction * limit:
        return "warn"
    if sigma == sigma and limits.sigma_factor * sigma > limit:  # sigma is not NaN
        return "warn"
    return "pass"


def judge(
    parameters: Iterable[ParameterEstimate],
    fits: Iterable[ChannelFit],
    limits: CompatibilityLimits,
    *,
    converged: bool,
    gust_model: Mapping[str, float] | None = None,
) -> tuple[tuple[LimitCheck, ...], str]:
    """Checks of every free sensor parameter and every fitted channel, and the overall verdict.

    A check fails when |value| > limit, warns when |value| > warn_fraction * limit or when
    sigma_factor standard errors exceed the limit (the estimate cannot show compliance). The
    standard errors include a consider part (``std_error`` vs ``std_error_plain``): the fixed
    parameters' prior uncertainty (output error) or the estimate's sensitivity to the gust
    model (filter error); an excess over the limit smaller than sigma_factor times that part
    alone (sqrt(se^2 - se_plain^2)) warns instead of failing: a fixed parameter's error, or
    the gust model, can produce it. ``gust_model``: per parameter the filter-error estimate's
    sensitivity to the gust model (standard deviation), added to the check's standard error
    and to the consider part (the parameter's own ``std_error`` stays the plain bound).
    """
    checks: list[LimitCheck] = []
    for p in parameters:
        if not p.free or p.channel is None:
            continue
        if p.name.endswith("_bias"):
            kind, value, limit = "bias", p.value, limits.max_bias.get(p.channel)
        elif p.name.endswith("_scale"):
            kind, value, limit = "scale", p.value - 1.0, limits.max_scale_error.get(p.channel)
        else:
            continue
        if limit is None:
            continue
        plain = p.std_error if p.std_error_plain is None else p.std_error_plain
        consider = math.sqrt(max(p.std_error**2 - plain**2, 0.0)) if plain == plain else 0.0
        gust = float((gust_model or {}).get(p.name, 0.0))
        sigma = math.sqrt(p.std_error**2 + gust**2)
        consider = math.hypot(consider, gust)
        verdict = _grade(value, sigma, limit, limits, consider)
        what = "|K - 1|" if kind == "scale" else "|bias|"
        note = f", {plain:.2g} plain bound" if consider > 0.1 * plain else ""
        if gust > 0.1 * plain:
            note += f", gust model {gust:.2g}"
        checks.append(
            LimitCheck(
                name=p.name,
                kind=kind,
                channel=p.channel,
                value=value,
                std_error=sigma,
                limit=limit,
                verdict=verdict,
                message=f"{p.name}: {what} = {abs(value):.4g} {p.unit if kind == 'bias' else ''}"
                f" (+/- {sigma:.2g}{note}), limit {limit:.4g}".replace("  ", " "),
            )
        )
    for f in fits:
        limit = limits.max_residual_rms.get(f.name)
        if limit is None:
            continue
        verdict = (
            "fail"
            if f.rms > limit
            else ("warn" if f.rms > limits.warn_fraction * limit else "pass")
        )
        checks.append(
            LimitCheck(
                name=f"{f.name}_rms",
                kind="residual_rms",
                channel=f.name,
                value=f.rms,
                std_error=float("nan"),
                limit=limit,
                verdict=verdict,
                message=f"{f.name} residual RMS {f.rms:.4g}, limit {limit:.4g}",
            )
        )
    if not converged:
        checks.append(
            LimitCheck(
                name="convergence",
                kind="convergence",
                channel=None,
                value=float("nan"),
                std_error=float("nan"),
                limit=float("nan"),
                verdict="warn",
                message="output-error iterations did not converge",
            )
        )
    return tuple(checks), worst(c.verdict for c in checks)
