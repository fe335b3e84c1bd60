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

Modules: ``filter_model`` (error-state model, gust, noise parameters), ``filter_kalman``
(filter, smoother, noise update), ``filter_fit`` (the estimator loop of one maneuver); this
module runs the check and assembles its result.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .config import CompatibilityConfig
from .corrections import smoothed_derivative
from .errors import CompatibilityError
from .estimator import OutputErrorFit
from .excitation import unexcited_scale_factors
from .filter_fit import DAMPING as DAMPING
from .filter_fit import GUST_TAU_FACTORS as GUST_TAU_FACTORS
from .filter_fit import FilterErrorFit, fit_filter_error
from .filter_model import NX as NX
from .filter_model import SIGMA_FLOOR as SIGMA_FLOOR
from .filter_model import TAU_RANGE as TAU_RANGE
from .filter_model import Noise, true_signals
from .filter_model import initial_noise as initial_noise
from .filter_model import linearise_block as linearise_block
from .kinematics import SegmentData
from .parameters import ACCEL_CHANNELS, GYRO_CHANNELS, PARAMETERS, global_names, local_names
from .reconstruct import (
    Priors,
    assemble_result,
    first_to_fix,
    setup_maneuver,
    start_locals,
    unidentified_parameters,
)
from .result import ChannelFit, CompatibilityResult, ParameterEstimate
from .verdict import judge

__all__ = ["FilterErrorFit", "fit_filter_error", "reconstruct_filter_error", "run_filter_error"]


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
    parameter, the gust-model sensitivity the verdict considers, ``gust_spread``)."""
    config = config or CompatibilityConfig()
    p = setup_maneuver(t, channels, config)
    t, inputs, outputs, sources = p.t, p.inputs, p.outputs, p.sources
    fit_outputs, sample_notes = p.fit_outputs, p.sample_notes
    # the filter models no qc output: the pitot calibration is output error's (and the joint
    # fit's calm maneuvers')
    global_free = tuple(n for n in p.global_free if not n.startswith("qc_"))
    local_free = p.local_free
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
    start = {**sensor, **start_locals(outputs, sensor, config.values, local_free)}
    # Parameters fixed as unidentifiable (by the check in the fit, then by the rule).
    reasons: dict[str, str] = {}
    noise: Noise | None = None
    priors = Priors(config, prior_std_errors)  # consider parameters, as output error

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
                drop = None if config.free is not None else first_to_fix(exc.parameters)
                if drop is None:
                    raise
                gfree = tuple(n for n in gfree if n != drop)
                start[drop] = sensor[drop]  # not a warm-start estimate of an earlier round
                priors.fix(drop)
                reasons[drop] = (
                    f"fixed at {sensor[drop]:g}: not identifiable from this maneuver "
                    f"(with {', '.join(n for n in exc.parameters if n != drop)})"
                )

    if config.free is None and config.identify:  # scale factors without excitation: held
        for name, why in unexcited_scale_factors(
            fit_outputs, global_free, config.excitation_ratio
        ).items():
            priors.hold(name, why, start, reasons)
        global_free = tuple(n for n in global_free if n not in reasons)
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
            drops = unidentified_parameters(proxy, config)
            if not drops:
                break
            for name, why in drops.items():
                priors.hold(name, why, start, reasons)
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
    reconstructed = true_signals(fit.smoothed, seg, values, config)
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
