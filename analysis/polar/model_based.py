"""Model-based drag polar: output error on the point-mass equations of motion.

The point-mass model (``pointmass.point_mass_rates``; states V, gamma, h) is integrated by
RK4 with the measured alpha, lift-bank cos(mu) (from attitudes), density (2 qbar / V^2),
thrust and mass as inputs, and with

    CL = sum_j c_j z_j   (regressors z: 1, alpha, and any extra columns given),
    CD = CD0 + k CL^2.

Outputs V, gamma, h, the lift-direction specific force a_L = (qbar S CL + T sin(alpha+tilt))/m
and the along-velocity specific force a_X = (T cos(alpha+tilt) - qbar S CD)/m are compared
with their measurements; CD0, k, the CL coefficients and each maneuver's initial V, gamma, h
are estimated by maximum likelihood (output error) with Levenberg-Marquardt-damped
Gauss-Newton steps, finite-difference output sensitivities and the diagonal noise covariance R
re-estimated each iteration. Cramer-Rao bounds are the square roots of diag(M^-1),
M = sum S' R^-1 S, and are also given corrected for coloured residuals (Klein & Morelli 2006,
sections 6.2-6.4 and 6.8; Jategaonkar 2015, ch. 4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from analysis.polar.coefficients import lift_drag_coefficients, wind_axis_specific_force
from analysis.polar.data import PolarManeuver
from analysis.polar.errors import PolarError
from analysis.polar.filtering import (
    FilterCriteria,
    band_label,
    basic_reasons,
    mach_bands,
    narrow_cl_range,
)
from analysis.polar.pointmass import flight_path_angle, lift_bank_cosine
from analysis.polar.regression import colored_sandwich
from analysis.polar.result import ModelFitDetail, PolarFit, derived_figures, thrust_spread
from ftdb.atmosphere import G0

__all__ = ["OUTPUTS", "ModelPolarResult", "model_polar"]

OUTPUTS = ("V", "gamma", "h", "aL", "aX")
_IC_STEP = np.array([1e-3, 1e-5, 1e-2])  # finite-difference steps for V0, gamma0, h0


@dataclass(frozen=True, eq=False)
class _Prepared:
    """One maneuver, decimated, as model inputs and measured outputs."""

    name: str
    time: np.ndarray
    alpha: np.ndarray
    cos_mu: np.ndarray
    rho: np.ndarray
    thrust: np.ndarray
    mass: np.ndarray
    z: np.ndarray  # CL regressors, n x nc
    y: np.ndarray  # measured outputs, n x 5
    weight: np.ndarray  # 1 for usable samples, 0 otherwise
    mach: np.ndarray
    cl_meas: np.ndarray
    cd_meas: np.ndarray
    qbar: np.ndarray
    a_l: np.ndarray
    gamma_in: np.ndarray | None  # measured gamma as an input (decoupled), None: gamma a state


@dataclass(frozen=True, eq=False)
class ModelPolarResult:
    """Model-based polars per Mach band (maneuvers grouped by their mean Mach)."""

    bands: tuple[PolarFit, ...]
    skipped: tuple[str, ...]


def _block_mean(a: np.ndarray, step: int) -> np.ndarray:
    n = (a.shape[0] // step) * step
    return a[:n].reshape(n // step, step, *a.shape[1:]).mean(axis=1)


def _prepare(
    m: PolarManeuver,
    *,
    s: float,
    tilt: float,
    extra: Sequence[str],
    criteria: FilterCriteria,
    max_rate: float,
    decouple: bool,
) -> _Prepared:
    m.require_thrust()
    for ch in ("phi", "theta", "vtas", "h"):
        if getattr(m, ch) is None:
            raise PolarError(f"maneuver {m.name!r} lacks channel {ch!r} (model-based method)")
    beta = m.channel("beta", 0.0)
    gamma = flight_path_angle(m.alpha, beta, m.phi, m.theta)
    cos_mu = lift_bank_cosine(m.alpha, m.phi, m.theta, gamma)
    a_x, a_l = wind_axis_specific_force(ax=m.ax, az=m.az, alpha=m.alpha)
    rho = 2.0 * m.qbar / m.vtas**2
    cl, cd = lift_drag_coefficients(
        ax=m.ax, ay=m.channel("ay", 0.0), az=m.az, alpha=m.alpha, beta=beta,
        qbar=m.qbar, mass=m.mass, thrust=m.thrust, s=s, tilt=tilt,
    )  # fmt: skip
    cols = [np.ones(m.n), m.alpha]
    for name in extra:
        cols.append(m.channel(name))
    z = np.column_stack(cols)
    flags = basic_reasons(
        cl=cl, cd=cd, beta=beta, qbar=m.qbar, thrust=m.thrust,
        p=m.p, q=m.q, r=m.r, criteria=criteria,
    )  # fmt: skip
    inputs = np.column_stack(
        [m.time, m.alpha, cos_mu, rho, m.thrust, m.mass, m.mach, cl, cd, m.qbar, a_l]
    )
    y = np.column_stack([m.vtas, gamma, m.h, a_l, a_x])
    if not np.all(np.isfinite(inputs)) or not np.all(np.isfinite(z)):
        raise PolarError(
            f"maneuver {m.name!r} has non-finite inputs (alpha, attitudes, qbar, vtas, thrust or "
            "mass); the model-based method integrates the whole time history and needs them all"
        )
    dt = float(np.median(np.diff(m.time)))
    step = max(1, int(math.floor(1.0 / (dt * max_rate) + 1e-9)))
    w = (flags == 0).astype(float)
    if step > 1:
        inputs, z, y, w = (_block_mean(a, step) for a in (inputs, z, y, w))
        w = (w > 0.999).astype(float)
    y = np.where(np.isfinite(y), y, 0.0)
    w = w * np.all(np.isfinite(y), axis=1)
    return _Prepared(
        name=m.name, time=inputs[:, 0], alpha=inputs[:, 1], cos_mu=inputs[:, 2],
        rho=inputs[:, 3], thrust=inputs[:, 4], mass=inputs[:, 5], z=z, y=y, weight=w,
        mach=inputs[:, 6], cl_meas=inputs[:, 7], cd_meas=inputs[:, 8], qbar=inputs[:, 9],
        a_l=inputs[:, 10], gamma_in=y[:, 1].copy() if decouple else None,
    )  # fmt: skip


def _simulate(
    mp: _Prepared, aero: np.ndarray, x0: np.ndarray, *, s: float, tilt: float, scale: float
) -> np.ndarray:
    """Model outputs (P, n, 5) for P parameter sets: aero (P, 2 + nc), x0 (P, 3)."""
    cd0, k, c = aero[:, 0], aero[:, 1], aero[:, 2:]
    n = mp.time.size
    thrust = mp.thrust * scale
    if c.shape[1]:
        cl_all = mp.z @ c.T  # (n, P)
        cl_mid = (0.5 * (mp.z[1:] + mp.z[:-1])) @ c.T
    else:  # measured lift: CL from the lift-direction specific force
        cl_in = (mp.mass * mp.a_l - thrust * np.sin(mp.alpha + tilt)) / (mp.qbar * s)
        cl_all = np.repeat(cl_in[:, None], aero.shape[0], axis=1)
        cl_mid = 0.5 * (cl_all[1:] + cl_all[:-1])

    # Point-mass rates (pointmass.point_mass_rates) with the per-sample factors precomputed:
    # V' = A - B V^2 CD - g sin(gamma), gamma' = ((B V^2 CL + C) cos(mu) - g cos(gamma)) / V.
    def mid(arr: np.ndarray) -> np.ndarray:
        return 0.5 * (arr[1:] + arr[:-1])

    def factors(al: np.ndarray, rho: np.ndarray, th: np.ndarray, ma: np.ndarray) -> tuple:
        return th * np.cos(al + tilt) / ma, 0.5 * rho * s / ma, th * np.sin(al + tilt) / ma

    fa, fb, fc = factors(mp.alpha, mp.rho, thrust, mp.mass)
    ma_, mb_, mc_ = factors(mid(mp.alpha), mid(mp.rho), mid(thrust), mid(mp.mass))
    cm_full, cm_mid = mp.cos_mu, mid(mp.cos_mu)
    cd_full = cd0 + k * cl_all * cl_all
    cd_mid = cd0 + k * cl_mid * cl_mid
    p_sets = aero.shape[0]
    vs, gs, hs = np.empty((n, p_sets)), np.empty((n, p_sets)), np.empty((n, p_sets))
    v, g, hh = x0[:, 0].copy(), x0[:, 1].copy(), x0[:, 2].copy()
    vs[0], gs[0], hs[0] = v, g, hh

    def f(v, g, a, b, c, cm, cl, cd):  # noqa: ANN001, ANN202
        bv2 = b * v * v
        sg = np.sin(g)
        return a - bv2 * cd - G0 * sg, ((bv2 * cl + c) * cm - G0 * np.cos(g)) / v, v * sg

    dts = np.diff(mp.time)
    if mp.gamma_in is not None:  # decoupled: gamma measured, only V and h integrated
        gm, gh = mp.gamma_in, mid(mp.gamma_in)
        for i in range(n - 1):
            dt = dts[i]
            bv = fb[i] * v * v
            k1v, k1h = fa[i] - bv * cd_full[i] - G0 * math.sin(gm[i]), v * math.sin(gm[i])
            v2 = v + 0.5 * dt * k1v
            k2v = ma_[i] - mb_[i] * v2 * v2 * cd_mid[i] - G0 * math.sin(gh[i])
            v3 = v + 0.5 * dt * k2v
            k3v = ma_[i] - mb_[i] * v3 * v3 * cd_mid[i] - G0 * math.sin(gh[i])
            v4 = v + dt * k3v
            k4v = fa[i + 1] - fb[i + 1] * v4 * v4 * cd_full[i + 1] - G0 * math.sin(gm[i + 1])
            sgh = math.sin(gh[i])
            hh = hh + dt / 6.0 * (k1h + 2 * (v2 + v3) * sgh + v4 * math.sin(gm[i + 1]))
            v = v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            vs[i + 1], hs[i + 1] = v, hh
        gs[:] = gm[:, None]
    for i in range(n - 1 if mp.gamma_in is None else 0):
        dt = dts[i]
        full = (fa[i], fb[i], fc[i], cm_full[i], cl_all[i], cd_full[i])
        half = (ma_[i], mb_[i], mc_[i], cm_mid[i], cl_mid[i], cd_mid[i])
        nxt = (fa[i + 1], fb[i + 1], fc[i + 1], cm_full[i + 1], cl_all[i + 1], cd_full[i + 1])
        k1v, k1g, k1h = f(v, g, *full)
        k2v, k2g, k2h = f(v + 0.5 * dt * k1v, g + 0.5 * dt * k1g, *half)
        k3v, k3g, k3h = f(v + 0.5 * dt * k2v, g + 0.5 * dt * k2g, *half)
        k4v, k4g, k4h = f(v + dt * k3v, g + dt * k3g, *nxt)
        v = v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        g = g + dt / 6.0 * (k1g + 2 * k2g + 2 * k3g + k4g)
        hh = hh + dt / 6.0 * (k1h + 2 * k2h + 2 * k3h + k4h)
        vs[i + 1], gs[i + 1], hs[i + 1] = v, g, hh
    x = np.stack([vs, gs, hs], axis=1)  # (n, 3, P)
    v = x[:, 0, :]
    qs = 0.5 * mp.rho[:, None] * v * v * s
    cd = cd0 + k * cl_all * cl_all
    th = thrust[:, None]
    al = mp.alpha[:, None]
    a_l = (qs * cl_all + th * np.sin(al + tilt)) / mp.mass[:, None]
    a_x = (th * np.cos(al + tilt) - qs * cd) / mp.mass[:, None]
    out = np.stack([v, x[:, 1, :], x[:, 2, :], a_l, a_x], axis=-1)  # (n, P, 5)
    return np.transpose(out, (1, 0, 2))


def _initial_guess(mps: Sequence[_Prepared], lift_model: bool) -> np.ndarray:
    """Equation-error start: CD on 1 and CL^2, then (lift_model) CL on its regressors."""
    w = np.concatenate([mp.weight for mp in mps]) > 0
    z = np.concatenate([mp.z for mp in mps])[w]
    cl = np.concatenate([mp.cl_meas for mp in mps])[w]
    cd = np.concatenate([mp.cd_meas for mp in mps])[w]
    c, *_ = np.linalg.lstsq(z, cl, rcond=None)
    pd, *_ = np.linalg.lstsq(np.column_stack([np.ones_like(cl), cl**2]), cd, rcond=None)
    return np.concatenate([pd, c]) if lift_model else pd


@dataclass
class _FitState:
    theta: np.ndarray
    r_diag: np.ndarray
    cost: float
    info: np.ndarray
    residuals: list[np.ndarray]
    sens: list[np.ndarray]
    iterations: int
    converged: bool


def _evaluate(
    mps: Sequence[_Prepared],
    theta: np.ndarray,
    n_aero: int,
    *,
    s: float,
    tilt: float,
    scale: float,
    out_idx: np.ndarray,
    with_sens: bool,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Residuals (n, ny) per maneuver and, with_sens, sensitivities (n, ny, n_theta)."""
    res, sens = [], []
    aero = theta[:n_aero]
    n_theta = theta.size
    for j, mp in enumerate(mps):
        ic = slice(n_aero + 3 * j, n_aero + 3 * j + 3)
        x0 = theta[ic]
        if with_sens:
            steps = np.concatenate([1e-6 * np.maximum(np.abs(aero), 1e-3), _IC_STEP])
            p = 1 + n_aero + 3
            aero_sets = np.tile(aero, (p, 1))
            x0_sets = np.tile(x0, (p, 1))
            for i in range(n_aero):
                aero_sets[1 + i, i] += steps[i]
            for i in range(3):
                x0_sets[1 + n_aero + i, i] += steps[n_aero + i]
            y = _simulate(mp, aero_sets, x0_sets, s=s, tilt=tilt, scale=scale)[..., out_idx]
            d = (y[1:] - y[0]) / steps[:, None, None]  # (n_aero + 3, n, ny)
            sj = np.zeros((mp.time.size, out_idx.size, n_theta))
            sj[:, :, :n_aero] = np.transpose(d[:n_aero], (1, 2, 0))
            sj[:, :, ic] = np.transpose(d[n_aero:], (1, 2, 0))
            sens.append(sj)
            y0 = y[0]
        else:
            y0 = _simulate(mp, aero[None], x0[None], s=s, tilt=tilt, scale=scale)[0][:, out_idx]
        res.append(mp.y[:, out_idx] - y0)
    return res, sens


def _cost(res: Sequence[np.ndarray], mps: Sequence[_Prepared], r_diag: np.ndarray) -> float:
    return 0.5 * sum(
        float(np.sum(mp.weight[:, None] * v**2 / r_diag)) for v, mp in zip(res, mps, strict=True)
    )


def _r_estimate(res: Sequence[np.ndarray], mps: Sequence[_Prepared]) -> np.ndarray:
    num = sum(np.sum(mp.weight[:, None] * v**2, axis=0) for v, mp in zip(res, mps, strict=True))
    den = sum(float(np.sum(mp.weight)) for mp in mps)
    return np.maximum(num / den, 1e-20)


def _output_error(
    mps: Sequence[_Prepared],
    theta0: np.ndarray,
    n_aero: int,
    *,
    s: float,
    tilt: float,
    scale: float,
    out_idx: np.ndarray,
    max_iter: int,
    tol: float,
    free: np.ndarray,
    r_fixed: np.ndarray | None = None,
) -> _FitState:
    """Levenberg-Marquardt output-error iterations on the ``free`` parameters; R re-estimated
    unless r_fixed."""
    kw = dict(s=s, tilt=tilt, scale=scale, out_idx=out_idx)
    theta = theta0.copy()
    res, sens = _evaluate(mps, theta, n_aero, with_sens=True, **kw)
    r_diag = r_fixed if r_fixed is not None else _r_estimate(res, mps)
    lam = 1e-3
    converged = False
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007
        cost = _cost(res, mps, r_diag)
        info = np.zeros((theta.size, theta.size))
        grad = np.zeros(theta.size)
        for v, sj, mp in zip(res, sens, mps, strict=True):
            ws = sj * (mp.weight[:, None, None] / r_diag[None, :, None])
            info += np.einsum("nyi,nyj->ij", ws, sj)
            grad += np.einsum("nyi,ny->i", ws, v)
        info, grad = _restrict(info, free), np.where(free, grad, 0.0)
        accepted = False
        for _ in range(12):
            damp = info + lam * np.diag(np.diag(info))
            try:
                step = np.linalg.solve(damp, grad)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            trial = theta + step
            res_t, _ = _evaluate(mps, trial, n_aero, with_sens=False, **kw)
            cost_t = _cost(res_t, mps, r_diag)
            if np.isfinite(cost_t) and cost_t <= cost:
                accepted = True
                break
            lam *= 10
        if not accepted:
            converged = True  # no descent direction left at this R
            break
        theta = trial
        lam = max(lam / 10, 1e-8)
        res, sens = _evaluate(mps, theta, n_aero, with_sens=True, **kw)
        r_new = r_fixed if r_fixed is not None else _r_estimate(res, mps)
        rel = (cost - cost_t) / max(cost, 1e-300)
        r_change = float(np.max(np.abs(r_new / r_diag - 1.0)))
        r_diag = r_new
        if rel < tol and r_change < 1e-3:
            converged = True
            break
    info = np.zeros((theta.size, theta.size))
    for sj, mp in zip(sens, mps, strict=True):
        ws = sj * (mp.weight[:, None, None] / r_diag[None, :, None])
        info += np.einsum("nyi,nyj->ij", ws, sj)
    info = _restrict(info, free)
    return _FitState(
        theta=theta, r_diag=r_diag, cost=_cost(res, mps, r_diag), info=info, residuals=res,
        sens=sens, iterations=it, converged=converged,
    )  # fmt: skip


def _restrict(info: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Information matrix with fixed parameters decoupled (unit diagonal, zero coupling)."""
    out = np.where(np.outer(free, free), info, 0.0)
    out[~free, ~free] = 1.0
    return out


def _speed_forcing(mp: _Prepared, cd0: float, k: float, *, s: float, tilt: float) -> np.ndarray:
    """V' [m/s^2] evaluated from the measured inputs and speed (decoupled model)."""
    cl = (mp.mass * mp.a_l - mp.thrust * np.sin(mp.alpha + tilt)) / (mp.qbar * s)
    drag = mp.qbar * s * (cd0 + k * cl * cl)
    return (mp.thrust * np.cos(mp.alpha + tilt) - drag) / mp.mass - G0 * np.sin(mp.gamma_in)


def _corrected_cov(
    fs: _FitState,
    mps: Sequence[_Prepared],
    free: np.ndarray,
    out_idx: np.ndarray,
    *,
    s: float,
    tilt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """M^-1 B M^-1 with B from each output's residual autocorrelation (cross-output lags
    neglected; Klein & Morelli 2006, section 6.8; Morelli & Klein 1997), plus, with gamma
    measured, the random walk that white noise on the inputs of the speed equation drives
    into V: Cov(e_i, e_j) = sigma_f^2 dt^2 min(i, j), with sigma_f^2 the white-noise variance
    of the input-driven acceleration V'_inputs, estimated robustly from its second
    differences (var = 6 sigma^2 for white noise; a smooth signal contributes ~ nothing)."""
    m_inv = np.linalg.inv(fs.info)
    b = np.zeros_like(fs.info)
    iv = int(np.flatnonzero(out_idx == 0)[0]) if np.any(out_idx == 0) else None
    for v, sj, mp in zip(fs.residuals, fs.sens, mps, strict=True):
        w = mp.weight
        for a in range(v.shape[1]):
            u = sj[:, a, :] * (w / fs.r_diag[a])[:, None]
            b += colored_sandwich(u, v[:, a] * w)
        if mp.gamma_in is not None and iv is not None:
            forcing = _speed_forcing(mp, fs.theta[0], fs.theta[1], s=s, tilt=tilt)
            d2 = np.diff(forcing, n=2)  # white noise: var(d2) = 6 sigma^2; smooth signal ~ 0
            var_f = (1.4826 * float(np.median(np.abs(d2 - np.median(d2))))) ** 2 / 6.0
            dt = float(np.median(np.diff(mp.time)))
            u = sj[:, iv, :] * (w / fs.r_diag[iv])[:, None]
            tail = np.cumsum(u[::-1], axis=0)[::-1]  # U_k = sum_{i >= k} u_i
            b += var_f * dt * dt * (tail.T @ tail)
    b = np.where(np.outer(free, free), b, 0.0)
    cov = m_inv @ b @ m_inv
    m_inv = np.where(np.outer(free, free), m_inv, 0.0)
    dc, dm = np.diag(cov)[free], np.diag(m_inv)[free]
    if np.any(dc < dm):
        cov = cov * max(1.0, float(np.max(dm / np.maximum(dc, 1e-300))))
    return cov, m_inv


def _tic(y: np.ndarray, yhat: np.ndarray) -> float:
    num = math.sqrt(float(np.mean((y - yhat) ** 2)))
    den = math.sqrt(float(np.mean(y**2))) + math.sqrt(float(np.mean(yhat**2)))
    return num / den if den > 0 else float("nan")


def model_polar(
    maneuvers: Sequence[PolarManeuver],
    *,
    s: float,
    aspect_ratio: float,
    tilt: float = 0.0,
    thrust_uncertainty: float = 0.0,
    criteria: FilterCriteria | None = None,
    bands: float | Sequence[tuple[float, float]] | None = None,
    lift: str = "measured",
    gamma: str | None = None,
    cl_regressors: Sequence[str] = (),
    outputs: Sequence[str] | None = None,
    max_rate: float = 10.0,
    max_iter: int = 30,
    tol: float = 1e-7,
) -> ModelPolarResult:
    """Drag polar per Mach band by output error on the point-mass equations (see module doc).

    s: wing area [m^2]; aspect_ratio: b^2/S; tilt [rad]; thrust_uncertainty: 1-sigma fraction,
    propagated by refitting with thrust x (1 +/- sigma); bands: None (one band), a width, or
    (lo, hi) pairs - each maneuver goes to the band of its mean Mach; cl_regressors: extra
    ``PolarManeuver`` channels in the CL model besides 1 and alpha (e.g. ``"q"``);
    lift: ``"measured"`` - CL in the equations is the measured one (from the lift-direction
    specific force, low noise) and only CD0, k and initial states are estimated, default
    outputs V and aX; or ``"model"`` - CL = CL0 + CLa alpha (+ cl_regressors) is estimated
    too, default outputs V, gamma, h, aL, aX (alpha noise then drives the integrated states);
    gamma: ``"measured"`` (default with measured lift) - the flight-path angle from attitudes
    is an input and only V (and h) are integrated (equation decoupling: lift and attitude
    noise do not drive the speed equation); ``"state"`` (default with lift="model") -
    gamma is integrated from the lift equation;
    outputs: subset of ``OUTPUTS``, must include V; max_rate: maneuvers are block-averaged
    down to at most this sample rate [Hz]. Raises PolarError like ``direct_polar``.
    """
    criteria = criteria or FilterCriteria()
    if not maneuvers:
        raise PolarError("no maneuvers given")
    if lift not in ("measured", "model"):
        raise PolarError(f"lift must be 'measured' or 'model', not {lift!r}")
    lift_model = lift == "model"
    if outputs is None:
        outputs = OUTPUTS if lift_model else ("V", "aX")
    outputs = tuple(outputs)
    unknown = set(outputs) - set(OUTPUTS)
    if unknown:
        raise PolarError(f"unknown outputs {sorted(unknown)}; choose from {OUTPUTS}")
    if "V" not in outputs:
        raise PolarError("outputs must include 'V' (initial states are otherwise not identifiable)")
    if gamma is None:
        gamma = "state" if lift_model else "measured"
    if gamma not in ("measured", "state"):
        raise PolarError(f"gamma must be 'measured' or 'state', not {gamma!r}")
    decouple = gamma == "measured"
    if decouple and "gamma" in outputs:
        raise PolarError("output 'gamma' is an input when gamma='measured'; drop it")
    if not lift_model and "aL" in outputs:
        raise PolarError(
            "output 'aL' is an input when lift='measured'; drop it or use lift='model'"
        )
    out_idx = np.array([OUTPUTS.index(o) for o in outputs])
    prepared = [
        _prepare(
            m,
            s=s,
            tilt=tilt,
            extra=cl_regressors,
            criteria=criteria,
            max_rate=max_rate,
            decouple=decouple,
        )
        for m in maneuvers
    ]
    means = np.array([float(np.mean(mp.mach)) for mp in prepared])
    cl_names = ("CL0", "CLa", *(f"CL_{n}" for n in cl_regressors)) if lift_model else ()
    fits: list[PolarFit] = []
    skipped: list[str] = []
    for lo, hi in mach_bands(means, bands):
        mps = [mp for mp, mm in zip(prepared, means, strict=True) if lo <= mm < hi]
        if not mps:
            continue
        names = tuple(mp.name for mp in mps)
        if bands is None:  # one band: report the Mach range actually flown
            lo = float(min(np.min(mp.mach) for mp in mps))
            hi = float(np.nextafter(max(np.max(mp.mach) for mp in mps), np.inf))
        where = band_label(lo, hi, names)
        n_ok = int(sum(np.sum(mp.weight) for mp in mps))
        # Thresholds count samples at the original rate (criteria refer to recorded samples).
        n_raw = sum(m.n for m in maneuvers if m.name in names)
        n_all = sum(mp.time.size for mp in mps)
        n_ok_raw = int(round(n_ok * n_raw / max(n_all, 1)))
        if n_ok_raw < criteria.min_samples or n_ok <= 2 + len(cl_names) + 3 * len(mps):
            skipped.append(
                f"too few usable samples: {n_ok_raw} (need at least {criteria.min_samples}) in "
                f"{where}"
            )
            continue
        cl_used = np.concatenate([mp.cl_meas[mp.weight > 0] for mp in mps])
        narrow = narrow_cl_range(cl_used, criteria, where)
        if narrow is not None:
            skipped.append(narrow)
            continue
        aero0 = _initial_guess(mps, lift_model)
        ics = np.concatenate([mp.y[0, :3] for mp in mps])
        theta0 = np.concatenate([aero0, ics])
        n_aero = aero0.size
        # h0 only matters through the h output (density is measured).
        ic_free = np.array([True, not decouple, "h" in outputs])
        free = np.concatenate([np.ones(n_aero, dtype=bool), np.tile(ic_free, len(mps))])
        kw = dict(s=s, tilt=tilt, out_idx=out_idx, max_iter=max_iter, tol=tol, free=free)
        fs = _output_error(mps, theta0, n_aero, scale=1.0, **kw)
        if not np.all(np.isfinite(fs.theta)):
            skipped.append(f"output error diverged in {where}")
            continue
        try:
            cov, m_inv = _corrected_cov(fs, mps, free, out_idx, s=s, tilt=tilt)
            crb = np.sqrt(np.diag(m_inv))
        except np.linalg.LinAlgError:
            skipped.append(f"information matrix singular (parameters not identifiable) in {where}")
            continue
        se = np.sqrt(np.diag(cov))
        cd0, k = float(fs.theta[0]), float(fs.theta[1])
        fig = derived_figures(cd0, k, cov[:2, :2], aspect_ratio)
        spread = {"thrust_dcd0": 0.0, "thrust_dk": 0.0, "thrust_de": 0.0}
        if thrust_uncertainty > 0:
            plus, minus = (
                _output_error(mps, fs.theta, n_aero, scale=sc, **kw).theta
                for sc in (1 + thrust_uncertainty, 1 - thrust_uncertainty)
            )
            spread = thrust_spread(plus, minus, cov[:2, :2], aspect_ratio)
        # Fit statistics per output, usable samples only.
        y_all = np.concatenate([mp.y[:, out_idx][mp.weight > 0] for mp in mps])
        v_all = np.concatenate([v[mp.weight > 0] for v, mp in zip(fs.residuals, mps, strict=True)])
        rms = tuple(float(np.sqrt(np.mean(v_all[:, j] ** 2))) for j in range(out_idx.size))
        tic = tuple(_tic(y_all[:, j], y_all[:, j] - v_all[:, j]) for j in range(out_idx.size))
        ic_names = tuple(f"{mp.name}:{x}" for mp in mps for x in ("V0", "gamma0", "h0"))
        detail = ModelFitDetail(
            parameter_names=("CD0", "k", *cl_names, *ic_names),
            values=tuple(float(x) for x in fs.theta),
            crb=tuple(float(x) for x in crb),
            crb_corrected=tuple(float(x) for x in se),
            outputs=tuple(outputs),
            residual_rms=rms,
            tic=tic,
            iterations=fs.iterations,
            converged=fs.converged,
            cost=fs.cost,
            maneuvers=names,
        )
        used_mach = np.concatenate([mp.mach[mp.weight > 0] for mp in mps])
        fits.append(
            PolarFit(
                method="model",
                mach_lo=lo,
                mach_hi=hi,
                mach_mean=float(np.mean(used_mach)),
                n_samples=n_ok,
                cl_min=float(cl_used.min()),
                cl_max=float(cl_used.max()),
                cd0=cd0,
                cd0_se=float(se[0]),
                k=k,
                k_se=float(se[1]),
                cov_cd0_k=float(cov[0, 1]),
                **fig,
                rms=float("nan"),
                se_white_ratio=float(se[0] / crb[0]),
                thrust_uncertainty=float(thrust_uncertainty),
                **spread,
                maneuvers=names,
                model=detail,
            )
        )
    if not fits:
        raise PolarError(skipped[0] if skipped else "no Mach band with usable maneuvers")
    return ModelPolarResult(bands=tuple(fits), skipped=tuple(skipped))
