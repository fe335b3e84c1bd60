"""Consider covariance: the uncertainty of fixed parameters carried into the free ones.

A parameter fixed at an a-priori value c (a predicted alpha-dot derivative, a term of an
input the maneuver does not move) is not known exactly: with 1-sigma uncertainties Pc of the
fixed values, the estimate theta of the free parameters moves by S dc, where
S = d theta / d c = -M_aa^-1 M_ac from the information matrix of free (a) and fixed (c)
parameters at the estimate (the Gauss-Newton normal equations; Tapley, Schutz & Born 2004,
sec. 6.3; Jategaonkar 2015, sec. 4.17). The reported covariance is

    P_total = P + S Pc S'

with P the Cramer-Rao (noise-only) covariance. ``consider_covariance`` works on an
output-error problem (``analysis.estimation.oe_problem._Problem``), ``from_information`` on
any information matrix (filter error uses it), ``from_regression`` on a least-squares fit
(equation error, stepwise regression): there theta = (X'X)^-1 X'(z - Xc c) is linear in
c, so S = -(X'X)^-1 X'Xc holds exactly, whatever the residuals' colour.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from analysis.estimation.errors import EstimationError

if TYPE_CHECKING:  # imported where used: regression (polar fits) needs no simulation
    from analysis.estimation.oe_problem import _Problem


@dataclass(frozen=True)
class Consider:
    """The consider terms of an estimate: the fixed values and their 1-sigma (``sigma``),
    the sensitivity of every unknown to each (``sensitivity[j, k]`` = d theta_j / d c_k,
    unknowns in the problem's label order) and the covariance added (S Pc S')."""

    names: tuple[str, ...]
    values: dict[str, float]
    sigma: dict[str, float]
    sensitivity: np.ndarray = field(repr=False)
    added: np.ndarray = field(repr=False)

    def summary(self, free: tuple[str, ...]) -> dict[str, object]:
        """JSON view: per consider term its value, sigma and d(free)/d(term) for the first
        ``len(free)`` unknowns (the model's free parameters)."""
        return {
            n: {
                "value": self.values[n],
                "sigma": self.sigma[n],
                "sensitivity": {f: float(self.sensitivity[j, k]) for j, f in enumerate(free)},
            }
            for k, n in enumerate(self.names)
        }


def check_consider(model, consider: Mapping[str, float]) -> dict[str, float]:
    """The consider terms of ``model`` with a positive finite sigma (fixed ones only);
    raises EstimationError for a free, absent or unknown name or a negative sigma."""
    out: dict[str, float] = {}
    for name, sigma in consider.items():
        p = model.parameter(name)
        if p.status != "fixed":
            raise EstimationError(f"consider term {name!r} is {p.status}: only fixed terms count")
        s = float(sigma)
        if not np.isfinite(s) or s < 0:
            raise EstimationError(f"consider term {name!r}: sigma must be >= 0, not {sigma!r}")
        if s > 0:
            out[name] = s
    return out


def consider_covariance(
    prob: _Problem, th: np.ndarray, w: np.ndarray, consider: Mapping[str, float]
) -> Consider:
    """S and S Pc S' over every unknown of ``prob`` at ``th`` (weights ``w`` = R^-1) for the
    fixed parameters ``consider`` (name -> 1-sigma), one batch of sensitivities with the
    consider terms freed."""
    from analysis.estimation.oe_problem import _Problem

    names = tuple(consider)
    n = prob.n
    if not names:
        return Consider((), {}, {}, np.zeros((n, 0)), np.zeros((n, n)))
    model = prob.model
    values = {k: float(prob.base[k]) for k in names}
    wide = model.with_parameters(free=names, values=values)
    ext = _Problem(
        wide, prob.preps, prob.c, prob.base, x0_spec(prob), bias_spec(prob),
        prob.interp, prob.gain, prob.x_meas, prob.step,
    )  # fmt: skip
    index = {lab: i for i, lab in enumerate(ext.layout.names)}
    own = [index[lab] for lab in prob.layout.names]
    cons = [index[k] for k in names]
    th_ext = np.zeros(ext.n)
    th_ext[own] = th
    th_ext[cons] = [values[k] for k in names]
    res, sens, cols = ext.sensitivities(th_ext)
    m, _ = ext.normal_equations(sens, res, cols, w)
    return from_information(m, own, cons, values, consider)


def from_information(
    m: np.ndarray,
    own: list[int],
    cons: list[int],
    values: Mapping[str, float],
    consider: Mapping[str, float],
) -> Consider:
    """The consider terms from the information matrix ``m`` of the unknowns (rows ``own``, in
    the estimate's order) and the consider terms (rows ``cons``, in ``consider``'s order)."""
    names = tuple(consider)
    s = -np.linalg.solve(m[np.ix_(own, own)], m[np.ix_(own, cons)])
    pc = np.diag([float(consider[k]) ** 2 for k in names])
    return Consider(names, {k: float(values[k]) for k in names},
                    {k: float(consider[k]) for k in names}, s, s @ pc @ s.T)  # fmt: skip


def from_regression(
    x: np.ndarray,
    xc: np.ndarray,
    values: Mapping[str, float],
    consider: Mapping[str, float],
) -> Consider:
    """The consider terms of a least-squares fit on regressors ``x`` (N, p) whose fixed terms
    (columns ``xc`` (N, k), in ``consider``'s order, value x column already subtracted from
    the measured side) have 1-sigma ``consider``: S = -(X'X)^-1 X'Xc."""
    names = tuple(consider)
    p = x.shape[1]
    if not names:
        return Consider((), {}, {}, np.zeros((p, 0)), np.zeros((p, p)))
    a = np.column_stack([x, np.reshape(xc, (x.shape[0], len(names)))])
    return from_information(a.T @ a, list(range(p)), list(range(p, a.shape[1])), values,
                            consider)  # fmt: skip


def merge_summaries(
    parts: Sequence[Mapping[str, Mapping[str, object]]],
    values: Mapping[str, float],
    sigma: Mapping[str, float],
) -> dict[str, dict[str, object]]:
    """One ``Consider.summary`` view of several independent fits (equations): every consider
    term of ``sigma`` with its value and the sensitivities of the free parameters of each
    fit it enters (empty where it enters none)."""
    out: dict[str, dict[str, object]] = {
        k: {"value": float(values[k]), "sigma": float(sigma[k]), "sensitivity": {}} for k in sigma
    }
    for part in parts:
        for k, v in part.items():
            out[k]["sensitivity"].update(v["sensitivity"])  # type: ignore[attr-defined]
    return out


def x0_spec(prob: _Problem) -> list[str]:
    """The states whose initial values ``prob`` estimates."""
    idx = prob.layout.x0_idx[0] if prob.layout.x0_idx else []
    return [prob.model.states[i] for i in idx]


def bias_spec(prob: _Problem) -> list[str]:
    """The outputs whose biases ``prob`` estimates."""
    idx = prob.layout.bias_idx[0] if prob.layout.bias_idx else []
    return [prob.model.outputs[i] for i in idx]
