"""Apply estimated sensor corrections to measured channels (new arrays; inputs untouched)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .config import SensorGeometry
from .kinematics import vane_angles
from .parameters import PARAMETERS
from .result import CompatibilityResult

__all__ = ["apply_corrections", "flow_angles_from_vanes", "probe_to_cg", "smoothed_derivative"]


def _savgol_derivative(y: np.ndarray, n: int, dt: float) -> np.ndarray:
    """First derivative along axis 0 by a local quadratic least-squares fit over n (odd)
    samples; the first and last n // 2 samples from the quadratic fitted to the first and last
    n samples (what ``scipy.signal.savgol_filter(y, n, 2, deriv=1, mode="interp")`` does)."""
    m = n // 2
    x = np.arange(n, dtype=float) - m  # centred: better conditioned
    vander = np.vander(x, 3, increasing=True)  # (n, 3): 1, x, x^2
    fit = np.linalg.pinv(vander)  # (3, n) polynomial coefficients from n samples
    # Derivative at each window position x: a1 + 2 a2 x (per sample step; divided by dt).
    deriv = (fit[1][None, :] + 2.0 * x[:, None] * fit[2][None, :]) / dt  # (n, n)
    out = np.empty_like(y, dtype=float)
    win = np.lib.stride_tricks.sliding_window_view(y, n, axis=0)  # (N-n+1, ..., n)
    out[m : len(y) - m] = np.einsum("...k,k->...", win, deriv[m])
    out[:m] = np.einsum("jk,k...->j...", deriv[:m], y[:n])
    out[len(y) - m :] = np.einsum("jk,k...->j...", deriv[n - m :], y[len(y) - n :])
    return out


def smoothed_derivative(t: np.ndarray, y: np.ndarray, window_s: float = 0.2) -> np.ndarray:
    """Time derivative of y (along axis 0) by a local quadratic (Savitzky-Golay) fit over about
    ``window_s`` seconds; sample spacing taken as the mean spacing of ``t``."""
    t = np.asarray(t, float)
    dt = float(np.mean(np.diff(t)))
    n = int(round(window_s / dt)) | 1
    n = max(n, 5)
    if len(t) < n:
        return np.gradient(y, t, axis=0)
    return _savgol_derivative(np.asarray(y, float), n, dt)


def _value(values: Mapping[str, float], name: str) -> float:
    return float(values.get(name, PARAMETERS[name].nominal))


def _vanes_to_cg(
    alpha_v: np.ndarray | None,
    beta_v: np.ndarray | None,
    alpha_cg: np.ndarray | None,
    beta_cg: np.ndarray | None,
    vt: np.ndarray,
    rates: Mapping[str, np.ndarray],
    geometry: SensorGeometry,
) -> tuple[np.ndarray, np.ndarray]:
    """Flow angles at the CG from vane readings, inverting ``vane_angles`` by fixed-point
    iteration (the first-order correction, then exact refinements)."""
    p, q, r = rates["p"], rates["q"], rates["r"]
    xa, ya, _ = geometry.alpha_vane
    xb, _, zb = geometry.beta_vane
    a = alpha_v - (p * ya - q * xa) / vt if alpha_v is not None else alpha_cg
    b = beta_v - (r * xb - p * zb) / vt if beta_v is not None else beta_cg
    a = np.zeros_like(vt) if a is None else a
    b = np.zeros_like(vt) if b is None else b
    for _ in range(4):
        u, v, w = vt * np.cos(a) * np.cos(b), vt * np.sin(b), vt * np.sin(a) * np.cos(b)
        if alpha_v is not None:
            a = a + (alpha_v - vane_angles(u, v, w, p, q, r, geometry.alpha_vane)[0])
        if beta_v is not None:
            b = b + (beta_v - vane_angles(u, v, w, p, q, r, geometry.beta_vane)[1])
    return a, b


def flow_angles_from_vanes(
    vtas: np.ndarray,
    rates: Mapping[str, np.ndarray],
    values: Mapping[str, float],
    geometry: SensorGeometry,
    *,
    alpha_vane: np.ndarray | None = None,
    beta_vane: np.ndarray | None = None,
    min_airspeed: float = 10.0,
) -> dict[str, np.ndarray]:
    """Angle of attack and sideslip [rad] at the CG from raw vane readings [rad]: each vane's
    bias and scale factor removed first (``values``: ``alpha_bias alpha_scale beta_bias
    beta_scale``, missing ones nominal), then moved to the CG with the corrected airspeed
    ``vtas`` [m/s] and body rates ``rates`` (p, q, r [rad/s]) by inverting the vane model
    (``kinematics.vane_angles``, the compatibility check's own). Removing the errors after the
    move, with the raw airspeed, leaves 1 - 1 / (scale * raw V / V) of the lever-arm term:
    7 % of p y / V on the demo light aircraft's wing-tip alpha vane (0.15 deg at 0.5 rad/s).
    Below ``min_airspeed`` [m/s] the corrected vane values pass unchanged (as
    ``ingest.derived.flow_angles_at_cg``)."""
    vt = np.asarray(vtas, float)

    def fix(ch: str, m: np.ndarray | None) -> np.ndarray | None:
        if m is None:
            return None
        return (np.asarray(m, float) - _value(values, f"{ch}_bias")) / _value(values, f"{ch}_scale")

    a, b = fix("alpha", alpha_vane), fix("beta", beta_vane)
    if a is None and b is None:
        return {}
    slow = ~(vt >= min_airspeed)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha, beta = _vanes_to_cg(a, b, None, None, np.where(slow, np.nan, vt), rates, geometry)
    return {k: np.where(slow, m, v) for k, v, m in (("alpha", alpha, a), ("beta", beta, b))
            if m is not None}  # fmt: skip


def probe_to_cg(
    vp: np.ndarray,
    channels: Mapping[str, np.ndarray],
    values: Mapping[str, float],
    rates: Mapping[str, np.ndarray],
    geometry: SensorGeometry,
) -> np.ndarray:
    """Airspeed at the CG from the probe's |V + omega x r|, along the flow direction given by
    the (bias-corrected) flow-angle readings (zero when absent)."""

    def angle(ch: str) -> np.ndarray | float:
        for src in (f"{ch}_vane", ch):
            if src in channels:
                m = np.asarray(channels[src], float)
                return (m - _value(values, f"{ch}_bias")) / _value(values, f"{ch}_scale")
        return 0.0

    a, b = angle("alpha"), angle("beta")
    e = (np.cos(a) * np.cos(b), np.sin(b) + 0.0 * vp, np.sin(a) * np.cos(b))
    x, y, z = geometry.pitot
    p, q, r = rates["p"], rates["q"], rates["r"]
    lever = (q * z - r * y, r * x - p * z, p * y - q * x)
    el = sum(ei * li for ei, li in zip(e, lever, strict=True))
    ll = sum(li**2 for li in lever)
    return -el + np.sqrt(np.clip(el**2 - ll + vp**2, 0.0, None))


def apply_corrections(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    corrections: CompatibilityResult | Mapping[str, float],
    *,
    geometry: SensorGeometry | None = None,
    omegadot_window_s: float = 0.2,
) -> dict[str, np.ndarray]:
    """Measured channels with the estimated sensor errors removed, as new arrays.

    ``corrections``: a ``CompatibilityResult`` (its sensor parameters and geometry) or a
    mapping of parameter values (missing ones nominal). Returns the canonical names present
    among ``ax ay az`` (specific force moved to the CG), ``p q r``, ``alpha`` and ``beta``
    (from ``alpha_vane``/``beta_vane`` moved to the CG by inverting the vane model, or from
    ``alpha``/``beta``), ``vtas``, ``qc`` (impact pressure),
    ``phi theta psi`` and ``h``; SI units. true = (measured - bias) / scale; airspeed moved
    from the probe to the CG when ``geometry.pitot`` is set.
    """
    if isinstance(corrections, CompatibilityResult):
        values = corrections.sensor_values()
        geometry = geometry or corrections.geometry
    else:
        values = dict(corrections)
    geometry = geometry or SensorGeometry()
    out: dict[str, np.ndarray] = {}

    def fix(ch: str, source: str | None = None) -> np.ndarray:
        m = np.asarray(channels[source or ch], float)
        return (m - _value(values, f"{ch}_bias")) / _value(values, f"{ch}_scale")

    rates = {ch: fix(ch) for ch in ("p", "q", "r") if ch in channels}
    out.update(rates)
    if all(ch in channels for ch in ("ax", "ay", "az")):
        f = np.column_stack([fix(ch) for ch in ("ax", "ay", "az")])
        r_acc = np.asarray(geometry.accelerometer, float)
        if np.any(r_acc != 0.0) and len(rates) == 3:
            w = np.column_stack([rates["p"], rates["q"], rates["r"]])
            wdot = smoothed_derivative(t, w, omegadot_window_s)
            f = f - np.cross(wdot, r_acc) - np.cross(w, np.cross(w, r_acc))
        out.update(ax=f[:, 0], ay=f[:, 1], az=f[:, 2])
    if "vtas" in channels:
        out["vtas"] = fix("vtas")
        if any(geometry.pitot) and len(rates) == 3:
            out["vtas"] = probe_to_cg(out["vtas"], channels, values, rates, geometry)
    if "qc" in channels:
        out["qc"] = fix("qc")
    vt = out.get("vtas")
    have_rates = len(rates) == 3 and vt is not None
    alpha = fix("alpha", "alpha_vane") if "alpha_vane" in channels else None
    beta = fix("beta", "beta_vane") if "beta_vane" in channels else None
    if have_rates and (alpha is not None or beta is not None):
        alpha_cg, beta_cg = _vanes_to_cg(
            alpha,
            beta,
            fix("alpha") if alpha is None and "alpha" in channels else None,
            fix("beta") if beta is None and "beta" in channels else None,
            vt,
            rates,
            geometry,
        )
        if alpha is not None:
            out["alpha"] = alpha_cg
        if beta is not None:
            out["beta"] = beta_cg
    else:
        if alpha is not None:
            out["alpha"] = alpha
        if beta is not None:
            out["beta"] = beta
    if "alpha" not in out and "alpha" in channels:
        out["alpha"] = fix("alpha")
    if "beta" not in out and "beta" in channels:
        out["beta"] = fix("beta")
    for ch in ("phi", "theta"):
        if ch in channels:
            out[ch] = np.asarray(channels[ch], float) - _value(values, f"{ch}_bias")
    if "psi" in channels:
        out["psi"] = np.asarray(channels["psi"], float) - _value(values, "psi_bias")
    if "h" in channels:
        out["h"] = np.asarray(channels["h"], float) - _value(values, "h_bias")
    return out
