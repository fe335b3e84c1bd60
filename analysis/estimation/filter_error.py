"""Filter-error estimation for data with process noise (atmospheric turbulence).

Jategaonkar (2015) ch. 5; Klein & Morelli (2006) ch. 8. A steady-state Kalman filter runs
inside the likelihood: the model is integrated from the corrected state x^_k (RK4 at the data
rate, ``analysis.estimation.simulation``), the predicted outputs y~_k give the innovations
v_k = z_k - y~_k - bias, and the correction is x^_k = x~_k + K v_k. The constant gain K follows
from the model linearised at the first sample (trim): A = df/dx, C = dh/dx, Phi = expm(A dt),
process-noise covariance Qd = F F' dt with F = diag(sigma_w) [state unit / sqrt(s)], the
measurement-noise covariance Rm, and P from the discrete algebraic Riccati equation;
B = C P C' + Rm is the innovation covariance and K = P C' B^-1.

Negative log-likelihood  L = 1/2 sum v' B^-1 v + N/2 ln det B.
Relaxation algorithm (documented): (1) Gauss-Newton steps for the model parameters and output
biases on sum v' B^-1 v with B held, sensitivities by central differences in one batch in
which every perturbed row has its own gain K; (2) the process-noise intensities sigma_w by a
coordinate-wise Newton step on L itself: per state five factors r^-1 ... r (all in one
batched filter pass), a parabola in log(factor) gives the step; r = 4 shrinks to sqrt(r) when
no state moves. The measurement-noise covariance Rm is estimated beforehand from the
high-frequency content of the data (``measurement_noise``) or given: estimating Rm and F
together by ML proved ill-conditioned on short records (an output can be declared noise-free).
Stop when L changes by less than ``tol_cost`` relative, the GN step is below ``tol_sd``
standard errors and r < 1.1. Standard errors: Cramer-Rao bounds M^-1 of the GN information
matrix with K held. Known limit: high-frequency turbulence response (e.g. in az) inflates the
Rm estimate of that output.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.errors import EstimationError
from analysis.estimation.fit_quality import FitQuality, fit_quality
from analysis.estimation.models.base import Model
from analysis.estimation.output_error import singular_check, start_values
from analysis.estimation.simulation import Prepared, constants_dict, prepare


@dataclass(frozen=True)
class FilterErrorResult:
    """Estimates with Cramer-Rao standard errors, process-noise intensities sigma_w per state,
    measurement-noise covariance, gain and fit quality of the innovations."""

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


def measurement_noise(preps: Sequence[Prepared], window_s: float = 0.2) -> np.ndarray:
    """Diagonal measurement-noise covariance [output units^2] from the residual of each output
    about its local-polynomial (Savitzky-Golay, cubic) smooth."""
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


class _Filter:
    def __init__(self, model: Model, preps: list[Prepared], c: Mapping[str, float]):
        self.model, self.preps, self.c = model, preps, c

    def _p_rows(self, base: Mapping[str, float], free: Sequence[str], th_rows: np.ndarray):
        p: dict[str, object] = {k: float(v) for k, v in base.items()}
        for j, n in enumerate(free):
            p[n] = th_rows[:, j].copy()
        return p

    def linear(self, prep: Prepared, p_row: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """A (nx, nx) and C (ny, nx) at the first sample for one parameter set."""
        m = self.model
        pp = dict(p_row)
        if m.param_transform is not None:
            pp = m.param_transform(pp)
        x0 = prep.x0
        nx = x0.size
        xb = np.repeat(x0[None, :], 2 * nx, axis=0)
        hs = 1e-6 * np.maximum(1.0, np.abs(x0))
        for j in range(nx):
            xb[2 * j, j] += hs[j]
            xb[2 * j + 1, j] -= hs[j]
        u = prep.step_inputs[0]
        fx = m.state_fn(xb, u, pp, self.c)
        y = m.output_fn(xb, fx, u, pp, self.c)
        a = ((fx[0::2] - fx[1::2]) / (2 * hs[:, None])).T
        cm = ((y[0::2] - y[1::2]) / (2 * hs[:, None])).T
        return a, cm

    def gains(self, prep, p_rows: list[dict], sig_w: np.ndarray, rm: np.ndarray):
        """Per row: gain K (nx, ny), innovation covariance B (ny, ny), C P C'."""
        ks, bs, cpcs = [], [], []
        for pr in p_rows:
            a, cm = self.linear(prep, pr)
            phi = expm(a * prep.dt)
            qd = np.diag(sig_w**2) * prep.dt
            try:
                p = solve_discrete_are(phi.T, cm.T, qd + 1e-14 * np.eye(a.shape[0]), rm)
            except (np.linalg.LinAlgError, ValueError) as exc:
                raise EstimationError(
                    f"filter error: Riccati equation has no solution ({exc})"
                ) from exc
            cpc = cm @ p @ cm.T
            b = cpc + rm
            ks.append(p @ cm.T @ np.linalg.inv(b))
            bs.append(b)
            cpcs.append(cpc)
        return np.array(ks), bs, cpcs

    def gains_cached(self, prep, p_rows: list[dict], sig_w: np.ndarray, rm: np.ndarray):
        """``gains`` computing each distinct parameter row once."""
        uniq: dict[int, int] = {}
        todo = []
        for r in p_rows:
            if id(r) not in uniq:
                uniq[id(r)] = len(todo)
                todo.append(r)
        k, bs, cpcs = self.gains(prep, todo, sig_w, rm)
        idx = [uniq[id(r)] for r in p_rows]
        return k[idx], [bs[i] for i in idx], [cpcs[i] for i in idx]

    def run(self, prep: Prepared, p: Mapping[str, object], k: np.ndarray, bias: np.ndarray):
        """Innovations (nb, N, ny) of the steady-state filter for a batch of rows; bias (nb, ny)."""
        m, c = self.model, self.c
        if m.param_transform is not None:
            p = m.param_transform(p)
        f, h = m.state_fn, m.output_fn
        nb = k.shape[0]
        n, dt = prep.n, prep.dt
        h2, h6 = 0.5 * dt, dt / 6.0
        x = np.repeat(prep.x0[None, :], nb, axis=0)
        z = prep.z
        v_all = np.empty((nb, n, z.shape[1]))
        kt = np.transpose(k, (0, 2, 1))  # (nb, ny, nx)
        steps, mids = prep.step_inputs, prep.mid_inputs
        with np.errstate(all="ignore"):
            for i in range(n):
                u = steps[i]
                xd = f(x, u, p, c)
                v = z[i] - h(x, xd, u, p, c) - bias
                v_all[:, i] = v
                x = x + np.einsum("by,byx->bx", v, kt)
                if i == n - 1:
                    break
                um, u1 = mids[i], steps[i + 1]
                k1 = f(x, u, p, c)
                k2 = f(x + h2 * k1, um, p, c)
                k3 = f(x + h2 * k2, um, p, c)
                k4 = f(x + dt * k3, u1, p, c)
                x = x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return v_all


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
) -> FilterErrorResult:
    """Filter-error (maximum-likelihood with a steady-state Kalman filter) estimate.

    ``process_noise_start``: sigma_w per state name [state unit/sqrt(s)] (default 1 % of the
    state's measured standard deviation per sqrt(s)). Raises EstimationError like
    ``output_error``.
    """
    t_start = time.perf_counter()
    mans = [maneuvers] if isinstance(maneuvers, Maneuver) else list(maneuvers)
    c = constants_dict(aircraft)
    model.check_constants(c)
    preps = [prepare(model, m, constant_inputs=constant_inputs, constants=c) for m in mans]
    for p in preps:
        p.maneuver.require([s for s in model.state_channels if s in model.outputs], "filter error")
    vals, _ = start_values(model, mans, c, start, start_method, constant_inputs)
    free = list(model.free)
    ng = len(free)
    ny, nx = len(model.outputs), len(model.states)
    if bias_free is True:
        bidx = list(range(ny))
    elif not bias_free:
        bidx = []
    else:
        bidx = [model.outputs.index(o) for o in bias_free]
    nm = len(preps)
    nb_unk = len(bidx) * nm
    labels = free + [
        f"bias[{model.outputs[j]}]@{p.maneuver.name or i}"
        for i, p in enumerate(preps)
        for j in bidx
    ]
    n_unk = ng + nb_unk
    th = np.zeros(n_unk)
    th[:ng] = [vals[n] for n in free]
    scale = np.maximum(np.abs(th), 1e-2)
    flt = _Filter(model, preps, c)
    # measurement noise from the data's high-frequency content (cf. Morelli's Fourier-smoothing
    # noise estimate in SIDPAC): residual about a local-polynomial smooth, corrected for the
    # smoother's centre weight h0 (white noise: var(z - smooth z) = sigma^2 (1 - h0))
    rm = (
        measurement_noise(preps)
        if measurement_noise_cov is None
        else np.asarray(measurement_noise_cov, dtype=float)
    )
    sd_states = []
    for s in model.state_channels:
        ch = [p.maneuver[s] for p in preps if p.maneuver.has(s)]
        sd_states.append(np.std(np.concatenate(ch)) if ch else 1e-3)
    sig_w = np.array(
        [
            (process_noise_start or {}).get(model.states[i], 0.01 * sd_states[i] + 1e-6)
            for i in range(nx)
        ]
    )

    sig_floor = 1e-3 * np.array(sd_states) + 1e-12  # below this a state is taken noise-free

    def biases(theta: np.ndarray, i: int) -> np.ndarray:
        b = np.zeros(ny)
        for jj, j in enumerate(bidx):
            b[j] = theta[ng + i * len(bidx) + jj]
        return b

    def evaluate(theta: np.ndarray, sens: bool, sig: np.ndarray, rmat: np.ndarray):
        """Innovations, sensitivities dy/dtheta, B and CPC' of the nominal row, per maneuver.
        Model parameters and this maneuver's biases are perturbed (central differences) in one
        batch; each parameter row has its own gain K."""
        out = []
        nbi = len(bidx)
        for i, prep in enumerate(preps):
            cols = list(range(ng)) + list(range(ng + i * nbi, ng + (i + 1) * nbi))
            npert = len(cols) if sens else 0
            nb = 1 + 2 * npert
            rows = np.repeat(theta[None, :], nb, axis=0)
            deltas = np.empty(npert)
            for j, col in enumerate(cols[:npert]):
                d = fd_step * max(abs(theta[col]), scale[col])
                deltas[j] = d
                rows[1 + 2 * j, col] += d
                rows[2 + 2 * j, col] -= d
            base = {k: float(v) for k, v in vals.items()}
            p_rows = []
            for r in range(nb):
                if r > 2 * ng:  # bias rows share the nominal gain
                    p_rows.append(p_rows[0])
                    continue
                pr = dict(base)
                pr.update({n: float(rows[r, j]) for j, n in enumerate(free)})
                p_rows.append(pr)
            k, bs, cpcs = flt.gains_cached(prep, p_rows, sig, rmat)
            p = flt._p_rows(base, free, rows[:, :ng])
            bias_rows = np.stack([biases(rows[r], i) for r in range(nb)])
            v = flt.run(prep, p, k, bias_rows)
            s = None
            if sens:
                s = np.zeros((prep.n, ny, n_unk))
                central = -(v[1::2] - v[2::2]) / (2 * deltas[:, None, None])  # dy = -dv
                s[:, :, cols] = np.moveaxis(central, 0, -1)
            out.append((v[0], s, bs[0], cpcs[0]))
        return out

    def grid_nll(theta: np.ndarray, sigs: list[np.ndarray], rmats: list[np.ndarray]) -> np.ndarray:
        """Negative log-likelihood for several noise settings (sigma_w, Rm) in one pass."""
        base = {k: float(v) for k, v in vals.items()}
        base.update({n: float(theta[j]) for j, n in enumerate(free)})
        total = np.zeros(len(sigs))
        for i, prep in enumerate(preps):
            parts = [
                flt.gains(prep, [base], sg, rmat) for sg, rmat in zip(sigs, rmats, strict=True)
            ]
            k = np.concatenate([p[0] for p in parts])
            v = flt.run(prep, base, k, np.repeat(biases(theta, i)[None], len(sigs), axis=0))
            for r, (_, bs, _) in enumerate(parts):
                b = bs[0]
                if not np.all(np.isfinite(v[r])):
                    total[r] = np.inf
                    continue
                bi = np.linalg.inv(b)
                total[r] += 0.5 * float(np.einsum("ky,yz,kz->", v[r], bi, v[r]))
                total[r] += 0.5 * v.shape[1] * float(np.linalg.slogdet(b)[1])
        return total

    def nll(ev) -> float:
        total = 0.0
        for v, _, b, _ in ev:
            if not np.all(np.isfinite(v)):
                return np.inf
            bi = np.linalg.inv(b)
            total += 0.5 * float(np.einsum("ky,yz,kz->", v, bi, v))
            total += 0.5 * v.shape[0] * float(np.linalg.slogdet(b)[1])
        return total

    sig_w = np.asarray(sig_w, dtype=float)
    ev = evaluate(th, True, sig_w, rm)
    if not np.isfinite(nll(ev)):
        raise EstimationError("filter error: the filter diverged with the start values")
    # start biases at the mean innovation
    for i, (v, _, _, _) in enumerate(ev):
        for jj, j in enumerate(bidx):
            th[ng + i * len(bidx) + jj] = float(np.mean(v[:, j]))
    ev = evaluate(th, True, sig_w, rm)
    cost = nll(ev)
    converged = False
    it = 0
    m_info = np.eye(n_unk)
    ratio = 4.0  # process-noise search factors 1/r, 1/sqrt(r), 1, sqrt(r), r; r shrinks
    history: list[tuple] = []
    for it in range(1, max_iter + 1):
        # (1) Gauss-Newton on model parameters and biases, B held
        m_info = np.zeros((n_unk, n_unk))
        g = np.zeros(n_unk)
        for v, s, b, _ in ev:
            w = np.linalg.inv(b)
            sw = np.einsum("kyp,yz->kzp", s, w)
            m_info += np.einsum("kzp,kzq->pq", sw, s)
            g += np.einsum("kzp,kz->p", sw, v)
        singular_check(m_info, labels)
        lam = 0.0
        accepted = False
        for _ in range(12):
            delta = np.linalg.solve(m_info + lam * np.diag(np.diag(m_info)), g)
            ev_new = evaluate(th + delta, False, sig_w, rm)
            c_new = nll(ev_new)
            if c_new <= cost:
                accepted = True
                break
            lam = 1e-3 if lam == 0.0 else lam * 10.0
        sd = np.sqrt(np.abs(np.diag(np.linalg.inv(m_info))))
        step_sd = float(np.max(np.abs(delta) / sd)) if accepted else 0.0
        if accepted:
            th = th + delta
        # (2) process-noise intensities sigma_w: per state five factors r^(-1 .. 1) in one
        # batched filter pass; a parabola in log(factor) through L gives a Newton step
        expo = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
        trials = []
        for i in range(nx):
            for e in expo:
                sg = sig_w.copy()
                sg[i] *= ratio**e
                trials.append(sg)
        costs = grid_nll(th, trials, [rm] * len(trials)).reshape(nx, expo.size)
        lr = np.log(ratio)
        steps = np.zeros(nx)
        for i in range(nx):
            ci = costs[i]
            if not np.all(np.isfinite(ci)):
                continue
            cf = np.polyfit(expo * lr, ci - ci[2], 2)
            if cf[0] > 0:
                step = float(np.clip(-cf[1] / (2 * cf[0]), -2 * lr, 2 * lr))
            else:
                step = float(expo[int(np.argmin(ci))] * lr)
            if sig_w[i] <= sig_floor[i] and step < 0:
                continue
            steps[i] = step
        # the per-state steps come from separate parabolas; taken together they can overshoot
        # where states are coupled (p and r: the step alternated between two points for ever),
        # so the joint step is halved until L does not rise
        l_now = float(costs[0, 2])
        moved = False
        for _ in range(4):
            new = np.maximum(sig_w * np.exp(steps), sig_floor)
            if not np.any(np.abs(np.log(new / sig_w)) > 0.1 * lr):
                break
            if grid_nll(th, [new], [rm])[0] <= l_now:
                moved = True
                sig_w = new
                break
            steps = 0.5 * steps
        if not moved:
            ratio = max(np.sqrt(ratio), 1.02)
        ev = evaluate(th, True, sig_w, rm)
        new_cost = nll(ev)
        rel = abs(new_cost - cost) / max(abs(cost), 1e-300)
        cost = new_cost
        history.append((cost, step_sd, tuple(sig_w), tuple(np.sqrt(np.diag(rm)))))
        if rel < tol_cost and step_sd < tol_sd and ratio < 1.1:
            converged = True
            break
        if not np.isfinite(cost):
            raise EstimationError(f"filter error diverged at iteration {it}")
    if not converged and raise_on_max_iter:
        raise EstimationError(f"filter error did not converge in {max_iter} iterations")
    m_info = np.zeros((n_unk, n_unk))
    for _, s, b, _ in ev:
        w = np.linalg.inv(b)
        sw = np.einsum("kyp,yz->kzp", s, w)
        m_info += np.einsum("kzp,kzq->pq", sw, s)
    singular_check(m_info, labels)
    cov = np.linalg.inv(m_info)
    d = np.sqrt(np.diag(cov))
    corr = cov / np.outer(d, d)
    est = dict(vals)
    est.update({n: float(th[j]) for j, n in enumerate(free)})
    base = {k: float(v) for k, v in est.items()}
    k_gain, bs, _ = flt.gains(preps[0], [base], sig_w, rm)
    quality = tuple(fit_quality(p.z, p.z - e[0]) for p, e in zip(preps, ev, strict=True))
    return FilterErrorResult(
        model_name=model.name,
        names=tuple(free),
        estimates=est,
        std_errors={n: float(d[j]) for j, n in enumerate(free)},
        correlation=corr[:ng, :ng],
        process_noise=dict(zip(model.states, sig_w.tolist(), strict=True)),
        measurement_noise=rm,
        gain=k_gain[0],
        bias=tuple(
            dict(zip(model.outputs, biases(th, i).tolist(), strict=True)) for i in range(nm)
        ),
        neg_log_likelihood=float(cost),
        iterations=it,
        converged=converged,
        quality=quality,
        wall_time_s=time.perf_counter() - t_start,
        history=tuple(history),
    )
