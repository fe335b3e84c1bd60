"""Steady-state Kalman filter of the filter-error method (Jategaonkar 2015, ch. 5).

The gain follows from the model linearised at a maneuver's first sample (A = df/dx,
C = dh/dx by central differences), the process-noise distribution matrix F = diag(f)
[state unit / sqrt(s)] and the innovation covariance R [output units^2]: the steady-state
Riccati equation in the form that uses R, not the measurement-noise covariance,

    A P + P A' - P C' R^-1 C P / dt + F F' = 0,    K = P C' R^-1,

(J eq. 5.31) and the measurement-noise covariance follows as G G' = R - C P C'; with G G'
known, P from the discrete Riccati equation instead and R = C P C' + G G'. The filter
pass integrates the nonlinear model (RK4 at the data rate) from the corrected state
x^_k = x~_k + K v_k, v_k = z_k - y~_k - bias, for a batch of parameter rows at once; the
state equations are evaluated for y~_k only when the outputs use xdot (``output_needs_xdot``),
and a pass whose nominal rows diverge stops early. For the rows of a finite-difference batch
the gains come from the nominal's P by Newton steps on the difference P - P0, every row at
once (``steady_gains_near``; a row that does not converge is solved directly).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

from analysis.estimation.errors import EstimationError
from analysis.estimation.models.base import Model
from analysis.estimation.simulation import Prepared, Stacked, stack_prepared


@dataclass(frozen=True)
class Gain:
    """Steady-state gain K (nx, ny), prediction-error covariance P (nx, nx), C (ny, nx) and,
    from ``steady_gain_known``, the innovation covariance B (ny, ny)."""

    k: np.ndarray
    p: np.ndarray
    c: np.ndarray
    b: np.ndarray | None = None  # innovation covariance C P C' + G G' (G G' given)

    @property
    def kc_diag(self) -> np.ndarray:
        """Diagonal of K C (each element must not exceed 1, J ch. 5)."""
        return np.einsum("iy,yi->i", self.k, self.c)


def linearise(
    model: Model, prep: Prepared, p_row: Mapping[str, float], c: Mapping[str, float]
) -> tuple[np.ndarray, np.ndarray]:
    """A (nx, nx) and C (ny, nx) at the first sample of ``prep`` for one parameter set."""
    pp = dict(p_row)
    if model.param_transform is not None:
        pp = model.param_transform(pp)
    x0 = prep.x0
    nx = x0.size
    xb = np.repeat(x0[None, :], 2 * nx, axis=0)
    hs = 1e-6 * np.maximum(1.0, np.abs(x0))
    for j in range(nx):
        xb[2 * j, j] += hs[j]
        xb[2 * j + 1, j] -= hs[j]
    u = prep.step_inputs[0]
    fx = model.state_fn(xb, u, pp, c)
    y = model.output_fn(xb, fx, u, pp, c)
    a = ((fx[0::2] - fx[1::2]) / (2 * hs[:, None])).T
    cm = ((y[0::2] - y[1::2]) / (2 * hs[:, None])).T
    return a, cm


def linearise_rows(
    model: Model, prep: Prepared, p_rows: Mapping[str, object], nb: int, c: Mapping[str, float]
) -> tuple[np.ndarray, np.ndarray]:
    """A (nb, nx, nx) and C (nb, ny, nx) at the first sample of ``prep`` for ``nb`` parameter
    sets (``p_rows[name]`` a float or an array (nb,)) in one model call; per row the same
    central differences as ``linearise``."""
    x0 = prep.x0
    nx = x0.size
    hs = 1e-6 * np.maximum(1.0, np.abs(x0))
    one = np.repeat(x0[None, :], 2 * nx, axis=0)
    for j in range(nx):
        one[2 * j, j] += hs[j]
        one[2 * j + 1, j] -= hs[j]
    xb = np.tile(one, (nb, 1))  # row b * 2 nx + m: parameter set b, perturbation m
    pp: dict[str, object] = {
        k: np.repeat(v, 2 * nx) if isinstance(v, np.ndarray) else v for k, v in p_rows.items()
    }
    if model.param_transform is not None:
        pp = dict(model.param_transform(pp))
    u = prep.step_inputs[0]
    fx = model.state_fn(xb, u, pp, c).reshape(nb, 2 * nx, -1)
    y = model.output_fn(xb, fx.reshape(nb * 2 * nx, -1), u, pp, c).reshape(nb, 2 * nx, -1)
    a = ((fx[:, 0::2] - fx[:, 1::2]) / (2 * hs[None, :, None])).transpose(0, 2, 1)
    cm = ((y[:, 0::2] - y[:, 1::2]) / (2 * hs[None, :, None])).transpose(0, 2, 1)
    return a, cm


def steady_gain(a: np.ndarray, cm: np.ndarray, f: np.ndarray, r: np.ndarray, dt: float) -> Gain:
    """Steady-state gain for the linear model (a, cm), process-noise distribution diag(f) and
    innovation covariance r at the sample interval dt [s]."""
    nx = a.shape[0]
    q = np.diag(np.asarray(f, dtype=float) ** 2)
    q += 1e-14 * max(float(np.max(np.diag(q))), 1e-12) * np.eye(nx)
    try:
        p = solve_continuous_are(a.T, cm.T, q, r * dt)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise EstimationError(f"filter error: Riccati equation has no solution ({exc})") from exc
    p = 0.5 * (p + p.T)
    return Gain(p @ cm.T @ np.linalg.inv(r), p, cm)


NEWTON_STEPS = 8  # at most, per batch of nearby Riccati equations
NEWTON_TOL = 1e-10  # Riccati residual at acceptance, relative to the perturbation's


def _noise(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f^2 and the regularisation of ``steady_gain`` per row: F F' = diag(f^2) + eps I."""
    f2 = np.asarray(f, dtype=float) ** 2
    return f2, 1e-14 * np.maximum(np.max(f2, axis=-1), 1e-12)


def _lyapunov(b: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """X (nb, n, n) with B X + X B' = rhs for every row at once (Kronecker form)."""
    nb, n = b.shape[0], b.shape[1]
    eye = np.eye(n)
    lhs = np.einsum("ij,bkl->bikjl", eye, b) + np.einsum("bij,kl->bikjl", b, eye)
    x = np.linalg.solve(lhs.reshape(nb, n * n, n * n), rhs.reshape(nb, n * n, 1))
    x = x.reshape(nb, n, n)
    return 0.5 * (x + np.transpose(x, (0, 2, 1)))


def steady_gains_near(
    a: np.ndarray,
    cm: np.ndarray,
    f: np.ndarray,
    r: np.ndarray,
    dt: float,
    base: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> list[Gain]:
    """``steady_gain`` for a batch of models (a (nb, nx, nx), cm (nb, ny, nx), f (nb, nx))
    near a solved one, ``base`` = (A0, C0, f0, P0) (the nominal of a finite-difference batch).

    Unknown per row: D = P - P0. With M = C' W C, W = (R dt)^-1, B = A - P0 M and
    E = (A - A0) P0 + P0 (A - A0)' - P0 (M - M0) P0 + F F' - F0 F0' (differences formed
    directly, so a tiny perturbation is not lost against P0), the Riccati equation reads
    E + B D + D B' - D M D = 0; Newton steps B_k D + D B_k' = -(E + D_k M D_k),
    B_k = B - D_k M, from D = 0, every row at once. A row whose residual stays above
    ``NEWTON_TOL`` times |E| after ``NEWTON_STEPS`` steps is solved by ``steady_gain``."""
    a0, c0, f0, p0 = base
    nb = a.shape[0]
    w = np.linalg.inv(r * dt)
    dc = cm - c0[None]
    ct = np.transpose(cm, (0, 2, 1))
    m = ct @ w @ cm
    dm = np.transpose(dc, (0, 2, 1)) @ w @ c0 + ct @ w @ dc  # M - M0
    f2, eps = _noise(f)
    f02, eps0 = _noise(np.asarray(f0)[None])
    df = np.asarray(f, dtype=float) - np.asarray(f0)[None]
    dq = (df * (np.asarray(f) + np.asarray(f0)[None]))[:, :, None] * np.eye(a.shape[1])
    dq += (eps - eps0)[:, None, None] * np.eye(a.shape[1])
    dap = (a - a0[None]) @ p0
    e = dap + np.transpose(dap, (0, 2, 1)) - p0 @ dm @ p0 + dq
    b = a - p0 @ m
    d = np.zeros_like(e)
    size = np.abs(e).max(axis=(1, 2))
    done = np.zeros(nb, dtype=bool)
    with np.errstate(all="ignore"):
        for step in range(NEWTON_STEPS + 1):
            bd = b @ d
            dmd = d @ m @ d
            res = e + bd + np.transpose(bd, (0, 2, 1)) - dmd
            done = np.abs(res).max(axis=(1, 2)) <= NEWTON_TOL * size
            if np.all(done) or step == NEWTON_STEPS:
                break
            try:
                d = _lyapunov(b - d @ m, -(e + dmd))
            except np.linalg.LinAlgError:
                break
    rinv = np.linalg.inv(r)
    out = []
    for i in range(nb):
        if done[i] and np.all(np.isfinite(d[i])):
            pi = p0 + d[i]
            out.append(Gain(pi @ cm[i].T @ rinv, pi, cm[i]))
        else:
            out.append(steady_gain(a[i], cm[i], f[i], r, dt))
    return out


def steady_gain_known(
    a: np.ndarray, cm: np.ndarray, f: np.ndarray, gg: np.ndarray, dt: float
) -> Gain:
    """Steady-state gain for a known measurement-noise covariance gg = G G': P from the
    discrete Riccati equation with Phi = expm(A dt), Qd = F F' dt; B = C P C' + G G',
    K = P C' B^-1."""
    nx = a.shape[0]
    q = np.diag(np.asarray(f, dtype=float) ** 2) * dt
    q += 1e-14 * max(float(np.max(np.diag(q))), 1e-12) * np.eye(nx)
    try:
        p = solve_discrete_are(expm(a * dt).T, cm.T, q, gg)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise EstimationError(f"filter error: Riccati equation has no solution ({exc})") from exc
    p = 0.5 * (p + p.T)
    b = cm @ p @ cm.T + gg
    return Gain(p @ cm.T @ np.linalg.inv(b), p, cm, b)


STOP_EVERY = 25  # samples between the finiteness checks of a filter pass


def output_needs_xdot(
    model: Model, x: np.ndarray, steps: Sequence[Mapping[str, object]],
    p: Mapping[str, object], c: Mapping[str, float],
) -> bool:  # fmt: skip
    """Whether the model outputs use xdot: False only when, at the first, middle and last
    sample (states ``x``, transformed parameters ``p``), the outputs with xdot replaced by
    NaN equal those with the true xdot."""
    f, h = model.state_fn, model.output_fn
    with np.errstate(all="ignore"):
        for i in sorted({0, len(steps) // 2, len(steps) - 1}):
            u = steps[i]
            y = h(x, f(x, u, p, c), u, p, c)
            if not np.array_equal(y, h(x, np.full_like(x, np.nan), u, p, c)):
                return True
    return False


class Filter:
    """Batched steady-state filter passes of one model over prepared maneuvers."""

    def __init__(self, model: Model, preps: list[Prepared], c: Mapping[str, float]):
        self.model, self.preps, self.c = model, preps, c
        self._stacks: dict[tuple, tuple[Stacked, np.ndarray, np.ndarray]] = {}

    def gain(
        self,
        i: int,
        p_row: Mapping[str, float],
        f: np.ndarray,
        r: np.ndarray,
        gg: np.ndarray | None = None,
    ) -> Gain:
        """Gain of maneuver ``i`` for one parameter set, process noise f and innovation
        covariance r (or, given, the measurement-noise covariance gg, r unused)."""
        a, cm = linearise(self.model, self.preps[i], p_row, self.c)
        if gg is not None:
            return steady_gain_known(a, cm, f, gg, self.preps[i].dt)
        return steady_gain(a, cm, f, r, self.preps[i].dt)

    def gains(
        self,
        i: int,
        p_rows: Mapping[str, object],
        f_rows: np.ndarray,
        r: np.ndarray,
        gg: np.ndarray | None = None,
    ) -> list[Gain]:
        """Gains of maneuver ``i`` for a batch of nearby parameter sets (``p_rows[name]`` a
        float or an array (nb,); process noise ``f_rows`` (nb, nx)): row 0 by ``steady_gain``,
        the others by ``steady_gains_near`` from its P (with ``gg``: each by
        ``steady_gain_known``)."""
        nb = f_rows.shape[0]
        a, cm = linearise_rows(self.model, self.preps[i], p_rows, nb, self.c)
        dt = self.preps[i].dt
        if gg is not None:
            return [steady_gain_known(a[b], cm[b], f_rows[b], gg, dt) for b in range(nb)]
        g0 = steady_gain(a[0], cm[0], f_rows[0], r, dt)
        if nb == 1:
            return [g0]
        near = steady_gains_near(a[1:], cm[1:], f_rows[1:], r, dt, (a[0], cm[0], f_rows[0], g0.p))
        return [g0, *near]

    def run(
        self,
        group: Sequence[int],
        rows: Sequence[int],
        p: Mapping[str, object],
        k: np.ndarray,
        bias: np.ndarray,
        stop_rows: Sequence[int] = (),
    ) -> list[np.ndarray]:
        """Innovations for maneuvers ``group`` (same sample interval) integrated as one batch
        with ``rows[j]`` rows for maneuver ``group[j]``: per-row parameters ``p``, gains ``k``
        (nb, nx, ny) and biases (nb, ny); one array (rows[j], n_j, ny) per maneuver. When the
        state of a row of ``stop_rows`` is no longer finite (checked every ``STOP_EVERY``
        samples) the pass ends there and the remaining innovations are NaN. The state
        equations are not evaluated for the outputs when ``output_needs_xdot`` says they do
        not use xdot (NaN is passed in its place)."""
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
        stop = np.asarray(stop_rows, dtype=int)
        with np.errstate(all="ignore"):
            no_dot = None if output_needs_xdot(m, x0, steps, p, c) else np.full_like(x0, np.nan)
            for i in range(n):
                u = steps[i]
                xd = f(x, u, p, c) if no_dot is None else no_dot
                v = np.subtract(z[i], h(x, xd, u, p, c), out=v_all[i])
                v -= bias
                if stop.size and i % STOP_EVERY == 0 and not np.all(np.isfinite(x[stop])):
                    v_all[i:] = np.nan
                    break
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
