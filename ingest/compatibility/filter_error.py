"""Filter-error flight-path reconstruction for turbulent data (docs/compatibility.md).

The output-error model (``kinematics.simulate``: measured accelerations and rates as inputs,
sensor biases, scale factors, initial states and a constant wind as parameters) gives the
nominal outputs ``y(theta)``. Around it a linear error state

    x = (s, dv, dh, g):  s  small attitude error (NED rotation, C_true = (I + [s x]) C),
                         dv inertial-velocity error (NED), dh altitude error,
                         g  gust: the wind minus the constant wind (NED)

is driven by the gyro and accelerometer noise (random walks of s and dv, levels from the
data's second differences) and by the turbulence (g: first-order Gauss-Markov, intensity
``sigma`` and time constant ``tau``). The measurements are ``z = y(theta) + H x + v``, ``v``
white with diagonal covariance R. For given noise the innovations of a Kalman filter are
linear in ``z - y(theta)``, so one filter pass over the residual and all output
sensitivities at once gives the likelihood, its Gauss-Newton step and the information
matrix (filter-error method, Jategaonkar 2015 ch. 5 and 10; Klein & Morelli 2006 ch. 10).
The noise parameters (R, sigma, tau) are estimated by expectation-maximisation with a
Rauch-Tung-Striebel smoother, which also gives the reconstructed wind time history.

Speed: the filter runs on blocks of ``filter_block_s`` (the error state moves only by
noise within a block: the deterministic part is carried exactly through a per-sample
transition, the process noise is added at block ends), the measurement update of a block
is in information form with sums precomputed for all blocks at once, and the covariance
recursion, which does not depend on the data, runs once per noise setting.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .config import CompatibilityConfig
from .corrections import smoothed_derivative
from .errors import CompatibilityError
from .estimator import (
    NOISE_FLOOR,
    OutputErrorFit,
    _check_identifiable,
    _consider_share,
    _extended_problem,
    _gram,
    _Problem,
    _residual,
    input_noise_sigma,
    normalised_inverse,
)
from .kinematics import SegmentData, simulate
from .parameters import ACCEL_CHANNELS, GYRO_CHANNELS, PARAMETERS, global_names, local_names
from .reconstruct import (
    _FIX_ORDER,
    _first_to_fix,
    _Priors,
    _setup,
    _start_locals,
    _unidentified,
    assemble_result,
)
from .result import ChannelFit, CompatibilityResult, ParameterEstimate
from .verdict import judge

__all__ = ["FilterErrorFit", "fit_filter_error", "reconstruct_filter_error", "run_filter_error"]

NX = 10  # s (3), dv (3), dh, g (3)
_S, _V, _H, _G = slice(0, 3), slice(3, 6), 6, slice(7, 10)
SIGMA_FLOOR = 0.01  # m/s: turbulence intensity below this is calm air
TAU_RANGE = (0.2, 60.0)  # s
DAMPING = 1e-6  # least Levenberg-Marquardt damping of the normalised information matrix
# Gust time constants the estimate's sensitivity is taken at, as factors of the estimated one
# (the first-order isotropic gust model against Dryden spectra, body-axis gusts in turns and
# gust-driven motion; see docs/compatibility.md, "Filter error", gust-model sensitivity).
GUST_TAU_FACTORS = (0.25, 4.0)


@dataclass(frozen=True)
class FilterErrorFit:
    """Raw filter-error result. ``names``/``values``/``std_errors``/``covariance`` over the free
    parameters, ``information`` M (the inverse covariance), ``values_by_segment`` every
    parameter's value; ``noise_variance`` R per output; ``sigma``/``tau`` the estimated
    turbulence intensity [m/s] and time constant [s]; ``smoothed`` the smoothed error state
    per sample (N, 10), ``innovations`` per output (NaN where no sample). With consider
    parameters, ``std_errors``/``covariance`` include their share and ``std_errors_plain``/
    ``covariance_plain`` are without it (else ``None``); ``considered`` maps each consider
    parameter to its prior standard deviation (as ``estimator.OutputErrorFit``)."""

    names: tuple[str, ...]
    values: np.ndarray
    std_errors: np.ndarray
    covariance: np.ndarray
    information: np.ndarray
    values_by_segment: tuple[dict[str, float], ...]
    noise_variance: dict[str, float]
    sigma: float
    tau: float
    iterations: int
    converged: bool
    warnings: tuple[str, ...]
    smoothed: np.ndarray
    innovations: dict[str, np.ndarray]
    nominal: dict[str, np.ndarray]
    rows: np.ndarray  # (N, p, 10) output rows of the error state, outputs in ``order``
    order: tuple[str, ...]
    covariance_gust: np.ndarray | None = None  # gust-model sensitivity part (``_gust_spread``)
    std_errors_plain: np.ndarray | None = None
    covariance_plain: np.ndarray | None = None
    considered: Mapping[str, float] | None = None


def _skew_cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis."""
    return np.cross(a, b)


class _Model:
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
            rows[:, j, _S] = _skew_cross(qn, va)
            rows[:, j, _V] = qn
            rows[:, j, _G] = -qn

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
                rows[:, j, _H] = 1.0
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
                    rows[:, j, _S] = _skew_cross(lever, np.broadcast_to(e, lever.shape))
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


def _transition(f: np.ndarray, g: np.ndarray, dt: np.ndarray, decay: np.ndarray) -> np.ndarray:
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


def _gust_spread(
    model: _Model,
    order: Sequence[str],
    res: np.ndarray,
    mask: np.ndarray,
    noise: _Noise,
    q_rates: np.ndarray,
    q_accel: np.ndarray,
) -> np.ndarray:
    """Covariance of the estimate's shifts when the gust time constant is another
    (``GUST_TAU_FACTORS`` times the estimated one): sum of s s' over the alternatives, s the
    Gauss-Newton step from the estimate under that gust model (its linearised refit).

    The gust model is first-order, isotropic and in NED axes; real turbulence is not (Dryden
    lateral and vertical spectra, gusts frozen in body axes while the aircraft turns, motion
    driven by the gust). Where a parameter is identified only through the gust statistics (the
    vane scale factor of a windup turn: a slow alpha ramp the gust could also make) its
    estimate depends on that model, and this part of the standard error says how much.
    """

    def step(nz: _Noise) -> np.ndarray:
        gram = _forward(model, order, res, mask, nz, q_rates, q_accel)["gram"]
        m = gram[1:, 1:]
        d = np.sqrt(np.diag(m))
        return _step(m / np.outer(d, d), gram[1:, 0] / d) / d

    base = step(noise)
    cov = np.zeros((res.shape[2] - 1,) * 2)
    for f in GUST_TAU_FACTORS:
        tau = float(np.clip(noise.tau * f, *TAU_RANGE))
        s = step(_Noise(noise.rvar, noise.sigma, tau)) - base
        cov += np.outer(s, s)
    return cov


def _dependent_directions(m: np.ndarray, max_correlation: float) -> int:
    """Number of (almost) linearly dependent directions of an information matrix, by the
    threshold of ``estimator._check_identifiable``."""
    d = np.sqrt(np.diag(m))
    w = np.linalg.eigvalsh(m / np.outer(d, d))
    return int(np.sum(w < (1.0 - max_correlation) * 1e-2 * max(w[-1], 1.0)))


def _dependency_culprit(m: np.ndarray, labels: Sequence[str], max_correlation: float) -> str | None:
    """The parameter to fix first so that a linearly dependent direction of M goes away, or
    None: the shortest prefix of the default set's give-up order whose fixing (deleting rows
    and columns) removes one, pruned of the members it does not need; its first member.

    The eigenvector of a dependency names the parameters by their normalised weights, which
    can leave out the sensor parameters that are part of it: in turbulence the gust absorbs a
    constant airspeed offset, and ``u0 - wind_n + vtas_bias`` (air velocity against wind,
    inertial velocity unchanged) is named ``u0, wind_n`` only; with the airspeed nearly
    constant the airspeed scale factor is the same offset, so both must go.
    """

    def count(fixed: Sequence[str]) -> int:
        keep = [i for i, n in enumerate(labels) if n not in fixed]
        return _dependent_directions(m[np.ix_(keep, keep)], max_correlation)

    cands = [n for n in _FIX_ORDER if n in labels]
    base = count(())
    for k in range(1, len(cands) + 1):
        if count(cands[:k]) < base:
            break
    else:
        return None
    need = list(cands[:k])
    for name in cands[: k - 1]:
        trial = [n for n in need if n != name]
        if count(trial) < base:
            need = trial
    return need[0]


def _step(mn: np.ndarray, grad: np.ndarray) -> np.ndarray:
    """Gauss-Newton step in normalised units, ``(mn + DAMPING I)^-1 grad``. Damped: a
    direction the data hardly see (eigenvalue far below 1, e.g. airspeed bias against wind and
    initial air velocity before the identifiability rule has fixed the bias) would otherwise
    take steps far outside the linearisation; undamped, the fit diverged on a 70-s demo
    slowdown (airspeed bias -2.6e8 m/s). Damping changes the path, not the solution."""
    return np.linalg.solve(mn + DAMPING * np.eye(len(grad)), grad)


@dataclass
class _Noise:
    rvar: dict[str, float]
    sigma: float
    tau: float


def _forward(
    model: _Model,
    order: Sequence[str],
    resid: np.ndarray,
    mask: np.ndarray,
    noise: _Noise,
    q_rates: np.ndarray,
    q_accel: np.ndarray,
) -> dict[str, np.ndarray]:
    """Block Kalman filter over the columns of resid (N, p, C): returns what the likelihood,
    the Gauss-Newton step and the smoother need."""
    n, p, ncol = resid.shape
    sd = np.sqrt(np.array([noise.rvar[o] for o in order]))
    decay_in = np.exp(-model.dt_in / noise.tau)
    phi_in = _transition(model.f_in, model.g_in, model.dt_in, decay_in)  # (N, 10, 10)
    heff = np.matmul(model.rows, phi_in)
    wgt = mask / sd[None, :]
    wh = heff * wgt[:, :, None]
    we = resid * wgt[:, :, None]
    nb = len(model.starts)
    size = nb * model.block
    whb = np.zeros((size, p, NX))
    web = np.zeros((size, p, ncol))
    whb[:n], web[:n] = wh, we
    whb = whb.reshape(nb, model.block * p, NX)
    web = web.reshape(nb, model.block * p, ncol)
    wht = np.swapaxes(whb, 1, 2)
    a_blk = np.matmul(wht, whb)
    g_blk = np.matmul(wht, web)
    decay = np.exp(-model.t_block / noise.tau)
    phi_b = _transition(model.f_end, model.g_end, model.t_block, decay)
    q = np.zeros((nb, NX, NX))
    cs = model.c_start
    tb = model.t_block
    q[:, _S, _S] = np.matmul(cs * q_rates, np.swapaxes(cs, 1, 2)) * tb[:, None, None]
    qa = np.matmul(cs * q_accel, np.swapaxes(cs, 1, 2))
    q[:, _V, _V] = qa * tb[:, None, None]
    q[:, 5, 6] = q[:, 6, 5] = -qa[:, 2, 2] * tb**2 / 2.0
    q[:, 6, 6] = qa[:, 2, 2] * tb**3 / 3.0
    gust = noise.sigma**2 * (1.0 - decay**2)
    for i in range(7, 10):
        q[:, i, i] = gust
    # Covariance recursion (independent of the data).
    p_prior = np.zeros((nb, NX, NX))
    p_post = np.zeros((nb, NX, NX))
    eye = np.eye(NX)
    pm = np.zeros((NX, NX))
    pm[_G, _G] = np.eye(3) * noise.sigma**2
    for b in range(nb):
        p_prior[b] = pm
        ab = a_blk[b]
        lhs = eye + pm @ ab
        pp = np.linalg.solve(lhs, pm)
        pp = 0.5 * (pp + pp.T)
        p_post[b] = pp
        pm = phi_b[b] @ pp @ phi_b[b].T + q[b]
    # State recursion, linear: x-_{b+1} = Phi (I - P+ A) x-_b + Phi P+ g.
    trans = np.matmul(phi_b, eye - np.matmul(p_post, a_blk))
    drive = np.matmul(phi_b, np.matmul(p_post, g_blk))
    x_prior = np.zeros((nb, NX, ncol))
    xm = np.zeros((NX, ncol))
    for b in range(nb):
        x_prior[b] = xm
        xm = trans[b] @ xm + drive[b]
    ax = np.matmul(a_blk, x_prior)
    r = g_blk - ax
    pr = np.matmul(p_post, r)
    x_post = x_prior + pr
    # Innovation Gram over columns: sum nu' B^-1 nu.
    flat = (nb * NX, ncol)
    xf = x_prior.reshape(flat)
    ee = _gram(we.reshape(n * p, ncol))
    xg = xf.T @ g_blk.reshape(flat)
    gram = ee - xg - xg.T + xf.T @ ax.reshape(flat) - r.reshape(flat).T @ pr.reshape(flat)
    return {
        "gram": 0.5 * (gram + gram.T),
        "x_prior": x_prior,
        "x_post": x_post,
        "p_prior": p_prior,
        "p_post": p_post,
        "phi_b": phi_b,
        "phi_in": phi_in,
        "heff": heff,
    }


def _smooth(
    x_post: np.ndarray, x_prior: np.ndarray, p_post: np.ndarray, p_prior: np.ndarray,
    phi_b: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """RTS smoother of one column: smoothed states (nb, 10), covariances (nb, 10, 10) and
    lag-one covariances Cov(x_b+1, x_b) (nb-1, 10, 10)."""
    nb = len(x_post)
    jitter = 1e-18 * np.eye(NX)
    # J_b = P+_b Phi_b' (P-_b+1)^-1, all blocks at once.
    rhs = np.matmul(phi_b[:-1], p_post[:-1])  # Phi P+ (symmetric P+)
    jt = np.linalg.solve(p_prior[1:] + jitter, rhs)  # J' (nb-1, 10, 10)
    j = np.swapaxes(jt, 1, 2)
    xs = np.empty_like(x_post)
    ps = np.empty_like(p_post)
    xs[-1], ps[-1] = x_post[-1], p_post[-1]
    for b in range(nb - 2, -1, -1):
        jb = j[b]
        xs[b] = x_post[b] + jb @ (xs[b + 1] - x_prior[b + 1])
        ps[b] = p_post[b] + jb @ (ps[b + 1] - p_prior[b + 1]) @ jb.T
    lag = np.matmul(ps[1:], jt)  # P^s_b+1 J_b'
    return xs, ps, lag


def _em_noise(
    model: _Model,
    order: Sequence[str],
    resid: np.ndarray,
    mask: np.ndarray,
    heff: np.ndarray,
    xs: np.ndarray,
    ps: np.ndarray,
    lag: np.ndarray,
    noise: _Noise,
) -> _Noise:
    """M-step: R per output, and the gust's Gauss-Markov coefficient and intensity."""
    m = model.blk
    fitted = np.matmul(heff, xs[m][:, :, None])[:, :, 0]
    var = np.sum(np.matmul(heff, ps[m]) * heff, axis=-1)
    e2 = mask * ((resid - fitted) ** 2 + var)
    cnt = np.maximum(mask.sum(axis=0), 1.0)
    rvar = {
        o: max(float(e2[:, j].sum() / cnt[j]), NOISE_FLOOR.get(o, 1e-15) ** 2)
        for j, o in enumerate(order)
    }
    g = xs[:, _G]
    pg = ps[:, _G, _G]
    s11 = np.einsum("bi,bi->", g[1:], g[1:]) + np.trace(pg[1:], axis1=1, axis2=2).sum()
    s00 = np.einsum("bi,bi->", g[:-1], g[:-1]) + np.trace(pg[:-1], axis1=1, axis2=2).sum()
    s10 = np.einsum("bi,bi->", g[1:], g[:-1]) + np.trace(lag[:, _G, _G], axis1=1, axis2=2).sum()
    dtb = float(np.median(model.t_block[:-1])) if len(model.t_block) > 1 else model.t_block[0]
    a = float(np.clip(s10 / max(s00, 1e-300), np.exp(-dtb / TAU_RANGE[0]),
                      np.exp(-dtb / TAU_RANGE[1])))  # fmt: skip
    nq = 3 * (len(g) - 1)
    qv = max((s11 - 2 * a * s10 + a * a * s00) / nq, 0.0)
    sigma = float(np.sqrt(qv / max(1.0 - a * a, 1e-12)))
    tau = float(-dtb / np.log(a))
    return _Noise(rvar, max(sigma, SIGMA_FLOOR), tau)


def linearise_block(
    prob: _Problem, xv: np.ndarray, order: Sequence[str], mask: np.ndarray, block: int
) -> tuple[_Model, np.ndarray]:
    """The error-state model at ``xv`` and the (N, outputs, 1 + P) residual and sensitivity
    columns of a one-window problem."""
    seg = prob.segments[0]
    vals = prob.segment_values(xv, 0)
    y, sens = prob.evaluate(xv, 0, sensitivities=True)
    assert sens is not None
    mod = _Model(seg, vals, order, prob.geometry, prob.gravity, block)
    res = np.zeros((len(seg.t), len(order), 1 + prob.size))
    for j, o in enumerate(order):
        z = np.asarray(seg.outputs[o], float)
        ok = mask[:, j] > 0
        res[ok, j, 0] = _residual(o, z[ok], y[o][ok])
        res[ok, j, 1:] = sens[o][ok]
    return mod, res


def initial_noise(
    seg: SegmentData, order: Sequence[str], mask: np.ndarray, config: CompatibilityConfig,
    vt: float,
) -> _Noise:  # fmt: skip
    """Start values of the noise parameters: measurement noise from each output's second
    differences, the configured gust intensity and the time constant L / V."""
    zs = np.column_stack([np.asarray(seg.outputs[o], float) for o in order])
    rvar = {}
    for j, o in enumerate(order):
        ok = mask[:, j] > 0
        s0 = float(input_noise_sigma(zs[ok, j][:, None])[0]) if ok.sum() > 10 else 1.0
        rvar[o] = max(s0**2, NOISE_FLOOR.get(o, 1e-15) ** 2)
    tau0 = config.turbulence_length / max(vt, 1.0)
    return _Noise(rvar, float(config.turbulence_sigma), float(tau0))


def fit_filter_error(
    seg: SegmentData,
    start: Mapping[str, float],
    free: Sequence[str],
    config: CompatibilityConfig,
    noise: _Noise | None = None,
    consider: Mapping[str, float] | None = None,
) -> tuple[FilterErrorFit, _Noise]:
    """Estimate the free parameters of one maneuver by the filter-error method.

    ``consider``: fixed parameters (name -> prior standard deviation) whose uncertainty is
    added to the free estimates' covariance (``estimator._consider_share``), with the
    information matrix of the final filter pass: the filter is linear in the data, so their
    output sensitivities go through it as extra columns beside the free ones'."""
    geometry, gravity = config.geometry, config.gravity
    gfree = tuple(nm for nm in free if not PARAMETERS[nm].local)
    lfree = tuple(nm for nm in free if PARAMETERS[nm].local)
    prob = _Problem([seg], [start], gfree, lfree, geometry, gravity)
    labels = prob.labels()
    order = prob.outputs
    x = prob.initial_vector()
    n = len(seg.t)
    dt = float(np.median(np.diff(seg.t)))
    block = max(1, int(round(config.filter_block_s / dt)))
    mask = np.column_stack([np.isfinite(np.asarray(seg.outputs[o], float)) for o in order])
    mask = mask.astype(float)
    q_rates = (input_noise_sigma(seg.rates) ** 2) * dt
    q_accel = (input_noise_sigma(seg.accel) ** 2) * dt
    vt = float(np.nanmedian(seg.outputs["vtas"]))

    def linearise(xv: np.ndarray) -> tuple[_Model, np.ndarray]:
        return linearise_block(prob, xv, order, mask, block)

    model, res = linearise(x)
    if noise is None:
        noise = initial_noise(seg, order, mask, config, vt)
    warnings: list[str] = []
    converged = False
    it = 0
    lin_x = x.copy()
    minfo = np.eye(len(labels))
    out: dict[str, np.ndarray] = {}
    for it in range(1, config.filter_iterations + 1):
        # Residual at x by the linearisation at lin_x (exact after re-linearising).
        cur = res.copy()
        cur[:, :, 0] -= res[:, :, 1:] @ (x - lin_x)
        out = _forward(model, order, cur, mask, noise, q_rates, q_accel)
        gram = out["gram"]
        minfo = gram[1:, 1:]
        if it == 1:
            try:
                warnings = _check_identifiable(minfo, labels, config.max_correlation)
            except CompatibilityError as exc:
                if config.free is not None or _first_to_fix(exc.parameters):
                    raise
                if "depend" in exc.problem:
                    # Default set: name the sensor parameter whose fixing removes the
                    # dependency (the caller fixes it and fits again), if there is one.
                    culprit = _dependency_culprit(minfo, labels, config.max_correlation)
                    if culprit is None:
                        raise
                    raise CompatibilityError(
                        exc.problem, parameters=(culprit, *exc.parameters)
                    ) from None
                # A confounded pair of states (e.g. u0 and wind_n with the airspeed bias and
                # scale factor free) is left to the identifiability rule, which fixes the
                # sensor parameter behind it (the steps are damped, ``_step``).
                warnings = [f"{', '.join(exc.parameters)}: {exc.problem}"]
        d = np.sqrt(np.diag(minfo))
        mn = minfo / np.outer(d, d)
        step = _step(mn, gram[1:, 0] / d) / d
        se = np.sqrt(np.diag(normalised_inverse(mn))) / d
        x = x + step
        # States of the residual at the new x (the filter is linear in the data).
        cols = np.r_[1.0, -step]
        x_post = out["x_post"] @ cols
        x_prior = out["x_prior"] @ cols
        xs, ps, lag = _smooth(x_post, x_prior, out["p_post"], out["p_prior"], out["phi_b"])
        r_new = cur[:, :, 0] - cur[:, :, 1:] @ step
        new = _em_noise(model, order, r_new, mask, out["heff"], xs, ps, lag, noise)
        change = max(
            [abs(np.sqrt(new.rvar[o] / noise.rvar[o]) - 1.0) for o in order]
            + [abs(new.sigma - noise.sigma) / max(noise.sigma, 0.1)]
            + [abs(new.tau / noise.tau - 1.0) * 0.2 * min(1.0, noise.sigma / 0.1)]
        )
        calm = new.sigma <= SIGMA_FLOOR and noise.sigma <= 1.5 * SIGMA_FLOOR
        noise = new
        small = bool(np.all(np.abs(step) < 1e-2 * np.maximum(se, 1e-300)))
        if np.any(np.abs(x - lin_x) > config.filter_relinearise * np.maximum(se, 1e-300)):
            model, res = linearise(x)
            lin_x = x.copy()
        if small and (change < config.filter_tolerance or calm):
            converged = True
            break
    # Final pass at the estimate (linearised there) for the statistics and the states.
    if np.any(x != lin_x):
        model, res = linearise(x)
    consider = {nm: float(v) for nm, v in (consider or {}).items() if nm not in labels}
    columns = res
    if consider:
        ext, x_ext, free_pos, _, prior = _extended_problem(prob, x, consider)
        cons_pos = np.setdiff1d(np.arange(ext.size), free_pos)
        _, sens_ext = ext.evaluate(x_ext, 0, sensitivities=True)
        assert sens_ext is not None
        extra = np.zeros((n, len(order), len(cons_pos)))
        for j, o in enumerate(order):
            ok = mask[:, j] > 0
            extra[ok, j] = sens_ext[o][ok][:, cons_pos]
        columns = np.concatenate([res, extra], axis=2)
    out = _forward(model, order, columns, mask, noise, q_rates, q_accel)
    nf = len(labels)
    minfo = out["gram"][1 : 1 + nf, 1 : 1 + nf]
    d = np.sqrt(np.diag(minfo))
    cov = normalised_inverse(minfo / np.outer(d, d)) / np.outer(d, d)
    se = np.sqrt(np.diag(cov))
    cov_plain = se_plain = None
    if consider:
        # the Gram's columns in the extended problem's order (free, then consider positions)
        where = np.empty(ext.size, dtype=int)
        where[free_pos] = np.arange(nf)
        where[cons_pos] = nf + np.arange(len(cons_pos))
        m_ext = out["gram"][1:, 1:][np.ix_(where, where)]
        cov_plain, se_plain = cov, se
        cov = cov + _consider_share(ext, m_ext, free_pos, prior)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    cov_gust = _gust_spread(model, order, res, mask, noise, q_rates, q_accel)
    x0 = out["x_post"][:, :, 0]
    xs, _, _ = _smooth(x0, out["x_prior"][:, :, 0], out["p_post"], out["p_prior"], out["phi_b"])
    smoothed = np.matmul(out["phi_in"], xs[model.blk][:, :, None])[:, :, 0]
    pred_prior = np.matmul(out["heff"], out["x_prior"][model.blk, :, :1])[:, :, 0]
    innov = {}
    for j, o in enumerate(order):
        v = res[:, j, 0] - pred_prior[:, j]
        innov[o] = np.where(mask[:, j] > 0, v, np.nan)
    return (
        FilterErrorFit(
            names=labels,
            values=x,
            std_errors=se,
            covariance=cov,
            information=minfo,
            values_by_segment=(prob.segment_values(x, 0),),
            noise_variance=dict(noise.rvar),
            sigma=noise.sigma,
            tau=noise.tau,
            iterations=it,
            converged=converged,
            warnings=tuple(warnings),
            smoothed=smoothed,
            innovations=innov,
            nominal=model.nominal,
            rows=model.rows,
            order=tuple(order),
            covariance_gust=cov_gust,
            std_errors_plain=se_plain,
            covariance_plain=cov_plain,
            considered=consider or None,
        ),
        noise,
    )


def _true_signals(fit: FilterErrorFit, seg: SegmentData, values: Mapping[str, float],
                  config: CompatibilityConfig) -> dict[str, np.ndarray]:  # fmt: skip
    """Reconstructed true signals at the CG: the nominal ones plus the smoothed error state
    (first order), and the wind time history (constant wind plus the smoothed gust)."""
    batch = {k: np.array([float(v)]) for k, v in values.items()}
    y = simulate(seg, batch, geometry=config.geometry, gravity=config.gravity, full=True)
    true = {k[5:]: a[0] for k, a in y.items() if k.startswith("true_")}
    x = fit.smoothed
    nb: dict[str, np.ndarray] = {}
    simulate(seg, batch, geometry=config.geometry, gravity=config.gravity, keep=nb)
    c = np.moveaxis(nb["c"][:, :, 0, :], -1, 0)
    va = nb["va_n"][:, 0, :].T
    s, dv, g = x[:, _S], x[:, _V], x[:, _G]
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
    out["h"] = true["h"] + x[:, _H]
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


def reconstruct_filter_error(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    *,
    config: CompatibilityConfig | None = None,
    prior_std_errors: Mapping[str, float] | None = None,
) -> CompatibilityResult:
    """Flight-path reconstruction of one maneuver by the filter-error method (turbulent air).

    Inputs as ``reconstruct`` (``prior_std_errors`` too: the consider covariance of fixed
    parameters); the same free sets, identifiability rule and verdict. The
    result's ``predicted`` outputs include the smoothed gust and error states,
    ``reconstructed`` adds the wind time history ``wind_n wind_e wind_d``, ``fits`` hold the
    innovation RMS per output, and the first warning names the method with the estimated
    turbulence intensity and time constant.
    """
    return run_filter_error(t, channels, config=config, prior_std_errors=prior_std_errors)[0]


def run_filter_error(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    *,
    config: CompatibilityConfig | None = None,
    prior_std_errors: Mapping[str, float] | None = None,
) -> tuple[CompatibilityResult, dict[str, object]]:
    """``reconstruct_filter_error`` and its figures: ``turbulence_sigma`` [m/s],
    ``turbulence_tau`` [s], ``filter_iterations``, ``gust_model_std_errors`` (per sensor
    parameter, the gust-model sensitivity the verdict considers, ``_gust_spread``)."""
    config = config or CompatibilityConfig()
    p = _setup(t, channels, config)
    t, inputs, outputs, sources = p.t, p.inputs, p.outputs, p.sources
    fit_outputs, sample_notes = p.fit_outputs, p.sample_notes
    global_free, local_free = p.global_free, p.local_free
    sensor = {n_: PARAMETERS[n_].nominal for n_ in global_names()}
    sensor.update({k: float(v) for k, v in config.values.items() if k in sensor})
    accel = np.column_stack([inputs[c] for c in ACCEL_CHANNELS])
    rates = np.column_stack([inputs[c] for c in GYRO_CHANNELS])
    seg = SegmentData(
        t=t,
        accel=accel,
        rates=rates,
        rates_dot=smoothed_derivative(t, rates, config.omegadot_window_s),
        outputs=fit_outputs,
        alpha_at_vane=sources.get("alpha") == "alpha_vane",
        beta_at_vane=sources.get("beta") == "beta_vane",
    )
    start = {**sensor, **_start_locals(outputs, sensor, config.values, local_free)}
    # Parameters fixed as unidentifiable (by the check in the fit, then by the rule).
    reasons: dict[str, str] = {}
    noise: _Noise | None = None
    priors = _Priors(config, prior_std_errors)  # consider parameters, as output error

    def fit_with(gfree: tuple[str, ...], lfree: tuple[str, ...]):
        nonlocal noise
        while True:
            try:
                with np.errstate(invalid="ignore", divide="ignore"):
                    fit, noise = fit_filter_error(
                        seg, start, gfree + lfree, config, noise,
                        consider=priors.outside(gfree + lfree),
                    )  # fmt: skip
                return fit, gfree
            except CompatibilityError as exc:
                drop = None if config.free is not None else _first_to_fix(exc.parameters)
                if drop is None:
                    raise
                gfree = tuple(n for n in gfree if n != drop)
                start[drop] = sensor[drop]  # not a warm-start estimate of an earlier round
                priors.fix(drop)
                reasons[drop] = (
                    f"fixed at {sensor[drop]:g}: not identifiable from this maneuver "
                    f"(with {', '.join(n for n in exc.parameters if n != drop)})"
                )

    fit, global_free = fit_with(global_free, local_free)
    if config.free is None and config.identify:
        for _ in range(3):
            proxy = OutputErrorFit(
                names=fit.names, values=fit.values, std_errors=fit.std_errors,
                covariance=fit.covariance, noise_variance=fit.noise_variance,
                values_by_segment=fit.values_by_segment, iterations=fit.iterations,
                converged=fit.converged, cost=0.0, warnings=fit.warnings,
                information=fit.information, std_errors_plain=fit.std_errors_plain,
            )  # fmt: skip
            drops = _unidentified(proxy, config)
            if not drops:
                break
            for name, why in drops.items():
                value = float(config.values.get(name, PARAMETERS[name].nominal))
                start[name] = value
                reasons[name] = f"fixed at {value:.4g}: {why}"
                priors.fix(name)
            global_free = tuple(n for n in global_free if n not in drops)
            local_free = tuple(n for n in local_free if n not in drops)
            # Warm start: the parameters still free from the last estimate (the noise
            # parameters carry over in fit_with).
            prev = fit.values_by_segment[0]
            start.update({n: prev[n] for n in (*global_free, *local_free)})
            fit, global_free = fit_with(global_free, local_free)
    values = fit.values_by_segment[0]
    se_by = dict(zip(fit.names, fit.std_errors, strict=True))
    se_plain = fit.std_errors if fit.std_errors_plain is None else fit.std_errors_plain
    plain_by = dict(zip(fit.names, se_plain, strict=True))
    # The estimates' sensitivity to the gust model: a consider part for the verdict only (the
    # standard errors hold the fixed parameters' consider part, not the gust model's).
    gust_se = {}
    if fit.covariance_gust is not None:
        gust_se = dict(zip(fit.names, np.sqrt(np.diag(fit.covariance_gust)), strict=True))
    given = set(config.values) | set(config.fixed) | set(reasons)
    params: list[ParameterEstimate] = []
    for name in (*global_names(), *local_names()):
        spec = PARAMETERS[name]
        free = name in global_free or name in local_free
        if free or name in given:
            params.append(
                ParameterEstimate(
                    name=name, value=values[name], std_error=float(se_by.get(name, np.nan)),
                    std_error_plain=float(plain_by.get(name, np.nan)), unit=spec.unit,
                    free=free, channel=spec.channel, reason=reasons.get(name),
                )
            )  # fmt: skip
    # Predicted sensor readings: nominal plus the smoothed error state through the rows.
    predicted = {}
    for j, o in enumerate(fit.order):
        predicted[o] = fit.nominal[o] + np.einsum("ni,ni->n", fit.rows[:, j], fit.smoothed)
    reconstructed = _true_signals(fit, seg, values, config)
    fits = []
    for name, z in outputs.items():
        v = fit.innovations[name]
        ok = np.isfinite(v)
        y = predicted[name]
        rms = float(np.sqrt(np.mean(v[ok] ** 2)))
        denom = float(np.sqrt(np.mean(z[ok] ** 2)) + np.sqrt(np.mean(y[ok] ** 2)))
        fits.append(ChannelFit(name=name, source=sources[name], rms=rms, n_samples=int(ok.sum()),
                               tic=rms / denom if denom > 0 else float("nan")))  # fmt: skip
    checks, verdict = judge(
        params, fits, config.limits, converged=fit.converged, gust_model=gust_se
    )
    sensor_final = {k: v for k, v in values.items() if k in sensor}
    note = (
        f"filter error: turbulence sigma {fit.sigma:.3g} m/s, time constant {fit.tau:.3g} s"
        f" ({fit.iterations} iterations)"
    )
    result = assemble_result(
        p, channels, config, fit, params, fits, checks, verdict, predicted, reconstructed,
        sensor_final, windows=((float(t[0]), float(t[-1])),),
        warnings=(note, *sample_notes, *(f"{n} {why}" for n, why in reasons.items()),
                  *fit.warnings),
    )  # fmt: skip
    figures: dict[str, object] = {
        "turbulence_sigma": float(fit.sigma),
        "turbulence_tau": float(fit.tau),
        "filter_iterations": int(fit.iterations),
        "gust_model_std_errors": {
            n: float(v) for n, v in gust_se.items() if PARAMETERS[n].channel is not None
        },
    }
    return result, figures
