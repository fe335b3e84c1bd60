"""Kinematic model of the flight-path reconstruction, batched over parameter sets.

The state equations are those of docs/domain.md section 4 (u v w, phi theta psi, h, flat
non-rotating earth, constant gravity), integrated in an equivalent form that vectorises well:

* attitude: the body-to-NED quaternion is propagated by exact rotation increments, with the
  rotation vector of a linearly varying rate over each sample interval,
  ``phi_k = (w_k + w_k+1) dt / 2 + dt^2 / 12 (w_k x w_k+1)`` (Bortz' coning term), and the
  increments are chained by a parallel prefix product; Euler angles (3-2-1) come out of the
  direction cosine matrix, so there is no singularity at theta = 90 deg;
* velocity: the inertial velocity in NED axes is the trapezoidal integral of the rotated
  specific force plus gravity, which is the same as integrating u' v' w' in body axes;
* altitude: ``h' = -vd`` (trapezoidal).

With every parameter a ``(B,)`` array, one call evaluates B parameter sets at once (the
nominal set and its finite-difference perturbations). Units SI throughout.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ftdb.atmosphere import impact_pressure, speed_of_sound

from .config import SensorGeometry

__all__ = [
    "OUTPUT_CHANNELS",
    "SegmentData",
    "probe_speed",
    "euler_to_quaternion",
    "impact",
    "impact_slope",
    "input_noise_gradients",
    "simulate",
    "simulate_tangent",
    "vane_angles",
    "wrap_angle",
]

OUTPUT_CHANNELS: tuple[str, ...] = (
    "alpha",
    "beta",
    "vtas",
    "phi",
    "theta",
    "psi",
    "h",
    "vn",
    "ve",
    "vd",
    "qc",
)


@dataclass(frozen=True)
class SegmentData:
    """Measured data of one time window.

    ``accel`` (N, 3) measured specific force [m/s^2] and ``rates`` (N, 3) measured body rates
    [rad/s]; ``rates_dot`` (N, 3) their smoothed time derivative [rad/s^2] (all three may be
    (B, N, 3): one input history per parameter set); ``outputs``
    measured output channels (NaN = no sample); ``alpha_at_vane``/``beta_at_vane`` say whether
    the flow angles are vane readings (lever-arm corrected) or already at the CG.
    """

    t: np.ndarray
    accel: np.ndarray
    rates: np.ndarray
    rates_dot: np.ndarray
    outputs: Mapping[str, np.ndarray]
    alpha_at_vane: bool = True
    beta_at_vane: bool = True
    air: Mapping[str, np.ndarray] | None = None


def impact(v: np.ndarray, ps: np.ndarray, sat: np.ndarray) -> np.ndarray:
    """Impact pressure qc [Pa] of airspeed v [m/s] at static pressure ps [Pa] and static
    temperature sat [K] (compressible: ``ftdb.atmosphere.impact_pressure`` of M = v / a)."""
    return impact_pressure(np.asarray(v, float) / speed_of_sound(sat), ps)


def impact_slope(v: np.ndarray, ps: np.ndarray, sat: np.ndarray) -> np.ndarray:
    """d qc / d v [Pa s/m] of ``impact`` (central difference in Mach, step 1e-6)."""
    a = speed_of_sound(sat)
    m = np.asarray(v, float) / a
    h = 1e-6
    return (impact_pressure(m + h, ps) - impact_pressure(m - h, ps)) / (2.0 * h * a)


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] to [-pi, pi)."""
    return (x + np.pi) % (2.0 * np.pi) - np.pi


def euler_to_quaternion(
    phi: np.ndarray, theta: np.ndarray, psi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Body-to-NED quaternion (w, x, y, z) of Euler 3-2-1 angles [rad]."""
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(theta / 2), np.sin(theta / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    return (
        cp * ct * cf + sp * st * sf,
        cp * ct * sf - sp * st * cf,
        cp * st * cf + sp * ct * sf,
        sp * ct * cf - cp * st * sf,
    )


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternion arrays stacked on axis 0 (shape (4, ...))."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        )
    )


def _prefix_product(dq: np.ndarray) -> np.ndarray:
    """Inclusive prefix product along the last axis: out[..., k] = dq[..., 0] ... dq[..., k].

    For a few histories a Hillis-Steele scan (log2 N vectorised passes); for many a blocked
    scan: sequential products inside blocks of about sqrt(N) samples (vectorised over blocks
    and histories), then over the block totals, then one pass combining the two.
    """
    n = dq.shape[-1]
    if int(np.prod(dq.shape[1:-1])) < 4:
        out = dq
        k = 1
        while k < n:
            nxt = np.empty_like(out)
            nxt[..., :k] = out[..., :k]
            nxt[..., k:] = _qmul(out[..., :-k], out[..., k:])
            out = nxt
            k *= 2
        return out
    if n <= 2:
        out = dq.copy()
        if n == 2:
            out[..., 1] = _qmul(dq[..., 0], dq[..., 1])
        return out
    bs = int(np.ceil(np.sqrt(n)))
    nb = -(-n // bs)
    pad = nb * bs - n
    lead = dq.shape[1:-1]
    ident = np.zeros((4, *lead, pad))
    ident[0] = 1.0
    blk = np.concatenate((dq, ident), axis=-1).reshape(4, *lead, nb, bs)
    for j in range(1, bs):
        blk[..., j] = _qmul(blk[..., j - 1], blk[..., j])
    tot = blk[..., -1].copy()  # (4, ..., nb)
    for i in range(1, nb):
        tot[..., i] = _qmul(tot[..., i - 1], tot[..., i])
    blk[..., 1:, :] = _qmul(tot[..., :-1, None], blk[..., 1:, :])
    return blk.reshape(4, *lead, nb * bs)[..., :n]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (length 3), with broadcasting."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def _rotation_vectors(t: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotation vector of each sample interval (U, N-1, 3) from rates w (U, N, 3) [rad/s]:
    the interval integral of the rate plus Bortz' coning term dt^2/12 w_k x w_k+1."""
    dt = np.diff(t)[None, :, None]
    return _interval_integrals(w, t, axis=1) + (dt**2 / 12.0) * _cross(w[:, :-1], w[:, 1:])


def _attitude(
    t: np.ndarray, w: np.ndarray, phi0: np.ndarray, theta0: np.ndarray, psi0: np.ndarray
) -> np.ndarray:
    """Direction cosines body-to-NED, shape (3, 3, U, N), from rates w (U, N, 3) [rad/s]."""
    rv = _rotation_vectors(t, w)
    ang = np.sqrt(np.sum(rv**2, axis=-1))
    half = 0.5 * np.sinc(ang / (2.0 * np.pi))  # sin(ang/2)/ang, finite at 0
    dq = np.stack((np.cos(ang / 2), half * rv[..., 0], half * rv[..., 1], half * rv[..., 2]))
    q0 = np.stack(euler_to_quaternion(phi0, theta0, psi0))[:, :, None]  # (4, U, 1)
    q = np.concatenate((q0, _qmul(np.broadcast_to(q0, dq.shape), _prefix_product(dq))), axis=-1)
    q = q / np.sqrt(np.sum(q**2, axis=0))
    qw, qx, qy, qz = q
    return np.array(
        [
            [1 - 2 * (qy**2 + qz**2), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx**2 + qz**2), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx**2 + qy**2)],
        ]
    )


def vane_angles(
    u: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    position: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Flow angles [rad] (alpha, beta) at a vane at ``position`` [m] from the CG: those of the
    local air velocity V + omega x r_v. To first order (Klein & Morelli 2006, ch. 10)
    alpha_v = alpha - q x_v / V + p y_v / V and beta_v = beta + r x_v / V - p z_v / V."""
    x, y, z = position
    uv, vv, wv = u + q * z - r * y, v + r * x - p * z, w + p * y - q * x
    alpha_v = np.arctan2(wv, uv)
    beta_v = np.arcsin(np.clip(vv / np.sqrt(uv**2 + vv**2 + wv**2), -1.0, 1.0))
    return alpha_v, beta_v


def probe_speed(
    u: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    position: tuple[float, float, float],
) -> np.ndarray:
    """Airspeed [m/s] seen by a probe at ``position`` [m] from the CG: |V + omega x r|."""
    x, y, z = position
    return np.sqrt((u + q * z - r * y) ** 2 + (v + r * x - p * z) ** 2 + (w + p * y - q * x) ** 2)


def _interval_integrals(y: np.ndarray, t: np.ndarray, axis: int = -1) -> np.ndarray:
    """Integrals of y over each sample interval [t_k, t_k+1] along ``axis`` (N-1 of them).

    Uniform sampling: the cubic through four neighbouring samples, (-y_k-1 + 13 y_k +
    13 y_k+1 - y_k+2) dt / 24, one-sided at the ends (fourth order); otherwise trapezoids.
    """
    y = np.moveaxis(y, axis, -1)
    d = np.diff(t)
    n = y.shape[-1]
    if n < 4 or np.max(np.abs(d - d.mean())) > 1e-6 * d.mean():
        out = 0.5 * (y[..., 1:] + y[..., :-1]) * d
    else:
        h = d.mean() / 24.0
        out = np.empty((*y.shape[:-1], n - 1))
        out[..., 1:-1] = h * (13.0 * (y[..., 1:-2] + y[..., 2:-1]) - y[..., :-3] - y[..., 3:])
        out[..., 0] = h * (9.0 * y[..., 0] + 19.0 * y[..., 1] - 5.0 * y[..., 2] + y[..., 3])
        out[..., -1] = h * (9.0 * y[..., -1] + 19.0 * y[..., -2] - 5.0 * y[..., -3] + y[..., -4])
    return np.moveaxis(out, -1, axis)


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cumulative integral along the last axis, starting at 0 (``_interval_integrals``)."""
    inc = _interval_integrals(y, t)
    out = np.zeros_like(y)
    np.cumsum(inc, axis=-1, out=out[..., 1:])
    return out


def _col(params: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    return np.asarray(params[name], dtype=float)[:, None]


def simulate(
    seg: SegmentData,
    params: Mapping[str, np.ndarray],
    *,
    geometry: SensorGeometry,
    gravity: float,
    full: bool = False,
    keep: dict[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Model outputs, each (B, N), as the sensors would read them, for B parameter sets.

    ``params`` maps every name of ``parameters.PARAMETERS`` to a (B,) array. With ``full``
    the reconstructed true signals at the CG are added under ``true_<name>`` (alpha, beta,
    vtas, phi, theta, psi, h, u, v, w, and the corrected inputs ax ay az p q r). ``keep``,
    when given, receives the intermediate signals (for ``simulate_tangent``).
    """
    t = seg.t
    bsz = len(np.asarray(params["p_bias"]))
    gb = np.stack([np.asarray(params[f"{c}_bias"], float) for c in "pqr"], axis=-1)
    gk = np.stack([np.asarray(params[f"{c}_scale"], float) for c in "pqr"], axis=-1)
    batched_inputs = seg.rates.ndim == 3  # one input history per parameter set
    rates = seg.rates if batched_inputs else seg.rates[None, :, :]
    accel = seg.accel if seg.accel.ndim == 3 else seg.accel[None, :, :]
    w = (rates - gb[:, None, :]) / gk[:, None, :]  # (B, N, 3)

    # Attitude depends on the gyro parameters and the initial attitude only: integrate it once
    # per distinct set of those and share it between the other perturbations.
    ones = np.ones(bsz)
    e0 = np.stack([np.asarray(params[n], float) * ones for n in ("phi0", "theta0", "psi0")], -1)
    att_key = np.column_stack((gb, gk, e0))
    if batched_inputs:
        first = inverse = np.arange(bsz)
    else:
        _, first, inverse = np.unique(att_key, axis=0, return_index=True, return_inverse=True)
        inverse = np.ravel(inverse)
    c_u = _attitude(t, w[first], e0[first, 0], e0[first, 1], e0[first, 2])
    c = c_u[:, :, inverse, :]  # (3, 3, B, N)

    # Specific force at the CG: remove the sensor errors, then the lever-arm terms.
    ab = np.stack([np.asarray(params[f"{c_}_bias"], float) for c_ in ("ax", "ay", "az")], -1)
    ak = np.stack([np.asarray(params[f"{c_}_scale"], float) for c_ in ("ax", "ay", "az")], -1)
    f = (accel - ab[:, None, :]) / ak[:, None, :]
    f_acc = f
    wdot = None
    r_acc = np.asarray(geometry.accelerometer, float)
    if np.any(r_acc != 0.0):
        wdot = (seg.rates_dot if seg.rates_dot.ndim == 3 else seg.rates_dot[None]) / gk[:, None, :]
        f = f - _cross(wdot, r_acc) - _cross(w, _cross(w, r_acc))
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    an = c[:, 0] * fx + c[:, 1] * fy + c[:, 2] * fz  # (3, B, N)
    an[2] += gravity

    wind = np.stack([np.asarray(params[f"wind_{a}"], float) * np.ones(bsz) for a in "ned"])
    u0 = np.stack([np.asarray(params[n], float) * np.ones(bsz) for n in ("u0", "v0", "w0")])
    c0 = c[:, :, :, 0]  # (3, 3, B)
    vn0 = np.einsum("ijb,jb->ib", c0, u0) + wind
    vel_n = vn0[:, :, None] + _cumtrapz(an, t)  # (3, B, N)
    h = _col(params, "h0") - _cumtrapz(vel_n[2], t)

    va_n = vel_n - wind[:, :, None]
    u = c[0, 0] * va_n[0] + c[1, 0] * va_n[1] + c[2, 0] * va_n[2]
    v = c[0, 1] * va_n[0] + c[1, 1] * va_n[1] + c[2, 1] * va_n[2]
    wz = c[0, 2] * va_n[0] + c[1, 2] * va_n[1] + c[2, 2] * va_n[2]
    vt = np.sqrt(u**2 + v**2 + wz**2)
    alpha = np.arctan2(wz, u)
    beta = np.arcsin(np.clip(v / vt, -1.0, 1.0))
    theta = -np.arcsin(np.clip(c[2, 0], -1.0, 1.0))
    phi = np.arctan2(c[2, 1], c[2, 2])
    psi = np.arctan2(c[1, 0], c[0, 0])

    p_, q_, r_ = w[..., 0], w[..., 1], w[..., 2]
    alpha_s = alpha
    if seg.alpha_at_vane:
        alpha_s = vane_angles(u, v, wz, p_, q_, r_, geometry.alpha_vane)[0]
    beta_s = beta
    if seg.beta_at_vane:
        beta_s = vane_angles(u, v, wz, p_, q_, r_, geometry.beta_vane)[1]

    out: dict[str, np.ndarray] = {}
    names = seg.outputs.keys()
    if "alpha" in names or full:
        out["alpha"] = _col(params, "alpha_scale") * alpha_s + _col(params, "alpha_bias")
    if "beta" in names or full:
        out["beta"] = _col(params, "beta_scale") * beta_s + _col(params, "beta_bias")
    vt_s = vt
    if any(geometry.pitot):
        vt_s = probe_speed(u, v, wz, p_, q_, r_, geometry.pitot)
    out["vtas"] = _col(params, "vtas_scale") * vt_s + _col(params, "vtas_bias")
    if "qc" in names and seg.air is not None:
        qc = impact(vt_s, seg.air["ps"], seg.air["sat"])
        out["qc"] = _col(params, "qc_scale") * qc + _col(params, "qc_bias")
    out["phi"] = phi + _col(params, "phi_bias")
    out["theta"] = theta + _col(params, "theta_bias")
    out["psi"] = wrap_angle(psi + _col(params, "psi_bias"))
    out["h"] = h + _col(params, "h_bias")
    if any(geometry.gps_antenna):
        lever = _cross(w, np.asarray(geometry.gps_antenna, float))  # (B, N, 3), body axes
        vel_n = vel_n + (
            c[:, 0] * lever[..., 0] + c[:, 1] * lever[..., 1] + c[:, 2] * lever[..., 2]
        )
    out["vn"], out["ve"], out["vd"] = vel_n[0], vel_n[1], vel_n[2]
    if keep is not None:
        keep.update(c=c, w=w, wdot=wdot, f_acc=f_acc, an=an, va_n=va_n, u=u, v=v, wz=wz, vt=vt)
        keep.update(gk=gk, ak=ak, alpha_s=alpha_s, beta_s=beta_s)
    if full:
        true = {
            "alpha": alpha,
            "beta": beta,
            "vtas": vt,
            "phi": phi,
            "theta": theta,
            "psi": psi,
            "h": h,
            "u": u,
            "v": v,
            "w": wz,
            "ax": fx,
            "ay": fy,
            "az": fz,
            "p": p_,
            "q": q_,
            "r": r_,
        }
        out.update({f"true_{k}": val for k, val in true.items()})
    return out


_GYRO_AXES = {"p": 0, "q": 1, "r": 2}
_ACCEL_AXES = {"ax": 0, "ay": 1, "az": 2}


def _cx(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over axis -2 (length 3; layout (..., 3, N)), with broadcasting."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-2)


def _right_jacobian(rv: np.ndarray) -> np.ndarray:
    """Right Jacobian of SO(3), J(phi) = I - a [phi x] + b [phi x]^2, for rotation vectors
    rv (3, M): Exp(phi + d) = Exp(phi) Exp(J(phi) d) to first order. Shape (3, 3, M)."""
    ang = np.sqrt(np.sum(rv**2, axis=0))
    a = 0.5 * np.sinc(ang / (2.0 * np.pi)) ** 2  # (1 - cos x) / x^2
    small = ang < 1e-2
    x = np.where(small, 1.0, ang)
    b = np.where(small, 1 / 6 - ang**2 / 120 + ang**4 / 5040, (x - np.sin(x)) / x**3)
    z = np.zeros_like(ang)
    k = np.array([[z, -rv[2], rv[1]], [rv[2], z, -rv[0]], [-rv[1], rv[0], z]])  # [phi x]
    eye = np.eye(3)[:, :, None]
    return eye - a * k + b * np.einsum("ijm,jlm->ilm", k, k)


def simulate_tangent(
    seg: SegmentData,
    params: Mapping[str, float],
    names: tuple[str, ...] | list[str],
    *,
    geometry: SensorGeometry,
    gravity: float,
    input_noise: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Model outputs (N,) of one parameter set and their exact first derivatives (P, N).

    The tangent-linear model of ``simulate``: derivatives with respect to the state-affecting
    parameters ``names`` (inertial biases and scale factors, initial states, wind; P of them),
    or, with ``input_noise`` = (accel, rates) perturbations (D, N, 3) of the measured inputs,
    the output changes those cause (P = D; the rate derivative in the accelerometer lever-arm
    term is left unperturbed). The attitude perturbation is carried as a small rotation psi
    in NED axes, C' = (I + [psi x]) C, propagated with the discrete model's own increments,
    psi_k+1 = psi_k + C_k+1 J(rv_k) d(rv_k) (J the right Jacobian of SO(3)); everything else
    is linear in the perturbations (the interval integrals are linear), so this is the
    derivative of the discrete model, not of the continuous equations. One nominal
    evaluation plus a few vectorised passes over a (P, 3, N) stack replace P + 1 model
    evaluations by finite differences.
    """
    t = seg.t
    n = len(t)
    batch = {k: np.array([float(v)]) for k, v in params.items()}
    nb: dict[str, np.ndarray] = {}
    y = simulate(seg, batch, geometry=geometry, gravity=gravity, keep=nb)
    nominal = {k: a[0] for k, a in y.items()}
    c = nb["c"][:, :, 0, :]  # (3, 3, N)
    w = nb["w"][0].T  # (3, N)
    wdot = None if nb["wdot"] is None else nb["wdot"][0].T
    f_acc = nb["f_acc"][0].T
    gk, ak = nb["gk"][0], nb["ak"][0]

    if input_noise is not None:
        noise_acc, noise_rates = input_noise
        size = noise_acc.shape[0]
        dw = np.moveaxis(noise_rates, -1, -2) / gk[None, :, None]
        df = np.moveaxis(noise_acc, -1, -2) / ak[None, :, None]
        dwdot = None
        psi0 = dvel0 = dwind = np.zeros((size, 3))
        dh0 = np.zeros(size)
        has_dw = True
    else:
        size = len(names)
        dw = np.zeros((size, 3, n))
        df = np.zeros((size, 3, n))
        dwdot = np.zeros((size, 3, n)) if wdot is not None else None
        psi0, dvel0, dwind = np.zeros((size, 3)), np.zeros((size, 3)), np.zeros((size, 3))
        dh0 = np.zeros(size)
        ph, th, ps = (float(params[k]) for k in ("phi0", "theta0", "psi0"))
        axes0 = {
            "phi0": (np.cos(th) * np.cos(ps), np.cos(th) * np.sin(ps), -np.sin(th)),
            "theta0": (-np.sin(ps), np.cos(ps), 0.0),
            "psi0": (0.0, 0.0, 1.0),
        }
        has_dw = False
        for j, name in enumerate(names):
            ch, _, kind = name.rpartition("_")
            if ch in _GYRO_AXES:
                i = _GYRO_AXES[ch]
                has_dw = True
                if kind == "bias":
                    dw[j, i] = -1.0 / gk[i]
                else:
                    dw[j, i] = -w[i] / gk[i]
                    if dwdot is not None and wdot is not None:
                        dwdot[j, i] = -wdot[i] / gk[i]
            elif ch in _ACCEL_AXES:
                i = _ACCEL_AXES[ch]
                df[j, i] = -1.0 / ak[i] if kind == "bias" else -f_acc[i] / ak[i]
            elif name in axes0:
                psi0[j] = axes0[name]
            elif name in ("u0", "v0", "w0"):
                dvel0[j] = c[:, "uvw".index(name[0]), 0]
            elif name.startswith("wind_"):
                dwind[j, "ned".index(name[-1])] = 1.0
            elif name == "h0":
                dh0[j] = 1.0
            else:
                raise ValueError(f"{name} does not act on the states")

    # Most directions touch few terms: only rate perturbations (rows ``rot``) move psi over
    # time, only those and accelerometer ones (``acc``) change the specific force.
    rot = np.flatnonzero(np.any(dw != 0.0, axis=(1, 2)))
    acc = np.flatnonzero(np.any(df != 0.0, axis=(1, 2)))
    turned = np.flatnonzero(np.any(psi0 != 0.0, axis=1))
    # Attitude: psi (P, 3, N).
    psi = np.broadcast_to(psi0[:, :, None], (size, 3, n)).copy()
    if has_dw and len(rot):
        rv = _rotation_vectors(t, w.T[None])[0].T  # (3, N-1)
        dt = np.diff(t)
        dwr = dw[rot]
        drv = _interval_integrals(dwr, t) + (dt**2 / 12.0) * (
            _cx(dwr[..., :-1], w[:, 1:]) + _cx(w[:, :-1], dwr[..., 1:])
        )
        amat = np.einsum("ijm,jlm->ilm", c[:, :, 1:], _right_jacobian(rv))
        psi[rot, :, 1:] += np.cumsum(np.einsum("ijm,pjm->pim", amat, drv), axis=-1)

    # Specific force at the CG and its NED rate of change of velocity (rows that have one).
    r_acc = np.asarray(geometry.accelerometer, float)[:, None]
    lever_acc = bool(np.any(r_acc != 0.0))
    moved = np.union1d(np.union1d(rot, turned), acc)
    forced = np.union1d(acc, rot) if lever_acc else acc
    sf_n = nb["an"][:, 0, :].copy()
    sf_n[2] -= gravity
    dan = _cx(psi[moved], sf_n)
    if len(forced):
        dfm = df[forced]
        if lever_acc:
            dwm = dw[forced]
            dfm = dfm - _cx(dwm, _cx(w, r_acc)) - _cx(w, _cx(dwm, r_acc))
            if dwdot is not None:
                dfm = dfm - _cx(dwdot[forced], r_acc)
        dan[np.searchsorted(moved, forced)] += np.einsum("ijm,pjm->pim", c, dfm)
    va_n = nb["va_n"][:, 0, :]  # (3, N)
    dvn0 = _cx(psi0[:, :, None], va_n[:, :1])[..., 0] + dvel0 + dwind
    dvel = np.broadcast_to(dvn0[:, :, None], (size, 3, n)).copy()
    dvel[moved] += _cumtrapz(dan, t)
    dh = dh0[:, None] - _cumtrapz(dvel[:, 2], t)
    dub = np.einsum("jim,pjm->pim", c, dvel - dwind[:, :, None] - _cx(psi, va_n))
    u, v, wz, vt = (nb[k][0] for k in ("u", "v", "wz", "vt"))
    du, dv, dwz = dub[:, 0], dub[:, 1], dub[:, 2]
    dp, dq, dr = dw[:, 0], dw[:, 1], dw[:, 2]
    p_, q_, r_ = w

    def flow(pos: tuple[float, float, float]) -> tuple[np.ndarray, ...]:
        """Local air velocity at pos and its derivative: (uv, vv, wv, duv, dvv, dwv)."""
        x, yy, z = pos
        return (
            u + q_ * z - r_ * yy, v + r_ * x - p_ * z, wz + p_ * yy - q_ * x,
            du + dq * z - dr * yy, dv + dr * x - dp * z, dwz + dp * yy - dq * x,
        )  # fmt: skip

    def d_alpha(uu, ww, duu, dww):
        return (uu * dww - ww * duu) / (uu**2 + ww**2)

    def d_beta(uu, vv, ww, duu, dvv, dww):
        vv2 = uu**2 + vv**2 + ww**2
        dvt2 = uu * duu + vv * dvv + ww * dww  # vt dvt
        return (vv2 * dvv - vv * dvt2) / (vv2 * np.sqrt(uu**2 + ww**2))

    sens: dict[str, np.ndarray] = {}
    names_out = seg.outputs.keys()
    if "alpha" in names_out:
        if seg.alpha_at_vane:
            uv, _, wv, duv, _, dwv = flow(geometry.alpha_vane)
            da = d_alpha(uv, wv, duv, dwv)
        else:
            da = d_alpha(u, wz, du, dwz)
        sens["alpha"] = float(params["alpha_scale"]) * da
    if "beta" in names_out:
        if seg.beta_at_vane:
            sens["beta"] = d_beta(*flow(geometry.beta_vane))
        else:
            sens["beta"] = d_beta(u, v, wz, du, dv, dwz)
        sens["beta"] = float(params["beta_scale"]) * sens["beta"]
    if any(geometry.pitot):
        uv, vv, wv, duv, dvv, dwv = flow(geometry.pitot)
        vt_s = np.sqrt(uv**2 + vv**2 + wv**2)
        dvt = (uv * duv + vv * dvv + wv * dwv) / vt_s
    else:
        vt_s = vt
        dvt = (u * du + v * dv + wz * dwz) / vt
    sens["vtas"] = float(params["vtas_scale"]) * dvt
    if "qc" in names_out and seg.air is not None:
        slope = impact_slope(vt_s, seg.air["ps"], seg.air["sat"])
        sens["qc"] = float(params["qc_scale"]) * slope * dvt
    # Euler angles of C' = (I + [psi x]) C: dC[:, j] = psi x C[:, j].
    c00, c10, c20 = c[0, 0], c[1, 0], c[2, 0]
    c01, c11, c21 = c[0, 1], c[1, 1], c[2, 1]
    c02, c12, c22 = c[0, 2], c[1, 2], c[2, 2]
    s0, s1, s2 = psi[:, 0], psi[:, 1], psi[:, 2]
    dc00, dc10, dc20 = s1 * c20 - s2 * c10, s2 * c00 - s0 * c20, s0 * c10 - s1 * c00
    dc21, dc22 = s0 * c11 - s1 * c01, s0 * c12 - s1 * c02
    sens["theta"] = -dc20 / np.sqrt(np.clip(1.0 - c20**2, 1e-300, None))
    sens["phi"] = (c22 * dc21 - c21 * dc22) / (c21**2 + c22**2)
    sens["psi"] = (c00 * dc10 - c10 * dc00) / (c00**2 + c10**2)
    sens["h"] = dh
    if "vn" in names_out:
        if any(geometry.gps_antenna):
            r_g = np.asarray(geometry.gps_antenna, float)[:, None]
            lever_n = np.einsum("ijm,jm->im", c, _cx(w, r_g))
            dvel = dvel + _cx(psi, lever_n) + np.einsum("ijm,pjm->pim", c, _cx(dw, r_g))
        sens["vn"], sens["ve"], sens["vd"] = dvel[:, 0], dvel[:, 1], dvel[:, 2]
    return nominal, {k: sens[k] for k in names_out}


def _interval_integrals_adjoint(a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Transpose of ``_interval_integrals`` along the last axis: (..., N-1) -> (..., N), so
    that sum(a * integrals(y)) == sum(y * adjoint(a)) for every y."""
    d = np.diff(t)
    n = len(t)
    y = np.zeros((*a.shape[:-1], n))
    if n < 4 or np.max(np.abs(d - d.mean())) > 1e-6 * d.mean():
        ad = 0.5 * a * d
        y[..., :-1] += ad
        y[..., 1:] += ad
        return y
    h = d.mean() / 24.0
    am = h * a[..., 1 : n - 2]  # the interior intervals 1 .. n-3
    y[..., 1 : n - 2] += 13.0 * am
    y[..., 2 : n - 1] += 13.0 * am
    y[..., 0 : n - 3] -= am
    y[..., 3:n] -= am
    a0, a1 = h * a[..., 0], h * a[..., -1]
    for j, c in enumerate((9.0, 19.0, -5.0, 1.0)):
        y[..., j] += c * a0
        y[..., n - 1 - j] += c * a1
    return y


def _reverse_cumsum(a: np.ndarray) -> np.ndarray:
    """out[..., i] = sum_{k >= i} a[..., k]."""
    return np.cumsum(a[..., ::-1], axis=-1)[..., ::-1]


def _cumtrapz_adjoint(a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Transpose of ``_cumtrapz`` along the last axis."""
    return _interval_integrals_adjoint(_reverse_cumsum(a)[..., 1:], t)


def input_noise_gradients(
    seg: SegmentData,
    params: Mapping[str, float],
    weights: Mapping[str, np.ndarray],
    *,
    geometry: SensorGeometry,
    gravity: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Gradients of the weighted output changes with respect to the measured inputs.

    For weights ``lambda_o`` (P, N) per output channel (outputs without weights count zero),
    returns ``(g_accel, g_rates)``, each (P, 3, N), such that for input perturbations
    ``(d_accel, d_rates)`` (N, 3) the first-order output changes ``dy_o`` of
    ``simulate_tangent(..., input_noise=...)`` satisfy
    ``sum_o sum_k lambda_o[:, k] dy_o[k] = sum (g_accel * d_accel.T) + sum (g_rates * d_rates.T)``.
    The adjoint (transpose) of the tangent-linear input-noise model, run backwards once for
    P directions: the exact covariance of ``sum_o lambda_o dy_o`` under white input noise is
    then ``sum_i sigma_i^2 g_i g_i'`` (no Monte-Carlo sampling error).
    """
    t = seg.t
    n = len(t)
    batch = {k: np.array([float(v)]) for k, v in params.items()}
    nb: dict[str, np.ndarray] = {}
    simulate(seg, batch, geometry=geometry, gravity=gravity, keep=nb)
    c = nb["c"][:, :, 0, :]  # (3, 3, N)
    w = nb["w"][0].T  # (3, N)
    gk, ak = nb["gk"][0], nb["ak"][0]
    u, v, wz, vt = (nb[k][0] for k in ("u", "v", "wz", "vt"))
    p_, q_, r_ = w
    size = next(iter(weights.values())).shape[0] if weights else 0
    zero = np.zeros((size, n))
    body = np.zeros((size, 3, n))  # adjoint of the air-relative body velocity (du, dv, dw)
    rate = np.zeros((size, 3, n))  # adjoint of the rate perturbation dw (dp, dq, dr)
    att = np.zeros((size, 3, n))  # adjoint of the attitude error psi (NED)
    vel = np.zeros((size, 3, n))  # adjoint of the NED inertial velocity error
    alt = zero.copy()  # adjoint of the altitude error

    def at_sensor(pos: tuple[float, float, float], coef: tuple[np.ndarray, ...]) -> None:
        """Adjoint of (duv, dvv, dwv) = (du, dv, dw) + d_omega x pos, weighted by coef."""
        a = np.stack(coef, axis=1)  # (P, 3, N)
        body[:] += a
        if any(pos):
            rate[:] += _cx(np.asarray(pos, float)[:, None], a)

    def local(pos: tuple[float, float, float] | None) -> tuple[np.ndarray, ...]:
        if pos is None:
            return u, v, wz
        x, yy, z = pos
        return u + q_ * z - r_ * yy, v + r_ * x - p_ * z, wz + p_ * yy - q_ * x

    if "alpha" in weights:
        pos = geometry.alpha_vane if seg.alpha_at_vane else None
        uu, _, ww = local(pos)
        lam = weights["alpha"] * float(params["alpha_scale"]) / (uu**2 + ww**2)
        at_sensor(pos or (0.0, 0.0, 0.0), (-lam * ww, zero, lam * uu))
    if "beta" in weights:
        pos = geometry.beta_vane if seg.beta_at_vane else None
        uu, vv, ww = local(pos)
        vv2 = uu**2 + vv**2 + ww**2
        lam = weights["beta"] * float(params["beta_scale"]) / (vv2 * np.sqrt(uu**2 + ww**2))
        at_sensor(pos or (0.0, 0.0, 0.0), (-lam * vv * uu, lam * (vv2 - vv**2), -lam * vv * ww))
    qc_w = "qc" in weights and seg.air is not None
    if "vtas" in weights or qc_w:
        pos = geometry.pitot if any(geometry.pitot) else None
        uu, vv, ww = local(pos)
        vt_s = np.sqrt(uu**2 + vv**2 + ww**2)
        lam = zero.copy()
        if "vtas" in weights:
            lam = lam + weights["vtas"] * float(params["vtas_scale"]) / vt_s
        if qc_w and seg.air is not None:
            slope = impact_slope(vt_s, seg.air["ps"], seg.air["sat"])
            lam = lam + weights["qc"] * float(params["qc_scale"]) * slope / vt_s
        at_sensor(pos or (0.0, 0.0, 0.0), (lam * uu, lam * vv, lam * ww))
    c00, c10, c20 = c[0, 0], c[1, 0], c[2, 0]
    c01, c11, c21 = c[0, 1], c[1, 1], c[2, 1]
    c02, c12, c22 = c[0, 2], c[1, 2], c[2, 2]
    if "theta" in weights:
        lam = weights["theta"] / np.sqrt(np.clip(1.0 - c20**2, 1e-300, None))
        att[:, 0] -= lam * c10
        att[:, 1] += lam * c00
    if "phi" in weights:
        lam = weights["phi"] / (c21**2 + c22**2)
        att[:, 0] += lam * (c22 * c11 - c21 * c12)
        att[:, 1] += lam * (c21 * c02 - c22 * c01)
    if "psi" in weights:
        lam = weights["psi"] / (c00**2 + c10**2)
        att[:, 0] -= lam * c00 * c20
        att[:, 1] -= lam * c10 * c20
        att[:, 2] += lam * (c00**2 + c10**2)
    if "h" in weights:
        alt += weights["h"]
    if any(k in weights for k in ("vn", "ve", "vd")):
        a = np.stack([weights.get(k, zero) for k in ("vn", "ve", "vd")], axis=1)  # (P, 3, N)
        vel += a
        if any(geometry.gps_antenna):
            r_g = np.asarray(geometry.gps_antenna, float)[:, None]
            lever_n = np.einsum("ijm,jm->im", c, _cx(w, r_g))
            att += _cx(lever_n, a)
            rate += _cx(r_g, np.einsum("jim,pjm->pim", c, a))
    # Body velocity (du, dv, dw) = C' (dvel - psi x va_n).
    va_n = nb["va_n"][:, 0, :]
    a_x = np.einsum("ijm,pjm->pim", c, body)
    vel += a_x
    att += _cx(a_x, va_n)
    # Altitude dh = -cumtrapz(dvel_d); velocity dvel = cumtrapz(dan).
    vel[:, 2] -= _cumtrapz_adjoint(alt, t)
    a_an = _cumtrapz_adjoint(vel, t)
    # dan = psi x sf_n + C dfm, dfm = df - dw x (w x r_a) - w x (dw x r_a).
    sf_n = nb["an"][:, 0, :].copy()
    sf_n[2] -= gravity
    att += _cx(sf_n, a_an)
    a_f = np.einsum("jim,pjm->pim", c, a_an)
    r_acc = np.asarray(geometry.accelerometer, float)[:, None]
    if np.any(r_acc != 0.0):
        rate += _cx(a_f, _cx(w, r_acc)) - _cx(r_acc, _cx(a_f, w))
    # psi_k = sum_{m < k} A_m drv_m, A = C_k+1 J(rv_k); drv = integrals(dw) + coning terms.
    if n > 1:
        rv = _rotation_vectors(t, w.T[None])[0].T  # (3, N-1)
        amat = np.einsum("ijm,jlm->ilm", c[:, :, 1:], _right_jacobian(rv))
        e = _reverse_cumsum(att)[..., 1:]  # (P, 3, N-1)
        a_rv = np.einsum("ijm,pim->pjm", amat, e)
        rate += _interval_integrals_adjoint(a_rv, t)
        k = (np.diff(t) ** 2 / 12.0)[None, None, :] * a_rv
        rate[..., :-1] += _cx(w[:, 1:], k)
        rate[..., 1:] += _cx(k, w[:, :-1])
    return a_f / ak[None, :, None], rate / gk[None, :, None]
