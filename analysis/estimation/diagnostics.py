"""Fit diagnostics of an estimate: each check gives ``pass`` or ``warn`` with a reason.

Pure functions of an estimator's result (and, for the stability check, the model, maneuvers
and aircraft). Checks and their thresholds (module constants):

- ``whiteness``: per output, the fraction of residual autocorrelation lags 1..50 outside the
  95 % white band +-1.96/sqrt(N) (``FitQuality.whiteness``); warn above ``WHITENESS_MAX``
  (white residuals put about 5 % outside);
- ``tic``: per output Theil inequality coefficient; warn above ``TIC_MAX``;
- ``cost``: det(R) of the fit against det(R) at the equation-error start (computed by output
  error when it started elsewhere, else its start); warn when the fit's is larger by more
  than ``DET_R_RATIO_MAX`` (a start from equation error begins at a lower cost: the fit is in
  a worse local minimum);
- ``conditioning``: condition number of the information matrix scaled to unit diagonal;
  warn above ``CONDITION_MAX``;
- ``correlation``: pairs of model parameters with |correlation| above ``CORRELATION_MAX``
  (pairs with a constant term, a name ending in 0 such as CL0 or Cm0, are listed but not
  judged: constant terms trade off with the initial states and output biases, and a poorly
  determined one is the job's ``poorly_identified``);
- ``bounds``: unknowns at a parameter bound;
- ``std_error_ratio``: largest coloured-residual corrected / plain standard error, both
  noise only (without the consider share of fixed terms, which would pull the ratio toward 1
  and hide the colour); warn above ``STD_RATIO_MAX`` (the plain Cramer-Rao bounds are then
  optimistic: quote the corrected);
- ``stability`` (plain output error only): eigenvalues of the state matrix linearised (central
  differences of ``state_fn``) at each maneuver's fitted initial states and initial inputs;
  warn when one doubles within the maneuver (real part > ln 2 / duration), advising
  stabilised output error (``--method soe``) or filter error (``--method fem``).

A check that cannot be computed is ``skipped`` (with the reason) and does not count.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.errors import EstimationError
from analysis.estimation.fit_quality import fit_quality
from analysis.estimation.regression import block_correlation

WHITENESS_MAX = 0.75  # fraction of lags outside the 95 % white band (white: about 0.05)
TIC_MAX = 0.3  # Theil inequality coefficient (Jategaonkar 2015: < 0.3 acceptable)
DET_R_RATIO_MAX = 1.0  # det R of the fit / det R at the equation-error start
CONDITION_MAX = 1e9  # scaled information matrix (estimators refuse above 1e10)
CORRELATION_MAX = 0.95  # |correlation| of a pair of model parameters
STD_RATIO_MAX = 2.0  # corrected / plain standard error
STATUSES = ("pass", "warn", "skipped")


@dataclass(frozen=True)
class Check:
    """One diagnostic: name, ``pass`` / ``warn`` / ``skipped``, reason, figures."""

    name: str
    status: str
    reason: str
    value: Any = None


@dataclass(frozen=True)
class Diagnostics:
    """The checks of one fit; ``status`` is ``warn`` when any check warns, else ``pass``."""

    checks: tuple[Check, ...]

    @property
    def status(self) -> str:
        return "warn" if any(c.status == "warn" for c in self.checks) else "pass"

    @property
    def warnings(self) -> list[str]:
        """The reasons of the checks that warn."""
        return [f"{c.name}: {c.reason}" for c in self.checks if c.status == "warn"]

    def __getitem__(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly: overall status and per check status, reason and figures."""
        return {
            "status": self.status,
            "checks": {c.name: {"status": c.status, "reason": c.reason, "value": _plain(c.value)}
                       for c in self.checks},
        }  # fmt: skip


def _plain(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple | np.ndarray):
        return [_plain(x) for x in v]
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _per_output(
    name: str, values: Mapping[str, float], limit: float, what: str, advice: str
) -> Check:
    bad = {k: v for k, v in values.items() if not v <= limit}
    if bad:
        worst = ", ".join(f"{k} {v:.2f}" for k, v in bad.items())
        return Check(name, "warn", f"{what} above {limit:g}: {worst} ({advice})", dict(values))
    top = max(values.values(), default=float("nan"))
    return Check(name, "pass", f"{what} at most {top:.2f} (limit {limit:g})", dict(values))


def whiteness_check(whiteness: Mapping[str, float]) -> Check:
    """Per output fraction of residual autocorrelation lags outside the 95 % white band."""
    return _per_output("whiteness", whiteness, WHITENESS_MAX,
                       "fraction of residual autocorrelation lags outside the white band",
                       "coloured residuals: unmodelled dynamics or turbulence; the corrected "
                       "standard errors account for them")  # fmt: skip


def tic_check(tic: Mapping[str, float]) -> Check:
    """Per output Theil inequality coefficient."""
    return _per_output("tic", tic, TIC_MAX, "Theil inequality coefficient",
                       "poor fit: check the model, start values and data")  # fmt: skip


def cost_check(det_r: float, reference_det_r: float) -> Check:
    """det(R) of the fit against det(R) at the equation-error start (NaN: skipped)."""
    if not (np.isfinite(det_r) and np.isfinite(reference_det_r) and reference_det_r > 0):
        return Check("cost", "skipped", "no equation-error start to compare with")
    ratio = det_r / reference_det_r
    value = {"det_r": det_r, "reference_det_r": reference_det_r, "ratio": ratio}
    if ratio > DET_R_RATIO_MAX:
        return Check("cost", "warn",
                     f"det R of the fit is {ratio:.3g} x that at the equation-error start: a "
                     "worse local minimum (start from equation error or closer values)",
                     value)  # fmt: skip
    return Check("cost", "pass", f"det R {ratio:.3g} x that at the equation-error start", value)


def conditioning_check(information: np.ndarray) -> Check:
    """Condition number of the information matrix scaled to unit diagonal."""
    m = np.asarray(information, dtype=float)
    d = np.sqrt(np.clip(np.diag(m), 1e-300, None))
    cond = float(np.linalg.cond(m / np.outer(d, d)))
    if not cond <= CONDITION_MAX:
        return Check("conditioning", "warn",
                     f"scaled information matrix condition {cond:.3g} > {CONDITION_MAX:g}: "
                     "nearly dependent unknowns (fix some, or excite the inputs differently)",
                     cond)  # fmt: skip
    return Check("conditioning", "pass", f"condition {cond:.3g}", cond)


def _constant_term(name: str) -> bool:
    return name.endswith("0")


def correlation_check(names: Sequence[str], correlation: np.ndarray) -> Check:
    """Pairs of parameters with |correlation| above ``CORRELATION_MAX`` (pairs with a constant
    term are listed in the figures, not judged)."""
    c = np.asarray(correlation, dtype=float)
    i, j = np.triu_indices(len(names), 1)
    hit = np.abs(c[i, j]) > CORRELATION_MAX
    both = [(names[a], names[b], float(c[a, b])) for a, b in zip(i[hit], j[hit], strict=True)]
    pairs = [p for p in both if not (_constant_term(p[0]) or _constant_term(p[1]))]
    if pairs:
        text = ", ".join(f"{a}/{b} {r:+.3f}" for a, b, r in pairs)
        return Check("correlation", "warn",
                     f"|correlation| > {CORRELATION_MAX:g}: {text} (their estimates trade off; "
                     "fix one or add maneuvers)", pairs)  # fmt: skip
    judged = [k for k in range(i.size) if not (_constant_term(names[i[k]])
                                               or _constant_term(names[j[k]]))]  # fmt: skip
    top = float(np.max(np.abs(c[i[judged], j[judged]]))) if judged else 0.0
    return Check("correlation", "pass", f"largest |correlation| {top:.3f} (constant terms "
                 "not judged)", both)  # fmt: skip


def bounds_check(at_bounds: Sequence[str]) -> Check:
    """Unknowns that ended at a parameter bound."""
    if at_bounds:
        return Check("bounds", "warn",
                     f"at a bound: {', '.join(at_bounds)} (the bounds decide these estimates)",
                     list(at_bounds))  # fmt: skip
    return Check("bounds", "pass", "no unknown at a bound", [])


def consider_variance(summary: Mapping[str, Any] | None) -> dict[str, float]:
    """Per free parameter the variance the consider terms of fixed parameters add,
    sum_k (d theta / d c_k sigma_k)^2, from a ``Consider.summary`` view (``extra["consider"]``
    of an estimator's result); {} without consider terms."""
    out: dict[str, float] = {}
    for term in (summary or {}).values():
        sigma = float(term["sigma"])
        for name, d in term["sensitivity"].items():
            out[name] = out.get(name, 0.0) + (float(d) * sigma) ** 2
    return out


def noise_only(std: Mapping[str, float], added: Mapping[str, float]) -> dict[str, float]:
    """Standard errors without the consider share ``added`` (variances by name, from
    ``consider_variance``): sqrt(std^2 - added), clipped at 0."""
    return {k: math.sqrt(max(float(v) ** 2 - added.get(k, 0.0), 0.0)) for k, v in std.items()}


def std_ratio_check(plain: Mapping[str, float], corrected: Mapping[str, float]) -> Check:
    """Coloured-residual corrected / plain standard error per parameter. Both should be the
    noise-only ones (without the consider share of fixed terms, ``noise_only``): a share
    common to both pulls the ratio toward 1 and would hide coloured residuals."""
    ratio = {k: corrected[k] / plain[k] for k in plain if k in corrected and plain[k] > 0}
    if not ratio:
        return Check("std_error_ratio", "skipped", "no corrected standard errors")
    worst = max(ratio, key=ratio.get)
    text = (f"corrected / plain standard error (noise only) up to {ratio[worst]:.2f} "
            f"({worst})")  # fmt: skip
    if ratio[worst] > STD_RATIO_MAX:
        return Check("std_error_ratio", "warn",
                     f"{text} > {STD_RATIO_MAX:g}: the plain bounds are optimistic, quote the "
                     "corrected ones", ratio)  # fmt: skip
    return Check("std_error_ratio", "pass", text, ratio)


def result_std_ratio_check(res) -> Check:
    """``std_ratio_check`` of an estimator result (output error, filter error) on its
    noise-only standard errors: the consider share (``extra["consider"]``) taken out of the
    plain and the corrected ones alike."""
    extra = getattr(res, "extra", None) or {}
    added = consider_variance(extra.get("consider"))
    corrected = getattr(res, "std_errors_corrected", None) or {}
    return std_ratio_check(noise_only(res.std_errors, added), noise_only(corrected, added))


def stability_check(
    model,
    estimates: Mapping[str, float],
    maneuvers: Sequence[Maneuver],
    x0: Sequence[Mapping[str, float]],
    aircraft: AircraftConstants | Mapping[str, float] | None,
) -> Check:
    """Unstable eigenvalues of the linearised state matrix at each maneuver's start (plain
    output error integrates open loop, so a divergent mode dominates its fit)."""
    from analysis.estimation.simulation import constants_dict
    from analysis.modal import linearize

    c = constants_dict(aircraft)
    worst: dict[str, float] = {}
    for man, xs in zip(maneuvers, x0, strict=True):
        head = max(5, man.n // 20)
        names = [*model.inputs, *model.optional_inputs]
        inputs = {k: float(np.mean(man[k][:head])) for k in names if man.has(k)}
        try:
            a = linearize(model, estimates, c, x_trim=xs, inputs=inputs)
        except (EstimationError, KeyError, ValueError) as exc:
            return Check("stability", "skipped", f"cannot linearise {man.name}: {exc}")
        lam = np.linalg.eigvals(a)
        duration = float(man.t[-1] - man.t[0])
        worst[man.name] = float(np.max(lam.real))
        if worst[man.name] * duration > math.log(2.0):
            t2 = math.log(2.0) / worst[man.name]
            return Check("stability", "warn",
                         f"unstable model at {man.name}: eigenvalue real part "
                         f"{worst[man.name]:.3g} 1/s (doubles in {t2:.2g} s of a "
                         f"{duration:.3g}-s maneuver); use stabilised output error "
                         "(--method soe) or filter error (--method fem)", worst)  # fmt: skip
    return Check("stability", "pass",
                 f"largest eigenvalue real part {max(worst.values()):.3g} 1/s", worst)  # fmt: skip


def _fit_checks(outputs: Sequence[str], qualities: Sequence[Any]) -> list[Check]:
    """Whiteness and TIC per output, the worst over maneuvers."""
    tic = {o: max(float(q.tic[j]) for q in qualities) for j, o in enumerate(outputs)}
    white = {o: max(float(q.whiteness[j]) for q in qualities) for j, o in enumerate(outputs)}
    return [whiteness_check(white), tic_check(tic)]


def diagnose_output_error(
    res,
    *,
    model=None,
    maneuvers: Sequence[Maneuver] | None = None,
    aircraft: AircraftConstants | Mapping[str, float] | None = None,
) -> Diagnostics:
    """Diagnostics of an ``OutputErrorResult`` (plain or stabilised). The stability check runs
    for plain output error when ``model`` and the fitted ``maneuvers`` are given."""
    checks = _fit_checks(res.outputs, [m.quality for m in res.maneuvers])
    reference = res.reference_det_r
    if not np.isfinite(reference) and res.start_method == "equation error":
        reference = res.start_det_r  # started there: det R at the start values
    checks.append(cost_check(res.det_r, reference))
    full = res.extra.get("full_covariance")
    if full is not None:
        checks.append(conditioning_check(np.linalg.inv(np.asarray(full))))
    checks.append(correlation_check(res.names, res.correlation))
    checks.append(bounds_check(res.at_bounds))
    checks.append(result_std_ratio_check(res))
    if res.method == "output_error" and model is not None and maneuvers is not None:
        est = {k: v for k, v in res.estimates.items() if k in model.parameter_names}
        x0 = [m.x0 for m in res.maneuvers]
        checks.append(stability_check(model, est, list(maneuvers), x0, aircraft))
    return Diagnostics(tuple(checks))


def _noise_white(r) -> np.ndarray:
    """Plain (white-residual) standard errors of a regression fit without the consider share."""
    if r.covariance_white is None:
        return np.asarray(r.std_errors_white)
    return np.sqrt(np.diag(r.covariance_white))


def diagnose_equation_error(ee) -> Diagnostics:
    """Diagnostics of an ``EquationErrorResult`` (or a mapping of ``RegressionResult`` per
    equation): whiteness and TIC of each equation's residuals, conditioning of the scaled
    X'X, correlations, corrected / plain standard errors."""
    regs = ee if isinstance(ee, Mapping) else ee.regressions
    if not regs:
        return Diagnostics((Check("fit", "skipped", "no equation fitted"),))
    names = list(regs)
    quals = [fit_quality(r.fitted + r.residuals, r.fitted) for r in regs.values()]
    tic = {n: float(q.tic[0]) for n, q in zip(names, quals, strict=True)}
    white = {n: float(q.whiteness[0]) for n, q in zip(names, quals, strict=True)}
    checks = [whiteness_check(white), tic_check(tic)]
    conds = [conditioning_check(np.linalg.inv(r.covariance_white)) for r in regs.values()]
    checks.append(max(conds, key=lambda c: c.value))
    checks.append(correlation_check(*block_correlation(regs)))
    # noise only: s (X'X)^-1/2 and the corrected ones without the consider share
    plain = {p: float(s) for r in regs.values()
             for p, s in zip(r.names, _noise_white(r), strict=True)}  # fmt: skip
    corrected = {p: s for r in regs.values() if r.colored
                 for p, s in r.std_dict_noise_only().items()}  # fmt: skip
    checks.append(std_ratio_check(plain, corrected))
    return Diagnostics(tuple(checks))
