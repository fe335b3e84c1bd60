"""The catalogue of compatibility parameters: names, units, nominal values, kinds.

Sensor models (measured = K * true + b):
    accelerometers ax ay az and gyros p q r: ``<ch>_bias`` [m/s^2 | rad/s], ``<ch>_scale`` [1];
    air data: ``alpha_bias``/``beta_bias`` [rad], ``vtas_bias`` [m/s], ``*_scale`` [1];
    attitude and altitude: ``phi_bias theta_bias psi_bias`` [rad], ``h_bias`` [m];
    impact pressure (pitot): ``qc_bias`` [Pa], ``qc_scale`` [1] (qc modelled from the
    reconstructed airspeed, the static pressure and temperature: ``kinematics.impact``).
Per-window (local) parameters: initial air-relative body velocity ``u0 v0 w0`` [m/s], initial
attitude ``phi0 theta0 psi0`` [rad], initial altitude ``h0`` [m] and a constant wind
``wind_n wind_e wind_d`` [m/s] (the velocity of the air mass in north-east-down axes).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "ACCEL_CHANNELS",
    "GYRO_CHANNELS",
    "INPUT_CHANNELS",
    "PARAMETERS",
    "ParameterSpec",
    "global_names",
    "local_names",
]

ACCEL_CHANNELS: tuple[str, ...] = ("ax", "ay", "az")
GYRO_CHANNELS: tuple[str, ...] = ("p", "q", "r")
INPUT_CHANNELS: tuple[str, ...] = ACCEL_CHANNELS + GYRO_CHANNELS


@dataclass(frozen=True)
class ParameterSpec:
    """One model parameter.

    ``scale`` is a typical magnitude (sets finite-difference steps); ``local`` parameters
    belong to one time window (initial states, wind), the others are common sensor errors;
    ``channel`` is the measured channel the parameter corrects (``None`` for states).
    """

    name: str
    unit: str
    nominal: float
    scale: float
    local: bool
    channel: str | None
    description: str


def _specs() -> tuple[ParameterSpec, ...]:
    out: list[ParameterSpec] = []
    for ch in ACCEL_CHANNELS:
        out.append(ParameterSpec(f"{ch}_bias", "m/s^2", 0.0, 0.1, False, ch, f"{ch} bias"))
        out.append(ParameterSpec(f"{ch}_scale", "1", 1.0, 0.01, False, ch, f"{ch} scale factor"))
    for ch in GYRO_CHANNELS:
        out.append(ParameterSpec(f"{ch}_bias", "rad/s", 0.0, 0.01, False, ch, f"{ch} bias"))
        out.append(ParameterSpec(f"{ch}_scale", "1", 1.0, 0.01, False, ch, f"{ch} scale factor"))
    for ch, unit, scale in (("alpha", "rad", 0.01), ("beta", "rad", 0.01), ("vtas", "m/s", 1.0)):
        out.append(ParameterSpec(f"{ch}_bias", unit, 0.0, scale, False, ch, f"{ch} bias"))
        out.append(ParameterSpec(f"{ch}_scale", "1", 1.0, 0.01, False, ch, f"{ch} scale factor"))
    out.append(ParameterSpec("qc_bias", "Pa", 0.0, 10.0, False, "qc", "impact pressure bias"))
    out.append(ParameterSpec("qc_scale", "1", 1.0, 0.01, False, "qc", "impact pressure scale"))
    for ch in ("phi", "theta", "psi"):
        out.append(ParameterSpec(f"{ch}_bias", "rad", 0.0, 0.01, False, ch, f"{ch} bias"))
    out.append(ParameterSpec("h_bias", "m", 0.0, 10.0, False, "h", "altitude bias"))
    for name, desc in (("u0", "body x"), ("v0", "body y"), ("w0", "body z")):
        out.append(
            ParameterSpec(name, "m/s", 0.0, 1.0, True, None, f"initial air velocity, {desc}")
        )
    for name in ("phi0", "theta0", "psi0"):
        out.append(ParameterSpec(name, "rad", 0.0, 0.01, True, None, f"initial {name[:-1]}"))
    out.append(ParameterSpec("h0", "m", 0.0, 10.0, True, None, "initial altitude"))
    for axis in ("n", "e", "d"):
        out.append(
            ParameterSpec(f"wind_{axis}", "m/s", 0.0, 1.0, True, None, f"wind, {axis} component")
        )
    return tuple(out)


PARAMETERS: dict[str, ParameterSpec] = {p.name: p for p in _specs()}


def global_names() -> tuple[str, ...]:
    """Names of the sensor (window-independent) parameters, in catalogue order."""
    return tuple(p.name for p in PARAMETERS.values() if not p.local)


def local_names() -> tuple[str, ...]:
    """Names of the per-window parameters (initial states, wind), in catalogue order."""
    return tuple(p.name for p in PARAMETERS.values() if p.local)
