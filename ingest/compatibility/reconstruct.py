"""Entry points: ``reconstruct`` (one maneuver) and ``reconstruct_record`` (a whole record)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .config import CompatibilityConfig
from .corrections import apply_corrections, smoothed_derivative
from .errors import CompatibilityError
from .estimator import OutputErrorFit, fit_output_error, normalised_inverse
from .excitation import unexcited_scale_factors
from .interpolated import keep_own_samples
from .kinematics import SegmentData, euler_to_quaternion, simulate, wrap_angle
from .parameters import ACCEL_CHANNELS, GYRO_CHANNELS, PARAMETERS, global_names, local_names
from .pitot import QC_PARAMETERS, air_for_qc, held_with_airspeed
from .result import ChannelFit, CompatibilityResult, LimitCheck, ParameterEstimate
from .verdict import judge, limit_of

__all__ = [
    "FIX_ORDER",
    "Priors",
    "first_to_fix",
    "reconstruct",
    "reconstruct_record",
    "setup_maneuver",
    "start_locals",
    "unidentified_parameters",
]

REQUIRED: tuple[str, ...] = ACCEL_CHANNELS + GYRO_CHANNELS + ("vtas", "phi", "theta")
MIN_SAMPLES = 20


def _as_array(name: str, values: object, n: int) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CompatibilityError("values are not numeric", channel=name) from exc
    if a.ndim != 1 or len(a) != n:
        raise CompatibilityError(
            f"expected a 1-D array of {n} samples, got shape {a.shape}", channel=name
        )
    return a


def _prepare(
    t: np.ndarray, channels: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray], dict[str, str], slice]:
    """Validate; return t, inputs, outputs by model name, output source channel names, and
    the slice of samples kept (leading/trailing samples without all inputs are dropped)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < MIN_SAMPLES:
        raise CompatibilityError(
            f"need a 1-D time array of at least {MIN_SAMPLES} samples", channel="time"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise CompatibilityError("time must be finite and strictly increasing", channel="time")
    n = len(t)
    for ch in REQUIRED:
        if ch not in channels:
            raise CompatibilityError("required channel is missing", channel=ch)
    inputs = {ch: _as_array(ch, channels[ch], n) for ch in ACCEL_CHANNELS + GYRO_CHANNELS}
    # Leading and trailing samples without every input (slower groups interpolated onto the
    # window) are cut off; a gap inside the window is an error.
    ok = np.all([np.isfinite(a) for a in inputs.values()], axis=0)
    if not ok.any():
        raise CompatibilityError("no sample has all six inputs", channel="ax")
    i0, i1 = int(np.argmax(ok)), int(n - np.argmax(ok[::-1]))
    for ch, a in inputs.items():
        bad = int(np.sum(~np.isfinite(a[i0:i1])))
        if bad:
            raise CompatibilityError(
                f"input channel has {bad} non-finite samples inside the window (inputs must "
                "be complete; interpolate or cut the window)",
                channel=ch,
            )
    if i1 - i0 < MIN_SAMPLES:
        raise CompatibilityError(
            f"fewer than {MIN_SAMPLES} samples with all inputs present", channel="time"
        )
    window = slice(i0, i1)
    t = t[window]
    inputs = {ch: a[window] for ch, a in inputs.items()}
    sources: dict[str, str] = {}
    for model_name, candidates in (
        ("alpha", ("alpha_vane", "alpha")),
        ("beta", ("beta_vane", "beta")),
        ("vtas", ("vtas",)),
        ("phi", ("phi",)),
        ("theta", ("theta",)),
        ("psi", ("psi",)),
        ("h", ("h",)),
    ):
        for c in candidates:
            if c in channels:
                sources[model_name] = c
                break
    vel = [c for c in ("vn", "ve", "vd") if c in channels]
    if vel and len(vel) < 3:
        missing = [c for c in ("vn", "ve", "vd") if c not in channels][0]
        raise CompatibilityError(
            "inertial velocities vn, ve, vd must be given together", channel=missing
        )
    for c in vel:
        sources[c] = c
    outputs = {}
    for model_name, src in sources.items():
        a = _as_array(src, channels[src], n)[window]
        a = np.where(np.isfinite(a), a, np.nan)
        if int(np.sum(np.isfinite(a))) < MIN_SAMPLES:
            raise CompatibilityError(f"fewer than {MIN_SAMPLES} finite samples", channel=src)
        outputs[model_name] = a
    vt = outputs["vtas"]
    if np.nanmedian(vt) < 5.0:
        raise CompatibilityError(
            "airspeed below 5 m/s: flight-path reconstruction needs forward flight",
            channel="vtas",
        )
    return t, inputs, outputs, sources, window


def _free_sets(
    outputs: Mapping[str, np.ndarray], config: CompatibilityConfig
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Global and local free parameter names, explicit (``config.free``) or default, less
    ``config.fixed``."""
    unknown = tuple(n for n in (*(config.free or ()), *config.fixed) if n not in PARAMETERS)
    if unknown:
        raise CompatibilityError("unknown parameter names", parameters=unknown)
    held = set(config.fixed)
    if config.free is not None:
        free = set(config.free) - held
        return (
            tuple(n for n in global_names() if n in free),
            tuple(n for n in local_names() if n in free),
        )
    g: list[str] = [f"{ch}_bias" for ch in ACCEL_CHANNELS + GYRO_CHANNELS]
    if config.input_scale_factors:
        g += [f"{ch}_scale" for ch in ACCEL_CHANNELS + GYRO_CHANNELS]
    for ch in ("alpha", "beta", "vtas"):
        if ch in outputs:
            g.append(f"{ch}_bias")
            if config.airdata_scale_factors:
                g.append(f"{ch}_scale")
    has_vel = "vn" in outputs
    if config.attitude_biases:
        g += ["phi_bias", "theta_bias"]
        if "psi" in outputs and has_vel:
            g.append("psi_bias")
    loc = ["u0", "v0", "w0", "phi0", "theta0"]
    if "psi" in outputs or has_vel:
        loc.append("psi0")
    if "h" in outputs:
        loc.append("h0")
    if config.initial_states == "first_sample":
        loc = []
    wind = has_vel if config.estimate_wind is None else config.estimate_wind
    if wind and not config.calm_air:
        loc += ["wind_n", "wind_e", "wind_d"]
    return (
        tuple(n for n in global_names() if n in g and n not in held),
        tuple(n for n in local_names() if n in loc and n not in held),
    )


# Order in which default-set parameters are given up when unidentifiable: scale factors, then
# attitude and air-data biases (never initial states, wind or inertial biases).
FIX_ORDER: tuple[str, ...] = (
    "qc_scale", "vtas_scale", "beta_scale", "alpha_scale",
    "ax_scale", "ay_scale", "az_scale", "p_scale", "q_scale", "r_scale",
    "psi_bias", "phi_bias", "theta_bias", "h_bias",
    "qc_bias", "vtas_bias", "beta_bias", "alpha_bias",
)  # fmt: skip


def first_to_fix(involved: tuple[str, ...]) -> str | None:
    """The parameter to fix first among those an identifiability error names."""
    for name in FIX_ORDER:
        if name in involved:
            return name
    return None


# Give-up order of the identifiability rule (first = fixed first when two are confounded):
# scale factors, attitude biases, the vertical wind (calm-air prior 0), the horizontal wind
# when a prior is given in config.values, air-data biases, inertial biases. Initial states
# and the horizontal wind without a prior are never fixed.
_GIVE_UP: tuple[str, ...] = (
    "qc_scale", "vtas_scale", "beta_scale", "alpha_scale",
    "ax_scale", "ay_scale", "az_scale", "p_scale", "q_scale", "r_scale",
    "psi_bias", "phi_bias", "theta_bias", "h_bias", "wind_d",
)  # fmt: skip
_AIR_BIASES: tuple[str, ...] = ("qc_bias", "vtas_bias", "beta_bias", "alpha_bias")
_INERTIAL_BIASES: tuple[str, ...] = tuple(f"{c}_bias" for c in ACCEL_CHANNELS + GYRO_CHANNELS)


def _give_up_order(config: CompatibilityConfig) -> tuple[str, ...]:
    wind = ("wind_n", "wind_e")
    known = tuple(w for w in wind if w in config.values)
    return _GIVE_UP + known + _AIR_BIASES + _INERTIAL_BIASES


def unidentified_parameters(fit: OutputErrorFit, config: CompatibilityConfig) -> dict[str, str]:
    """Free parameters a single-maneuver fit does not identify, name -> reason.

    Works on the fit's information matrix M, fixing one parameter at a time (fixing =
    deleting its row and column of M). (1) In the give-up order, a candidate is fixed when
    its estimate correlates above ``identified_correlation`` with another free parameter
    and a judged sensor parameter of the two is vague (``sigma_factor`` standard errors
    above ``warn_fraction`` of its limit: the data cannot tell pass from warn); initial
    states, and the horizontal wind without a prior, are never fixed. (2) Then, largest
    ratio first, a judged parameter whose ``sigma_factor`` standard errors exceed its limit.
    Standard errors carry the fit's input-noise share as a per-parameter inflation factor
    (not the consider part of parameters fixed in an earlier round).
    """
    m = fit.information
    if m is None:
        return {}
    names = list(fit.names)
    limits = {n: limit_of(n, config.limits) for n in names}
    judged = {n for n in names if PARAMETERS[n].channel is not None and limits[n] is not None}
    d = np.sqrt(np.diag(m))
    plain = np.sqrt(np.diag(normalised_inverse(m / np.outer(d, d)))) / d
    # the data's own uncertainty: without the consider part of parameters already fixed
    se_fit = fit.std_errors if fit.std_errors_plain is None else fit.std_errors_plain
    inflate = dict(zip(names, np.maximum(se_fit / plain, 1.0), strict=True))
    keep = list(names)
    out: dict[str, str] = {}

    def stats() -> tuple[np.ndarray, np.ndarray]:
        idx = [names.index(n) for n in keep]
        sub = m[np.ix_(idx, idx)]
        ds = np.sqrt(np.diag(sub))
        cov = normalised_inverse(sub / np.outer(ds, ds))
        sd = np.sqrt(np.diag(cov))
        return cov / np.outer(sd, sd), sd / ds

    def vague(n: str, se: np.ndarray) -> bool:
        """A judged parameter whose uncertainty cannot tell pass from warn."""
        if n not in judged:
            return False
        u = config.limits.sigma_factor * se[keep.index(n)] * inflate[n]
        return bool(u > config.limits.warn_fraction * limits[n])

    for cand in _give_up_order(config):
        if cand not in keep or len(keep) < 2:
            continue
        corr, se = stats()
        i = keep.index(cand)
        partners = [
            (abs(float(corr[i, j])), float(corr[i, j]), x)
            for j, x in enumerate(keep)
            if x != cand
            and abs(corr[i, j]) > config.identified_correlation
            and (vague(cand, se) or vague(x, se))
        ]
        top = max(partners, default=None)
        if top is not None:
            why = f"correlated {top[1]:+.3f} with {top[2]}"
            out[cand] = f"not identifiable from this maneuver ({why})"
            keep.remove(cand)
    while len(keep) > 1:
        _, se = stats()
        ratios = {
            n: config.limits.sigma_factor * se[i] * inflate[n] / limits[n]
            for i, n in enumerate(keep)
            if n in judged
        }
        worst = max(ratios, key=lambda n: ratios[n], default=None)
        if worst is None or ratios[worst] <= 1.0:
            break
        s_err = se[keep.index(worst)] * inflate[worst]
        out[worst] = (
            f"not identifiable from this maneuver (standard error {s_err:.2g} x "
            f"{config.limits.sigma_factor:g} exceeds its limit {limits[worst]:.3g})"
        )
        keep.remove(worst)
    return out


# A fixed parameter's prior uncertainty when none is given: its verdict limit read as a uniform
# distribution over +-limit (a sensor within its specification), sigma = limit / sqrt(3).
UNIFORM_SIGMA = 1.0 / float(np.sqrt(3.0))


def _prior_sigma(
    name: str, config: CompatibilityConfig, given: Mapping[str, float] | None
) -> float | None:
    """Prior standard deviation of a fixed parameter for the consider covariance: ``given``
    (the prior's own standard error), else limit / sqrt(3); None (taken as exact) for a
    parameter without either (states, wind)."""
    if given and name in given:
        return float(given[name])
    limit = limit_of(name, config.limits)
    return None if limit is None else limit * UNIFORM_SIGMA


class Priors:
    """The consider parameters of one fit: fixed ones given a prior standard error, and those
    the identifiability rule fixes (prior sigma from ``prior_std_errors``, else limit /
    sqrt(3); see ``_prior_sigma``). Shared by output and filter error."""

    def __init__(
        self, config: CompatibilityConfig, prior_std_errors: Mapping[str, float] | None
    ) -> None:
        given = dict(prior_std_errors or {})
        bad = tuple(n for n in given if n not in PARAMETERS)
        if bad:
            raise CompatibilityError("unknown parameter names in prior_std_errors", parameters=bad)
        self._config, self._given = config, given
        self.sigma = {n: float(v) for n, v in given.items() if v > 0.0}

    def fix(self, name: str) -> None:
        """``name`` is fixed by the rule: consider it when it has a prior sigma."""
        sigma = _prior_sigma(name, self._config, self._given)
        if sigma is not None and sigma > 0.0:
            self.sigma[name] = sigma

    def hold(self, name: str, why: str, start: dict[str, float], reasons: dict[str, str]) -> None:
        """Fix ``name`` at its prior (``config.values``, else nominal: biases and vertical wind
        0, scale factors 1) in ``start``, with the reason, and consider it."""
        value = float(self._config.values.get(name, PARAMETERS[name].nominal))
        start[name] = value
        reasons[name] = f"fixed at {value:.4g}: {why}"
        self.fix(name)

    def outside(self, free: tuple[str, ...]) -> dict[str, float]:
        """The consider parameters that are not free."""
        return {n: v for n, v in self.sigma.items() if n not in free}


def _first(a: np.ndarray, k: int = 5) -> float:
    """Median of the first k finite samples."""
    f = a[np.isfinite(a)]
    return float(np.median(f[:k])) if len(f) else float("nan")


def start_locals(
    outputs: Mapping[str, np.ndarray],
    sensor: Mapping[str, float],
    given: Mapping[str, float],
    free: tuple[str, ...] | None = None,
) -> dict[str, float]:
    """Start values of the per-window parameters from the window's first samples.

    The wind starts at the inertial minus the air velocity when it is estimated; a wind
    component not in ``free`` (the free local names; ``None``: all free) is held at its
    ``given`` value or 0, never at a value computed from the (biased) measurements."""
    s: dict[str, float] = {}
    s["phi0"] = _first(outputs["phi"]) - sensor["phi_bias"]
    s["theta0"] = _first(outputs["theta"]) - sensor["theta_bias"]
    if "psi" in outputs:
        f = outputs["psi"][np.isfinite(outputs["psi"])][:5]
        s["psi0"] = float(np.angle(np.mean(np.exp(1j * f)))) - sensor["psi_bias"]
    elif "vn" in outputs:
        s["psi0"] = float(np.arctan2(_first(outputs["ve"]), _first(outputs["vn"])))
    else:
        s["psi0"] = 0.0
    v = (_first(outputs["vtas"]) - sensor["vtas_bias"]) / sensor["vtas_scale"]
    if "alpha" in outputs:
        al = (_first(outputs["alpha"]) - sensor["alpha_bias"]) / sensor["alpha_scale"]
    elif "vd" in outputs:
        al = s["theta0"] - float(np.arcsin(np.clip(-_first(outputs["vd"]) / v, -1, 1)))
    else:
        al = s["theta0"]
    be = 0.0
    if "beta" in outputs:
        be = (_first(outputs["beta"]) - sensor["beta_bias"]) / sensor["beta_scale"]
    s["u0"] = v * np.cos(al) * np.cos(be)
    s["v0"] = v * np.sin(be)
    s["w0"] = v * np.sin(al) * np.cos(be)
    s["h0"] = _first(outputs["h"]) - sensor["h_bias"] if "h" in outputs else 0.0
    s["wind_n"] = s["wind_e"] = s["wind_d"] = 0.0
    if "vn" in outputs:
        q = euler_to_quaternion(s["phi0"], s["theta0"], s["psi0"])
        qw, qx, qy, qz = (float(c) for c in q)
        c = np.array(
            [
                [1 - 2 * (qy**2 + qz**2), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
                [2 * (qx * qy + qw * qz), 1 - 2 * (qx**2 + qz**2), 2 * (qy * qz - qw * qx)],
                [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx**2 + qy**2)],
            ]
        )
        air_n = c @ np.array([s["u0"], s["v0"], s["w0"]])
        for i, ax in enumerate("ned"):
            if free is None or f"wind_{ax}" in free:
                s[f"wind_{ax}"] = _first(outputs[f"v{ax}"]) - float(air_n[i])
    s = {k: float(v) for k, v in s.items()}
    s.update({k: float(v) for k, v in given.items() if k in s})
    return s


@dataclass(frozen=True)
class _Setup:
    """What both reconstructions start from (``setup_maneuver``)."""

    t: np.ndarray
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    sources: dict[str, str]
    kept: np.ndarray
    fit_outputs: dict[str, np.ndarray]
    sample_notes: list[str]
    global_free: tuple[str, ...]
    local_free: tuple[str, ...]
    air: dict[str, np.ndarray] | None = None


def setup_maneuver(
    t: np.ndarray, channels: Mapping[str, np.ndarray], config: CompatibilityConfig
) -> _Setup:
    """Channels prepared, slower interpolated outputs marked, names checked, free sets; shared
    by output error (``_run``) and filter error."""
    t, inputs, outputs, sources, kept = _prepare(t, channels)
    # A slower channel interpolated onto the time base counts at its own samples only.
    fit_outputs, sample_notes = keep_own_samples(t, outputs, sources)
    unknown = tuple(n for n in config.values if n not in PARAMETERS)
    if unknown:
        raise CompatibilityError("unknown parameter names in config.values", parameters=unknown)
    global_free, local_free = _free_sets(outputs, config)
    air, note = air_for_qc(t, channels, kept, config.qc_calibration, MIN_SAMPLES)
    if note:
        sample_notes = (*sample_notes, note)
    if air is not None:
        own, _ = keep_own_samples(t, {"qc": air["qc"]}, {"qc": "qc"})
        air["qc"] = own["qc"]
        sources = {**sources, "qc": "qc"}
        if config.free is None:
            want = QC_PARAMETERS if config.airdata_scale_factors else QC_PARAMETERS[:1]
            add = {n for n in want if n not in config.fixed}
            global_free = tuple(n for n in global_names() if n in global_free or n in add)
    if not global_free and not local_free:
        raise CompatibilityError("no free parameters")
    return _Setup(
        t, inputs, outputs, sources, kept, fit_outputs, list(sample_notes), global_free,
        local_free, air,
    )  # fmt: skip


def sensor_start(config: CompatibilityConfig) -> dict[str, float]:
    """Every sensor parameter's start (or fixed) value: ``config.values``, else nominal."""
    sensor = {n_: PARAMETERS[n_].nominal for n_ in global_names()}
    sensor.update({k: float(v) for k, v in config.values.items() if k in sensor})
    return sensor


def window_segment(p: _Setup, sl: slice, config: CompatibilityConfig) -> SegmentData:
    """The model's data of samples ``sl`` of a prepared maneuver (``setup_maneuver``)."""
    accel = np.column_stack([p.inputs[c] for c in ACCEL_CHANNELS])[sl]
    rates = np.column_stack([p.inputs[c] for c in GYRO_CHANNELS])[sl]
    tt = p.t[sl]
    outs = {k: v[sl] for k, v in p.fit_outputs.items()}
    air = None
    if p.air is not None:
        outs["qc"] = p.air["qc"][sl]
        air = {"ps": p.air["ps"][sl], "sat": p.air["sat"][sl]}
    for k, v in outs.items():
        if int(np.sum(np.isfinite(v))) < 3:
            raise CompatibilityError(
                f"window {tt[0]:.1f}-{tt[-1]:.1f} s has no samples",
                channel=p.sources.get(k, k),
            )
    return SegmentData(
        t=tt,
        accel=accel,
        rates=rates,
        rates_dot=smoothed_derivative(tt, rates, config.omegadot_window_s),
        outputs=outs,
        alpha_at_vane=p.sources.get("alpha") == "alpha_vane",
        beta_at_vane=p.sources.get("beta") == "beta_vane",
        air=air,
    )


def _run(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    config: CompatibilityConfig,
    window_s: float | None,
    prior_std_errors: Mapping[str, float] | None = None,
) -> CompatibilityResult:
    p = setup_maneuver(t, channels, config)
    if p.air is not None:  # the impact pressure is an output of output error only
        p = replace(
            p, outputs={**p.outputs, "qc": p.air["qc"]},
            fit_outputs={**p.fit_outputs, "qc": p.air["qc"]},
        )  # fmt: skip
    t, outputs, sources = p.t, p.outputs, p.sources
    fit_outputs, sample_notes = p.fit_outputs, p.sample_notes
    global_free, local_free = p.global_free, p.local_free

    # Window boundaries (sample indices); the last window absorbs a short remainder.
    n = len(t)
    if window_s is None:
        bounds = [(0, n)]
    else:
        edges = [0]
        while True:
            nxt = int(np.searchsorted(t, t[edges[-1]] + window_s))
            if nxt >= n or n - nxt < MIN_SAMPLES or t[-1] - t[nxt] < 0.5 * window_s:
                break
            edges.append(nxt)
        bounds = list(zip(edges, edges[1:] + [n], strict=True))

    sensor = sensor_start(config)
    segments, starts = [], []
    for i0, i1 in bounds:
        seg = window_segment(p, slice(i0, i1), config)
        segments.append(seg)
        starts.append({**sensor, **start_locals(seg.outputs, sensor, config.values, local_free)})
    # With the default free set, parameters this maneuver cannot identify (a scale factor
    # without excitation, a bias confounded with a state) are fixed one by one and named in
    # the warnings; an explicit free set is taken as given and raises instead.
    fixed_notes: list[str] = []
    priors = Priors(config, prior_std_errors)

    def fit_with(gfree: tuple[str, ...], lfree: tuple[str, ...]) -> tuple[OutputErrorFit, ...]:
        nonlocal fixed_notes
        while True:
            try:
                with np.errstate(invalid="ignore", divide="ignore"):
                    out = fit_output_error(
                        segments,
                        starts,
                        global_free=gfree,
                        local_free=lfree,
                        geometry=config.geometry,
                        gravity=config.gravity,
                        max_iterations=config.max_iterations,
                        tolerance=config.tolerance,
                        max_correlation=config.max_correlation,
                        colored_residuals=config.colored_residuals,
                        max_lag_fraction=config.max_lag_fraction,
                        input_noise=config.input_noise_draws > 0,
                        input_noise_bias=config.input_noise_bias,
                        consider=priors.outside(gfree + lfree),
                    )
                return out, gfree
            except CompatibilityError as exc:
                drop = None if config.free is not None else first_to_fix(exc.parameters)
                if drop is None:
                    raise
                gfree = tuple(n for n in gfree if n != drop)
                priors.fix(drop)
                fixed_notes.append(
                    f"{drop} fixed at {sensor[drop]:g}: not identifiable from this maneuver "
                    f"(with {', '.join(n for n in exc.parameters if n != drop)})"
                )

    # Identifiability rule (single maneuvers, default set): scale factors without excitation
    # are fixed before the fit; then fix what the fit shows the maneuver does not identify,
    # refit, and repeat with the new estimate's statistics (at most three rounds).
    reasons: dict[str, str] = {}
    single = config.free is None and config.identify and len(segments) == 1
    if single:
        for name, why in unexcited_scale_factors(
            fit_outputs, global_free, config.excitation_ratio
        ).items():
            priors.hold(name, why, starts[0], reasons)
        global_free = tuple(n for n in global_free if n not in reasons)
    fit, global_free = fit_with(global_free, local_free)
    if single:
        for _ in range(3):
            drops = unidentified_parameters(fit, config)
            if not drops:
                break
            for name, why in drops.items():
                priors.hold(name, why, starts[0], reasons)
            global_free = tuple(n for n in global_free if n not in drops)
            local_free = tuple(n for n in local_free if n not in drops)
            fit, global_free = fit_with(global_free, local_free)
        tied = held_with_airspeed(global_free, p.global_free, outputs)
        if tied:  # qc then left out of this check (held, it would fail its residual limit)
            fixed_notes.append("qc not calibrated on this maneuver: " + "; ".join(tied.values()))
            segments = [replace(sg, outputs={k: v for k, v in sg.outputs.items() if k != "qc"})
                        for sg in segments]  # fmt: skip
            outputs = {k: v for k, v in p.outputs.items() if k != "qc"}
            fit_outputs = {k: v for k, v in p.fit_outputs.items() if k != "qc"}
            p = replace(p, outputs=outputs, fit_outputs=fit_outputs)
            global_free = tuple(n for n in global_free if n not in QC_PARAMETERS)
            reasons = {k: v for k, v in reasons.items() if k not in QC_PARAMETERS}
            fit, global_free = fit_with(global_free, local_free)
    multi = len(segments) > 1
    se_by_label = dict(zip(fit.names, fit.std_errors, strict=True))
    plain_by_label = dict(
        zip(fit.names, fit.std_errors if fit.std_errors_plain is None else fit.std_errors_plain,
            strict=True)
    )  # fmt: skip

    params: list[ParameterEstimate] = []
    given = set(config.values) | set(config.fixed) | set(reasons)
    if "vn" in outputs:  # a wind held fixed is reported with its value
        given |= {"wind_n", "wind_e", "wind_d"}
    if config.initial_states == "first_sample":
        given |= {n for n in local_names() if not n.startswith("wind_")}
    for name in global_names():
        spec = PARAMETERS[name]
        if name in global_free or name in given:
            params.append(
                ParameterEstimate(
                    name=name,
                    value=fit.values_by_segment[0][name],
                    std_error=float(se_by_label.get(name, np.nan)),
                    std_error_plain=float(plain_by_label.get(name, np.nan)),
                    unit=spec.unit,
                    free=name in global_free,
                    channel=spec.channel,
                    reason=reasons.get(name),
                )
            )
    for k in range(len(segments)):
        for name in local_names():
            if name in local_free or name in given:
                label = f"{name}@{k}" if multi else name
                params.append(
                    ParameterEstimate(
                        name=name,
                        value=fit.values_by_segment[k][name],
                        std_error=float(se_by_label.get(label, np.nan)),
                        std_error_plain=float(plain_by_label.get(label, np.nan)),
                        unit=PARAMETERS[name].unit,
                        free=name in local_free,
                        window=k if multi else None,
                        reason=reasons.get(name),
                    )
                )

    # Predicted outputs and reconstructed true signals, window by window.
    pred: dict[str, list[np.ndarray]] = {}
    for k, seg in enumerate(segments):
        batch = {n_: np.array([v]) for n_, v in fit.values_by_segment[k].items()}
        y = simulate(seg, batch, geometry=config.geometry, gravity=config.gravity, full=True)
        for name, arr in y.items():
            pred.setdefault(name, []).append(arr[0])
    allpred = {k: np.concatenate(v) for k, v in pred.items()}
    predicted = {k: allpred[k] for k in outputs}
    reconstructed = {k[5:]: v for k, v in allpred.items() if k.startswith("true_")}

    fits = []
    for name, z in fit_outputs.items():
        mask = np.isfinite(z)
        y = predicted[name]
        d = z[mask] - y[mask]
        if name == "psi":
            d = wrap_angle(d)
        rms = float(np.sqrt(np.mean(d**2)))
        denom = float(np.sqrt(np.mean(z[mask] ** 2)) + np.sqrt(np.mean(y[mask] ** 2)))
        fits.append(
            ChannelFit(
                name=name,
                source=sources[name],
                rms=rms,
                n_samples=int(mask.sum()),
                tic=rms / denom if denom > 0 else float("nan"),
            )
        )
    checks, verdict = judge(params, fits, config.limits, converged=fit.converged)
    sensor_final = {k: v for k, v in fit.values_by_segment[0].items() if k in sensor}
    return assemble_result(
        p, channels, config, fit, params, fits, checks, verdict, predicted, reconstructed,
        sensor_final,
        windows=tuple((float(t[i0]), float(t[i1 - 1])) for i0, i1 in bounds),
        warnings=(*sample_notes, *fixed_notes, *(f"{n} {why}" for n, why in reasons.items()),
                  *fit.warnings),
    )  # fmt: skip


def assemble_result(
    p: _Setup,
    channels: Mapping[str, np.ndarray],
    config: CompatibilityConfig,
    fit: Any,
    params: list[ParameterEstimate],
    fits: list[ChannelFit],
    checks: tuple[LimitCheck, ...],
    verdict: str,
    predicted: Mapping[str, np.ndarray],
    reconstructed: Mapping[str, np.ndarray],
    sensor_final: Mapping[str, float],
    *,
    windows: tuple[tuple[float, float], ...],
    warnings: tuple[str, ...],
) -> CompatibilityResult:
    """The result of either method (``fit``: an ``OutputErrorFit`` or a ``FilterErrorFit``):
    the corrected channels (measured ones kept apart) and the fit's covariances beside the
    estimates, checks and signals."""
    used = {
        c: np.asarray(channels[c], float)[p.kept] for c in list(p.inputs) + list(p.sources.values())
    }
    corrected = apply_corrections(
        p.t, used, sensor_final, geometry=config.geometry,
        omegadot_window_s=config.omegadot_window_s,
    )  # fmt: skip
    return CompatibilityResult(
        t=p.t,
        parameters=tuple(params),
        fits=tuple(fits),
        checks=checks,
        verdict=verdict,
        predicted=dict(predicted),
        reconstructed=dict(reconstructed),
        corrected=corrected,
        covariance=fit.covariance,
        covariance_plain=fit.covariance if fit.covariance_plain is None else fit.covariance_plain,
        considered=dict(fit.considered or {}),
        covariance_names=fit.names,
        converged=fit.converged,
        iterations=fit.iterations,
        geometry=config.geometry,
        gravity=config.gravity,
        channel_sources=p.sources,
        windows=windows,
        warnings=tuple(warnings),
        measured=p.outputs,
    )


def reconstruct(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    *,
    config: CompatibilityConfig | None = None,
    prior_std_errors: Mapping[str, float] | None = None,
) -> CompatibilityResult:
    """Flight-path reconstruction over one maneuver.

    ``t`` [s] strictly increasing; ``channels`` canonical names (ftdb/vocab.py), SI, each of
    the length of ``t``: required ``ax ay az p q r vtas phi theta``; optional ``alpha_vane`` (or
    ``alpha``), ``beta_vane`` (or ``beta``), ``psi``, ``h``, ``vn ve vd``. Raises
    ``CompatibilityError`` for missing or bad channels and for unidentifiable parameters.
    ``prior_std_errors``: 1-sigma uncertainty of fixed parameters' values (``config.values``),
    added to the free estimates' standard errors as a consider covariance; parameters fixed
    for want of identifiability without an entry here get limit / sqrt(3).
    """
    return _run(t, channels, config or CompatibilityConfig(), None, prior_std_errors)


def reconstruct_record(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    *,
    config: CompatibilityConfig | None = None,
    window_s: float = 60.0,
    prior_std_errors: Mapping[str, float] | None = None,
) -> CompatibilityResult:
    """Flight-path reconstruction over a whole record cut into windows of about ``window_s``
    seconds: sensor errors common to all windows, initial states and wind per window;
    ``prior_std_errors`` as in ``reconstruct``."""
    if window_s <= 0:
        raise CompatibilityError("window_s must be positive")
    return _run(t, channels, config or CompatibilityConfig(), float(window_s), prior_std_errors)
