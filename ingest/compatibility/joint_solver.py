"""Block Gauss-Newton of a joint output-error fit: shared parameters plus per-maneuver blocks.

Each maneuver k is a one-window problem of the single-maneuver estimator (``estimator.Problem``)
whose free names are the shared parameters it sees (positions ``shared`` in the shared vector)
followed by its own (initial states, wind, per-maneuver sensor parameters). Its information
A_k = S_k' R_k^-1 S_k and gradient are those of ``estimator.information_matrix``, R_k its own noise
covariance re-estimated after every accepted step. The normal equations are solved by
eliminating the per-maneuver blocks (Schur complement):
    (M_ss - sum_k A_sl,k A_ll,k^-1 A_ls,k) d_s = g_s - sum_k A_sl,k A_ll,k^-1 g_l,k,
    d_l,k = A_ll,k^-1 (g_l,k - A_ls,k d_s),
so one iteration costs one evaluation per maneuver plus a solve of the shared size: linear in
the number of maneuvers. Levenberg-Marquardt damping on the unit-diagonal scaled system.
Covariances: C_ss = (reduced M)^-1, C_ll,k = A_ll^-1 + B_k C_ss B_k' (B_k = A_ll^-1 A_ls),
plus the exact linearised share of white noise on the measured inputs
(``estimator.scaled_input_gradients``), for the shared and the per-maneuver parameters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .estimator import (
    Problem,
    check_identifiable,
    gram_matrix,
    information_matrix,
    output_noise_variance,
    output_residuals,
    residual_correlation_information,
    scaled_input_gradients,
    weighted_cost,
)

__all__ = [
    "Block",
    "BlockSolution",
    "damped_step",
    "reduced_information",
    "scaled_inverse",
    "solve_blocks",
    "split_blocks",
]


@dataclass
class Block:
    """One maneuver: its one-window problem (free names: ``prob.gf`` shared, ``prob.lf`` own),
    the positions of ``prob.gf`` in the shared vector, and its noise variance per output."""

    prob: Problem
    shared: np.ndarray
    rvar: dict[str, float] = field(default_factory=dict)

    def vector(self, xs: np.ndarray, xl: np.ndarray) -> np.ndarray:
        return np.concatenate((xs[self.shared], xl))


@dataclass(frozen=True)
class BlockSolution:
    """Estimates, covariances and statistics of a joint fit.

    ``cov_shared``: covariance of the shared parameters (with the input-noise share);
    ``cov_local[k]``: of maneuver k's own parameters; ``contribution[k]``: the diagonal of the
    information maneuver k gives the shared parameters once its own are eliminated (the
    rows sum to the reduced information's diagonal); ``information``: the reduced
    information of the shared parameters; ``residuals[k]``: maneuver k's output residuals;
    ``parts[k]`` and ``scores[k]``: maneuver k's reduced information and reduced gradient
    over its shared parameters (``Block.shared`` order) at the estimate, ``noise_parts[k]``
    the covariance of that gradient from the input noise (for consistency tests of one
    maneuver against the others); ``cov_plain``: ``cov_shared`` without the input noise.
    """

    xs: np.ndarray
    xl: tuple[np.ndarray, ...]
    cov_shared: np.ndarray
    cov_local: tuple[np.ndarray, ...]
    contribution: np.ndarray
    information: np.ndarray
    rvar: tuple[dict[str, float], ...]
    residuals: tuple[dict[str, np.ndarray], ...]
    iterations: int
    converged: bool
    warnings: tuple[str, ...]
    parts: tuple[np.ndarray, ...] = ()
    scores: tuple[np.ndarray, ...] = ()
    noise_parts: tuple[np.ndarray, ...] = ()
    cov_plain: np.ndarray | None = None


def split_blocks(a: np.ndarray, ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return a[:ns, :ns], a[:ns, ns:], a[ns:, ns:]


def reduced_information(
    blocks: Sequence[Block], lin: Sequence[tuple[np.ndarray, np.ndarray]], size: int
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Reduced information of the shared parameters, reduced gradient, and each maneuver's
    reduced information (its contribution)."""
    s = np.zeros((size, size))
    r = np.zeros(size)
    parts = []
    for b, (a, g) in zip(blocks, lin, strict=True):
        ns = len(b.shared)
        a_ss, a_sl, a_ll = split_blocks(a, ns)
        inv = scaled_inverse(a_ll)
        x = a_sl @ inv
        part = a_ss - x @ a_sl.T
        s[np.ix_(b.shared, b.shared)] += part
        r[b.shared] += g[:ns] - x @ g[ns:]
        parts.append(part)
    return s, r, parts


def scaled_inverse(a: np.ndarray) -> np.ndarray:
    """Inverse of a small information block, scaled to unit diagonal (a tiny ridge: a
    direction the data do not see gets a huge variance, not zero)."""
    if a.size == 0:
        return a.copy()
    d = np.sqrt(np.clip(np.diag(a), 1e-300, None))
    return np.linalg.inv(a / np.outer(d, d) + 1e-10 * np.eye(len(d))) / np.outer(d, d)


def damped_step(
    blocks: Sequence[Block],
    lin: Sequence[tuple[np.ndarray, np.ndarray]],
    size: int,
    lam: float,
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Damped Gauss-Newton step (shared, per maneuver) and the shared scaling."""
    diag = np.zeros(size)
    for b, (a, _) in zip(blocks, lin, strict=True):
        diag[b.shared] += np.diag(a)[: len(b.shared)]
    ds = np.sqrt(np.clip(diag, 1e-300, None))
    s = lam * np.eye(size)
    r = np.zeros(size)
    keep = []
    for b, (a, g) in zip(blocks, lin, strict=True):
        ns = len(b.shared)
        a_ss, a_sl, a_ll = split_blocks(a, ns)
        d_s = ds[b.shared]
        dl = np.sqrt(np.clip(np.diag(a_ll), 1e-300, None))
        all_n = a_ll / np.outer(dl, dl) + lam * np.eye(len(dl))
        asl_n = a_sl / np.outer(d_s, dl)
        gl_n = g[ns:] / dl
        sol = np.linalg.solve(all_n, np.column_stack((asl_n.T, gl_n))) if len(dl) else None
        s[np.ix_(b.shared, b.shared)] += a_ss / np.outer(d_s, d_s)
        r[b.shared] += g[:ns] / d_s
        if sol is not None:
            s[np.ix_(b.shared, b.shared)] -= asl_n @ sol[:, :-1]
            r[b.shared] -= asl_n @ sol[:, -1]
        keep.append((sol, dl))
    step_n = np.linalg.solve(s, r) if size else np.zeros(0)
    steps = []
    for b, (sol, dl) in zip(blocks, keep, strict=True):
        if sol is None:
            steps.append(np.zeros(0))
            continue
        steps.append((sol[:, -1] - sol[:, :-1] @ step_n[b.shared]) / dl)
    return step_n / ds, steps, ds


def _cost(blocks: Sequence[Block], xs: np.ndarray, xl: Sequence[np.ndarray]) -> tuple[float, list]:
    """Weighted cost at (xs, xl) and each maneuver's residuals."""
    total, res = 0.0, []
    for b, x in zip(blocks, xl, strict=True):
        r = output_residuals(b.prob, b.vector(xs, x))
        total += weighted_cost(r, b.rvar)
        res.append(r)
    return total, res


def _ml(blocks: Sequence[Block]) -> float:
    return sum(
        0.5 * sum(b.prob.nobs[n] * np.log(b.rvar[n]) for n in b.prob.outputs) for b in blocks
    )


def solve_blocks(
    blocks: Sequence[Block],
    xs0: np.ndarray,
    xl0: Sequence[np.ndarray],
    *,
    labels: Sequence[str],
    max_iterations: int = 30,
    tolerance: float = 1e-8,
    max_correlation: float = 0.99999,
    input_noise: bool = True,
    colored_lag: float | None = None,
) -> BlockSolution:
    """Estimate the shared (``xs0``, named ``labels``) and per-maneuver (``xl0``) parameters.

    ``colored_lag``: correct the shared parameters' covariance for residual autocorrelation
    (lags up to that fraction of each maneuver; ``estimator.residual_correlation_information``
    per maneuver, reduced as the information is: C = S^-1 (sum T_k C_k T_k') S^-1).

    Raises ``CompatibilityError`` (naming shared labels) when the reduced information shows
    shared parameters without influence or linearly dependent on others."""
    size = len(xs0)
    xs, xl = np.array(xs0, float), [np.array(x, float) for x in xl0]
    for b, x in zip(blocks, xl, strict=True):
        b.rvar = output_noise_variance(b.prob, output_residuals(b.prob, b.vector(xs, x)))
    lam, ml_cost, converged, it = 1e-3, np.inf, False, 0
    warnings: list[str] = []
    for it in range(1, max_iterations + 1):
        lin, cost = [], 0.0
        for b, x in zip(blocks, xl, strict=True):
            m, g, res = information_matrix(b.prob, b.vector(xs, x), b.rvar)
            lin.append((m, g))
            cost += weighted_cost(res, b.rvar)
        if it == 1 and size:
            warnings = check_identifiable(
                reduced_information(blocks, lin, size)[0], labels, max_correlation
            )
        accepted = False
        for _ in range(12):
            step_s, steps_l, ds = damped_step(blocks, lin, size, lam)
            xs_try = xs + step_s
            xl_try = [x + d for x, d in zip(xl, steps_l, strict=True)]
            try:
                cost_try, res_try = _cost(blocks, xs_try, xl_try)
            except FloatingPointError:
                lam *= 10.0
                continue
            if np.isfinite(cost_try) and cost_try <= cost:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            _, r, _ = reduced_information(blocks, lin, size)
            d = np.sqrt(np.clip(np.diag(reduced_information(blocks, lin, size)[0]), 1e-300, None))
            converged = bool(np.max(np.abs(r / d), initial=0.0) < 1e-6 * max(1.0, cost))
            break
        lam = max(lam / 10.0, 1e-9)
        xs, xl = xs_try, xl_try
        for b, r in zip(blocks, res_try, strict=True):
            b.rvar = output_noise_variance(b.prob, r)
        ml_new = _ml(blocks)
        dls = [np.sqrt(np.clip(np.diag(a)[len(b.shared) :], 0, None)) for b, (a, _) in
               zip(blocks, lin, strict=True)]  # fmt: skip
        small = bool(np.all(np.abs(step_s) * ds < 1e-3)) and all(
            bool(np.all(np.abs(d) * dl < 1e-3)) for d, dl in zip(steps_l, dls, strict=True)
        )
        if small or abs(ml_cost - ml_new) < tolerance * max(1.0, abs(ml_new)):
            converged, ml_cost = True, ml_new
            break
        ml_cost = ml_new
    return _statistics(blocks, xs, xl, size, it, converged, warnings, input_noise, colored_lag)


def _statistics(
    blocks: Sequence[Block],
    xs: np.ndarray,
    xl: Sequence[np.ndarray],
    size: int,
    iterations: int,
    converged: bool,
    warnings: list[str],
    input_noise: bool,
    colored_lag: float | None = None,
) -> BlockSolution:
    """Covariances and information shares at the estimate."""
    lin, evals, res = [], [], []
    for b, x in zip(blocks, xl, strict=True):
        ev: list = []
        m, g, r = information_matrix(b.prob, b.vector(xs, x), b.rvar, ev)
        lin.append((m, g))
        evals.append(ev[0])
        res.append(r[0])
    s, _, parts = reduced_information(blocks, lin, size)
    c = scaled_inverse(s) if size else np.zeros((0, 0))
    contribution = np.zeros((len(blocks), size))
    bs, ill, scores = [], [], []
    for k, (b, (a, g), part) in enumerate(zip(blocks, lin, parts, strict=True)):
        contribution[k, b.shared] = np.diag(part)
        ns = len(b.shared)
        _, a_sl, a_ll = split_blocks(a, ns)
        inv = scaled_inverse(a_ll)
        ill.append(inv)
        bs.append(inv @ a_sl.T)
        scores.append(g[:ns] - a_sl @ (inv @ g[ns:]))
    cov_local = [
        inv + bk @ c[np.ix_(b.shared, b.shared)] @ bk.T
        for b, inv, bk in zip(blocks, ill, bs, strict=True)
    ]
    if colored_lag is not None and size:
        wc = np.zeros((size, size))
        for b, x, bk in zip(blocks, xl, bs, strict=True):
            ck = residual_correlation_information(b.prob, b.vector(xs, x), b.rvar, colored_lag)
            t = np.hstack((np.eye(len(b.shared)), -bk.T))
            wc[np.ix_(b.shared, b.shared)] += t @ ck @ t.T
        c = c @ wc @ c.T
    noise_parts: list[np.ndarray] = []
    c_plain = c
    if input_noise:
        qs = []
        w = np.zeros((size, size))
        for b, x, (_, sens), bk in zip(blocks, xl, evals, bs, strict=True):
            seg = b.prob.segments[0]
            weights = {
                o: np.where(b.prob.masks[0][o], sens[o].T, 0.0) / b.rvar[o] for o in seg.outputs
            }
            gk = scaled_input_gradients(b.prob, 0, b.prob.segment_values(b.vector(xs, x), 0),
                                         weights)  # fmt: skip
            q = gram_matrix(gk.T)
            ns = len(b.shared)
            t = np.hstack((np.eye(ns), -bk.T))  # eliminates the maneuver's own parameters
            w[np.ix_(b.shared, b.shared)] += t @ q @ t.T
            qs.append((q, t))
            noise_parts.append(t @ q @ t.T)
        v = c @ w @ c.T
        for k, (b, (q, t), inv, bk) in enumerate(zip(blocks, qs, ill, bs, strict=True)):
            ns = len(b.shared)
            c_kk = c[np.ix_(b.shared, b.shared)]
            cross = inv @ q[ns:, :] @ t.T @ c_kk.T @ bk.T
            own = inv @ q[ns:, ns:] @ inv + bk @ v[np.ix_(b.shared, b.shared)] @ bk.T
            cov_local[k] = cov_local[k] + own - cross - cross.T
        c = c + v
    return BlockSolution(
        xs=xs,
        xl=tuple(xl),
        cov_shared=c,
        cov_local=tuple(cov_local),
        contribution=contribution,
        information=s,
        rvar=tuple(dict(b.rvar) for b in blocks),
        residuals=tuple(res),
        iterations=iterations,
        converged=converged,
        warnings=tuple(warnings),
        parts=tuple(parts),
        scores=tuple(scores),
        noise_parts=tuple(noise_parts),
        cov_plain=c_plain,
    )
