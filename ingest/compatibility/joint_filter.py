"""Filter-error stage of a joint fit: turbulent maneuvers through the Kalman filter.

After the output-error joint fit (``joint_solver.solve_blocks``) converges, the maneuvers
named turbulent get the filter-error method of ``filter_error`` (gust as Gauss-Markov
states, inertial-sensor noise as process noise, noise parameters by expectation-
maximisation), each with its own noise parameters; the calm ones keep output error with
their noise covariance. Every iteration takes from each maneuver its information and
gradient — the filtered Gram of residual and sensitivities
(``filter_kalman.filter_forward``) for a turbulent one, ``estimator._information`` for a
calm one — and solves the shared and per-maneuver steps by the same Schur complement
(``joint_solver._step``). Standard errors:
the reduced information's inverse (the filter's innovations carry the gust) plus the calm
maneuvers' input-noise share of the output-error stage (a turbulent maneuver's input noise
is process noise of its filter).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .config import CompatibilityConfig
from .estimator import check_identifiable, information_matrix, input_noise_sigma
from .filter_kalman import em_noise, filter_forward, rts_smooth
from .filter_model import SIGMA_FLOOR, ErrorModel, Noise, initial_noise, linearise_block
from .joint_solver import (
    Block,
    BlockSolution,
    damped_step,
    reduced_information,
    scaled_inverse,
    split_blocks,
)

__all__ = ["refine_filter_error"]


@dataclass
class _State:
    """Filter-error state of one turbulent maneuver."""

    model: ErrorModel
    res: np.ndarray
    lin_x: np.ndarray
    noise: Noise
    mask: np.ndarray
    order: tuple[str, ...]
    q_rates: np.ndarray
    q_accel: np.ndarray
    block: int


def _start(b: Block, x: np.ndarray, config: CompatibilityConfig) -> _State:
    seg = b.prob.segments[0]
    order = tuple(o for o in b.prob.outputs if o != "qc")  # the filter models no qc output
    mask = np.column_stack([np.isfinite(np.asarray(seg.outputs[o], float)) for o in order])
    mask = mask.astype(float)
    dt = float(np.median(np.diff(seg.t)))
    blk = max(1, int(round(config.filter_block_s / dt)))
    model, res = linearise_block(b.prob, x, order, mask, blk)
    noise = initial_noise(seg, order, mask, config, float(np.nanmedian(seg.outputs["vtas"])))
    return _State(model, res, x.copy(), noise, mask, order,
                  (input_noise_sigma(seg.rates) ** 2) * dt,
                  (input_noise_sigma(seg.accel) ** 2) * dt, blk)  # fmt: skip


def _filtered(st: _State, x: np.ndarray) -> tuple[dict, np.ndarray]:
    cur = st.res.copy()
    cur[:, :, 0] -= st.res[:, :, 1:] @ (x - st.lin_x)
    return filter_forward(st.model, st.order, cur, st.mask, st.noise, st.q_rates, st.q_accel), cur


def refine_filter_error(
    blocks: Sequence[Block],
    oe: BlockSolution,
    turbulent: Sequence[bool],
    *,
    labels: Sequence[str],
    config: CompatibilityConfig,
) -> BlockSolution:
    """The joint estimate with the ``turbulent`` maneuvers by filter error, from the output-
    error solution ``oe``."""
    size = len(oe.xs)
    xs, xl = oe.xs.copy(), [x.copy() for x in oe.xl]
    states: list[_State | None] = [
        _start(b, b.vector(xs, x), config) if rough else None
        for b, x, rough in zip(blocks, xl, turbulent, strict=True)
    ]
    converged, it = False, 0
    warnings: list[str] = list(oe.warnings)
    for it in range(1, config.filter_iterations + 1):
        lin, outs = [], []
        for b, x, st in zip(blocks, xl, states, strict=True):
            xk = b.vector(xs, x)
            if st is None:
                m, g, _ = information_matrix(b.prob, xk, b.rvar)
                lin.append((m, g))
                outs.append(None)
                continue
            out, cur = _filtered(st, xk)
            lin.append((out["gram"][1:, 1:], out["gram"][1:, 0]))
            outs.append((out, cur))
        if it == 1 and size:
            check_identifiable(
                reduced_information(blocks, lin, size)[0], labels, config.max_correlation
            )
        step_s, steps_l, _ = damped_step(blocks, lin, size, 1e-6)
        xs = xs + step_s
        xl = [x + d for x, d in zip(xl, steps_l, strict=True)]
        small, change = True, 0.0
        for k, (b, st, o) in enumerate(zip(blocks, states, outs, strict=True)):
            a, _ = lin[k]
            se = np.sqrt(np.clip(np.diag(scaled_inverse(a)), 1e-300, None))
            stepk = np.concatenate((step_s[b.shared], steps_l[k]))
            small = small and bool(np.all(np.abs(stepk) < 1e-2 * se))
            if st is None or o is None:
                continue
            out, cur = o
            cols = np.r_[1.0, -stepk]
            xsm, ps, lag = rts_smooth(out["x_post"] @ cols, out["x_prior"] @ cols, out["p_post"],
                                      out["p_prior"], out["phi_b"])  # fmt: skip
            r_new = cur[:, :, 0] - cur[:, :, 1:] @ stepk
            new = em_noise(st.model, st.order, r_new, st.mask, out["heff"], xsm, ps, lag,
                           st.noise)  # fmt: skip
            calm = new.sigma <= SIGMA_FLOOR and st.noise.sigma <= 1.5 * SIGMA_FLOOR
            if not calm:
                change = max(
                    change,
                    *(abs(np.sqrt(new.rvar[n] / st.noise.rvar[n]) - 1.0) for n in st.order),
                    abs(new.sigma - st.noise.sigma) / max(st.noise.sigma, 0.1),
                )
            st.noise = new
            xk = b.vector(xs, xl[k])
            if np.any(np.abs(xk - st.lin_x) > config.filter_relinearise * se):
                st.model, st.res = linearise_block(b.prob, xk, st.order, st.mask, st.block)
                st.lin_x = xk.copy()
        if small and change < config.filter_tolerance:
            converged = True
            break
    if not converged:
        warnings.append("filter-error iterations did not converge")
    return _final(blocks, states, xs, xl, size, it, converged, warnings, oe)


def _final(
    blocks: Sequence[Block],
    states: Sequence[_State | None],
    xs: np.ndarray,
    xl: Sequence[np.ndarray],
    size: int,
    iterations: int,
    converged: bool,
    warnings: list[str],
    oe: BlockSolution,
) -> BlockSolution:
    """Statistics at the estimate (each filter re-linearised there)."""
    lin, res, rvar = [], [], []
    for b, x, st in zip(blocks, xl, states, strict=True):
        xk = b.vector(xs, x)
        if st is None:
            m, g, r = information_matrix(b.prob, xk, b.rvar)
            lin.append((m, g))
            res.append(r[0])
            rvar.append(dict(b.rvar))
            continue
        st.model, st.res = linearise_block(b.prob, xk, st.order, st.mask, st.block)
        st.lin_x = xk.copy()
        out, cur = _filtered(st, xk)
        lin.append((out["gram"][1:, 1:], out["gram"][1:, 0]))
        pred = np.matmul(out["heff"], out["x_prior"][st.model.blk, :, :1])[:, :, 0]
        res.append({o: np.where(st.mask[:, j] > 0, cur[:, j, 0] - pred[:, j], 0.0)
                    for j, o in enumerate(st.order)})  # fmt: skip
        rvar.append(dict(st.noise.rvar))
    s, _, parts = reduced_information(blocks, lin, size)
    c = scaled_inverse(s) if size else np.zeros((0, 0))
    # the calm maneuvers' input-noise share, as in the output-error stage
    w = np.zeros((size, size))
    noise_parts = []
    for k, (b, st) in enumerate(zip(blocks, states, strict=True)):
        q = oe.noise_parts[k] if st is None and oe.noise_parts else np.zeros((len(b.shared),) * 2)
        w[np.ix_(b.shared, b.shared)] += q
        noise_parts.append(q)
    c_plain, c = c, c + c @ w @ c.T
    contribution = np.zeros((len(blocks), size))
    cov_local, scores = [], []
    for k, (b, (a, g), part) in enumerate(zip(blocks, lin, parts, strict=True)):
        contribution[k, b.shared] = np.diag(part)
        _, a_sl, a_ll = split_blocks(a, len(b.shared))
        inv = scaled_inverse(a_ll)
        bk = inv @ a_sl.T
        cov_local.append(inv + bk @ c_plain[np.ix_(b.shared, b.shared)] @ bk.T)
        scores.append(g[: len(b.shared)] - a_sl @ (inv @ g[len(b.shared) :]))
    return BlockSolution(
        xs=xs, xl=tuple(xl), cov_shared=c, cov_local=tuple(cov_local),
        contribution=contribution, information=s, rvar=tuple(rvar), residuals=tuple(res),
        iterations=oe.iterations + iterations, converged=converged, warnings=tuple(warnings),
        parts=tuple(parts), scores=tuple(scores), noise_parts=tuple(noise_parts),
        cov_plain=c_plain,
    )  # fmt: skip
