"""A-priori terms of a derivatives run (``analysis.jobs.derivatives``): which model terms are
fixed at the aircraft's predicted values (``[predicted]``) and how uncertain those are.

Flight-test practice (Klein & Morelli 2006, sec. 6.x and 8.x; Jategaonkar 2015, sec. 4.17):
a term the maneuver cannot identify is fixed at its a-priori value, not at zero, and the
a-priori uncertainty is carried into the free parameters' standard errors (a consider
covariance, ``analysis.estimation.consider``). Two kinds of such terms:

- the model's ``predicted`` terms (the built-in short period and longitudinal models: CLq,
  CLadot, Cmadot, the short period also CD0, CDa, from the predicted polar; the lateral
  model: CYp, CYda): a short period identifies Cmq + Cmadot and
  CLq with CLde only together; left at zero they bias CLde by -40 % and Cmq, Cma by 5-10 %
  on the demo aircraft;
- the terms of a control input the maneuvers do not move (the aileron in a rudder-only
  Dutch roll: its motion is sensor noise, and Clda, Cnda estimated from it go to zero
  with optimistic bounds).

The 1-sigma of a prediction is the aircraft's ``[predicted.uncertainty]`` entry, else
``PRIOR_FRACTION`` of its magnitude (at least ``PRIOR_FLOOR``), the rule of the aero
database (``analysis.aero.fusion.prior_std_error``). A term that should be fixed but has no
prediction is left out and the run warns, naming it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from analysis.aero.fusion import PRIOR_FLOOR, PRIOR_FRACTION, prior_std_error
from analysis.estimation import Maneuver, Model
from analysis.jobs.derivatives_controls import CONTROLS, MIN_EXCITATION
from ftdb.noise import noise_std

NOISE_RATIO = 3.0  # an input moves when its spread is this many times its sample noise

__all__ = [
    "PRIOR_FLOOR",
    "PRIOR_FRACTION",
    "Priors",
    "excited",
    "hold_still_inputs",
    "resolve_priors",
    "with_polar_terms",
]


@dataclass
class Priors:
    """Terms fixed at their predictions (``fixed``: name -> value), each one's 1-sigma and
    where it came from, the inputs found not to move with their terms, terms left out for
    want of a prediction (``missing``; ``absent``: those of them that were free) and the
    warnings the run must carry."""

    fixed: dict[str, float] = field(default_factory=dict)
    sigma: dict[str, float] = field(default_factory=dict)
    source: dict[str, str] = field(default_factory=dict)
    unexcited: dict[str, list[str]] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    absent: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def record(self) -> dict[str, Any]:
        """JSON view for the run's parameters (``priors``)."""
        return {
            "sigma": dict(self.sigma),
            "sigma_source": dict(self.source),
            "unexcited_inputs": {k: list(v) for k, v in self.unexcited.items()},
            "held_at_mean": sorted(self.unexcited),
            "missing_prediction": list(self.missing),
            "rule": f"[predicted.uncertainty], else {PRIOR_FRACTION:g} x |value| "
            f"(at least {PRIOR_FLOOR:g})",
        }


def excited(u: np.ndarray) -> bool:
    """True when the control history ``u`` [rad] moves: at least ``MIN_EXCITATION`` peak to
    peak and a spread of ``NOISE_RATIO`` times its sample-to-sample noise (robust spread of
    the first differences / sqrt 2), so a still surface recorded with noise is no input."""
    u = np.asarray(u, float)
    u = u[np.isfinite(u)]
    if u.size < 5 or np.ptp(u) < MIN_EXCITATION:
        return False
    return float(np.std(u)) > NOISE_RATIO * noise_std(u, order=1)


def _unexcited(model: Model, mans: Sequence[Maneuver], chosen: set[str]) -> dict[str, list[str]]:
    """Control inputs of ``model`` that move on none of ``mans`` (while another control
    moves) -> their free terms not chosen by the caller."""
    controls = [u for u in model.inputs if u in CONTROLS and all(m.has(u) for m in mans)]
    still = [u for u in controls if not any(excited(m[u]) for m in mans)]
    if len(still) == len(controls):  # nothing moves: check_model_fits refuses (or --force)
        return {}
    out = {}
    for u in still:
        terms = [n for n, reg in model.regressors.items() if reg == u and n not in chosen
                 and model.parameter(n).status == "free"]  # fmt: skip
        if terms:
            out[u] = terms
    return out


def hold_still_inputs(mans: Sequence[Maneuver], still: Mapping[str, Any]) -> list[Maneuver]:
    """``mans`` with each input named in ``still`` replaced by its mean over the maneuver: a
    surface that does not move is recorded as sensor noise, and noise fed through a fixed
    term (Clda x noise) acts as process noise that biases output error (the demo jet's
    Dutch roll: Clr -14 %, Cldr -10 % with the aileron's 0.02 deg noise as input)."""
    if not still:
        return list(mans)
    out = []
    for m in mans:
        sig = dict(m.signals)
        for u in still:
            if u in sig:
                sig[u] = np.full_like(sig[u], float(np.nanmean(sig[u])))
        out.append(replace(m, signals=sig))
    return out


def with_polar_terms(predicted: Mapping[str, Any]) -> dict[str, Any]:
    """``predicted`` with CD0 and CDa of the linear drag model CD = CD0 + CDa alpha where
    it gives none: the ``[predicted.polar]`` CD = cd0 + k CL^2 with CL = CL0 + CLa alpha,
    linearised at alpha = 0 (CD0 = cd0 + k CL0^2, CDa = 2 k CL0 CLa). The short period's az
    carries CD sin(alpha); left out, CLa comes out about 1 % high on the demo aircraft."""
    out = dict(predicted)
    polar = predicted.get("polar")
    if not isinstance(polar, Mapping):
        return out
    cd0, k = _number(polar.get("cd0")), _number(polar.get("k"))
    cl0, cla = _number(predicted.get("CL0")), _number(predicted.get("CLa"))
    if cd0 is None or k is None or cl0 is None:
        return out
    out.setdefault("CD0", cd0 + k * cl0**2)
    if cla is not None:
        out.setdefault("CDa", 2.0 * k * cl0 * cla)
    return out


def _number(v: Any) -> float | None:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v)
    return float(v) if ok else None


def resolve_priors(
    model: Model,
    names: Sequence[str],
    predicted: Mapping[str, Any],
    chosen: Sequence[str],
    mans: Sequence[Maneuver] = (),
    *,
    unexcited: bool = True,
) -> Priors:
    """The a-priori terms of a run of ``model`` on ``mans``: ``names`` (terms to fix at the
    prediction when not free and not ``chosen`` by the caller as absent or fixed) and, when
    ``unexcited``, the free terms of inputs that do not move; values from ``predicted``
    (the aircraft's ``[predicted]``, with its optional ``uncertainty`` table)."""
    pri = Priors()
    predicted = with_polar_terms(predicted)
    ch = set(chosen)
    unc = predicted.get("uncertainty")
    unc = {k: float(v) for k, v in unc.items() if _number(v) is not None} if isinstance(
        unc, Mapping) else {}  # fmt: skip
    wanted = [n for n in names if n in model.parameter_names and n not in ch
              and model.parameter(n).status != "free"]  # fmt: skip
    if unexcited and mans:
        pri.unexcited = _unexcited(model, mans, ch)
    for n in [*wanted, *(t for terms in pri.unexcited.values() for t in terms)]:
        v = _number(predicted.get(n))
        if v is None:
            pri.missing.append(n)
            continue
        pri.fixed[n] = v
        pri.sigma[n], pri.source[n] = prior_std_error(n, v, unc)
    for u, terms in pri.unexcited.items():
        gone = [t for t in terms if t not in pri.fixed]
        pri.absent += gone
        if gone:
            pri.warnings.append(
                f"input {u} does not move on the maneuvers: {', '.join(gone)} cannot be "
                f"identified and the aircraft gives no [predicted] value; left out (0)"
            )
    lost = [n for n in wanted if n in pri.missing]
    if lost:
        pri.warnings.append(
            f"{', '.join(lost)}: the model fixes them at the aircraft's prediction and "
            f"[predicted] has none; left out (0), which biases the estimates where the aircraft "
            f"has these terms: add them to [predicted] or give --fix NAME=VALUE"
        )
    return pri
