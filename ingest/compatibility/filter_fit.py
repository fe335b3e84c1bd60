"""Filter error: the estimator loop of one maneuver (Gauss-Newton steps through the filter,
noise parameters by expectation-maximisation, the identifiability check) and its raw result
``FilterErrorFit``, with the gust-model sensitivity of the estimate."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .config import CompatibilityConfig
from .errors import CompatibilityError
from .estimator import (
    Problem,
    check_identifiable,
    consider_share,
    extended_problem,
    input_noise_sigma,
    normalised_inverse,
)
from .filter_kalman import em_noise, filter_forward, rts_smooth
from .filter_model import (
    SIGMA_FLOOR,
    TAU_RANGE,
    ErrorModel,
    Noise,
    initial_noise,
    linearise_block,
)
from .kinematics import SegmentData
from .parameters import PARAMETERS
from .reconstruct import FIX_ORDER, first_to_fix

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
    covariance_gust: np.ndarray | None = None  # gust-model sensitivity part (``gust_spread``)
    std_errors_plain: np.ndarray | None = None
    covariance_plain: np.ndarray | None = None
    considered: Mapping[str, float] | None = None


def gust_spread(
    model: ErrorModel,
    order: Sequence[str],
    res: np.ndarray,
    mask: np.ndarray,
    noise: Noise,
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

    def step(nz: Noise) -> np.ndarray:
        gram = filter_forward(model, order, res, mask, nz, q_rates, q_accel)["gram"]
        m = gram[1:, 1:]
        d = np.sqrt(np.diag(m))
        return damped_step(m / np.outer(d, d), gram[1:, 0] / d) / d

    base = step(noise)
    cov = np.zeros((res.shape[2] - 1,) * 2)
    for f in GUST_TAU_FACTORS:
        tau = float(np.clip(noise.tau * f, *TAU_RANGE))
        s = step(Noise(noise.rvar, noise.sigma, tau)) - base
        cov += np.outer(s, s)
    return cov


def dependent_directions(m: np.ndarray, max_correlation: float) -> int:
    """Number of (almost) linearly dependent directions of an information matrix, by the
    threshold of ``estimator._check_identifiable``."""
    d = np.sqrt(np.diag(m))
    w = np.linalg.eigvalsh(m / np.outer(d, d))
    return int(np.sum(w < (1.0 - max_correlation) * 1e-2 * max(w[-1], 1.0)))


def dependency_culprit(m: np.ndarray, labels: Sequence[str], max_correlation: float) -> str | None:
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
        return dependent_directions(m[np.ix_(keep, keep)], max_correlation)

    cands = [n for n in FIX_ORDER if n in labels]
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


def damped_step(mn: np.ndarray, grad: np.ndarray) -> np.ndarray:
    """Gauss-Newton step in normalised units, ``(mn + DAMPING I)^-1 grad``. Damped: a
    direction the data hardly see (eigenvalue far below 1, e.g. airspeed bias against wind and
    initial air velocity before the identifiability rule has fixed the bias) would otherwise
    take steps far outside the linearisation; undamped, the fit diverged on a 70-s demo
    slowdown (airspeed bias -2.6e8 m/s). Damping changes the path, not the solution."""
    return np.linalg.solve(mn + DAMPING * np.eye(len(grad)), grad)


def fit_filter_error(
    seg: SegmentData,
    start: Mapping[str, float],
    free: Sequence[str],
    config: CompatibilityConfig,
    noise: Noise | None = None,
    consider: Mapping[str, float] | None = None,
) -> tuple[FilterErrorFit, Noise]:
    """Estimate the free parameters of one maneuver by the filter-error method.

    ``consider``: fixed parameters (name -> prior standard deviation) whose uncertainty is
    added to the free estimates' covariance (``estimator._consider_share``), with the
    information matrix of the final filter pass: the filter is linear in the data, so their
    output sensitivities go through it as extra columns beside the free ones'."""
    geometry, gravity = config.geometry, config.gravity
    gfree = tuple(nm for nm in free if not PARAMETERS[nm].local)
    lfree = tuple(nm for nm in free if PARAMETERS[nm].local)
    prob = Problem([seg], [start], gfree, lfree, geometry, gravity)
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

    def linearise(xv: np.ndarray) -> tuple[ErrorModel, np.ndarray]:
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
        out = filter_forward(model, order, cur, mask, noise, q_rates, q_accel)
        gram = out["gram"]
        minfo = gram[1:, 1:]
        if it == 1:
            try:
                warnings = check_identifiable(minfo, labels, config.max_correlation)
            except CompatibilityError as exc:
                if config.free is not None or first_to_fix(exc.parameters):
                    raise
                if "depend" in exc.problem:
                    # Default set: name the sensor parameter whose fixing removes the
                    # dependency (the caller fixes it and fits again), if there is one.
                    culprit = dependency_culprit(minfo, labels, config.max_correlation)
                    if culprit is None:
                        raise
                    raise CompatibilityError(
                        exc.problem, parameters=(culprit, *exc.parameters)
                    ) from None
                # A confounded pair of states (e.g. u0 and wind_n with the airspeed bias and
                # scale factor free) is left to the identifiability rule, which fixes the
                # sensor parameter behind it (the steps are damped, ``damped_step``).
                warnings = [f"{', '.join(exc.parameters)}: {exc.problem}"]
        d = np.sqrt(np.diag(minfo))
        mn = minfo / np.outer(d, d)
        step = damped_step(mn, gram[1:, 0] / d) / d
        se = np.sqrt(np.diag(normalised_inverse(mn))) / d
        x = x + step
        # States of the residual at the new x (the filter is linear in the data).
        cols = np.r_[1.0, -step]
        x_post = out["x_post"] @ cols
        x_prior = out["x_prior"] @ cols
        xs, ps, lag = rts_smooth(x_post, x_prior, out["p_post"], out["p_prior"], out["phi_b"])
        r_new = cur[:, :, 0] - cur[:, :, 1:] @ step
        new = em_noise(model, order, r_new, mask, out["heff"], xs, ps, lag, noise)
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
        ext, x_ext, free_pos, _, prior = extended_problem(prob, x, consider)
        cons_pos = np.setdiff1d(np.arange(ext.size), free_pos)
        _, sens_ext = ext.evaluate(x_ext, 0, sensitivities=True)
        assert sens_ext is not None
        extra = np.zeros((n, len(order), len(cons_pos)))
        for j, o in enumerate(order):
            ok = mask[:, j] > 0
            extra[ok, j] = sens_ext[o][ok][:, cons_pos]
        columns = np.concatenate([res, extra], axis=2)
    out = filter_forward(model, order, columns, mask, noise, q_rates, q_accel)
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
        cov = cov + consider_share(ext, m_ext, free_pos, prior)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    cov_gust = gust_spread(model, order, res, mask, noise, q_rates, q_accel)
    x0 = out["x_post"][:, :, 0]
    xs, _, _ = rts_smooth(x0, out["x_prior"][:, :, 0], out["p_post"], out["p_prior"], out["phi_b"])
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
