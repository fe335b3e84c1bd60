"""Filter error: the block Kalman filter, the Rauch-Tung-Striebel smoother and the
expectation-maximisation step of the noise parameters."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .estimator import NOISE_FLOOR, gram_matrix
from .filter_model import ATT, GUST, NX, SIGMA_FLOOR, TAU_RANGE, VEL, ErrorModel, Noise, transition


def filter_forward(
    model: ErrorModel,
    order: Sequence[str],
    resid: np.ndarray,
    mask: np.ndarray,
    noise: Noise,
    q_rates: np.ndarray,
    q_accel: np.ndarray,
) -> dict[str, np.ndarray]:
    """Block Kalman filter over the columns of resid (N, p, C): returns what the likelihood,
    the Gauss-Newton step and the smoother need."""
    n, p, ncol = resid.shape
    sd = np.sqrt(np.array([noise.rvar[o] for o in order]))
    decay_in = np.exp(-model.dt_in / noise.tau)
    phi_in = transition(model.f_in, model.g_in, model.dt_in, decay_in)  # (N, 10, 10)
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
    phi_b = transition(model.f_end, model.g_end, model.t_block, decay)
    q = np.zeros((nb, NX, NX))
    cs = model.c_start
    tb = model.t_block
    q[:, ATT, ATT] = np.matmul(cs * q_rates, np.swapaxes(cs, 1, 2)) * tb[:, None, None]
    qa = np.matmul(cs * q_accel, np.swapaxes(cs, 1, 2))
    q[:, VEL, VEL] = qa * tb[:, None, None]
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
    pm[GUST, GUST] = np.eye(3) * noise.sigma**2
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
    ee = gram_matrix(we.reshape(n * p, ncol))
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


def rts_smooth(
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


def em_noise(
    model: ErrorModel,
    order: Sequence[str],
    resid: np.ndarray,
    mask: np.ndarray,
    heff: np.ndarray,
    xs: np.ndarray,
    ps: np.ndarray,
    lag: np.ndarray,
    noise: Noise,
) -> Noise:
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
    g = xs[:, GUST]
    pg = ps[:, GUST, GUST]
    s11 = np.einsum("bi,bi->", g[1:], g[1:]) + np.trace(pg[1:], axis1=1, axis2=2).sum()
    s00 = np.einsum("bi,bi->", g[:-1], g[:-1]) + np.trace(pg[:-1], axis1=1, axis2=2).sum()
    s10 = np.einsum("bi,bi->", g[1:], g[:-1]) + np.trace(lag[:, GUST, GUST], axis1=1, axis2=2).sum()
    dtb = float(np.median(model.t_block[:-1])) if len(model.t_block) > 1 else model.t_block[0]
    a = float(np.clip(s10 / max(s00, 1e-300), np.exp(-dtb / TAU_RANGE[0]),
                      np.exp(-dtb / TAU_RANGE[1])))  # fmt: skip
    nq = 3 * (len(g) - 1)
    qv = max((s11 - 2 * a * s10 + a * a * s00) / nq, 0.0)
    sigma = float(np.sqrt(qv / max(1.0 - a * a, 1e-12)))
    tau = float(-dtb / np.log(a))
    return Noise(rvar, max(sigma, SIGMA_FLOOR), tau)
