"""Consider covariance of data corrections: the uncertainty of the sensor calibration carried
into an output-error estimate.

The maneuvers an estimator gets are corrected data: the compatibility check's sensor biases
and scale factors (flow-angle and airspeed calibration, gyro and accelerometer biases) are
applied before the fit, and they are known only to their standard errors. A correction
c_k known to sigma_k moves the estimate by S_k sigma_k with, at the converged estimate theta
(Gauss-Newton normal equations M dtheta = sum S' W v; Tapley, Schutz & Born 2004, sec. 6.3),

    dtheta_k = M^-1 sum_i S_i' W (v_i(c_k + sigma_k) - v_i(c_k)),

v the residuals at theta with the data corrected by c_k + sigma_k instead of c_k (one
simulation per correction, the sensitivities S and M of the final iteration reused). The
corrections are taken as independent (the diagonal of their covariance), and the covariance
added to the estimate's is sum_k dtheta_k dtheta_k'. The caller describes each correction
by a ``DataTerm``: its name, sigma and a function that returns a maneuver with the data
moved by +sigma (the same maneuver object when the term does not touch it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from analysis.estimation.data import Maneuver
    from analysis.estimation.oe_problem import _Problem
    from analysis.estimation.simulation import Prepared


@dataclass(frozen=True)
class DataTerm:
    """One data correction known to ``sigma`` (in its own unit); ``perturb(maneuver)`` gives
    the maneuver with the correction moved by +sigma, or the maneuver itself if untouched."""

    name: str
    sigma: float
    perturb: Callable[[Maneuver], Maneuver]


@dataclass(frozen=True)
class DataConsider:
    """Per term the change of every unknown for a +1-sigma move of the correction
    (``shift[:, k]``, the problem's label order) and the covariance added."""

    names: tuple[str, ...]
    sigma: dict[str, float]
    shift: np.ndarray = field(repr=False)
    added: np.ndarray = field(repr=False)

    def summary(self, free: tuple[str, ...]) -> dict[str, object]:
        """JSON view: per term its sigma and the shift of each free parameter for +1 sigma."""
        return {
            n: {"sigma": self.sigma[n],
                "shift": {f: float(self.shift[j, k]) for j, f in enumerate(free)}}
            for k, n in enumerate(self.names)
        }  # fmt: skip


def usable(terms: Sequence[DataTerm]) -> list[DataTerm]:
    """The terms with a positive finite sigma."""
    return [t for t in terms if np.isfinite(t.sigma) and t.sigma > 0]


def moved_maneuvers(
    terms: Sequence[DataTerm], preps: Sequence[Prepared],
    prepare_fn: Callable[[Maneuver, Prepared], Prepared],
) -> list[tuple[int, int, Prepared]]:  # fmt: skip
    """(term, maneuver, the prepared moved data) for every maneuver a term touches."""
    out = []
    for k, term in enumerate(terms):
        for i, p in enumerate(preps):
            a = term.perturb(p.maneuver)
            if a is not p.maneuver:
                out.append((k, i, prepare_fn(a, p)))
    return out


def from_shifts(terms: Sequence[DataTerm], shifts: np.ndarray) -> DataConsider:
    """The ``DataConsider`` of ``terms`` with their shifts (n_unknowns, n_terms)."""
    return DataConsider(tuple(t.name for t in terms), {t.name: float(t.sigma) for t in terms},
                        shifts, shifts @ shifts.T)  # fmt: skip


def data_consider(
    prob: _Problem,
    th: np.ndarray,
    m: np.ndarray,
    sens: list[np.ndarray],
    cols: list[list[int]],
    w: np.ndarray,
    terms: Sequence[DataTerm],
    prepare_fn: Callable[[Maneuver, Prepared], Prepared],
) -> DataConsider:
    """The ``DataConsider`` of ``terms`` for the output-error problem ``prob`` at ``th``
    (information ``m``, sensitivities ``sens`` and their columns ``cols`` of the final
    iteration, weights ``w``); ``prepare_fn(maneuver, original)`` prepares a perturbed
    maneuver as the original was."""
    from analysis.estimation.consider import bias_spec, x0_spec
    from analysis.estimation.oe_problem import _Problem

    n = prob.n
    terms = usable(terms)
    if not terms:
        return from_shifts((), np.zeros((n, 0)))
    base = prob.residuals(th)
    lay = prob.layout
    # every moved maneuver of every term in one batch (one integration, as the iterations')
    moved = moved_maneuvers(terms, prob.preps, prepare_fn)
    shifts = np.zeros((n, len(terms)))
    if moved:
        preps = [q for _, _, q in moved]
        x_meas = None
        if prob.x_meas is not None:  # stabilised: the measured states move with the data
            x_meas = [np.stack([q.maneuver[ch] for ch in prob.model.state_channels], axis=-1)
                      for q in preps]  # fmt: skip
        big = _Problem(prob.model, preps, prob.c, prob.base, x0_spec(prob), bias_spec(prob),
                       prob.interp, prob.gain, x_meas, prob.step)  # fmt: skip
        ng = lay.n_global
        parts = [th[:ng]]
        for _, i, _ in moved:  # maneuver i's initial states and biases for its moved copy
            o = lay.offsets[i]
            parts.append(th[o : o + len(lay.x0_idx[i]) + len(lay.bias_idx[i])])
        res = big.residuals(np.concatenate(parts))
        dv_of: dict[int, list[np.ndarray]] = {}
        for (k, i, _), r in zip(moved, res, strict=True):
            dv_of.setdefault(k, [np.zeros_like(b) for b in base])[i] = r - base[i]
        for k, dv in dv_of.items():
            _, g = prob.normal_equations(sens, dv, cols, w)
            shifts[:, k] = np.linalg.solve(m, g)
    return from_shifts(terms, shifts)
