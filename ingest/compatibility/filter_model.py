"""Filter error: the linear error-state model around a nominal trajectory, and the gust.

The error state ``x = (s, dv, dh, g)`` (``NX`` = 10: attitude error ``ATT``, inertial-velocity
error ``VEL``, altitude error ``ALT``, gust ``GUST``; see ``filter_error``) with the output
rows ``H`` and the within-block and block-end transitions (``ErrorModel``), the noise
parameters (``Noise``: measurement noise variances, gust intensity and time constant) and
their start values, one window's residual and sensitivity columns (``linearise_block``), and
the reconstructed true signals and wind from the smoothed error state (``true_signals``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .config import CompatibilityConfig
from .estimator import NOISE_FLOOR, Problem, input_noise_sigma, output_residual
from .kinematics import SegmentData, simulate

NX = 10  # s (3), dv (3), dh, g (3)
ATT, VEL, ALT, GUST = slice(0, 3), slice(3, 6), 6, slice(7, 10)
SIGMA_FLOOR = 0.01  # m/s: turbulence intensity below this is calm air
TAU_RANGE = (0.2, 60.0)  # s


@dataclass
class Noise:
    rvar: dict[str, float]
    sigma: float
    tau: float


def _skew_cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis."""
    return np.cross(a, b)


class ErrorModel:
    """Linearisation of the error state around one nominal trajectory."""

    def __init__(
        self,
        seg: SegmentData,
        values: Mapping[str, float],
        order: Sequence[str],
        geometry: object,
        gravity: float,
        block: int,
    ) -> None:
        batch = {k: np.array([float(v)]) for k, v in values.items()}
        nb: dict[str, np.ndarray] = {}
        y = simulate(seg, batch, geometry=geometry, gravity=gravity, keep=nb)  # type: ignore[arg-type]
        self.nominal = {k: a[0] for k, a in y.items()}
        t = seg.t
        n = len(t)
        c = np.moveaxis(nb["c"][:, :, 0, :], -1, 0)  # (N, 3, 3) body -> NED
        w = nb["w"][0]  # (N, 3)
        va = nb["va_n"][:, 0, :].T  # (N, 3)
        sf = nb["an"][:, 0, :].T.copy()
        sf[:, 2] -= gravity  # specific force, NED
        ub = np.stack([nb["u"][0], nb["v"][0], nb["wz"][0]], axis=-1)  # (N, 3) body
        self.c, self.w, self.va, self.ub = c, w, va, ub
        rows = np.zeros((n, len(order), NX))
        geo = geometry

        def air_row(j: int, vec_b: np.ndarray) -> None:
            """Row of an output that depends on the body air velocity through vec_b (N, 3)."""
            qn = np.einsum("nij,nj->ni", c, vec_b)
            rows[:, j, ATT] = _skew_cross(qn, va)
            rows[:, j, VEL] = qn
            rows[:, j, GUST] = -qn

        def local(pos: Sequence[float]) -> np.ndarray:
            return ub + _skew_cross(w, np.asarray(pos, float))

        for j, name in enumerate(order):
            if name == "alpha":
                lv = local(geo.alpha_vane) if seg.alpha_at_vane else ub  # type: ignore[attr-defined]
                uu, ww = lv[:, 0], lv[:, 2]
                d = uu**2 + ww**2
                vec = np.stack([-ww / d, np.zeros(n), uu / d], -1) * values["alpha_scale"]
                air_row(j, vec)
            elif name == "beta":
                lv = local(geo.beta_vane) if seg.beta_at_vane else ub  # type: ignore[attr-defined]
                uu, vv, ww = lv[:, 0], lv[:, 1], lv[:, 2]
                v2 = uu**2 + vv**2 + ww**2
                den = v2 * np.sqrt(uu**2 + ww**2)
                vec = np.stack([-vv * uu, v2 - vv**2, -vv * ww], -1) / den[:, None]
                air_row(j, vec * values["beta_scale"])
            elif name == "vtas":
                lv = local(geo.pitot) if any(geo.pitot) else ub  # type: ignore[attr-defined]
                vec = lv / np.sqrt(np.sum(lv**2, axis=-1))[:, None]
                air_row(j, vec * values["vtas_scale"])
            elif name == "theta":
                sq = np.sqrt(np.clip(1.0 - c[:, 2, 0] ** 2, 1e-300, None))
                rows[:, j, 0] = -c[:, 1, 0] / sq
                rows[:, j, 1] = c[:, 0, 0] / sq
            elif name == "phi":
                den = c[:, 2, 1] ** 2 + c[:, 2, 2] ** 2
                rows[:, j, 0] = (c[:, 2, 2] * c[:, 1, 1] - c[:, 2, 1] * c[:, 1, 2]) / den
                rows[:, j, 1] = -(c[:, 2, 2] * c[:, 0, 1] - c[:, 2, 1] * c[:, 0, 2]) / den
            elif name == "psi":
                den = c[:, 0, 0] ** 2 + c[:, 1, 0] ** 2
                rows[:, j, 0] = -c[:, 0, 0] * c[:, 2, 0] / den
                rows[:, j, 1] = -c[:, 1, 0] * c[:, 2, 0] / den
                rows[:, j, 2] = 1.0
            elif name == "h":
                rows[:, j, ALT] = 1.0
            elif name in ("vn", "ve", "vd"):
                i = {"vn": 0, "ve": 1, "vd": 2}[name]
                rows[:, j, 3 + i] = 1.0
                if any(geo.gps_antenna):  # type: ignore[attr-defined]
                    lever = np.einsum(
                        "nij,nj->ni",
                        c,
                        _skew_cross(w, np.asarray(geo.gps_antenna, float)),  # type: ignore[attr-defined]
                    )
                    e = np.zeros(3)
                    e[i] = 1.0
                    # d(vel)_i = (s x lever)_i = (lever x e_i) . s
                    rows[:, j, ATT] = _skew_cross(lever, np.broadcast_to(e, lever.shape))
        self.rows = rows
        # Within-block transition from the block start: F = int sf dt, G = int F dt.
        starts = np.arange(0, n, block)
        blk = np.repeat(np.arange(len(starts)), block)[:n]
        t0 = t[starts][blk]
        dt = np.diff(t)
        inc = 0.5 * (sf[1:] + sf[:-1]) * dt[:, None]
        cum = np.vstack([np.zeros(3), np.cumsum(inc, axis=0)])
        cum_g = np.vstack([np.zeros(3), np.cumsum(0.5 * (cum[1:] + cum[:-1]) * dt[:, None], 0)])
        f_in = cum - cum[starts][blk]
        g_in = cum_g - cum_g[starts][blk] - (t - t0)[:, None] * cum[starts][blk]
        self.t, self.starts, self.blk, self.block = t, starts, blk, block
        self.f_in, self.g_in, self.dt_in = f_in, g_in, t - t0
        # Block transitions to the next block start (last block: to the last sample).
        ends = np.minimum(starts + block, n - 1)
        self.t_block = t[ends] - t[starts]
        self.f_end = cum[ends] - cum[starts]
        self.g_end = cum_g[ends] - cum_g[starts] - self.t_block[:, None] * cum[starts]
        self.c_start = c[starts]


def transition(f: np.ndarray, g: np.ndarray, dt: np.ndarray, decay: np.ndarray) -> np.ndarray:
    """Transition matrices (K, 10, 10) over spans with specific-force integrals f, g (K, 3),
    durations dt (K,) and gust decay factors (K,)."""
    k = len(dt)
    phi = np.zeros((k, NX, NX))
    idx = np.arange(NX)
    phi[:, idx, idx] = 1.0
    # dv += s x F  ->  -[F x] s
    phi[:, 3, 1], phi[:, 3, 2] = f[:, 2], -f[:, 1]
    phi[:, 4, 0], phi[:, 4, 2] = -f[:, 2], f[:, 0]
    phi[:, 5, 0], phi[:, 5, 1] = f[:, 1], -f[:, 0]
    # dh -= dt dv_d + (s x G)_3 ... (s x G)_3 = s0 G1 - s1 G0
    phi[:, 6, 5] = -dt
    phi[:, 6, 0], phi[:, 6, 1] = -g[:, 1], g[:, 0]
    for i in range(7, 10):
        phi[:, i, i] = decay
    return phi


def linearise_block(
    prob: Problem, xv: np.ndarray, order: Sequence[str], mask: np.ndarray, block: int
) -> tuple[ErrorModel, np.ndarray]:
    """The error-state model at ``xv`` and the (N, outputs, 1 + P) residual and sensitivity
    columns of a one-window problem."""
    seg = prob.segments[0]
    vals = prob.segment_values(xv, 0)
    y, sens = prob.evaluate(xv, 0, sensitivities=True)
    assert sens is not None
    mod = ErrorModel(seg, vals, order, prob.geometry, prob.gravity, block)
    res = np.zeros((len(seg.t), len(order), 1 + prob.size))
    for j, o in enumerate(order):
        z = np.asarray(seg.outputs[o], float)
        ok = mask[:, j] > 0
        res[ok, j, 0] = output_residual(o, z[ok], y[o][ok])
        res[ok, j, 1:] = sens[o][ok]
    return mod, res


def initial_noise(
    seg: SegmentData, order: Sequence[str], mask: np.ndarray, config: CompatibilityConfig,
    vt: float,
) -> Noise:  # fmt: skip
    """Start values of the noise parameters: measurement noise from each output's second
    differences, the configured gust intensity and the time constant L / V."""
    zs = np.column_stack([np.asarray(seg.outputs[o], float) for o in order])
    rvar = {}
    for j, o in enumerate(order):
        ok = mask[:, j] > 0
        s0 = float(input_noise_sigma(zs[ok, j][:, None])[0]) if ok.sum() > 10 else 1.0
        rvar[o] = max(s0**2, NOISE_FLOOR.get(o, 1e-15) ** 2)
    tau0 = config.turbulence_length / max(vt, 1.0)
    return Noise(rvar, float(config.turbulence_sigma), float(tau0))


def true_signals(
    smoothed: np.ndarray, seg: SegmentData, values: Mapping[str, float], config: CompatibilityConfig
) -> dict[str, np.ndarray]:
    """Reconstructed true signals at the CG: the nominal ones plus the smoothed error state
    (first order), and the wind time history (constant wind plus the smoothed gust)."""
    batch = {k: np.array([float(v)]) for k, v in values.items()}
    y = simulate(seg, batch, geometry=config.geometry, gravity=config.gravity, full=True)
    true = {k[5:]: a[0] for k, a in y.items() if k.startswith("true_")}
    x = smoothed
    nb: dict[str, np.ndarray] = {}
    simulate(seg, batch, geometry=config.geometry, gravity=config.gravity, keep=nb)
    c = np.moveaxis(nb["c"][:, :, 0, :], -1, 0)
    va = nb["va_n"][:, 0, :].T
    s, dv, g = x[:, ATT], x[:, VEL], x[:, GUST]
    dva = dv - g - np.cross(s, va)  # NED air velocity change, body = C' dva
    ub = np.stack([true["u"], true["v"], true["w"]], -1) + np.einsum("nji,nj->ni", c, dva)
    ct = c + np.einsum("nij,njk->nik", _skew(s), c)
    out = dict(true)
    out["u"], out["v"], out["w"] = ub[:, 0], ub[:, 1], ub[:, 2]
    out["vtas"] = np.sqrt(np.sum(ub**2, axis=-1))
    out["alpha"] = np.arctan2(ub[:, 2], ub[:, 0])
    out["beta"] = np.arcsin(np.clip(ub[:, 1] / out["vtas"], -1.0, 1.0))
    out["theta"] = -np.arcsin(np.clip(ct[:, 2, 0], -1.0, 1.0))
    out["phi"] = np.arctan2(ct[:, 2, 1], ct[:, 2, 2])
    out["psi"] = np.arctan2(ct[:, 1, 0], ct[:, 0, 0])
    out["h"] = true["h"] + x[:, ALT]
    for i, a in enumerate("ned"):
        out[f"wind_{a}"] = float(values[f"wind_{a}"]) + g[:, i]
    return out


def _skew(s: np.ndarray) -> np.ndarray:
    z = np.zeros(len(s))
    return np.stack(
        [
            np.stack([z, -s[:, 2], s[:, 1]], -1),
            np.stack([s[:, 2], z, -s[:, 0]], -1),
            np.stack([-s[:, 1], s[:, 0], z], -1),
        ],
        axis=1,
    )
