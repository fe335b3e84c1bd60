"""Output-error (maximum-likelihood) estimation with Cramer-Rao bounds.

Cost (Jategaonkar 2015, ch. 4; Klein & Morelli 2006, ch. 6), with R the measurement-noise
covariance:   J = 1/2 sum_k v_k' R^-1 v_k,   v_k = z_k - y_k(theta).
Each iteration: (1) output sensitivities S = dy/dtheta by central differences, all
perturbations integrated together in one vectorised batch (one pass over the data per
maneuver per iteration); output-bias sensitivities are exact (identity). (2) A Gauss-Newton
step  (M + lambda diag M) dtheta = g,  M = sum S' R^-1 S,  g = sum S' R^-1 v,  with
Levenberg-Marquardt damping lambda (0 while Gauss-Newton steps reduce J, raised x10 when a
step fails, lowered x10 after a success); the step is projected onto the parameter bounds.
(3) R re-estimated as the (diagonal, or full) sample covariance of the residuals.

Convergence (documented criteria): stop when the relative change of det(R) between iterations
is below ``tol_cost`` while every parameter moved by less than ``tol_sd`` of its current
Cramer-Rao standard error, or when the largest parameter change relative to max(|theta|, 0.01)
is below ``tol_param``; raise EstimationError after ``max_iter`` iterations, when no damped step
reduces J from the start values, or when the simulation diverges.

Cramer-Rao bounds: Cov(theta) ~ M^-1 at the optimum with the final R; standard errors are the
square roots of its diagonal; the correlation matrix is reported for every estimate. Beside them
(``std_errors_corrected``) the bounds corrected for coloured residuals
(``analysis.estimation.colored``, Morelli's method), from the same final sensitivities.
Initial states and output biases are nuisance parameters per maneuver; several maneuvers share
the model parameters and R. Integration: see ``analysis.estimation.simulation``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from analysis.estimation.colored import corrected_covariance, std_from
from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.errors import EstimationError
from analysis.estimation.fit_quality import FitQuality, fit_quality
from analysis.estimation.models.base import Model
from analysis.estimation.simulation import (
    Prepared,
    Stacked,
    constants_dict,
    integrate,
    outputs,
    prepare,
    stack_prepared,
)


@dataclass(frozen=True)
class Iteration:
    """One accepted iteration: weighted cost, det(R), max relative undamped Gauss-Newton step,
    damping after the step, fraction of the step taken (1, or halved)."""

    cost: float
    det_r: float
    max_rel_step: float
    lm_lambda: float
    step_fraction: float = 1.0


@dataclass(frozen=True)
class ManeuverFit:
    """Per-maneuver nuisance estimates, time histories and fit quality."""

    name: str
    x0: dict[str, float]
    x0_std: dict[str, float]
    bias: dict[str, float]
    bias_std: dict[str, float]
    t: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    quality: FitQuality = field(repr=False)


@dataclass(frozen=True)
class OutputErrorResult:
    """Estimates with Cramer-Rao standard errors (``std_errors``, the plain bounds) and the
    coloured-residual corrected ones (``std_errors_corrected``, lag window
    ``correction_lag`` samples), correlation, R and per-maneuver fits. ``det_r`` is det(R) at
    the estimate, ``start_det_r`` at the start values and ``reference_det_r`` at the
    equation-error start when the fit started elsewhere (NaN when not computed)."""

    model_name: str
    method: str
    names: tuple[str, ...]
    estimates: dict[str, float]
    std_errors: dict[str, float]
    covariance: np.ndarray = field(repr=False)
    correlation: np.ndarray = field(repr=False)
    outputs: tuple[str, ...] = ()
    r: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    cost: float = 0.0
    iterations: int = 0
    converged: bool = False
    history: tuple[Iteration, ...] = field(default=(), repr=False)
    maneuvers: tuple[ManeuverFit, ...] = field(default=(), repr=False)
    at_bounds: tuple[str, ...] = ()
    start: dict[str, float] = field(default_factory=dict)
    start_method: str = ""
    wall_time_s: float = 0.0
    extra: dict[str, object] = field(default_factory=dict, repr=False)
    std_errors_corrected: dict[str, float] = field(default_factory=dict)
    covariance_corrected: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    correction_lag: int = 0
    det_r: float = float("nan")
    start_det_r: float = float("nan")
    reference_det_r: float = float("nan")

    def relative_std(self) -> dict[str, float]:
        """Standard error / |estimate| per free parameter (inf for a zero estimate)."""
        return {
            k: (self.std_errors[k] / abs(self.estimates[k]) if self.estimates[k] else np.inf)
            for k in self.names
        }

    def summary(self) -> dict[str, object]:
        """A JSON-friendly summary."""
        return {
            "model": self.model_name,
            "method": self.method,
            "estimates": dict(self.estimates),
            "std_errors": dict(self.std_errors),
            "std_errors_corrected": dict(self.std_errors_corrected),
            "correlation": self.correlation.tolist(),
            "names": list(self.names),
            "cost": self.cost,
            "iterations": self.iterations,
            "converged": self.converged,
            "at_bounds": list(self.at_bounds),
            "fit": {
                m.name: {
                    "tic": dict(zip(self.outputs, m.quality.tic.tolist(), strict=True)),
                    "r_squared": dict(zip(self.outputs, m.quality.r_squared.tolist(), strict=True)),
                }
                for m in self.maneuvers
            },
        }


# ------------------------------------------------------------------------------------------
_HALVINGS = 4  # halvings of a failed undamped Gauss-Newton step before damping


@dataclass
class _Layout:
    """Where each unknown sits in the full parameter vector."""

    names: list[str]  # labels of every unknown
    n_global: int
    x0_idx: list[list[int]]  # per maneuver: state indices that are free
    bias_idx: list[list[int]]  # per maneuver: output indices that are free
    offsets: list[int]  # per maneuver: index of its first nuisance unknown


def _choose(spec: bool | Sequence[str], names: Sequence[str], what: str) -> list[int]:
    if spec is True:
        return list(range(len(names)))
    if spec is False or spec is None:
        return []
    bad = [s for s in spec if s not in names]
    if bad:
        raise EstimationError(f"{what}: unknown name(s) {bad} (choose from {list(names)})")
    return [names.index(s) for s in spec]


def singular_check(m: np.ndarray, labels: Sequence[str], *, rcond: float = 1e-10) -> None:
    """Raise EstimationError naming unidentifiable unknowns when the information matrix M is
    singular (zero sensitivity, or a near-null direction of the scaled matrix)."""
    d = np.sqrt(np.clip(np.diag(m), 0.0, None))
    dead = [labels[i] for i in range(len(labels)) if not d[i] > 0]
    if dead:
        raise EstimationError(
            f"information matrix is singular: parameter(s) {dead} do not influence the outputs "
            "(fix them or mark them absent)"
        )
    mn = m / np.outer(d, d)
    w, vec = np.linalg.eigh(mn)
    if w[0] < rcond * w[-1]:
        v = vec[:, 0]
        culprits = [labels[i] for i in np.argsort(-np.abs(v)) if abs(v[i]) > 0.2]
        raise EstimationError(
            f"information matrix is singular (condition {w[-1] / max(w[0], 1e-300):.3g}): "
            f"parameters {culprits} cannot be separated by these data "
            "(fix some of them, add maneuvers or excite the inputs differently)"
        )


class _Problem:
    """The output-error problem for one model and a list of prepared maneuvers."""

    def __init__(
        self,
        model: Model,
        preps: list[Prepared],
        c: Mapping[str, float],
        base_values: dict[str, float],
        x0_spec: bool | Sequence[str],
        bias_spec: bool | Sequence[str],
        interpolation: str,
        gain: np.ndarray | None,
        x_meas: list[np.ndarray] | None,
        step: float,
    ) -> None:
        self.model, self.preps, self.c = model, preps, c
        self.base = dict(base_values)
        self.free = list(model.free)
        self.interp, self.gain, self.x_meas, self.step = interpolation, gain, x_meas, step
        xi = _choose(x0_spec, model.states, "x0_free")
        bi = _choose(bias_spec, model.outputs, "bias_free")
        labels = list(self.free)
        x0_idx, bias_idx, offsets = [], [], []
        for p in preps:
            offsets.append(len(labels))
            x0_idx.append(xi)
            bias_idx.append(bi)
            tag = p.maneuver.name or f"#{len(offsets) - 1}"
            labels += [f"x0[{model.states[i]}]@{tag}" for i in xi]
            labels += [f"bias[{model.outputs[i]}]@{tag}" for i in bi]
        self.layout = _Layout(labels, len(self.free), x0_idx, bias_idx, offsets)
        lo = [model.parameter(n).lower for n in self.free] + [-np.inf] * (
            len(labels) - len(self.free)
        )
        hi = [model.parameter(n).upper for n in self.free] + [np.inf] * (
            len(labels) - len(self.free)
        )
        self.lower, self.upper = np.array(lo), np.array(hi)
        self.scale = np.array(
            [max(abs(base_values[n]), 1e-2) for n in self.free]
            + [1e-2] * (len(labels) - len(self.free))
        )
        # maneuvers with the same sample interval are integrated together in one batch
        groups: dict[float, list[int]] = {}
        for i, p in enumerate(preps):
            groups.setdefault(round(p.dt, 9), []).append(i)
        self.groups = list(groups.values())
        self._stacks: dict[tuple[int, bool], tuple[Stacked, np.ndarray | None]] = {}

    @property
    def n(self) -> int:
        return len(self.layout.names)

    def initial(self) -> np.ndarray:
        th = np.zeros(self.n)
        th[: self.layout.n_global] = [self.base[n] for n in self.free]
        for i, p in enumerate(self.preps):
            o = self.layout.offsets[i]
            for j, s in enumerate(self.layout.x0_idx[i]):
                th[o + j] = p.x0[s]
        return th

    def _unpack(self, th: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        lay = self.layout
        x0 = self.preps[i].x0.copy()
        o = lay.offsets[i]
        nx = len(lay.x0_idx[i])
        for j, s in enumerate(lay.x0_idx[i]):
            x0[s] = th[o + j]
        bias = np.zeros(len(self.model.outputs))
        for j, s in enumerate(lay.bias_idx[i]):
            bias[s] = th[o + nx + j]
        return x0, bias

    def _params(self, th: np.ndarray, nb: int) -> dict[str, np.ndarray | float]:
        p: dict[str, np.ndarray | float] = {k: float(v) for k, v in self.base.items()}
        for j, n in enumerate(self.free):
            p[n] = np.full(nb, th[j])
        return p

    def _rows(self, i: int, sens: bool) -> int:
        return 1 + 2 * (self.layout.n_global + len(self.layout.x0_idx[i])) if sens else 1

    def _stack(self, gi: int, sens: bool) -> tuple[Stacked, np.ndarray | None]:
        key = (gi, sens)
        if key not in self._stacks:
            group = self.groups[gi]
            rows = [self._rows(i, sens) for i in group]
            st = stack_prepared([self.preps[i] for i in group], rows, self.interp)
            xm = None
            if self.x_meas is not None:
                parts = []
                for i, r in zip(group, rows, strict=True):
                    a = self.x_meas[i]
                    if a.shape[0] < st.n:
                        a = np.concatenate([a, np.repeat(a[-1:], st.n - a.shape[0], axis=0)])
                    parts.append(np.repeat(a[:, None, :], r, axis=1))
                xm = np.concatenate(parts, axis=1)
            self._stacks[key] = (st, xm)
        return self._stacks[key]

    def _simulate(self, th: np.ndarray, sens: bool) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per maneuver: (outputs (rows, N, ny) without biases, perturbation sizes)."""
        lay = self.layout
        ng = lay.n_global
        out: list[tuple[np.ndarray, np.ndarray]] = [None] * len(self.preps)  # type: ignore[list-item]
        for gi, group in enumerate(self.groups):
            st, xm = self._stack(gi, sens)
            nb = st.rows[-1].stop
            p = self._params(th, nb)
            x0 = np.empty((nb, len(self.model.states)))
            deltas_all = []
            for i, sl in zip(group, st.rows, strict=True):
                x0i, _ = self._unpack(th, i)
                x0[sl] = x0i
                deltas = np.empty(0)
                if sens:
                    o = lay.offsets[i]
                    nxf = len(lay.x0_idx[i])
                    deltas = np.empty(ng + nxf)
                    for j in range(ng + nxf):
                        col = j if j < ng else o + (j - ng)
                        d = self.step * max(abs(th[col]), self.scale[col])
                        deltas[j] = d
                        rp, rm = sl.start + 1 + 2 * j, sl.start + 2 + 2 * j
                        if j < ng:
                            name = self.free[j]
                            p[name][rp] += d
                            p[name][rm] -= d
                        else:
                            s = lay.x0_idx[i][j - ng]
                            x0[rp, s] += d
                            x0[rm, s] -= d
                deltas_all.append(deltas)
            with np.errstate(all="ignore"):
                xs = integrate(
                    self.model,
                    p,
                    x0,
                    st,
                    self.c,
                    interpolation=self.interp,
                    gain=self.gain,
                    x_meas=xm,
                )
                for i, sl, deltas in zip(group, st.rows, deltas_all, strict=True):
                    prep = self.preps[i]
                    pi = {k: (v[sl] if isinstance(v, np.ndarray) else v) for k, v in p.items()}
                    y = outputs(self.model, pi, xs[sl, : prep.n], prep, self.c)
                    out[i] = (y, deltas)
        return out

    def residuals(self, th: np.ndarray) -> list[np.ndarray]:
        """v = z - y for every maneuver at ``th``."""
        res = []
        for i, (y, _) in enumerate(self._simulate(th, False)):
            _, bias = self._unpack(th, i)
            res.append(self.preps[i].z - (y[0] + bias))
        return res

    def sensitivities(
        self, th: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray], list[list[int]]]:
        """Residuals, local sensitivities dy/dtheta (N, ny, n_local) and their columns."""
        lay = self.layout
        ng = lay.n_global
        res, sens, cols = [], [], []
        for i, (y, deltas) in enumerate(self._simulate(th, True)):
            prep = self.preps[i]
            _, bias = self._unpack(th, i)
            o = lay.offsets[i]
            nxf = len(lay.x0_idx[i])
            npert = ng + nxf
            ny = y.shape[2]
            nbf = len(lay.bias_idx[i])
            s_loc = np.zeros((prep.n, ny, npert + nbf))
            with np.errstate(all="ignore"):
                central = (y[1::2] - y[2::2]) / (2.0 * deltas[:, None, None])
            s_loc[:, :, :npert] = np.moveaxis(central, 0, -1)
            for j, s in enumerate(lay.bias_idx[i]):
                s_loc[:, s, npert + j] = 1.0
            res.append(prep.z - (y[0] + bias))
            sens.append(s_loc)
            cols.append(list(range(ng)) + list(range(o, o + nxf + nbf)))
        return res, sens, cols

    def normal_equations(self, sens, res, cols, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = np.zeros((self.n, self.n))
        g = np.zeros(self.n)
        for s, v, c in zip(sens, res, cols, strict=True):
            sw = np.einsum("kyp,yz->kzp", s, w)
            m[np.ix_(c, c)] += np.einsum("kzp,kzq->pq", sw, s)
            g[c] += np.einsum("kzp,kz->p", sw, v)
        return m, g


def _bounded_step(
    a: np.ndarray, g: np.ndarray, th: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Solve a delta = g with unknowns at a bound held there when the step points outward
    (a simple active-set projection)."""
    n = g.size
    held = np.zeros(n, dtype=bool)
    for _ in range(n + 1):
        free = ~held
        delta = np.zeros(n)
        try:
            delta[free] = np.linalg.solve(a[np.ix_(free, free)], g[free])
        except np.linalg.LinAlgError:
            return np.full(n, np.nan)
        out = free & (((th <= lower) & (delta < 0)) | ((th >= upper) & (delta > 0)))
        if not out.any():
            return delta
        held |= out
    return delta


def _cost(res: list[np.ndarray], w: np.ndarray) -> float:
    total = 0.0
    for v in res:
        if not np.all(np.isfinite(v)):
            return np.inf
        total += 0.5 * float(np.einsum("ky,yz,kz->", v, w, v))
    return total


def _estimate_r(res: list[np.ndarray], full: bool, floor: np.ndarray) -> np.ndarray:
    v = np.concatenate(res, axis=0)
    r = (v.T @ v) / v.shape[0]
    if not full:
        r = np.diag(np.diag(r))
    r[np.diag_indices_from(r)] = np.maximum(np.diag(r), floor)
    return r


def _as_list(maneuvers: Maneuver | Sequence[Maneuver]) -> list[Maneuver]:
    mans = [maneuvers] if isinstance(maneuvers, Maneuver) else list(maneuvers)
    if not mans:
        raise EstimationError("no maneuvers given")
    names = [m.name for m in mans]
    if len(set(names)) != len(names):
        mans = [
            Maneuver(m.t, m.signals, m.name or f"#{i}", m.meta) if not m.name else m
            for i, m in enumerate(mans)
        ]
    return mans


def start_values(
    model: Model,
    maneuvers: Sequence[Maneuver],
    c: Mapping[str, float],
    start: Mapping[str, float] | None,
    start_method: str,
    constant_inputs: Sequence[str] = (),
) -> tuple[dict[str, float], str]:
    """Start values: ``start`` where given, else equation error (where the model has an
    equation-error form and the channels exist), else the model's parameter values."""
    vals = model.values()
    used = "model defaults"
    if start:
        for k in start:
            model.parameter(k)
        vals.update({k: float(v) for k, v in start.items()})
        used = "given"
    missing = [n for n in model.free if not start or n not in start]
    if missing and start_method == "equation_error" and model.regressions:
        from analysis.estimation.equation_error import equation_error

        ee = equation_error(model, maneuvers, c, skip_missing=True, constant_inputs=constant_inputs)
        got = [n for n in missing if n in ee.estimates]
        for n in got:
            p = model.parameter(n)
            vals[n] = float(np.clip(ee.estimates[n], p.lower, p.upper))
        if got:
            used = "equation error" if not start else "given + equation error"
    elif start_method not in ("equation_error", "model"):
        raise EstimationError("start_method must be 'equation_error' or 'model'")
    return vals, used


def output_error(
    model: Model,
    maneuvers: Maneuver | Sequence[Maneuver],
    aircraft: AircraftConstants | Mapping[str, float] | None = None,
    *,
    start: Mapping[str, float] | None = None,
    start_method: str = "equation_error",
    x0_free: bool | Sequence[str] = True,
    x0_values: Sequence[Mapping[str, float]] | None = None,
    bias_free: bool | Sequence[str] = True,
    constant_inputs: Sequence[str] = (),
    interpolation: str = "linear",
    full_r: bool = False,
    max_iter: int = 50,
    tol_cost: float = 1e-4,
    tol_param: float = 1e-7,
    tol_sd: float = 0.05,
    fd_step: float = 1e-5,
    raise_on_max_iter: bool = True,
    _gain: np.ndarray | None = None,
    _method: str = "output_error",
) -> OutputErrorResult:
    """Maximum-likelihood output-error estimate of ``model``'s free parameters.

    ``maneuvers`` share the model parameters; each has its own initial states (``x0_free``:
    True, False or state names) and output biases (``bias_free``). ``constant_inputs`` holds
    e.g. qbar and V at trim. Returns estimates with Cramer-Rao standard errors; raises
    EstimationError for a missing channel, a singular information matrix (naming the
    parameters), divergence, or no convergence in ``max_iter`` iterations.
    """
    t_start = time.perf_counter()
    mans = _as_list(maneuvers)
    c = constants_dict(aircraft)
    model.check_constants(c)
    preps = [
        prepare(model, m, constant_inputs=constant_inputs, interpolation=interpolation, constants=c)
        for m in mans
    ]
    # x0_values: per maneuver, initial states replacing the smoothed first sample (the value
    # of a fixed state, the start of a free one)
    for p, xv in zip(preps, x0_values or (), strict=False):
        for k, v in xv.items():
            p.x0[model.states.index(k)] = float(v)
    vals, used = start_values(model, mans, c, start, start_method, constant_inputs)
    x_meas = None
    if _gain is not None:
        x_meas = []
        for p in preps:
            p.maneuver.require(list(model.state_channels), "stabilised output error")
            x_meas.append(np.stack([p.maneuver[ch] for ch in model.state_channels], axis=-1))
    prob = _Problem(
        model, preps, c, vals, x0_free, bias_free, interpolation, _gain, x_meas, fd_step
    )
    if prob.n == 0:
        raise EstimationError("nothing to estimate: no free parameters, initial states or biases")
    th = prob.initial()
    # start output biases at the mean residual of the start model (bias sensitivity = 1)
    res, sens, cols = prob.sensitivities(th)
    if not all(np.all(np.isfinite(v)) for v in res + sens):
        raise EstimationError(
            "simulation with the start values diverged (non-finite outputs); give better start "
            "values, or use stabilised output error for an unstable aircraft"
        )
    lay = prob.layout
    for i, v in enumerate(res):
        o = lay.offsets[i] + len(lay.x0_idx[i])
        for j, s in enumerate(lay.bias_idx[i]):
            b = float(np.mean(v[:, s]))
            th[o + j] = b
            v[:, s] -= b
    zall = np.concatenate([p.z for p in preps], axis=0)
    floor = np.maximum(1e-14 * np.var(zall, axis=0), 1e-300)
    r = _estimate_r(res, full_r, floor)
    w = np.linalg.inv(r)
    det_r = start_det_r = float(np.linalg.det(r))
    ref_det_r = np.nan
    if used != "equation error" and model.regressions:
        ref_det_r = _reference_det_r(prob, mans, c, constant_inputs, full_r, floor)
    history: list[Iteration] = []
    converged = False
    lam = 0.0
    it = 0
    for it in range(1, max_iter + 1):
        cost = _cost(res, w)
        m, g = prob.normal_equations(sens, res, cols, w)
        singular_check(m, lay.names)
        dm = np.diag(np.diag(m))
        # the undamped Gauss-Newton step: the distance to the minimum of the local quadratic
        # model, which the convergence test judges (a damped or shortened step is no sign of
        # convergence: along a weakly identified direction it is much shorter)
        gn = _bounded_step(m, g, th, prob.lower, prob.upper)
        try:
            sd = np.sqrt(np.abs(np.diag(np.linalg.inv(m))))
            step_sd = float(np.max(np.abs(gn) / sd))
        except np.linalg.LinAlgError:
            step_sd = np.inf
        step_rel = float(np.max(np.abs(gn) / np.maximum(np.abs(th), prob.scale)))
        accepted = False
        while True:
            delta = gn if lam == 0.0 else _bounded_step(m + lam * dm, g, th, prob.lower, prob.upper)
            # undamped steps that raise the cost are first shortened (halved up to
            # ``_HALVINGS`` times) along the Gauss-Newton direction, then damped
            fractions = (1.0,) if lam > 0.0 else tuple(0.5**k for k in range(_HALVINGS + 1))
            for frac in fractions:
                th_new = np.clip(th + frac * delta, prob.lower, prob.upper)
                new_sens = None
                cost_new = np.inf
                if np.all(np.isfinite(th_new)):
                    # every trial computes the sensitivities too: the batch costs about as much
                    # as the nominal row alone (per-step overhead dominates), and an accepted
                    # step then needs no further integration
                    res_new, new_sens, new_cols = prob.sensitivities(th_new)
                    cost_new = _cost(res_new, w)
                    if not all(np.all(np.isfinite(x)) for x in new_sens):
                        cost_new = np.inf
                if cost_new <= cost:
                    accepted = True
                    break
            if accepted:
                lam = 0.0 if lam <= 1e-4 else lam / 10.0
                break
            lam = 1e-3 if lam == 0.0 else lam * 10.0
            if lam > 1e10:
                break
        if not accepted:
            if it == 1:
                raise EstimationError(
                    "output error diverged: no damped Gauss-Newton step reduces the cost from the "
                    "start values (check the model, the data or the start values)"
                )
            converged = True  # no step reduces the cost: a (local) minimum
            break
        th = th_new
        if new_sens is None:
            res_new, new_sens, new_cols = prob.sensitivities(th)
        res, sens, cols = res_new, new_sens, new_cols
        r = _estimate_r(res, full_r, floor)
        w = np.linalg.inv(r)
        det_new = float(np.linalg.det(r))
        history.append(Iteration(cost_new, det_new, step_rel, lam, frac))
        rel_det = abs(det_new - det_r) / max(abs(det_r), 1e-300)
        det_r = det_new
        if (rel_det < tol_cost and step_sd < tol_sd) or step_rel < tol_param:
            converged = True
            break
    if not converged and raise_on_max_iter:
        last = history[-1].max_rel_step if history else np.nan
        raise EstimationError(
            f"output error did not converge in {max_iter} iterations "
            f"(last relative parameter step {last:.3g}); "
            "raise max_iter, improve start values or fix poorly identified parameters"
        )
    # Cramer-Rao bounds at the final estimate (its sensitivities are already computed)
    m, _ = prob.normal_equations(sens, res, cols, w)
    singular_check(m, lay.names)
    cov = np.linalg.inv(m)
    std = np.sqrt(np.diag(cov))
    corr_all = cov / np.outer(std, std)
    cov_c, lag = corrected_covariance(cov, sens, res, cols, w)
    std_c = std_from(cov_c)
    ng = lay.n_global
    estimates = dict(vals)
    for j, n in enumerate(prob.free):
        estimates[n] = float(th[j])
    at_bounds = tuple(
        lay.names[i] for i in range(prob.n) if th[i] <= prob.lower[i] or th[i] >= prob.upper[i]
    )
    fits = []
    for i, prep in enumerate(preps):
        x0, bias = prob._unpack(th, i)
        o = lay.offsets[i]
        nxf = len(lay.x0_idx[i])
        x0_std = {model.states[s]: float(std[o + j]) for j, s in enumerate(lay.x0_idx[i])}
        b_std = {model.outputs[s]: float(std[o + nxf + j]) for j, s in enumerate(lay.bias_idx[i])}
        y = prep.z - res[i]
        fits.append(
            ManeuverFit(
                name=prep.maneuver.name,
                x0=dict(zip(model.states, x0.tolist(), strict=True)),
                x0_std=x0_std,
                bias=dict(zip(model.outputs, bias.tolist(), strict=True)),
                bias_std=b_std,
                t=prep.maneuver.t,
                z=prep.z,
                y=y,
                quality=fit_quality(prep.z, y),
            )
        )
    return OutputErrorResult(
        model_name=model.name,
        method=_method,
        names=tuple(prob.free),
        estimates=estimates,
        std_errors={n: float(std[j]) for j, n in enumerate(prob.free)},
        covariance=cov[:ng, :ng],
        correlation=corr_all[:ng, :ng],
        outputs=model.outputs,
        r=r,
        cost=_cost(res, w),
        iterations=it,
        converged=converged,
        history=tuple(history),
        maneuvers=tuple(fits),
        at_bounds=at_bounds,
        start={n: vals[n] for n in prob.free},
        start_method=used,
        wall_time_s=time.perf_counter() - t_start,
        extra={"full_covariance": cov, "full_covariance_corrected": cov_c,
               "labels": tuple(lay.names)},
        std_errors_corrected={n: float(std_c[j]) for j, n in enumerate(prob.free)},
        covariance_corrected=cov_c[:ng, :ng],
        correction_lag=lag,
        det_r=float(np.linalg.det(r)),
        start_det_r=start_det_r,
        reference_det_r=float(ref_det_r),
    )  # fmt: skip


def _reference_det_r(
    prob: _Problem,
    mans: Sequence[Maneuver],
    c: Mapping[str, float],
    constant_inputs: Sequence[str],
    full_r: bool,
    floor: np.ndarray,
) -> float:
    """det(R) at the equation-error start values (initial states from the data, output biases
    at the mean residual): what a fit started there begins from; NaN when equation error
    cannot run or its model diverges."""
    try:
        ee, _ = start_values(prob.model, mans, c, None, "equation_error", constant_inputs)
    except EstimationError:
        return np.nan
    th = prob.initial()
    th[: prob.layout.n_global] = [ee[n] for n in prob.free]
    res = prob.residuals(th)
    if not all(np.all(np.isfinite(v)) for v in res):
        return np.nan
    lay = prob.layout
    for i, v in enumerate(res):
        for s in lay.bias_idx[i]:
            v[:, s] -= np.mean(v[:, s])
    return float(np.linalg.det(_estimate_r(res, full_r, floor)))
