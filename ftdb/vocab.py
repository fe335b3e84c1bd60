"""Controlled vocabularies: canonical channels (SI units), maneuver types, input shapes, axes.

Every canonical channel is stored in the SI unit given here. Sources: docs/domain.md sections 2-6.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CanonicalChannel:
    """A canonical channel name with its SI unit and a short description."""

    name: str
    unit: str
    description: str


CANONICAL_CHANNELS: tuple[CanonicalChannel, ...] = (
    CanonicalChannel("time", "s", "time since record start"),
    CanonicalChannel("alpha", "rad", "angle of attack at the CG (positive nose up)"),
    CanonicalChannel("beta", "rad", "sideslip angle at the CG (positive wind from the right)"),
    CanonicalChannel("alpha_vane", "rad", "angle of attack measured at the vane"),
    CanonicalChannel("beta_vane", "rad", "sideslip measured at the vane"),
    CanonicalChannel("p", "rad/s", "body roll rate"),
    CanonicalChannel("q", "rad/s", "body pitch rate"),
    CanonicalChannel("r", "rad/s", "body yaw rate"),
    CanonicalChannel("pdot", "rad/s^2", "body roll acceleration"),
    CanonicalChannel("qdot", "rad/s^2", "body pitch acceleration"),
    CanonicalChannel("rdot", "rad/s^2", "body yaw acceleration"),
    CanonicalChannel("ax", "m/s^2", "specific force along body x at the CG"),
    CanonicalChannel("ay", "m/s^2", "specific force along body y at the CG"),
    CanonicalChannel("az", "m/s^2", "specific force along body z at the CG (-g level)"),
    CanonicalChannel("nz", "1", "normal load factor (-az/g0)"),
    CanonicalChannel("phi", "rad", "bank angle (Euler 3-2-1)"),
    CanonicalChannel("theta", "rad", "pitch attitude (Euler 3-2-1)"),
    CanonicalChannel("psi", "rad", "heading (Euler 3-2-1)"),
    CanonicalChannel("vtas", "m/s", "true airspeed"),
    CanonicalChannel("vcas", "m/s", "calibrated airspeed"),
    CanonicalChannel("veas", "m/s", "equivalent airspeed"),
    CanonicalChannel("mach", "1", "Mach number"),
    CanonicalChannel("qbar", "Pa", "dynamic pressure"),
    CanonicalChannel("h", "m", "pressure altitude"),
    CanonicalChannel("h_gps", "m", "geometric (GNSS) altitude"),
    CanonicalChannel("ps", "Pa", "static pressure"),
    CanonicalChannel("pt", "Pa", "total pressure"),
    CanonicalChannel("qc", "Pa", "impact pressure (pt - ps)"),
    CanonicalChannel("tt", "K", "total air temperature"),
    CanonicalChannel("sat", "K", "static (outside) air temperature"),
    CanonicalChannel("rho", "kg/m^3", "air density"),
    CanonicalChannel("vn", "m/s", "inertial velocity north"),
    CanonicalChannel("ve", "m/s", "inertial velocity east"),
    CanonicalChannel("vd", "m/s", "inertial velocity down"),
    CanonicalChannel("wind_n", "m/s", "wind velocity north (air mass moving north positive)"),
    CanonicalChannel("wind_e", "m/s", "wind velocity east"),
    CanonicalChannel("wind_d", "m/s", "wind velocity down"),
    CanonicalChannel("de", "rad", "elevator deflection (trailing edge down positive)"),
    CanonicalChannel("da", "rad", "aileron deflection (right aileron trailing edge down positive)"),
    CanonicalChannel("dr", "rad", "rudder deflection (trailing edge left positive)"),
    CanonicalChannel("df", "rad", "flap deflection (trailing edge down positive)"),
    CanonicalChannel("throttle", "1", "throttle lever position, 0 idle to 1 maximum"),
    CanonicalChannel("rpm", "rad/s", "engine or propeller rotational speed"),
    CanonicalChannel("thrust", "N", "engine thrust along the thrust line"),
    CanonicalChannel("fuel_mass", "kg", "fuel on board"),
    CanonicalChannel("mass", "kg", "aircraft mass"),
    CanonicalChannel("gear", "1", "landing gear, 0 up, 1 down"),
    CanonicalChannel("speed_brake", "1", "speed brake, 0 retracted, 1 extended"),
)

CHANNELS_BY_NAME: dict[str, CanonicalChannel] = {c.name: c for c in CANONICAL_CHANNELS}

# Maneuver types (docs/domain.md section 2).
MANEUVER_TYPES: dict[str, str] = {
    "trim": "steady trimmed flight",
    "short_period": "elevator doublet / 3211 / pulse exciting the short-period mode",
    "phugoid": "elevator pulse exciting the phugoid (1-2 min speed oscillation)",
    "thrust_input": "throttle step or doublet",
    "flap_input": "flap step",
    "aileron_roll": "aileron doublet or bank-to-bank roll",
    "bank_to_bank": "bank-to-bank roll",
    "rudder_input": "rudder step or pulse",
    "dutch_roll": "rudder doublet exciting the Dutch roll",
    "steady_heading_sideslip": "crossed controls in steps",
    "large_amplitude": "high-AOA or large-amplitude maneuver",
    "roller_coaster": "pull-up / push-over at near-constant Mach",
    "slowdown": "idle-thrust deceleration at constant altitude",
    "level_accel_decel": "level acceleration-deceleration",
    "windup_turn": "turn with growing bank and load factor at near-constant Mach",
    "frequency_sweep": "frequency sweep on one axis",
    "multisine": "orthogonal multisines on several axes",
    "takeoff": "take-off",
    "approach_landing": "approach and landing",
    "other": "anything else",
}

INPUT_TYPES: dict[str, str] = {
    "none": "no deliberate input",
    "step": "step",
    "pulse": "pulse",
    "doublet": "doublet (+A dt, -A dt)",
    "3211": "3211 multistep (+A 3dt, -A 2dt, +A dt, -A dt)",
    "multistep": "other multistep",
    "sweep": "frequency sweep",
    "multisine": "Schroeder-phased multisine",
    "bank_to_bank": "bank-to-bank",
    "ramp": "slow ramp",
    "load_factor_profile": "pilot-flown load-factor profile (roller coaster, windup turn)",
}

AXES: tuple[str, ...] = ("pitch", "roll", "yaw", "thrust", "flap", "multi", "none")

VERDICTS: tuple[str, ...] = ("pass", "warn", "fail")

ROLES: tuple[str, ...] = ("viewer", "engineer", "reviewer", "admin")

# Analysis-run statuses (ftdb.runs): running while the job works (heartbeat), then done, warn
# (finished with doubts) or failed; abandoned when the job's process died while running.
RUN_STATUSES: tuple[str, ...] = ("running", "done", "warn", "failed", "abandoned")


# Sign conventions of recorded control positions, per surface: name -> factor taking the
# recorded value to the canonical convention of CANONICAL_CHANNELS (the first name, +1).
SIGN_CONVENTIONS: dict[str, dict[str, float]] = {
    "elevator": {"trailing_edge_down_positive": 1.0, "trailing_edge_up_positive": -1.0},
    "aileron": {
        "right_trailing_edge_down_positive": 1.0,
        "right_trailing_edge_up_positive": -1.0,
        "left_trailing_edge_down_positive": -1.0,
        "left_trailing_edge_up_positive": 1.0,
    },
    "rudder": {"trailing_edge_left_positive": 1.0, "trailing_edge_right_positive": -1.0},
}
# short spellings accepted for the same conventions
SIGN_ALIASES: dict[str, str] = {
    "te_down_positive": "trailing_edge_down_positive",
    "te_up_positive": "trailing_edge_up_positive",
    "right_te_down_positive": "right_trailing_edge_down_positive",
    "right_te_up_positive": "right_trailing_edge_up_positive",
    "left_te_down_positive": "left_trailing_edge_down_positive",
    "left_te_up_positive": "left_trailing_edge_up_positive",
    "te_left_positive": "trailing_edge_left_positive",
    "te_right_positive": "trailing_edge_right_positive",
}
CONTROL_SURFACES: dict[str, str] = {"elevator": "de", "aileron": "da", "rudder": "dr"}


def sign_convention(surface: str, value: object) -> tuple[str, float]:
    """The full name of a surface's convention and its factor to the canonical sign;
    ValueError (one line listing the allowed names) for an unknown surface or value."""
    if surface not in SIGN_CONVENTIONS:
        raise ValueError(f"unknown control surface {surface!r} (use {', '.join(SIGN_CONVENTIONS)})")
    allowed = SIGN_CONVENTIONS[surface]
    name = SIGN_ALIASES.get(str(value), str(value)) if isinstance(value, str) else None
    if name not in allowed:
        raise ValueError(f"{surface} = {value!r} is not one of {', '.join(allowed)}")
    return name, allowed[name]
