"""Steady-state Kalman filter of the filter-error method (Jategaonkar 2015, ch. 5).

The gain follows from the model linearised at a maneuver's first sample (A = df/dx,
C = dh/dx by central differences), the process-noise distribution matrix F = diag(f)
[state unit / sqrt(s)] and the innovation covariance R [output units^2]: the steady-state
Riccati equation in the form that uses R, not the measurement-noise covariance,

    A P + P A' - P C' R^-1 C P / dt + F F' = 0,    K = P C' R^-1,

(J eq. 5.31) and the measurement-noise covariance follows as G G' = R - C P C'; with G G'
known, P from the discrete Riccati equation instead and R = C P C' + G G'. The filter
pass integrates the nonlinear model (RK4 at the data rate) from the corrected state
x^_k = x~_k + K v_k, v_k = z_k - y~_k - bias, for a batch of parameter rows at once.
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

    def run(
        self,
        group: Sequence[int],
        rows: Sequence[int],
        p: Mapping[str, object],
        k: np.ndarray,
        bias: np.ndarray,
    ) -> list[np.ndarray]:
        """Innovations for maneuvers ``group`` (same sample interval) integrated as one batch
        with ``rows[j]`` rows for maneuver ``group[j]``: per-row parameters ``p``, gains ``k``
        (nb, nx, ny) and biases (nb, ny); one array (rows[j], n_j, ny) per maneuver."""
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
