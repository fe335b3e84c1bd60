"""Output-error (maximum-likelihood) estimation of the compatibility parameters.

Gauss-Newton with Levenberg-Marquardt damping, output sensitivities from the tangent-linear
model, the diagonal measurement-noise covariance R re-estimated from the residuals after every
accepted step (Klein & Morelli 2006, chs. 6 and 10; Jategaonkar 2015, chs. 4 and 10).
Parameters are sensor errors common to all windows and per-window initial states and wind.
Cramér-Rao bounds: cov = M^-1, M = sum S' R^-1 S, plus (on request) the exact linearised
share of the input noise and the consider part of fixed parameters with an a-priori
uncertainty (Klein & Morelli ch. 6; Jategaonkar ch. 4, "consider parameters"), and, opt-in,
the removal of the second-order bias the input noise gives the air-data scale factors.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .config import SensorGeometry
from .errors import CompatibilityError
from .kinematics import (
    SegmentData,
    input_noise_gradients,
    simulate,
    simulate_tangent,
    wrap_angle,
)
from .parameters import PARAMETERS

__all__ = [
    "OutputErrorFit",
    "Problem",
    "check_identifiable",
    "consider_share",
    "extended_problem",
    "fit_output_error",
    "gram_matrix",
    "information_matrix",
    "output_noise_variance",
    "output_residual",
    "output_residuals",
    "residual_correlation_information",
    "scaled_input_gradients",
    "weighted_cost",
]

ANGLE_WRAPPED = frozenset({"psi"})
# Parameters that act on one output only, y = K s + b, and not on the states.
OUTPUT_ONLY = frozenset(
    {f"{c}_bias" for c in ("alpha", "beta", "vtas", "phi", "theta", "psi", "h")}
    | {f"{c}_scale" for c in ("alpha", "beta", "vtas")}
    | {"qc_bias", "qc_scale"}
)
# Floor of the noise standard deviation per output (about twice the model's own integration
# error, docs/compatibility.md "Integration"): a channel derived from noise-free data (e.g.
# pressure altitude of a simulated static pressure) would otherwise drive R towards 0 and the
# likelihood without bound, and the fit would never converge.
NOISE_FLOOR: dict[str, float] = {
    "alpha": 1e-5, "beta": 1e-5, "phi": 1e-5, "theta": 1e-5, "psi": 1e-5,
    "vtas": 1e-3, "vn": 1e-3, "ve": 1e-3, "vd": 1e-3, "h": 1e-2, "qc": 1e-2,
}  # fmt: skip


@dataclass(frozen=True)
class OutputErrorFit:
    """Raw estimator result: full parameter vector layout and statistics.

    ``names`` are the free parameter labels (local ones suffixed ``@k`` for window k when
    there are several windows), ``values``/``std_errors`` their estimates and Cramér-Rao
    standard errors, ``covariance`` M^-1, ``noise_variance`` R per output channel,
    ``values_by_segment`` every parameter's value (free and fixed) per window,
    ``information`` the Fisher information M at the estimate (before the input-noise share).
    With consider parameters, ``std_errors``/``covariance`` include their share and
    ``std_errors_plain``/``covariance_plain`` are without it (else both are ``None``);
    ``considered`` maps each consider parameter to its prior standard deviation.
    """

    names: tuple[str, ...]
    values: np.ndarray
    std_errors: np.ndarray
    covariance: np.ndarray
    noise_variance: dict[str, float]
    values_by_segment: tuple[dict[str, float], ...]
    iterations: int
    converged: bool
    cost: float
    warnings: tuple[str, ...]
    information: np.ndarray | None = None
    std_errors_plain: np.ndarray | None = None
    covariance_plain: np.ndarray | None = None
    considered: Mapping[str, float] | None = None


def output_residual(name: str, z: np.ndarray, y: np.ndarray) -> np.ndarray:
    d = z - y
    return wrap_angle(d) if name in ANGLE_WRAPPED else d


class Problem:
    def __init__(
        self,
        segments: Sequence[SegmentData],
        start: Sequence[Mapping[str, float]],
        global_free: Sequence[str],
        local_free: Sequence[str],
        geometry: SensorGeometry,
        gravity: float,
    ) -> None:
        self.segments = list(segments)
        self.start = [dict(s) for s in start]
        self.gf = tuple(global_free)
        self.lf = tuple(local_free)
        self.geometry = geometry
        self.gravity = gravity
        self.nseg = len(self.segments)
        self.outputs = tuple(
            sorted({k for seg in self.segments for k in seg.outputs}, key=_output_order)
        )
        self.masks = [
            {k: np.isfinite(np.asarray(seg.outputs[k], float)) for k in seg.outputs}
            for seg in self.segments
        ]
        self.nobs = {
            k: int(sum(int(m[k].sum()) for m in self.masks if k in m)) for k in self.outputs
        }

    @property
    def size(self) -> int:
        return len(self.gf) + self.nseg * len(self.lf)

    def labels(self) -> tuple[str, ...]:
        if self.nseg == 1:
            return self.gf + self.lf
        return self.gf + tuple(f"{n}@{k}" for k in range(self.nseg) for n in self.lf)

    def initial_vector(self) -> np.ndarray:
        x = [self.start[0][n] for n in self.gf]
        for k in range(self.nseg):
            x.extend(self.start[k][n] for n in self.lf)
        return np.array(x, dtype=float)

    def index(self, k: int) -> np.ndarray:
        """Positions in the full vector of window k's parameters (globals, then locals)."""
        ng, nl = len(self.gf), len(self.lf)
        return np.r_[np.arange(ng), ng + k * nl + np.arange(nl)].astype(int)

    def segment_values(self, x: np.ndarray, k: int) -> dict[str, float]:
        vals = dict(self.start[k])
        for name, xi in zip(self.gf + self.lf, x[self.index(k)], strict=True):
            vals[name] = float(xi)
        return vals

    def evaluate(
        self, x: np.ndarray, k: int, *, sensitivities: bool, full: bool = False
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray] | None]:
        """Outputs of window k at x (each (N,)) and, if asked, sensitivities (N, n_k)."""
        vals = self.segment_values(x, k)
        names = self.gf + self.lf
        if not sensitivities:
            batch = {n: np.array([v]) for n, v in vals.items()}
            y = simulate(
                self.segments[k], batch, geometry=self.geometry, gravity=self.gravity, full=full
            )
            return {n: a[0] for n, a in y.items()}, None
        # Output-only parameters (y = K s + b) get exact sensitivities; the others come from
        # the tangent-linear model (one nominal evaluation, all directions stacked).
        fd = [i for i, n in enumerate(names) if n not in OUTPUT_ONLY]
        nominal, d = simulate_tangent(
            self.segments[k],
            vals,
            [names[i] for i in fd],
            geometry=self.geometry,
            gravity=self.gravity,
        )
        sens = {}
        for name in self.segments[k].outputs:
            s = np.zeros((len(nominal[name]), len(names)))
            s[:, fd] = d[name].T
            for i, n in enumerate(names):
                if n in OUTPUT_ONLY and PARAMETERS[n].channel == name:
                    if n.endswith("_bias"):
                        s[:, i] = 1.0
                    else:
                        bias = vals[n.replace("_scale", "_bias")]
                        s[:, i] = (nominal[name] - bias) / vals[n]
            sens[name] = s
        return nominal, sens


def _output_order(name: str) -> int:
    order = ("alpha", "beta", "vtas", "phi", "theta", "psi", "h", "vn", "ve", "vd", "qc")
    return order.index(name) if name in order else len(order)


def output_residuals(prob: Problem, x: np.ndarray) -> list[dict[str, np.ndarray]]:
    out = []
    for k, seg in enumerate(prob.segments):
        y, _ = prob.evaluate(x, k, sensitivities=False)
        out.append(
            {
                n: np.where(prob.masks[k][n], output_residual(n, seg.outputs[n], y[n]), 0.0)
                for n in seg.outputs
            }
        )
    return out


def output_noise_variance(prob: Problem, res: list[dict[str, np.ndarray]]) -> dict[str, float]:
    r = {}
    for n in prob.outputs:
        ss = sum(float(np.sum(v[n] ** 2)) for v in res if n in v)
        r[n] = max(ss / max(prob.nobs[n], 1), NOISE_FLOOR.get(n, 1e-15) ** 2)
    return r


def weighted_cost(res: list[dict[str, np.ndarray]], rvar: Mapping[str, float]) -> float:
    return 0.5 * sum(float(np.sum(v**2)) / rvar[n] for seg in res for n, v in seg.items())


def gram_matrix(a: np.ndarray, block: int = 256) -> np.ndarray:
    """a' a for a tall (K, P) array, as a sum of products of row blocks: each block product is
    below OpenBLAS' threading threshold. One threaded product costs 3-5 times the CPU time of
    the whole fit on a loaded 2-core machine (the threads spin), per-output einsums 5 times
    that of the blocks."""
    nb = len(a) // block
    head = a[: nb * block].reshape(nb, block, a.shape[1])
    tail = a[nb * block :]
    return np.matmul(head.transpose(0, 2, 1), head).sum(axis=0) + tail.T @ tail


def information_matrix(
    prob: Problem, x: np.ndarray, rvar: Mapping[str, float], evaluations: list | None = None
) -> tuple[np.ndarray, np.ndarray, list[dict[str, np.ndarray]]]:
    """Fisher information M, gradient g = sum S' R^-1 v, and the residuals at x; the outputs
    and sensitivities of each window are appended to ``evaluations`` when given."""
    m = np.zeros((prob.size, prob.size))
    g = np.zeros(prob.size)
    res = []
    for k, seg in enumerate(prob.segments):
        y, sens = prob.evaluate(x, k, sensitivities=True)
        assert sens is not None
        if evaluations is not None:
            evaluations.append((y, sens))
        idx = prob.index(k)
        rk = {}
        ws, vs = [], []
        for n in seg.outputs:
            mask = prob.masks[k][n]
            v = np.where(mask, output_residual(n, seg.outputs[n], y[n]), 0.0)
            rk[n] = v
            scale = 1.0 / np.sqrt(rvar[n])
            ws.append(sens[n][mask] * scale)
            vs.append(v[mask] * scale)
        w_all = np.concatenate(ws)  # W = R^-1/2 S, all outputs stacked
        m[np.ix_(idx, idx)] += gram_matrix(w_all)
        g[idx] += np.einsum("ki,k->i", w_all, np.concatenate(vs))
        res.append(rk)
    return m, g, res


def lagged_information(v: np.ndarray, w: np.ndarray, max_lag: int) -> np.ndarray:
    """sum_{|k| <= max_lag} (1 - |k|/(max_lag+1)) sum_i W(i)' Rvv(k) W(i-k) for residuals
    v (ny, N) and weighted sensitivities w (ny, N, P); Rvv(k)_cd = 1/N sum_m v_c(m) v_d(m-k).
    Computed with FFTs (zero-padded, so the correlations are linear, not circular)."""
    n = v.shape[1]
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    vf = np.fft.rfft(v, nfft, axis=-1)  # (ny, F)
    wf = np.fft.rfft(w, nfft, axis=1)  # (ny, F, P)
    lag = np.fft.irfft(vf[:, None, :] * np.conj(vf[None, :, :]), nfft, axis=-1) / n
    kk = np.arange(nfft)
    kk = np.minimum(kk, nfft - kk)  # |lag| of each circular index
    window = np.clip(1.0 - kk / (max_lag + 1.0), 0.0, None)
    sf = np.fft.rfft(lag * window, nfft, axis=-1)  # (ny, ny, F)
    fw = np.full(sf.shape[-1], 2.0)
    fw[0] = 1.0
    if nfft % 2 == 0:
        fw[-1] = 1.0
    y_fda = np.einsum("cdf,cfa->fda", sf, np.conj(wf))
    c = np.real(np.einsum("fda,dfb,f->ab", y_fda, wf, fw)) / nfft
    return 0.5 * (c + c.T)


def residual_correlation_information(
    prob: Problem, x: np.ndarray, rvar: Mapping[str, float], max_lag_fraction: float
) -> np.ndarray:
    """C = sum_k w(k) sum_i W(i)' Rvv(k) W(i-k), W = R^-1 S, with the residual auto- and
    cross-correlations Rvv(k) estimated from the residuals and a Bartlett lag window up to
    ``max_lag_fraction`` of each window's length; cov = M^-1 C M^-1 (Morelli and Klein 1997;
    Klein & Morelli 2006, ch. 6). Computed in the frequency domain; windows independent."""
    c_total = np.zeros((prob.size, prob.size))
    for k, seg in enumerate(prob.segments):
        y, sens = prob.evaluate(x, k, sensitivities=True)
        assert sens is not None
        names = list(seg.outputs)
        n = len(seg.t)
        v = np.stack(
            [
                np.where(prob.masks[k][o], output_residual(o, seg.outputs[o], y[o]), 0.0)
                for o in names
            ]
        )  # (ny, N)
        w = np.stack(
            [np.where(prob.masks[k][o][:, None], sens[o], 0.0) / rvar[o] for o in names]
        )  # (ny, N, P)
        c = lagged_information(v, w, max(int(max_lag_fraction * n), 1))
        idx = prob.index(k)
        c_total[np.ix_(idx, idx)] += c
    return c_total


def input_noise_sigma(x: np.ndarray) -> np.ndarray:
    """White-noise 1-sigma of sampled signals x (N, k) from their second differences (robust:
    1.4826 MAD / sqrt(6)); the signal's own curvature is negligible at flight-test rates."""
    d2 = np.diff(x, 2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return 1.4826 * mad / np.sqrt(6.0)


def scaled_input_gradients(
    prob: Problem, k: int, vals: Mapping[str, float], weights: Mapping[str, np.ndarray]
) -> np.ndarray:
    """(P, 6 N) gradients of window k's weighted output changes (weights (P, N) per output)
    with respect to its measured inputs ax..r, each input's column times its noise level
    (``input_noise_sigma``): the white-noise covariance of the weighted sums is g g'."""
    seg = prob.segments[k]
    g_acc, g_rates = input_noise_gradients(
        seg, vals, weights, geometry=prob.geometry, gravity=prob.gravity
    )
    sigma = np.concatenate((input_noise_sigma(seg.accel), input_noise_sigma(seg.rates)))
    g = np.concatenate((g_acc, g_rates), axis=1) * sigma[None, :, None]  # (P, 6, N)
    return g.reshape(g.shape[0], -1)


def _input_noise_covariance(
    prob: Problem,
    x: np.ndarray,
    rvar: Mapping[str, float],
    minv: np.ndarray,
    evaluations: list,
    gradients: list | None = None,
) -> np.ndarray:
    """Parameter covariance caused by white noise on the measured inputs (ax..r), which output
    error treats as exact: d(theta) = -M^-1 sum S' R^-1 dy with dy the tangent-linear output
    change, so cov = M^-1 (sum_i sigma_i^2 G_i G_i') M^-1, G_i = (S' R^-1 dy/d input_i), by
    the adjoint of the tangent model (``kinematics.input_noise_gradients``), the noise level
    sigma_i estimated from each input's second differences. Exact for the linearised model:
    no Monte-Carlo sampling error. Each window's scaled G is appended to ``gradients``."""
    info = np.zeros((prob.size, prob.size))
    for k, seg in enumerate(prob.segments):
        _, sens = evaluations[k]
        weights = {
            o: np.where(prob.masks[k][o], sens[o].T, 0.0) / rvar[o] for o in seg.outputs
        }  # (P_k, N): lambda_o = R^-1 S_o
        g = scaled_input_gradients(prob, k, prob.segment_values(x, k), weights)
        if gradients is not None:
            gradients.append(g)
        idx = prob.index(k)
        info[np.ix_(idx, idx)] += gram_matrix(g.T)
    return minv @ info @ minv.T


# Samples between the output samples at which the scale-factor bias evaluates the input-noise
# variance of the modelled output (interpolated between them: it varies smoothly, being
# mostly the integrated noise; every 5th sample gives the same bias to 1 %).
BIAS_ROW_STEP = 25
SCALED_OUTPUTS: tuple[str, ...] = ("alpha", "beta", "vtas")


def _input_noise_bias(
    prob: Problem,
    x: np.ndarray,
    rvar: Mapping[str, float],
    minv: np.ndarray,
    evaluations: list,
    gradients: Sequence[np.ndarray],
) -> np.ndarray:
    """Second-order bias of the estimates from the white noise on the measured inputs through
    the air-data scale factors (errors in variables: y_c = K s_c + b_c with s_c modelled from
    noisy inputs, so K is estimated against a regressor that carries the integrated noise and
    comes out low). With dtheta_1 = -A n, A = M^-1 G, the second-order normal equations give
    E[dtheta_2] = M^-1 e, e_K = E[ds_c' R_c^-1 r_1] = -1/K sum_k E[eps_k (J_c - S_c A)_k n]
    with eps = (J_c - S_c,st A_st) n the modelled s_c's error times K (st: the parameters that
    act on the states) and J_c the output's response to the inputs (``input_noise_gradients``
    with unit weights at every ``BIAS_ROW_STEP``-th sample). ``gradients``: the scaled G of
    each window (``_input_noise_covariance``). Other second-order terms (the sensitivities'
    change for the other parameters, the output's curvature) are left out: on the 6-DOF
    benchmark flight this gives the bias measured with antithetic noise pairs
    (alpha_scale -0.19 against -0.23 +- 0.04 standard errors, beta_scale -0.08 against
    -0.09 +- 0.01, vtas_scale -0.03 against -0.03 +- 0.01); on a 30-s synthetic maneuver
    with five times tactical-grade gyro noise it over-corrects alpha_scale by about a quarter
    (bias -0.29 +- 0.04 standard errors -> +0.09 +- 0.04; beta_scale -0.27 -> 0.00)."""
    e = np.zeros(prob.size)
    local = prob.gf + prob.lf
    st = np.array([i for i, n in enumerate(local) if n not in OUTPUT_ONLY], dtype=int)
    for k, seg in enumerate(prob.segments):
        vals = prob.segment_values(x, k)
        _, sens = evaluations[k]
        idx = prob.index(k)
        n = len(seg.t)
        a = minv[np.ix_(idx, idx)] @ gradients[k]  # (P_k, 6 N)
        for c in SCALED_OUTPUTS:
            name = f"{c}_scale"
            if name not in local or c not in seg.outputs:
                continue
            rows = np.flatnonzero(prob.masks[k][c])
            at = np.unique(np.r_[rows[::BIAS_ROW_STEP], rows[-1]])
            unit = np.zeros((len(at), n))
            unit[np.arange(len(at)), at] = 1.0
            jc = scaled_input_gradients(prob, k, vals, {c: unit})  # rows of J_c at ``at``
            s_c = sens[c][at]
            eps = jc - s_c[:, st] @ a[st]
            per_sample = np.sum(eps * (jc - s_c @ a), axis=1)
            total = float(np.sum(np.interp(rows, at, per_sample))) / rvar[c]
            e[idx[local.index(name)]] -= total / vals[name]
    return minv @ e


def extended_problem(
    prob: Problem, x: np.ndarray, consider: Mapping[str, float]
) -> tuple[Problem, np.ndarray, np.ndarray, list[int], np.ndarray]:
    """The problem with the consider parameters appended (globals after the free globals,
    locals after the free locals), its vector at x, the positions of the free parameters in
    it, the columns of window k's free parameters in its sensitivities (the same for every
    window), and the prior variance of each consider position."""
    cg = tuple(n for n in consider if not PARAMETERS[n].local)
    cl = tuple(n for n in consider if PARAMETERS[n].local)
    start = [prob.segment_values(x, k) for k in range(prob.nseg)]
    ext = Problem(prob.segments, start, prob.gf + cg, prob.lf + cl, prob.geometry, prob.gravity)
    ng, nl, ngx, nlx = len(prob.gf), len(prob.lf), len(ext.gf), len(ext.lf)
    local = [ngx + k * nlx + np.arange(nl) for k in range(prob.nseg)]
    free = np.concatenate([np.arange(ng), *local]).astype(int)
    columns = list(range(ng)) + list(range(ngx, ngx + nl))
    names = [*cg, *(n for _ in range(prob.nseg) for n in cl)]
    prior = np.array([consider[n] ** 2 for n in names])
    return ext, ext.initial_vector(), free, columns, prior


def consider_share(
    ext: Problem, m_ext: np.ndarray, free: np.ndarray, prior: np.ndarray
) -> np.ndarray:
    """(M_ff^-1 M_fc) P_c (M_ff^-1 M_fc)': the free estimates' covariance caused by the
    consider parameters' prior variances P_c (diagonal), M_fc the free-consider block of the
    information matrix. A considered ``<ch>_scale`` whose ``<ch>_bias`` is free acts through
    its sensitivity less the mean (``s - mean(s)`` for y = K s + b): the bias estimate then
    stands for the effective bias at the maneuver's mean signal, b + (K - 1) mean(s), as the
    identified estimates are read (docs/compatibility.md, "Identifiability rule")."""
    ext_labels = ext.labels()
    cons = np.setdiff1d(np.arange(ext.size), free)
    m_fc = m_ext[np.ix_(free, cons)].copy()
    for j, c in enumerate(cons):
        name = ext_labels[c]
        if name.endswith("_scale") and name.replace("_scale", "_bias") in ext_labels:
            b = ext_labels.index(name.replace("_scale", "_bias"))
            if b in free:
                mean = m_ext[b, c] / m_ext[b, b]  # sum s/R over sum 1/R: the signal's mean
                m_fc[:, j] -= mean * m_ext[free, b]
    m_ff = m_ext[np.ix_(free, free)]
    d = np.sqrt(np.diag(m_ff))
    a = np.linalg.solve(m_ff / np.outer(d, d), m_fc / d[:, None]) / d[:, None]
    return (a * prior[None, :]) @ a.T


def normalised_inverse(mn: np.ndarray, ridge: float = 1e-10) -> np.ndarray:
    """Inverse of an information matrix normalised to unit diagonal, with a tiny ridge: a
    direction the data do not see gets a huge variance (a pseudo-inverse would give it 0, and
    its parameters would look perfectly identified)."""
    return np.linalg.inv(mn + ridge * np.eye(mn.shape[0]))


def check_identifiable(m: np.ndarray, labels: Sequence[str], max_correlation: float) -> list[str]:
    """Raise CompatibilityError for parameters without influence or linearly dependent ones;
    return warnings for strongly correlated pairs."""
    d = np.sqrt(np.diag(m))
    dead = [labels[i] for i in range(len(labels)) if not d[i] > 0.0]
    if dead:
        raise CompatibilityError(
            "no measured output depends on these parameters (fix them or add channels)",
            parameters=tuple(dead),
        )
    corr_info = m / np.outer(d, d)
    w, vecs = np.linalg.eigh(corr_info)
    if w[0] < (1.0 - max_correlation) * 1e-2 * max(w[-1], 1.0):
        v = np.abs(vecs[:, 0])
        involved = [labels[i] for i in range(len(labels)) if v[i] > 0.1 * v.max()]  # in order
        raise CompatibilityError(
            "these parameters cannot be told apart from the data (linearly dependent "
            "sensitivities); fix some of them or use a maneuver that excites them",
            parameters=tuple(involved),
        )
    cov = np.linalg.inv(corr_info)
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    warnings = []
    n = len(labels)
    for i in range(n):
        for j in range(i + 1, n):
            if abs(corr[i, j]) > max_correlation:
                raise CompatibilityError(
                    f"estimates correlated {corr[i, j]:+.6f}: not separately identifiable",
                    parameters=(labels[i], labels[j]),
                )
            if abs(corr[i, j]) > 0.98:
                warnings.append(
                    f"{labels[i]} and {labels[j]} are strongly correlated ({corr[i, j]:+.3f})"
                )
    return warnings


def fit_output_error(
    segments: Sequence[SegmentData],
    start: Sequence[Mapping[str, float]],
    *,
    global_free: Sequence[str],
    local_free: Sequence[str],
    geometry: SensorGeometry,
    gravity: float,
    max_iterations: int = 30,
    tolerance: float = 1e-8,
    max_correlation: float = 0.99999,
    colored_residuals: bool = False,
    max_lag_fraction: float = 0.25,
    input_noise: bool = False,
    consider: Mapping[str, float] | None = None,
    input_noise_bias: bool = False,
) -> OutputErrorFit:
    """Estimate the free parameters over the windows ``segments``.

    ``start[k]`` holds every parameter's start (or fixed) value for window k; global
    parameters take their start value from window 0. ``input_noise``: add the share of the
    white noise on the measured inputs to the covariance (``_input_noise_covariance``);
    with ``input_noise_bias`` also remove the second-order bias that noise gives the air-data
    scale factors (``_input_noise_bias``; the estimates move, the covariance and residual
    statistics stay those of the fitted point). Off by default: it moves a weakly excited
    scale factor by a tenth of a standard error or more (the demo Dutch roll's alpha_scale
    0.13 SE, across its warn threshold), where the second-order expansion is least sure.
    ``consider``: fixed parameters (name -> prior standard deviation) whose uncertainty is
    added to the free estimates' covariance (``consider_share``); their sensitivities come
    from the same final tangent-model evaluation as the free ones'.
    """
    prob = Problem(segments, start, global_free, local_free, geometry, gravity)
    labels = prob.labels()
    x = prob.initial_vector()
    res = output_residuals(prob, x)
    rvar = output_noise_variance(prob, res)
    lam = 1e-3
    converged = False
    warnings: list[str] = []
    ml_cost = np.inf
    it = 0
    m = np.eye(prob.size)
    for it in range(1, max_iterations + 1):
        m, g, res = information_matrix(prob, x, rvar)
        if it == 1:
            warnings = check_identifiable(m, labels, max_correlation)
        cost = weighted_cost(res, rvar)
        d = np.sqrt(np.diag(m))
        mn = m / np.outer(d, d)
        gn = g / d
        accepted = False
        for _ in range(12):
            step = np.linalg.solve(mn + lam * np.eye(prob.size), gn) / d
            x_try = x + step
            try:
                res_try = output_residuals(prob, x_try)
            except FloatingPointError:
                lam *= 10.0
                continue
            cost_try = weighted_cost(res_try, rvar)
            if np.isfinite(cost_try) and cost_try <= cost:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged = bool(np.max(np.abs(gn)) < 1e-6 * max(1.0, cost))
            break
        lam = max(lam / 10.0, 1e-9)
        x = x_try
        rvar_new = output_noise_variance(prob, res_try)
        ml_new = 0.5 * sum(prob.nobs[n] * np.log(rvar_new[n]) for n in prob.outputs)
        rvar = rvar_new
        small_step = bool(np.all(np.abs(step) * d < 1e-3))
        small_change = abs(ml_cost - ml_new) < tolerance * max(1.0, abs(ml_new))
        if small_step or small_change:
            converged = True
            ml_cost = ml_new
            break
        ml_cost = ml_new
    evaluations: list = []
    consider = {n: float(v) for n, v in (consider or {}).items() if n not in prob.gf + prob.lf}
    if consider:
        ext, x_ext, free, columns, prior = extended_problem(prob, x, consider)
        ext_eval: list = []
        m_ext, _, res = information_matrix(ext, x_ext, rvar, ext_eval)
        m = m_ext[np.ix_(free, free)]
        evaluations = [(y, {o: s[:, columns] for o, s in sens.items()}) for y, sens in ext_eval]
    else:
        m, _, res = information_matrix(prob, x, rvar, evaluations)
    cov = np.linalg.inv(m)
    if colored_residuals:
        c = residual_correlation_information(prob, x, rvar, max_lag_fraction)
        cov = cov @ c @ cov
    if input_noise:
        minv = np.linalg.inv(m)
        gradients: list[np.ndarray] = []
        cov = cov + _input_noise_covariance(prob, x, rvar, minv, evaluations, gradients)
        if input_noise_bias:
            x = x - _input_noise_bias(prob, x, rvar, minv, evaluations, gradients)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    cov_plain = se_plain = None
    if consider:
        cov_plain, se_plain = cov, se
        cov = cov + consider_share(ext, m_ext, free, prior)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return OutputErrorFit(
        names=labels,
        values=x,
        std_errors=se,
        covariance=cov,
        noise_variance=rvar,
        values_by_segment=tuple(prob.segment_values(x, k) for k in range(prob.nseg)),
        iterations=it,
        converged=converged,
        cost=float(0.5 * sum(prob.nobs[n] * np.log(rvar[n]) for n in prob.outputs)),
        warnings=tuple(warnings),
        information=m,
        std_errors_plain=se_plain,
        covariance_plain=cov_plain,
        considered=consider or None,
    )
