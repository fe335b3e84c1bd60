"""Configuration of the compatibility check: sensor geometry, limits, free parameters."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = [
    "METHODS",
    "PRIORS",
    "CompatibilityConfig",
    "CompatibilityLimits",
    "SensorGeometry",
    "default_max_bias",
    "default_max_residual_rms",
    "default_max_scale_error",
]

Vector3 = tuple[float, float, float]
METHODS: tuple[str, ...] = ("output_error", "filter_error", "auto")
PRIORS: tuple[str, ...] = ("none", "whole")
INITIAL_STATES: tuple[str, ...] = ("estimate", "first_sample")
WIND_NAMES: tuple[str, ...] = ("wind_n", "wind_e", "wind_d")
STATE_NAMES: tuple[str, ...] = ("u0", "v0", "w0", "phi0", "theta0", "psi0", "h0")


@dataclass(frozen=True)
class SensorGeometry:
    """Sensor positions relative to the CG [m], body axes (x forward, y right, z down).

    ``alpha_vane`` and ``beta_vane``: the flow-angle vanes (or the air-data boom tip);
    ``accelerometer``: the linear accelerometers; ``pitot``: the airspeed probe (the speed it
    reads is that of V + omega x r); ``gps_antenna``: the antenna whose velocity vn ve vd are.
    Usually taken from the channel profile's ``[positions]``.
    """

    alpha_vane: Vector3 = (0.0, 0.0, 0.0)
    beta_vane: Vector3 = (0.0, 0.0, 0.0)
    accelerometer: Vector3 = (0.0, 0.0, 0.0)
    pitot: Vector3 = (0.0, 0.0, 0.0)
    gps_antenna: Vector3 = (0.0, 0.0, 0.0)


def default_max_bias() -> dict[str, float]:
    """Default max |bias| per channel (SI: m/s^2, rad/s, rad, m/s, m)."""
    return {
        "ax": 0.3,
        "ay": 0.3,
        "az": 0.3,
        "p": 0.01,
        "q": 0.01,
        "r": 0.01,
        "alpha": 0.035,
        "beta": 0.035,
        "vtas": 3.0,
        "qc": 100.0,
        "phi": 0.035,
        "theta": 0.035,
        "psi": 0.05,
        "h": 50.0,
    }


def default_max_scale_error() -> dict[str, float]:
    """Default max |K - 1| per channel (vanes carry upwash, so their limit is wider)."""
    return {
        "ax": 0.05,
        "ay": 0.05,
        "az": 0.05,
        "p": 0.05,
        "q": 0.05,
        "r": 0.05,
        "alpha": 0.15,
        "beta": 0.15,
        "vtas": 0.05,
        "qc": 0.03,
    }


def default_max_residual_rms() -> dict[str, float]:
    """Default max residual RMS per output channel (rad, m/s, m)."""
    return {
        "alpha": 0.005,
        "beta": 0.005,
        "vtas": 1.0,
        "qc": 100.0,
        "phi": 0.01,
        "theta": 0.01,
        "psi": 0.02,
        "h": 10.0,
        "vn": 1.0,
        "ve": 1.0,
        "vd": 1.0,
    }


@dataclass(frozen=True)
class CompatibilityLimits:
    """Pass/warn/fail limits.

    A check fails when the estimate exceeds its limit, warns when it exceeds ``warn_fraction``
    of the limit or when its uncertainty (``sigma_factor`` standard errors) exceeds the limit,
    and passes otherwise. The mappings given are merged over the defaults, so a profile can
    change one channel's limit; a limit of ``None`` switches that channel's check off.
    """

    max_bias: Mapping[str, float | None] = field(default_factory=default_max_bias)
    max_scale_error: Mapping[str, float | None] = field(default_factory=default_max_scale_error)
    max_residual_rms: Mapping[str, float | None] = field(default_factory=default_max_residual_rms)
    warn_fraction: float = 0.5
    sigma_factor: float = 2.0

    def __post_init__(self) -> None:
        for name, defaults in (
            ("max_bias", default_max_bias()),
            ("max_scale_error", default_max_scale_error()),
            ("max_residual_rms", default_max_residual_rms()),
        ):
            merged = {**defaults, **dict(getattr(self, name))}
            clean = {k: float(v) for k, v in merged.items() if v is not None}
            object.__setattr__(self, name, clean)


@dataclass(frozen=True)
class CompatibilityConfig:
    """What to estimate and how.

    ``free``: explicit names of the parameters to estimate (see ``parameters.PARAMETERS``);
    ``None`` builds the default set from the channels present and the flags below: biases of
    all six inertial sensors, flow-angle and airspeed biases and (``airdata_scale_factors``)
    scale factors, attitude biases (``attitude_biases``), inertial-sensor scale factors
    (``input_scale_factors``), initial states, and the wind when ``vn ve vd`` are given
    (``estimate_wind=None``) or when asked. ``values``: values of fixed parameters and start
    values of free ones (defaults: biases 0, scale factors 1, states from the first samples).
    ``fixed``: names held at their ``values`` (or nominal) even when ``free`` or the default
    set lists them (for example a known vane upwash factor ``alpha_scale``).
    ``colored_residuals``: correct the Cramér-Rao standard errors for residual
    autocorrelation (lags up to ``max_lag_fraction`` of the window; Klein & Morelli ch. 6);
    ``input_noise_draws``: > 0 adds the standard-error share of the noise on the measured
    accelerations and rates (level estimated from the data), computed exactly by the adjoint
    of the tangent model (the count itself is no longer used); 0 ignores input noise;
    ``input_noise_bias``: remove the second-order bias that white noise on those inputs gives
    the air-data scale factors (errors in variables; off by default, see docs);
    ``max_correlation``: pairwise estimate correlation above which the problem is called
    unidentifiable. ``identify``: with the default free set, fit a single maneuver only with
    the parameters it identifies: a sensor parameter whose standard error times
    ``limits.sigma_factor`` exceeds its limit, or whose estimate correlates above
    ``identified_correlation`` with another free parameter, is fixed at its ``values`` entry
    (a prior, e.g. a whole-record estimate) or nominal value and the fit repeated; the
    vertical wind is fixed (at its ``values`` entry or 0) when it cannot be told from the
    alpha bias, the horizontal wind when a prior is given in ``values`` (see
    docs/compatibility.md, "Identifiability rule"); before that, an air-data scale factor
    whose channel varies less than ``excitation_ratio`` times its noise about its mean is
    fixed (``ingest.compatibility.excitation``; 0 turns the test off).

    ``method``: ``output_error`` (constant wind per window), ``filter_error`` (Kalman filter
    with the gust as Gauss-Markov states and the inertial-sensor noise as process noise; for
    turbulent air; single maneuvers only) or ``auto`` (filter error where segmentation
    flagged turbulence on the maneuver, else output error; the catalog step decides, a
    direct ``reconstruct`` call with ``auto`` uses output error). Filter-error settings:
    ``turbulence_sigma`` start value of the gust intensity [m/s], ``turbulence_length`` the
    scale length [m] giving the start time constant L / V, ``filter_block_s`` the filter's
    update interval [s], ``filter_iterations`` and ``filter_tolerance`` (relative change of
    the noise parameters) for the iterations.

    Wind: ``estimate_wind`` ``None`` estimates it when ``vn ve vd`` are given, ``True``
    always, ``False`` fixes it at the ``values`` entries ``wind_n wind_e wind_d`` (0 where
    not given), never at values computed from the measurements; ``calm_air`` fixes it at
    zero (the record's sidecar flag ``calm_air`` sets it; with ``estimate_wind=True`` or a
    non-zero wind value it is refused). A wind component not free is always held at its
    ``values`` entry or 0. Initial states: ``initial_states`` ``estimate`` (default) or
    ``first_sample`` (held at the first samples' values, corrected by the sensor values);
    states named in ``fixed`` are held at their ``values``.

    ``priors``: where a catalog run on request (``run_on_record``) takes the per-maneuver
    checks' priors from: ``none`` (``values`` or nominal, limit / sqrt(3) consider sigma) or
    ``whole`` (a whole-record fit first; its sensor estimates and standard errors); the
    reconstruction itself ignores it.

    ``qc_calibration``: when the maneuver has ``qc`` and ``ps`` (output error only), fit the
    impact pressure as an output, ``qc = qc_scale qc(V, ps, T) + qc_bias`` (pitot-static
    calibration against the reconstructed airspeed; docs "Impact-pressure calibration").
    """

    geometry: SensorGeometry = field(default_factory=SensorGeometry)
    limits: CompatibilityLimits = field(default_factory=CompatibilityLimits)
    free: tuple[str, ...] | None = None
    values: Mapping[str, float] = field(default_factory=dict)
    fixed: tuple[str, ...] = ()
    input_scale_factors: bool = False
    airdata_scale_factors: bool = True
    attitude_biases: bool = False
    estimate_wind: bool | None = None
    calm_air: bool = False
    initial_states: str = "estimate"
    gravity: float = 9.80665
    max_iterations: int = 30
    tolerance: float = 1e-8
    omegadot_window_s: float = 0.2
    max_correlation: float = 0.99999
    colored_residuals: bool = False
    max_lag_fraction: float = 0.25
    input_noise_draws: int = 24
    input_noise_bias: bool = False
    identify: bool = True
    identified_correlation: float = 0.95
    excitation_ratio: float = 2.0
    method: str = "auto"
    turbulence_sigma: float = 0.5
    turbulence_length: float = 533.4
    filter_block_s: float = 0.05
    filter_iterations: int = 60
    filter_tolerance: float = 0.01
    filter_relinearise: float = 0.5
    priors: str = "none"
    qc_calibration: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method {self.method!r}: expected one of {', '.join(METHODS)}")
        if self.priors not in PRIORS:
            raise ValueError(f"priors {self.priors!r}: expected one of {', '.join(PRIORS)}")
        if self.initial_states not in INITIAL_STATES:
            raise ValueError(
                f"initial_states {self.initial_states!r}: expected one of "
                f"{', '.join(INITIAL_STATES)}"
            )
        if self.calm_air:
            if self.estimate_wind:
                raise ValueError("calm_air fixes the wind at zero: not with estimate_wind=on")
            windy = [w for w in WIND_NAMES if float(self.values.get(w, 0.0)) != 0.0]
            if windy or any(w in (self.free or ()) for w in WIND_NAMES):
                raise ValueError(
                    f"calm_air fixes the wind at zero: drop {', '.join(windy or WIND_NAMES)} "
                    "from values and free"
                )
        if self.initial_states == "first_sample":
            both = [n for n in (self.free or ()) if n in STATE_NAMES]
            if both:
                raise ValueError(
                    f"initial_states=first_sample holds {', '.join(both)}: drop them from free"
                )
