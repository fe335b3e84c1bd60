"""Monte Carlo of coloured-residual standard errors (``analysis.estimation.colored``).

Two textbook problems with known truth, AR(1) residuals v(i) = rho v(i - 1) + e(i) of unit
(or stated) variance, many seeded draws; per parameter the scatter of the estimates (sample
standard deviation over the draws) divided by the mean reported standard error, for the plain
bound (white residuals), Morelli's banded lag sum (``method="morelli"``, ``auto_max_lag``)
and the autoregressive model at all lags (``method="ar"``, the default). 1 is right; below 1
the reported bound is too large, above 1 too small.

- ``regression``: z = X theta + v, N samples, X = [1, sin(2 pi t / 8 s), 3211 multistep of
  4-s steps, slow ramp] at 50 Hz: slowly varying regressors (the hard case for fitted
  residuals);
- ``segments``: three maneuvers sharing three regressors, each with its own intercept (a
  local unknown): the per-maneuver models and the fit correction across maneuvers;
- ``output_error``: the linear short period x' = A x + B u, x = (alpha, q), outputs both
  states, A and B unknown (6 parameters), a 3211 elevator input, by Gauss-Newton with
  central-difference sensitivities and R re-estimated, AR(1) noise on each output.

    from benchmarks.colored_monte_carlo import regression_mc, segments_mc, output_error_mc
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from analysis.estimation.colored import corrected_covariance, std_from
from analysis.estimation.synthetic import multistep

METHODS = ("plain", "morelli", "ar")
DT = 0.02  # s


def ar1(rng: np.random.Generator, shape: tuple[int, ...], rho: float) -> np.ndarray:
    """Stationary AR(1) noise of unit variance along axis 0 of ``shape``."""
    e = rng.standard_normal(shape) * np.sqrt(1.0 - rho**2)
    v = np.empty(shape)
    v[0] = rng.standard_normal(shape[1:])
    for k in range(1, shape[0]):
        v[k] = rho * v[k - 1] + e[k]
    return v


def _ratios(est: np.ndarray, se: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    scatter = np.std(est, axis=0, ddof=1)
    return {m: scatter / np.mean(s, axis=0) for m, s in se.items()}


def regressors(n: int) -> np.ndarray:
    """The slowly varying regressors of ``regression_mc`` (n, 4)."""
    t = np.arange(n) * DT
    step = multistep(t, 0.5, 1.0, 1.0)
    return np.column_stack([np.ones(n), np.sin(2 * np.pi * t / 8.0), step, t / t[-1] - 0.5])


def regression_mc(rho: float, draws: int, n: int = 400, seed: int = 0) -> dict[str, np.ndarray]:
    """Scatter / mean SE per regressor (``METHODS`` -> (4,)) over ``draws`` fits."""
    x = regressors(n)
    xtx_inv = np.linalg.inv(x.T @ x)
    theta = np.array([1.0, 0.5, -0.2, 0.3])
    rng = np.random.default_rng(seed)
    est, se = [], {m: [] for m in METHODS}
    for _ in range(draws):
        z = x @ theta + ar1(rng, (n,), rho)
        th = xtx_inv @ (x.T @ z)
        v = z - x @ th
        s2 = float(v @ v) / (n - x.shape[1])
        est.append(th)
        se["plain"].append(np.sqrt(s2 * np.diag(xtx_inv)))
        for m in ("morelli", "ar"):
            cov, _ = corrected_covariance(xtx_inv, [x[:, None, :]], [v[:, None]], [range(4)],
                                          np.ones((1, 1)), method=m)  # fmt: skip
            se[m].append(std_from(cov))
    return _ratios(np.array(est), {m: np.array(s) for m, s in se.items()})


def segments_mc(rho: float, draws: int, n: int = 150, seed: int = 0) -> dict[str, np.ndarray]:
    """Three maneuvers of ``n`` samples: three shared regressors (those of ``regressors``
    without the constant, varied per maneuver) and a per-maneuver intercept (a local unknown,
    as output error's initial states and biases); AR(1) residuals independent between
    maneuvers. Scatter / mean SE per unknown (``METHODS`` -> (6,))."""
    k = 3
    x = np.vstack([regressors(n) for _ in range(k)])
    x[n : 2 * n, 1] *= -0.5
    x[2 * n :, 3] *= 2.0
    local = np.kron(np.eye(k), np.ones((n, 1)))
    xx = np.column_stack([x[:, 1:], local])
    xtx_inv = np.linalg.inv(xx.T @ xx)
    cols = [[0, 1, 2, 3 + i] for i in range(k)]
    sens = [xx[i * n : (i + 1) * n][:, None, c] for i, c in enumerate(cols)]
    rng = np.random.default_rng(seed)
    est, se = [], {m: [] for m in METHODS}
    for _ in range(draws):
        z = np.concatenate([ar1(rng, (n,), rho) for _ in range(k)])
        th = xtx_inv @ (xx.T @ z)
        v = z - xx @ th
        res = [v[i * n : (i + 1) * n, None] for i in range(k)]
        est.append(th)
        s2 = float(v @ v) / (k * n - xx.shape[1])
        se["plain"].append(np.sqrt(s2 * np.diag(xtx_inv)))
        for m in ("morelli", "ar"):
            cov, _ = corrected_covariance(xtx_inv, sens, res, cols, np.ones((1, 1)), method=m)
            se[m].append(std_from(cov))
    return _ratios(np.array(est), {m: np.array(s) for m, s in se.items()})


SP_TRUTH = np.array([-1.2, 0.95, -4.0, -1.8, -0.12, -6.0])  # a11 a12 a21 a22 b1 b2
SP_NOISE = np.radians([0.1, 0.2])  # rad, rad/s: standard deviation of the AR(1) noise


def _simulate(thetas: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Outputs (B, N, 2) of the short period for parameter rows ``thetas`` (B, 6), exact
    zero-order-hold discretisation at ``DT``."""
    b = thetas.shape[0]
    phis, gams = np.empty((b, 2, 2)), np.empty((b, 2))
    for i, th in enumerate(thetas):
        big = np.zeros((3, 3))
        big[:2, :2] = th[:4].reshape(2, 2)
        big[:2, 2] = th[4:]
        e = expm(big * DT)
        phis[i], gams[i] = e[:2, :2], e[:2, 2]
    x = np.zeros((b, 2))
    out = np.empty((b, u.size, 2))
    for k in range(u.size):
        out[:, k] = x
        x = (phis @ x[:, :, None])[:, :, 0] + gams * u[k]
    return out


def _output_error_fit(z: np.ndarray, u: np.ndarray, start: np.ndarray, iters: int = 4):
    """Gauss-Newton output error: estimate, sensitivities (N, 2, 6), residuals, R^-1, M^-1."""
    th = start.copy()
    for _ in range(iters + 1):
        h = 1e-6 * np.maximum(np.abs(th), 0.1)
        pert = np.concatenate([th[None], th + np.diag(h), th - np.diag(h)])
        y = _simulate(pert, u)
        v = z - y[0]
        sens = np.transpose((y[1:7] - y[7:]) / (2 * h[:, None, None]), (1, 2, 0))
        w = np.diag(1.0 / np.mean(v**2, axis=0))
        m = np.einsum("kyp,yz,kzq->pq", sens, w, sens)
        g = np.einsum("kyp,yz,kz->p", sens, w, v)
        m_inv = np.linalg.inv(m)
        th = th + m_inv @ g
    return th, sens, v, w, m_inv


def output_error_mc(rho: float, draws: int, n: int = 400, seed: int = 0, iters: int = 4):
    """Scatter / mean SE per parameter (``METHODS`` -> (6,)) of the short-period output
    error over ``draws`` fits (``iters`` Gauss-Newton steps from the truth)."""
    t = np.arange(n) * DT
    u = multistep(t, 0.5, 0.6, np.radians(2.0))
    y0 = _simulate(SP_TRUTH[None], u)[0]
    rng = np.random.default_rng(seed)
    est, se = [], {m: [] for m in METHODS}
    for _ in range(draws):
        z = y0 + ar1(rng, (n, 2), rho) * SP_NOISE
        th, sens, v, w, m_inv = _output_error_fit(z, u, SP_TRUTH, iters)
        est.append(th)
        se["plain"].append(np.sqrt(np.diag(m_inv)))
        for m in ("morelli", "ar"):
            cov, _ = corrected_covariance(m_inv, [sens], [v], [range(6)], w, method=m)
            se[m].append(std_from(cov))
    return _ratios(np.array(est), {m: np.array(s) for m, s in se.items()})


if __name__ == "__main__":  # pragma: no cover
    import sys

    draws = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    cases = (("regression", regression_mc), ("segments", segments_mc),
             ("output_error", output_error_mc))  # fmt: skip
    for name, fn in cases:
        for rho in (0.0, 0.5, 0.8, 0.95):
            r = fn(rho, draws)
            print(name, rho, {m: np.round(v, 3).tolist() for m, v in r.items()})
