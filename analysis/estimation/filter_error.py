"""Filter-error estimation for data with process noise (atmospheric turbulence).

Jategaonkar (2015) ch. 5 (the relaxation algorithm of FVSysID's ``ml_fem``; Maine & Iliff
1981); Klein & Morelli (2006) ch. 8. A steady-state Kalman filter (``analysis.estimation.
kalman``) runs inside the likelihood

    L = 1/2 sum v' R^-1 v + N/2 ln det R,

v the innovations, R their covariance. Unknowns: the model parameters, the output biases and
the process-noise distribution matrix F = diag(f) [state unit / sqrt(s)]. Each iteration:

1. Gauss-Newton step on (parameters, biases, f) with R held; sensitivities by central
   differences in one batched filter pass (all maneuvers whose dt agree to 1e-9 s in one
   batch) in which every perturbed row has its own gain K: the nominal's from the Riccati
   equation, the perturbed rows' by Newton steps from the nominal's P, all rows at once
   (``kalman.Filter.gains``); rows that differ in the biases only share the nominal's;
   the step is halved until J = 1/2 sum v' R^-1 v falls; f >= 0 (a state at f = 0 with a
   negative step is held there); the linearised constraint diag(K C) <= 1 is imposed on the
   step by projection (J ch. 5, constrained Gauss-Newton).
2. When the step has converged with R held, J fell by less than 0.1 % or after ``R_EVERY``
   steps: R = 1/N sum v v' from the innovations of the last pass (gain held), followed by
   the F-compensation heuristic
   f_j <- f_j sqrt(sum_k C_kj^2 / R_kk,old / sum_k C_kj^2 / R_kk,new), which keeps K about
   unchanged; an f that makes a diagonal element of K C exceed 1 is shrunk until it does not.

Converged when a Gauss-Newton step with R held moves every unknown by less than ``tol_sd``
standard errors, changes J by less than ``tol_cost`` relative and the R update that follows
changes no diagonal element of R by more than ``tol_r`` relative. The measurement-noise
covariance G G' = R - C P C' (P the steady-state prediction-error covariance); given
``measurement_noise_cov``, R = C P C' + G G' at each update instead. Standard errors:
Cramer-Rao bounds M^-1 of the Gauss-Newton information matrix with R held (parameters, biases
and f together).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from analysis.estimation.consider import check_consider, from_information
from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.data_consider import (
    DataConsider,
    DataTerm,
    from_shifts,
    moved_maneuvers,
    usable,
)
from analysis.estimation.errors import EstimationError
from analysis.estimation.fit_quality import FitQuality, fit_quality
from analysis.estimation.kalman import Filter, Gain
from analysis.estimation.models.base import Model
from analysis.estimation.output_error import singular_check, start_values
from analysis.estimation.simulation import Prepared, constants_dict, prepare

KC_MAX = 1.0 - 1e-3  # diag(K C) limit with a margin for the linearised constraint
R_EVERY = 3  # R is updated at least every R_EVERY Gauss-Newton steps


@dataclass(frozen=True)
class FilterErrorResult:
    """Estimates with Cramer-Rao standard errors, process-noise std per state, measurement-
    noise std per output, innovation covariance, gain and fit quality of the innovations.

    ``process_noise``: f per state [state unit / sqrt(s)] (diagonal of F; the discrete
    process-noise std per sample is f sqrt(dt)); ``process_noise_std_errors`` their Cramer-Rao
    bounds; ``measurement_noise``: G G' [output units^2]; ``measurement_noise_std``: sqrt of its
    diagonal per output; ``innovation_covariance``: R."""

    model_name: str
    names: tuple[str, ...]
    estimates: dict[str, float]
    std_errors: dict[str, float]
    correlation: np.ndarray = field(repr=False)
    process_noise: dict[str, float] = field(default_factory=dict)
    measurement_noise: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    gain: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    bias: tuple[dict[str, float], ...] = ()
    neg_log_likelihood: float = 0.0
    iterations: int = 0
    converged: bool = False
    quality: tuple[FitQuality, ...] = field(default=(), repr=False)
    wall_time_s: float = 0.0
    history: tuple = field(default=(), repr=False)
    measurement_noise_std: dict[str, float] = field(default_factory=dict)
    process_noise_std_errors: dict[str, float] = field(default_factory=dict)
    innovation_covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    extra: dict[str, object] = field(default_factory=dict, repr=False)


def measurement_noise(preps: Sequence[Prepared], window_s: float = 0.2) -> np.ndarray:
    """Diagonal measurement-noise covariance [output units^2] from the residual of each output
    about its local-polynomial (Savitzky-Golay, cubic) smooth (the start value of R)."""
    from scipy.signal import savgol_coeffs

    from analysis.estimation.differentiate import _window, smooth

    parts, h0 = [], 0.0
    for p in preps:
        w = _window(p.dt, window_s, 3, p.n)
        h0 = float(savgol_coeffs(w, 3)[w // 2])
        parts.append(p.z - np.column_stack([smooth(col, p.dt, window_s=window_s) for col in p.z.T]))
    hf = np.concatenate(parts)
    var = np.var(hf, axis=0) / (1.0 - h0)
    return np.diag(np.maximum(var, 1e-300))


class _Problem:
    """Unknowns theta = [model parameters | biases per maneuver | f per state] and the batched
    filter passes at theta with the innovation covariance R held."""

    def __init__(self, model: Model, preps: list[Prepared], c, vals, bidx, fd_step, f_scale, gg):
        self.model, self.preps, self.vals, self.bidx = model, preps, vals, bidx
        self.gg = gg  # G G' when given (gain from the discrete Riccati equation)
        self.free = list(model.free)
        self.ng, self.nbi, self.nx = len(self.free), len(bidx), len(model.states)
        self.ny, self.nm = len(model.outputs), len(preps)
        self.jf = self.ng + self.nbi * self.nm  # first f column
        self.n_unk = self.jf + self.nx
        self.flt = Filter(model, preps, c)
        self.fd_step = fd_step
        self.f_scale = f_scale
        self.groups: dict[float, list[int]] = {}
        for i, prep in enumerate(preps):  # dt to 1e-9 s: one batch despite rounding
            self.groups.setdefault(round(prep.dt, 9), []).append(i)

    def columns(self, i: int) -> list[int]:
        """Unknowns that influence maneuver i: parameters, its own biases, f."""
        b0 = self.ng + i * self.nbi
        return [*range(self.ng), *range(b0, b0 + self.nbi), *range(self.jf, self.n_unk)]

    def biases(self, theta: np.ndarray, i: int) -> np.ndarray:
        """Output biases (ny,) of maneuver i."""
        b = np.zeros(self.ny)
        b[self.bidx] = theta[self.ng + i * self.nbi : self.ng + (i + 1) * self.nbi]
        return b

    def params(self, theta: np.ndarray) -> dict[str, float]:
        """Every model parameter at theta."""
        p = {k: float(v) for k, v in self.vals.items()}
        p.update({n: float(theta[j]) for j, n in enumerate(self.free)})
        return p

    def gains(self, theta: np.ndarray, r: np.ndarray) -> list[Gain]:
        """Nominal gain per maneuver."""
        p, f = self.params(theta), theta[self.jf :]
        return [self.flt.gain(i, p, f, r) for i in range(self.nm)]

    def rows(self, theta: np.ndarray, sens: bool) -> tuple[list[np.ndarray], np.ndarray]:
        """Perturbed unknown vectors (nominal first, then + and - per column) and the actual
        two-sided differences (f is kept >= 0, so its minus side may be one-sided)."""
        out, diffs = [theta], []
        for col in range(self.n_unk) if sens else ():
            d = self.fd_step * max(abs(theta[col]), self.scale(col))
            hi, lo = theta.copy(), theta.copy()
            hi[col] += d
            lo[col] -= d
            if col >= self.jf:
                lo[col] = max(lo[col], 0.0)
            out += [hi, lo]
            diffs.append(hi[col] - lo[col])
        return out, np.array(diffs)

    def scale(self, col: int) -> float:
        """Perturbation scale of an unknown."""
        return self.f_scale[col - self.jf] if col >= self.jf else 1e-2

    def row_gains(self, i: int, used: list[np.ndarray], r: np.ndarray) -> list[Gain]:
        """Gain of maneuver i per unknown vector of ``used`` (nominal first); rows that
        differ in the biases only share one, the perturbed ones come from the nominal's P
        by Newton steps (``Filter.gains``)."""
        pos: dict[bytes, int] = {}
        idx, uniq = [], []
        for th in used:
            key = th[: self.ng].tobytes() + th[self.jf :].tobytes()
            if key not in pos:
                pos[key] = len(uniq)
                uniq.append(th)
            idx.append(pos[key])
        ut = np.array(uniq)
        p: dict[str, object] = {k: float(v) for k, v in self.vals.items()}
        for j, n in enumerate(self.free):
            p[n] = ut[:, j].copy()
        gains = self.flt.gains(i, p, ut[:, self.jf :], r, self.gg)
        return [gains[j] for j in idx]

    def evaluate(self, theta: np.ndarray, r: np.ndarray, sens: bool) -> dict:
        """One batched filter pass: per maneuver the innovations ``v``, with ``sens`` the
        output sensitivities ``s`` (n, ny, n_unk) and the derivative of diag(K C) ``dkc``
        (nx, n_unk); J = 1/2 sum v' R^-1 v (``cost``, inf when the filter diverged). With
        G G' given (``self.gg``): per maneuver its innovation covariance ``b`` and, with
        ``sens``, its derivative ``db`` (ny, ny, n_unk); the cost is then L itself."""
        rows, diffs = self.rows(theta, sens)
        out: dict = {"v": [None] * self.nm, "s": [None] * self.nm, "kc": [None] * self.nm,
                     "dkc": [None] * self.nm, "b": [r] * self.nm, "db": [None] * self.nm,
                     "cost": 0.0, "theta": theta, "r": r}  # fmt: skip
        for group in self.groups.values():
            ks, bias_rows, th_rows, kcs, bs = [], [], [], [], []
            for i in group:
                cols = self.columns(i)
                used = [rows[0]] + [rows[1 + 2 * j + s] for j in cols for s in (0, 1)] if sens \
                    else [rows[0]]  # fmt: skip
                for th, g in zip(used, self.row_gains(i, used, r), strict=True):
                    ks.append(g.k)
                    bs.append(r if g.b is None else g.b)
                    kcs.append(g.kc_diag)
                    bias_rows.append(self.biases(th, i))
                    th_rows.append(th)
            allth = np.array(th_rows)
            p: dict[str, object] = {k: float(v) for k, v in self.vals.items()}
            for j, n in enumerate(self.free):
                p[n] = allth[:, j].copy()
            nper = len(th_rows) // len(group)
            stop = [gi * nper for gi in range(len(group))]  # the nominal rows
            vs = self.flt.run(group, [nper] * len(group), p, np.array(ks), np.array(bias_rows),
                              stop_rows=stop)  # fmt: skip
            for gi, (i, v) in enumerate(zip(group, vs, strict=True)):
                kc = np.array(kcs[gi * nper : (gi + 1) * nper])
                b = np.array(bs[gi * nper : (gi + 1) * nper])
                out["v"][i], out["kc"][i], out["b"][i] = v[0], kc[0], b[0]
                if not np.all(np.isfinite(v[0])):
                    out["cost"] = np.inf
                    continue
                w = np.linalg.inv(b[0])
                out["cost"] += 0.5 * float(np.einsum("ky,yz,kz->", v[0], w, v[0]))
                if self.gg is not None:
                    out["cost"] += 0.5 * v.shape[1] * float(np.linalg.slogdet(b[0])[1])
                if sens:
                    cols = self.columns(i)
                    dd = diffs[cols][:, None, None]
                    central = -(v[1::2] - v[2::2]) / dd  # dy = -dv
                    s = np.zeros((self.preps[i].n, self.ny, self.n_unk))
                    s[:, :, cols] = np.moveaxis(central, 0, -1)
                    out["s"][i] = s
                    dkc = np.zeros((self.nx, self.n_unk))
                    dkc[:, cols] = ((kc[1::2] - kc[2::2]) / diffs[cols][:, None]).T
                    out["dkc"][i] = dkc
                    db = np.zeros((self.ny, self.ny, self.n_unk))
                    db[:, :, cols] = np.moveaxis((b[1::2] - b[2::2]) / dd, 0, -1)
                    out["db"][i] = db
        return out

    def information(self, ev: dict) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Newton information matrix M and gradient g with R held; with G G' given,
        the Fisher scoring terms of B(theta) added (n/2 tr(B^-1 dB_p B^-1 dB_q) to M, the
        ln det B and B-weighting derivatives to g)."""
        m_info = np.zeros((self.n_unk, self.n_unk))
        g = np.zeros(self.n_unk)
        for v, s, b, db in zip(ev["v"], ev["s"], ev["b"], ev["db"], strict=True):
            w = np.linalg.inv(b)
            sw = np.einsum("kyp,yz->kzp", s, w)
            m_info += np.einsum("kzp,kzq->pq", sw, s)
            g += np.einsum("kzp,kz->p", sw, v)
            if self.gg is not None:
                n = v.shape[0]
                wdb = np.einsum("yz,zxp->yxp", w, db)  # B^-1 dB_p
                m_info += 0.5 * n * np.einsum("yxp,xyq->pq", wdb, wdb)
                vv_w = w @ (v.T @ v) / n  # B^-1 (1/n sum v v')
                g -= 0.5 * n * (np.einsum("yyp->p", wdb) - np.einsum("yxp,xy->p", wdb, vv_w))
        return m_info, g

    def step(self, ev: dict, m_info: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Gauss-Newton step with f >= 0 held at its bound, diag(K C) <= KC_MAX imposed on the
        linearised step (projection in the metric M) and no f moving by more than
        max(3 f, 0.5 state std)."""
        theta = ev["theta"]
        act = np.ones(self.n_unk, dtype=bool)
        act[self.jf :] = np.diag(m_info)[self.jf :] > 0
        delta = np.zeros(self.n_unk)
        for _ in range(self.nx + 1):
            idx = np.flatnonzero(act)
            mi = _inverse(m_info[np.ix_(idx, idx)])
            d = mi @ g[idx]
            kc = np.concatenate(ev["kc"])
            gk = np.concatenate(ev["dkc"])[:, idx]
            for _ in range(gk.shape[0]):
                viol = kc + gk @ d > KC_MAX + 1e-9
                if not np.any(viol) or not np.any(gk[viol]):
                    break
                ga = gk[viol]
                lam = np.linalg.lstsq(ga @ mi @ ga.T, ga @ d - (KC_MAX - kc[viol]), rcond=None)[0]
                d = d - mi @ ga.T @ lam
            delta[:] = 0.0
            delta[idx] = d
            low = (theta[self.jf :] + delta[self.jf :] < 0) & (theta[self.jf :] <= 0)
            low &= act[self.jf :]
            if not np.any(low):
                break
            act[self.jf :][low] = False
        # trust region on f: a state whose f has almost no influence (f near 0 where P goes
        # with f^2) would otherwise take a huge step; the whole step is scaled, direction kept
        cap = np.maximum(3.0 * theta[self.jf :], 50.0 * self.f_scale)
        big = np.max(np.abs(delta[self.jf :]) / cap)
        return delta / big if big > 1.0 else delta


def _inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric information matrix, scaled to unit diagonal first."""
    d = np.sqrt(np.maximum(np.diag(m), 1e-300))
    return np.linalg.pinv(m / np.outer(d, d), rcond=1e-13, hermitian=True) / np.outer(d, d)


def _update_r(prob: _Problem, ev: dict, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """New innovation covariance R from the innovations (gain held), the F-compensation, and
    f shrunk where diag(K C) would exceed 1."""
    theta = ev["theta"]
    gains = prob.gains(theta, r)
    f = theta[prob.jf :]
    vv = np.concatenate(ev["v"])
    r_new = vv.T @ vv / vv.shape[0]
    r_new = 0.5 * (r_new + r_new.T)
    c2 = gains[0].c ** 2  # (ny, nx)
    old, new = c2.T @ (1.0 / np.diag(r)), c2.T @ (1.0 / np.diag(r_new))
    f = f * np.sqrt(np.where(new > 0, old / np.where(new > 0, new, 1.0), 1.0))
    th = theta.copy()
    for _ in range(40):
        th[prob.jf :] = f
        kc = np.max([g.kc_diag for g in prob.gains(th, r_new)], axis=0)
        over = kc > KC_MAX
        if not np.any(over):
            break
        f = np.where(over, 0.8 * f, f)
    return r_new, f


def filter_error(
    model: Model,
    maneuvers: Maneuver | Sequence[Maneuver],
    aircraft: AircraftConstants | Mapping[str, float] | None = None,
    *,
    start: Mapping[str, float] | None = None,
    start_method: str = "equation_error",
    bias_free: bool | Sequence[str] = True,
    process_noise_start: Mapping[str, float] | None = None,
    constant_inputs: Sequence[str] = (),
    max_iter: int = 30,
    tol_cost: float = 1e-6,
    tol_sd: float = 0.05,
    fd_step: float = 1e-5,
    raise_on_max_iter: bool = True,
    measurement_noise_cov: np.ndarray | None = None,
    tol_r: float = 0.01,
    progress: Callable[[int, float], None] | None = None,
    consider: Mapping[str, float] | None = None,
    data_terms: Sequence[DataTerm] = (),
) -> FilterErrorResult:
    """Filter-error (maximum-likelihood with a steady-state Kalman filter) estimate.

    ``process_noise_start``: f per state name [state unit/sqrt(s)] (default 1 % of the state's
    measured standard deviation per sqrt(s)); ``measurement_noise_cov``: G G' when known (else
    estimated). Raises EstimationError like ``output_error``; ``progress(iteration, cost)``
    (negative log-likelihood) is called after each iteration. ``consider``: fixed
    parameters' 1-sigma carried into the standard errors, as in ``output_error``;
    ``data_terms``: corrections of the data known to their 1-sigma, the same
    (``analysis.estimation.data_consider``; innovations at the estimate with R and the gains'
    parameters held, one batched pass).
    """
    t_start = time.perf_counter()
    mans = [maneuvers] if isinstance(maneuvers, Maneuver) else list(maneuvers)
    c = constants_dict(aircraft)
    model.check_constants(c)
    cons_sigma = check_consider(model, consider or {})
    preps = [prepare(model, m, constant_inputs=constant_inputs, constants=c) for m in mans]
    for p in preps:
        p.maneuver.require([s for s in model.state_channels if s in model.outputs], "filter error")
    vals, _ = start_values(model, mans, c, start, start_method, constant_inputs)
    ny = len(model.outputs)
    if bias_free is True:
        bidx = list(range(ny))
    elif not bias_free:
        bidx = []
    else:
        bidx = [model.outputs.index(o) for o in bias_free]
    sd_states = np.array(
        [
            np.std(np.concatenate(ch)) if (ch := [p.maneuver[s] for p in preps
                                               if p.maneuver.has(s)]) else 1e-3
            for s in model.state_channels
        ]
    )  # fmt: skip
    unknown = set(process_noise_start or {}) - set(model.states)
    if unknown:
        raise EstimationError(
            f"filter error: process_noise_start names {sorted(unknown)}, not states of "
            f"{model.name} (states: {list(model.states)})"
        )
    f0 = np.array(
        [(process_noise_start or {}).get(s, 0.01 * sd_states[i] + 1e-6)
         for i, s in enumerate(model.states)]
    )  # fmt: skip
    gg_given = None
    if measurement_noise_cov is not None:
        gg_given = np.asarray(measurement_noise_cov, dtype=float)
        if gg_given.shape != (ny, ny):
            raise EstimationError(
                f"filter error: measurement_noise_cov has shape {gg_given.shape}, the model "
                f"has {ny} outputs {list(model.outputs)}: give a ({ny}, {ny}) matrix"
            )
    prob = _Problem(model, preps, c, vals, bidx, fd_step, 1e-2 * sd_states + 1e-9, gg_given)
    labels = prob.free + [
        f"bias[{model.outputs[j]}]@{p.maneuver.name or i}"
        for i, p in enumerate(preps)
        for j in bidx
    ] + [f"f[{s}]" for s in model.states]  # fmt: skip
    jf = prob.jf
    r = measurement_noise(preps) if gg_given is None else gg_given.copy()
    th = np.concatenate([[vals[n] for n in prob.free], np.zeros(prob.nbi * prob.nm), f0])
    ev = prob.evaluate(th, r, False)
    if not np.isfinite(ev["cost"]):
        raise EstimationError("filter error: the filter diverged with the start values")
    for i, v in enumerate(ev["v"]):  # biases start at the mean innovation
        th[prob.ng + i * prob.nbi : prob.ng + (i + 1) * prob.nbi] = np.mean(v[:, bidx], axis=0)
    ev = prob.evaluate(th, r, False)
    if gg_given is None:
        r, th[jf:] = _update_r(prob, ev, r)
    ev = prob.evaluate(th, r, True)
    if not np.isfinite(ev["cost"]):
        raise EstimationError("filter error: the filter diverged with the start values")
    n_total = sum(p.n for p in preps)

    def nll(e: dict) -> float:
        if gg_given is not None:
            return e["cost"]  # ln det B included
        return e["cost"] + 0.5 * n_total * float(np.linalg.slogdet(e["r"])[1])

    cost, converged, stalled, it, since_r = ev["cost"], False, False, 0, 0
    history: list[tuple] = []
    for it in range(1, max_iter + 1):
        m_info, g = prob.information(ev)
        singular_check(m_info[:jf, :jf], labels[:jf])
        delta = prob.step(ev, m_info, g)
        sd = np.sqrt(np.abs(np.diag(_inverse(m_info))))
        new = None
        for h in range(10):
            t = th + delta * 0.5**h
            t[jf:] = np.maximum(t[jf:], 0.0)
            e = prob.evaluate(t, r, h == 0)
            if e["cost"] <= cost and max(np.max(k) for k in e["kc"]) <= 1.0:
                new = e if h == 0 else prob.evaluate(t, r, True)
                break
        rel, step_sd = 0.0, 0.0
        if new is not None:
            step_sd = float(np.max(np.abs(new["theta"] - th) / np.maximum(sd, 1e-300)))
            rel = (cost - new["cost"]) / max(abs(cost), 1e-300)
            th, ev, cost = new["theta"].copy(), new, new["cost"]
        since_r += 1
        # no descent along a step of under one standard error: at the optimum to the
        # precision of J; along a larger step: stalled (not converged)
        small = float(np.max(np.abs(delta) / np.maximum(sd, 1e-300))) < 1.0
        if new is None and not small:
            stalled = True
            break
        inner_done = new is None or (rel < tol_cost and step_sd < tol_sd)
        if gg_given is not None:
            converged = inner_done
        elif inner_done or since_r >= R_EVERY or rel < 1e-3:
            r_new, th[jf:] = _update_r(prob, ev, r)
            dr = float(np.max(np.abs(np.diag(r_new) / np.diag(r) - 1.0)))
            r, since_r = r_new, 0
            ev = prob.evaluate(th, r, True)
            cost = ev["cost"]
            if not np.isfinite(cost):
                raise EstimationError(f"filter error diverged at iteration {it}")
            if inner_done and dr < tol_r:
                converged = True
        history.append((nll(ev), step_sd, tuple(th[jf:]), tuple(np.sqrt(np.diag(r)))))
        if progress is not None:
            progress(it, float(history[-1][0]))
        if converged:
            break
    if stalled and raise_on_max_iter:
        raise EstimationError(
            f"filter error stalled at iteration {it}: no step lowers the cost (check the "
            "model and start values, or pass raise_on_max_iter=False to take the last iterate)"
        )
    if not converged and raise_on_max_iter:
        raise EstimationError(
            f"filter error did not converge in {max_iter} iterations (raise max_iter, or pass "
            "raise_on_max_iter=False to take the last iterate)"
        )
    m_info, _ = prob.information(ev)
    singular_check(m_info[:jf, :jf], labels[:jf])
    keep = np.ones(prob.n_unk, dtype=bool)
    keep[jf:] = th[jf:] > 0
    cov = np.full((prob.n_unk, prob.n_unk), np.nan)
    cov[np.ix_(keep, keep)] = _inverse(m_info[np.ix_(keep, keep)])
    d_noise = np.sqrt(np.diag(cov))
    ng = prob.ng
    # the identifiability diagnostics (correlation) are the data's: noise-only covariance
    corr = cov[:ng, :ng] / np.outer(d_noise[:ng], d_noise[:ng])
    cons = _consider(prob, th, r, keep, cons_sigma, (preps, c, fd_step, gg_given))
    if cons is not None:
        cov[np.ix_(keep, keep)] += cons.added
    dcons = _data_shifts(prob, th, r, keep, m_info, ev, data_terms,
                         lambda man: prepare(model, man, constant_inputs=constant_inputs,
                                             constants=c))  # fmt: skip
    if dcons is not None:
        cov[np.ix_(keep, keep)] += dcons.added[np.ix_(keep, keep)]
    d = np.sqrt(np.diag(cov))
    est = prob.params(th)
    gains = prob.gains(th, r)
    if gg_given is None:
        gg = r - np.mean([g.c @ g.p @ g.c.T for g in gains], axis=0)
    else:
        gg, r = gg_given, ev["b"][0]
    quality = tuple(fit_quality(p.z, p.z - v) for p, v in zip(preps, ev["v"], strict=True))
    return FilterErrorResult(
        model_name=model.name,
        names=tuple(prob.free),
        estimates=est,
        std_errors={n: float(d[j]) for j, n in enumerate(prob.free)},
        correlation=corr,
        process_noise=dict(zip(model.states, th[jf:].tolist(), strict=True)),
        measurement_noise=gg,
        gain=gains[0].k,
        bias=tuple(
            dict(zip(model.outputs, prob.biases(th, i).tolist(), strict=True))
            for i in range(prob.nm)
        ),
        neg_log_likelihood=nll(ev),
        iterations=it,
        converged=converged,
        quality=quality,
        wall_time_s=time.perf_counter() - t_start,
        history=tuple(history),
        measurement_noise_std=dict(
            zip(model.outputs, np.sqrt(np.maximum(np.diag(gg), 0.0)).tolist(), strict=True)
        ),
        process_noise_std_errors=dict(zip(model.states, d[jf:].tolist(), strict=True)),
        innovation_covariance=r,
        extra=_consider_extra(cons, dcons, prob.free, d_noise),
    )


def _consider_extra(cons, dcons, free: list[str], d_noise: np.ndarray) -> dict[str, object]:
    """The result's ``extra``: the consider terms of fixed parameters and of the data
    corrections, and the noise-only standard errors."""
    out: dict[str, object] = {}
    if cons is not None:
        out["consider"] = cons.summary(tuple(free))
    if dcons is not None:
        out["data_consider"] = dcons.summary(tuple(free))
    if out:
        out["std_errors_noise_only"] = {n: float(d_noise[j]) for j, n in enumerate(free)}
    return out


def _data_shifts(prob: _Problem, th: np.ndarray, r: np.ndarray, keep: np.ndarray,
                 m_info: np.ndarray, ev: dict, terms: Sequence[DataTerm],
                 prepare_fn: Callable[[Maneuver], Prepared]) -> DataConsider | None:  # fmt: skip
    """The data corrections' shifts of the unknowns ``keep`` for +1 sigma: M^-1 sum s' B^-1
    dv, dv the innovations' change with the data moved (every moved maneuver in one pass)."""
    terms = usable(terms)
    if not terms:
        return None
    moved = moved_maneuvers(terms, prob.preps, lambda a, _p: prepare_fn(a))
    n = prob.n_unk
    shifts = np.zeros((n, len(terms)))
    if moved:
        big = _Problem(prob.model, [q for _, _, q in moved], prob.flt.c, prob.vals, prob.bidx,
                       prob.fd_step, prob.f_scale, prob.gg)  # fmt: skip
        ng, nbi, jf = prob.ng, prob.nbi, prob.jf
        parts = [th[:ng]] + [th[ng + i * nbi : ng + (i + 1) * nbi] for _, i, _ in moved]
        vb = big.evaluate(np.concatenate([*parts, th[jf:]]), r, False)["v"]
        g = np.zeros((n, len(terms)))
        for (k, i, _), v in zip(moved, vb, strict=True):
            sw = np.einsum("kyp,yz->kzp", ev["s"][i], np.linalg.inv(ev["b"][i]))
            g[:, k] += np.einsum("kzp,kz->p", sw, v - ev["v"][i])
        idx = np.flatnonzero(keep)
        shifts[idx] = np.linalg.solve(m_info[np.ix_(idx, idx)], g[idx])
    return from_shifts(terms, shifts)


def _consider(prob: _Problem, th: np.ndarray, r: np.ndarray, keep: np.ndarray,
              sigma: Mapping[str, float], setup: tuple):  # fmt: skip
    """The consider terms (``analysis.estimation.consider``) of the fixed parameters
    ``sigma`` at the estimate ``th`` (R held; unknowns ``keep``: f > 0), or None."""
    if not sigma:
        return None
    preps, c, fd_step, gg = setup
    names = tuple(sigma)
    values = {k: float(prob.vals[k]) for k in names}
    wide = prob.model.with_parameters(free=names, values=values)
    ext = _Problem(wide, preps, c, {**prob.vals, **prob.params(th)}, prob.bidx, fd_step,
                   prob.f_scale, gg)  # fmt: skip
    col = {n: j for j, n in enumerate(ext.free)}
    tail = list(range(ext.ng, ext.n_unk))
    own_all = [col[n] for n in prob.free] + tail
    own = [j for j, k in zip(own_all, keep, strict=True) if k]
    th_ext = np.zeros(ext.n_unk)
    th_ext[own_all] = th
    th_ext[[col[k] for k in names]] = [values[k] for k in names]
    m, _ = ext.information(ext.evaluate(th_ext, r, True))
    return from_information(m, own, [col[k] for k in names], values, sigma)
