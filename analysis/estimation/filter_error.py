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
from analysis.estimation.simulation import (
    Prepared,
    Stacked,
    constants_dict,
    prepare,
    stack_prepared,
)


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
        self._stacks: dict[tuple, tuple[Stacked, np.ndarray, np.ndarray]] = {}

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

    def run(
        self,
        group: Sequence[int],
        rows: Sequence[int],
        p: Mapping[str, object],
        k: np.ndarray,
        bias: np.ndarray,
    ) -> list[np.ndarray]:
        """Innovations of the steady-state filter for maneuvers ``group`` (same sample
        interval) integrated as one batch with ``rows[j]`` rows for maneuver ``group[j]``:
        per-row parameters ``p``, gains ``k`` (nb, nx, ny) and biases (nb, ny); one array
        (rows[j], n_j, ny) per maneuver."""
        m, c = self.model, self.c
        if m.param_transform is not None:
            p = m.param_transform(p)
        f, h = m.state_fn, m.output_fn
        preps = [self.preps[i] for i in group]
        key = (tuple(group), tuple(rows))
        if key not in self._stacks:
            st = stack_prepared(preps, rows)
            n, ny = st.n, preps[0].z.shape[1]
            z = np.empty((n, sum(rows), ny))
            x0 = np.empty((sum(rows), preps[0].x0.size))
            for pr, sl in zip(preps, st.rows, strict=True):
                zz = np.concatenate([pr.z, np.repeat(pr.z[-1:], n - pr.n, axis=0)])
                z[:, sl] = zz[:, None, :]
                x0[sl] = pr.x0
            if len(self._stacks) > 8:
                self._stacks.clear()
            self._stacks[key] = (st, z, x0)
        st, z, x0 = self._stacks[key]
        n, dt = st.n, st.dt
        h2, h6 = 0.5 * dt, dt / 6.0
        x = x0.copy()
        v_all = np.empty((n, x.shape[0], z.shape[2]))
        kt = np.transpose(k, (0, 2, 1))  # (nb, ny, nx)
        steps, mids = st.step_inputs, st.mid_inputs
        with np.errstate(all="ignore"):
            for i in range(n):
                u = steps[i]
                v = np.subtract(z[i], h(x, f(x, u, p, c), u, p, c), out=v_all[i])
                v -= bias
                x = x + (v[:, None, :] @ kt)[:, 0, :]
                if i == n - 1:
                    break
                um = mids[i]
                k1 = f(x, u, p, c)
                k2 = f(x + h2 * k1, um, p, c)
                k3 = f(x + h2 * k2, um, p, c)
                k4 = f(x + dt * k3, steps[i + 1], p, c)
                acc = k2 + k3
                acc *= 2.0
                acc += k1
                acc += k4
                acc *= h6
                x += acc
        vt = v_all.transpose(1, 0, 2)
        return [vt[sl, : pr.n] for pr, sl in zip(preps, st.rows, strict=True)]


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

    nbi = len(bidx)
    npert = ng + nbi  # perturbed columns per maneuver: model parameters, its own biases
    expo = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    groups: dict[float, list[int]] = {}
    for i, prep in enumerate(preps):
        groups.setdefault(prep.dt, []).append(i)

    def evaluate(theta: np.ndarray, sig: np.ndarray, sens: bool, ratio: float = 0.0,
                 extra: Sequence[tuple[np.ndarray, np.ndarray]] = ()) -> dict:  # fmt: skip
        """One batched filter pass over all maneuvers at (theta, sig): per maneuver the nominal
        innovations, B, and with ``sens`` the sensitivities dy/dtheta (central differences,
        every parameter row with its own gain K); with ``ratio`` L at the process-noise
        factors ratio^(-1 .. 1) per state; L at the ``extra`` (theta, sig) settings."""
        deltas = np.zeros(0)
        if sens:
            deltas = np.empty(npert)
        grid = []
        if ratio:
            for j in range(nx):
                for e in expo:
                    sg = sig.copy()
                    sg[j] *= ratio**e
                    grid.append(sg)
        nrow = 1 + 2 * deltas.size + len(grid) + len(extra)
        out: dict = {"v": [None] * nm, "s": [None] * nm, "b": [None] * nm,
                     "l": np.zeros(nrow)}  # fmt: skip
        for group in groups.values():
            th_rows, sg_rows = [], []
            for i in group:
                cols = list(range(ng)) + list(range(ng + i * nbi, ng + (i + 1) * nbi))
                rows_i = [theta]
                for j, col in enumerate(cols if sens else ()):
                    d = fd_step * max(abs(theta[col]), scale[col])
                    deltas[j] = d
                    for sgn in (1.0, -1.0):
                        r = theta.copy()
                        r[col] += sgn * d
                        rows_i.append(r)
                sgs = [sig] * len(rows_i) + grid
                rows_i += [theta] * len(grid)
                rows_i += [t for t, _ in extra]
                sgs += [sg for _, sg in extra]
                th_rows.append(np.array(rows_i))
                sg_rows.append(sgs)
            ks, bs = [], []
            for i, thr, sgs in zip(group, th_rows, sg_rows, strict=True):
                cache: dict[bytes, int] = {}
                uniq, uniq_sg, idx = [], [], []
                for r in range(nrow):
                    key = thr[r, :ng].tobytes() + sgs[r].tobytes()
                    if key not in cache:
                        cache[key] = len(uniq)
                        pr = {k: float(v) for k, v in vals.items()}
                        pr.update({n: float(thr[r, j]) for j, n in enumerate(free)})
                        uniq.append(pr)
                        uniq_sg.append(sgs[r])
                    idx.append(cache[key])
                kb = [
                    flt.gains(preps[i], [pr], sg, rm) for pr, sg in zip(uniq, uniq_sg, strict=True)
                ]
                ks.append(np.concatenate([kb[j][0] for j in idx]))
                bs.append([kb[j][1][0] for j in idx])
            allth = np.concatenate(th_rows)
            p = flt._p_rows(vals, free, allth[:, :ng])
            bias_rows = np.concatenate(
                [
                    np.stack([biases(r, i) for r in thr])
                    for i, thr in zip(group, th_rows, strict=True)
                ]
            )
            vs = flt.run(group, [nrow] * len(group), p, np.concatenate(ks), bias_rows)
            for i, v, b in zip(group, vs, bs, strict=True):
                out["v"][i], out["b"][i] = v[0], b[0]
                for r in range(nrow):
                    if r > 2 * ng and r <= 2 * deltas.size:  # bias rows: nominal B
                        bi, ld = out.setdefault(
                            ("bi", i), (np.linalg.inv(b[0]), np.linalg.slogdet(b[0])[1])
                        )
                    else:
                        bi, ld = np.linalg.inv(b[r]), np.linalg.slogdet(b[r])[1]
                    vr = v[r]
                    if not np.all(np.isfinite(vr)):
                        out["l"][r] = np.inf
                        continue
                    out["l"][r] += 0.5 * float(np.einsum("ky,yz,kz->", vr, bi, vr))
                    out["l"][r] += 0.5 * vr.shape[0] * float(ld)
                if sens:
                    s = np.zeros((preps[i].n, ny, n_unk))
                    cols = list(range(ng)) + list(range(ng + i * nbi, ng + (i + 1) * nbi))
                    central = -(v[1 : 1 + 2 * npert : 2] - v[2 : 2 + 2 * npert : 2]) / (
                        2 * deltas[:, None, None]
                    )  # dy = -dv
                    s[:, :, cols] = np.moveaxis(central, 0, -1)
                    out["s"][i] = s
        k0 = 1 + 2 * deltas.size
        out["cost"] = float(out["l"][0])
        out["grid"] = out["l"][k0 : k0 + len(grid)].reshape(nx, expo.size) if grid else None
        out["extra"] = out["l"][k0 + len(grid) :]
        out["theta"], out["sig"] = theta, sig
        return out

    def information(ev: dict) -> tuple[np.ndarray, np.ndarray]:
        m_info = np.zeros((n_unk, n_unk))
        g = np.zeros(n_unk)
        for v, s, b in zip(ev["v"], ev["s"], ev["b"], strict=True):
            w = np.linalg.inv(b)
            sw = np.einsum("kyp,yz->kzp", s, w)
            m_info += np.einsum("kzp,kzq->pq", sw, s)
            g += np.einsum("kzp,kz->p", sw, v)
        return m_info, g

    def sigma_steps(ev: dict, sig: np.ndarray, ratio: float) -> np.ndarray:
        """Per-state Newton steps in log sigma_w from parabolas through L at the factors."""
        lr = np.log(ratio)
        steps = np.zeros(nx)
        for i in range(nx):
            ci = ev["grid"][i]
            if not np.all(np.isfinite(ci)):
                continue
            cf = np.polyfit(expo * lr, ci - ci[2], 2)
            if cf[0] > 0:
                step = float(np.clip(-cf[1] / (2 * cf[0]), -2 * lr, 2 * lr))
            else:
                step = float(expo[int(np.argmin(ci))] * lr)
            if sig[i] <= sig_floor[i] and step < 0:
                continue
            steps[i] = step
        return steps

    sig_w = np.asarray(sig_w, dtype=float)
    ev = evaluate(th, sig_w, False)
    if not np.isfinite(ev["cost"]):
        raise EstimationError("filter error: the filter diverged with the start values")
    # start biases at the mean innovation
    for i, v in enumerate(ev["v"]):
        for jj, j in enumerate(bidx):
            th[ng + i * len(bidx) + jj] = float(np.mean(v[:, j]))
    ratio = 4.0  # process-noise search factors 1/r, 1/sqrt(r), 1, sqrt(r), r; r shrinks
    ev = evaluate(th, sig_w, True, ratio)
    cost = ev["cost"]
    converged = False
    it = 0
    history: list[tuple] = []
    for it in range(1, max_iter + 1):
        # (1) Gauss-Newton step for model parameters and biases, B held; (2) per-state Newton
        # steps for log sigma_w from the batched L at the factors; the per-state steps come from
        # separate parabolas and can overshoot together where states are coupled (p and r), so
        # the joint step is halved (and the sigma step dropped) until L does not rise. The trial
        # point is evaluated with its sensitivities and factors: accepted, it needs no new pass.
        m_info, g = information(ev)
        singular_check(m_info, labels)
        delta = np.linalg.solve(m_info, g)
        sd = np.sqrt(np.abs(np.diag(np.linalg.inv(m_info))))
        steps = sigma_steps(ev, sig_w, ratio)
        lr = np.log(ratio)

        sig_at = [np.maximum(sig_w * np.exp(fr * steps), sig_floor) for fr in (1.0, 0.5, 0.25)]
        cands = [(th + delta, sig_at[1]), (th + delta, sig_at[2]), (th + delta, sig_w),
                 (th, sig_at[1])]  # fmt: skip
        trial = evaluate(th + delta, sig_at[0], True, ratio, extra=cands)
        accepted, new = True, trial
        if not trial["cost"] <= cost:
            ok = [j for j, c_j in enumerate(trial["extra"]) if c_j <= cost]
            if ok:
                j = min(ok, key=lambda j: trial["extra"][j])
                new = evaluate(*cands[j], True, ratio)
            else:  # Levenberg-Marquardt on the model parameters, sigma_w held
                accepted, lam = False, 1e-3
                for _ in range(11):
                    d2 = np.linalg.solve(m_info + lam * np.diag(np.diag(m_info)), g)
                    if evaluate(th + d2, sig_w, False)["cost"] <= cost:
                        new, accepted = evaluate(th + d2, sig_w, True, ratio), True
                        break
                    lam *= 10.0
        if accepted:
            d_th = new["theta"] - th
            moved = np.abs(np.log(new["sig"] / sig_w))
            step_sd = float(np.max(np.abs(d_th) / sd))
            th, sig_w, ev = new["theta"], new["sig"], new
        else:
            moved, step_sd = np.zeros(nx), 0.0
        # the factors shrink to the size of the last sigma step (at most sqrt per iteration)
        r_new = float(np.exp(2.0 * np.max(moved))) if np.any(moved > 0.1 * lr) else 1.0
        r_new = min(max(r_new, 1.02), np.sqrt(ratio)) if r_new < ratio else ratio
        if r_new != ratio:
            ratio = r_new
            ev = evaluate(th, sig_w, True, ratio)
        new_cost = ev["cost"]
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
    m_info, _ = information(ev)
    singular_check(m_info, labels)
    cov = np.linalg.inv(m_info)
    d = np.sqrt(np.diag(cov))
    corr = cov / np.outer(d, d)
    est = dict(vals)
    est.update({n: float(th[j]) for j, n in enumerate(free)})
    base = {k: float(v) for k, v in est.items()}
    k_gain, bs, _ = flt.gains(preps[0], [base], sig_w, rm)
    quality = tuple(fit_quality(p.z, p.z - v) for p, v in zip(preps, ev["v"], strict=True))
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
