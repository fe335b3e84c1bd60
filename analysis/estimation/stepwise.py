"""Stepwise regression for model-structure determination (Klein & Morelli 2006, section 5.4).

Forward selection with backward elimination: at each step the candidate regressor with the
largest partial F enters if F > ``f_in``; then every entered term with partial F < ``f_out`` is
removed (smallest first). A term is entered only when it lowers the predicted squared error

    PSE = (1/N) v'v + sigma_max^2 p / N,   sigma_max^2 = (1/N) sum (z - zbar)^2,

p = number of terms (K&M eq. 5.9x), so the search stops when PSE would rise. The bias term is
always in the model. Fixed terms (already on the measured side) given as ``consider`` carry
their uncertainty into the final fit's standard errors (``least_squares``); they do not
take part in the selection.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from analysis.estimation.errors import EstimationError
from analysis.estimation.regression import FixedTerm, RegressionResult, least_squares


@dataclass(frozen=True)
class StepwiseStep:
    """One entry or removal: action ("enter"/"remove"), term, partial F, R^2, PSE after."""

    action: str
    term: str
    partial_f: float
    r_squared: float
    pse: float


@dataclass(frozen=True)
class StepwiseResult:
    """Selected terms (bias first), the final least-squares fit and the step history."""

    selected: tuple[str, ...]
    fit: RegressionResult
    history: tuple[StepwiseStep, ...]
    pse: float


def _sse(z: np.ndarray, x: np.ndarray) -> float:
    theta, *_ = np.linalg.lstsq(x, z, rcond=None)
    v = z - x @ theta
    return float(v @ v)


def stepwise_regression(
    z: np.ndarray,
    candidates: Mapping[str, np.ndarray],
    *,
    bias_name: str = "bias",
    forced: Sequence[str] = (),
    f_in: float = 4.0,
    f_out: float = 4.0,
    max_terms: int | None = None,
    colored: bool = True,
    segments: Sequence[int] | None = None,
    consider: Mapping[str, FixedTerm] | None = None,
) -> StepwiseResult:
    """Select regressors for measured ``z`` from ``candidates`` (name -> array).

    ``forced`` terms are always kept. The final fit is ``least_squares`` on the selection with
    coloured-residual standard errors, plus the share of the fixed terms ``consider``.
    """
    z = np.asarray(z, dtype=float).ravel()
    n = z.size
    if f_out > f_in:
        raise EstimationError("stepwise: f_out must not exceed f_in (the search could cycle)")
    cand = {k: np.broadcast_to(np.asarray(v, float), z.shape) for k, v in candidates.items()}
    if bias_name in cand:
        raise EstimationError(f"stepwise: candidate name {bias_name!r} is reserved for the bias")
    both = sorted(set(consider or {}) & set(cand))
    if both:
        raise EstimationError(f"stepwise: {both} cannot be both candidates and fixed")
    bad = [f for f in forced if f not in cand]
    if bad:
        raise EstimationError(f"stepwise: forced term(s) {bad} are not candidates")
    sig2max = float(np.mean((z - z.mean()) ** 2))
    if sig2max == 0.0:
        raise EstimationError("stepwise: measured data are constant")
    sst = sig2max * n
    selected = [bias_name, *forced]
    cols = {bias_name: np.ones(n), **cand}

    def design(names: Sequence[str]) -> np.ndarray:
        return np.column_stack([cols[k] for k in names])

    def pse_of(sse: float, p: int) -> float:
        return sse / n + sig2max * p / n

    sse = _sse(z, design(selected))
    pse = pse_of(sse, len(selected))
    history: list[StepwiseStep] = []
    limit = max_terms if max_terms is not None else len(cand) + 1
    for _ in range(4 * (len(cand) + 1)):
        best, best_f, best_sse = None, -np.inf, None
        if len(selected) < limit:
            for k in cand:
                if k in selected:
                    continue
                s_new = _sse(z, design([*selected, k]))
                dof = n - len(selected) - 1
                if dof <= 0:
                    continue
                s2 = s_new / dof
                f = (sse - s_new) / s2 if s2 > 0 else np.inf
                if f > best_f:
                    best, best_f, best_sse = k, f, s_new
        if best is None or best_f < f_in or pse_of(best_sse, len(selected) + 1) >= pse:
            break
        selected.append(best)
        sse, pse = best_sse, pse_of(best_sse, len(selected))
        history.append(StepwiseStep("enter", best, float(best_f), 1 - sse / sst, pse))
        # backward elimination
        while True:
            s2 = sse / (n - len(selected))
            worst, worst_f, worst_sse = None, np.inf, None
            for k in selected:
                if k == bias_name or k in forced:
                    continue
                rest = [j for j in selected if j != k]
                s_red = _sse(z, design(rest))
                f = (s_red - sse) / s2 if s2 > 0 else np.inf
                if f < worst_f:
                    worst, worst_f, worst_sse = k, f, s_red
            if worst is None or worst_f >= f_out:
                break
            selected.remove(worst)
            sse, pse = worst_sse, pse_of(worst_sse, len(selected))
            history.append(StepwiseStep("remove", worst, float(worst_f), 1 - sse / sst, pse))
    fit = least_squares(z, {k: cols[k] for k in selected}, colored=colored, segments=segments,
                        consider=consider)  # fmt: skip
    return StepwiseResult(tuple(selected), fit, tuple(history), float(pse))
