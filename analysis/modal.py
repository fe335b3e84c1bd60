"""Modal characteristics and handling-qualities levels from an estimated model.

The model's state equations are linearised numerically (central differences) at a trim point;
the eigenvalues of A give the modes: short period and phugoid (longitudinal), Dutch roll, roll
and spiral (lateral-directional). Natural frequency omega_n [rad/s], damping ratio zeta, time
constant tau = -1/lambda [s], time to half / double amplitude ln 2 / |Re lambda| [s].
CAP = omega_sp^2 / (n/alpha) with n/alpha = qbar S CLa / (m g) [1/rad] (docs/domain.md section 11).

Levels are those of MIL-F-8785C (1980) for the aircraft class (I, II, II-C, II-L, III, IV) and
flight-phase category (A, B, C):
- short-period damping: Table IV (section 3.2.2.1.2);
- CAP: the short-period frequency requirement, Figures 1-3 (section 3.2.2.1.1);
- phugoid: section 3.2.1.2 (zeta >= 0.04 Level 1, >= 0 Level 2, T2 >= 55 s Level 3);
- Dutch roll minima: Table VI (section 3.3.1.1);
- roll-mode time constant maxima: Table VII (section 3.3.1.2);
- spiral minimum time to double amplitude: Table VIII (section 3.3.1.3).
Level 4 here means "worse than Level 3".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from analysis.estimation.data import AircraftConstants
from analysis.estimation.errors import EstimationError
from analysis.estimation.models.base import Model

LN2 = math.log(2.0)
G0 = 9.80665


@dataclass(frozen=True)
class Mode:
    """One mode: eigenvalue [1/s], natural frequency [rad/s], damping ratio, time constant [s]
    (real modes), period [s] (oscillatory), time to half (stable) or double (unstable) [s]."""

    name: str
    eigenvalue: complex
    omega_n: float
    zeta: float
    time_constant: float
    period: float
    time_to_half: float
    time_to_double: float


def _mode(name: str, lam: complex) -> Mode:
    wn = abs(lam)
    zeta = -lam.real / wn if wn > 0 else 1.0
    tau = -1.0 / lam.real if lam.imag == 0 and lam.real != 0 else math.nan
    period = 2 * math.pi / abs(lam.imag) if lam.imag != 0 else math.inf
    th = LN2 / -lam.real if lam.real < 0 else math.inf
    td = LN2 / lam.real if lam.real > 0 else math.inf
    return Mode(
        name, complex(lam), float(wn), float(zeta), float(tau), float(period), float(th), float(td)
    )


def _pair_from_reals(name: str, l1: float, l2: float) -> Mode:
    """An overdamped second-order mode from two real roots."""
    wn = math.sqrt(abs(l1 * l2))
    zeta = -(l1 + l2) / (2 * wn) if wn > 0 else math.inf
    lam = complex(-zeta * wn, 0.0)
    th = LN2 / -max(l1, l2) if max(l1, l2) < 0 else math.inf
    td = LN2 / max(l1, l2) if max(l1, l2) > 0 else math.inf
    return Mode(name, lam, wn, zeta, math.nan, math.inf, th, td)


def linearize(
    model: Model,
    values: Mapping[str, float],
    aircraft: AircraftConstants | Mapping[str, float],
    *,
    x_trim: Mapping[str, float] | None = None,
    inputs: Mapping[str, float],
    eps: float = 1e-6,
) -> np.ndarray:
    """State matrix A = df/dx [1/s] at the trim states ``x_trim`` (by state name, default 0)
    and constant trim ``inputs`` (by input channel: qbar, vtas, de, ...)."""
    c = aircraft.as_dict() if isinstance(aircraft, AircraftConstants) else dict(aircraft)
    p = model.values()
    p.update({k: float(v) for k, v in values.items() if k in p})
    p = {k: float(v) for k, v in p.items()}
    if model.param_transform is not None:
        p = model.param_transform(p)
    u = {}
    for k in model.inputs:
        if k not in inputs:
            raise EstimationError(f"linearize: trim value of input {k!r} missing")
        u[k] = float(inputs[k])
    for k, d in model.optional_inputs.items():
        u[k] = float(inputs[k]) if k in inputs else (0.0 if callable(d) else float(d))
    if "v_ref" in model.optional_inputs and "v_ref" not in inputs and "vtas" in u:
        u["v_ref"] = u["vtas"]
    x0 = np.array([float((x_trim or {}).get(s, 0.0)) for s in model.states])
    nx = x0.size
    xb = np.repeat(x0[None, :], 2 * nx, axis=0)
    for j in range(nx):
        h = eps * max(1.0, abs(x0[j]))
        xb[2 * j, j] += h
        xb[2 * j + 1, j] -= h
    f = model.state_fn(xb, u, p, c)
    a = np.empty((nx, nx))
    for j in range(nx):
        h = eps * max(1.0, abs(x0[j]))
        a[:, j] = (f[2 * j] - f[2 * j + 1]) / (2 * h)
    if not np.all(np.isfinite(a)):
        raise EstimationError("linearize: non-finite state matrix at the trim point")
    return a


# ------------------------------------------------------------------------------------------
# MIL-F-8785C criteria
# ------------------------------------------------------------------------------------------
def _norm_class(hq_class: str) -> str:
    c = str(hq_class).upper().replace("CLASS", "").strip()
    if c not in ("I", "II", "II-C", "II-L", "III", "IV"):
        raise EstimationError(f"unknown aircraft class {hq_class!r} (I, II, II-C, II-L, III, IV)")
    return c


def _norm_cat(category: str) -> str:
    c = str(category).upper().strip()
    if c not in ("A", "B", "C"):
        raise EstimationError(f"unknown flight-phase category {category!r} (A, B, C)")
    return c


def short_period_damping_level(zeta: float, category: str) -> int:
    """MIL-F-8785C Table IV: Cat A and C L1 0.35-1.30, L2 0.25-2.00; Cat B L1 0.30-2.00,
    L2 0.20-2.00; L3 zeta >= 0.15."""
    cat = _norm_cat(category)
    l1, l2 = ((0.35, 1.30), (0.25, 2.00)) if cat in ("A", "C") else ((0.30, 2.00), (0.20, 2.00))
    if l1[0] <= zeta <= l1[1]:
        return 1
    if l2[0] <= zeta <= l2[1]:
        return 2
    return 3 if zeta >= 0.15 else 4


_CAP = {"A": ((0.28, 3.6), (0.16, 10.0)), "B": ((0.085, 3.6), (0.038, 10.0)),
        "C": ((0.16, 3.6), (0.096, 10.0))}  # fmt: skip


def cap_level(cap: float, category: str) -> int:
    """MIL-F-8785C Figures 1-3 (omega_sp^2/(n/alpha) [1/s^2]): Cat A L1 0.28-3.6, L2
    0.16-10; Cat B L1 0.085-3.6, L2 0.038-10; Cat C L1 0.16-3.6, L2 0.096-10; else Level 3."""
    (a1, b1), (a2, b2) = _CAP[_norm_cat(category)]
    if a1 <= cap <= b1:
        return 1
    if a2 <= cap <= b2:
        return 2
    return 3


def phugoid_level(mode: Mode) -> int:
    """MIL-F-8785C 3.2.1.2: zeta >= 0.04 Level 1, zeta >= 0 Level 2, T2 >= 55 s Level 3."""
    if mode.zeta >= 0.04:
        return 1
    if mode.zeta >= 0.0:
        return 2
    return 3 if mode.time_to_double >= 55.0 else 4


def dutch_roll_level(zeta: float, omega_n: float, hq_class: str, category: str) -> int:
    """MIL-F-8785C Table VI minima (zeta, zeta omega_n [rad/s], omega_n [rad/s]):
    L1 Cat A class I, IV 0.19/0.35/1.0, class II, III 0.19/0.35/0.4; Cat B 0.08/0.15/0.4;
    Cat C class I, II-C, IV 0.08/0.15/1.0, class II-L, III 0.08/0.15/0.4;
    L2 0.02/0.05/0.4; L3 0/-/0.4."""
    cls, cat = _norm_class(hq_class), _norm_cat(category)
    if cat == "A":
        l1 = (0.19, 0.35, 1.0) if cls in ("I", "IV") else (0.19, 0.35, 0.4)
    elif cat == "B":
        l1 = (0.08, 0.15, 0.4)
    else:
        l1 = (0.08, 0.15, 1.0) if cls in ("I", "II-C", "IV") else (0.08, 0.15, 0.4)
    zw = zeta * omega_n
    if zeta >= l1[0] and zw >= l1[1] and omega_n >= l1[2]:
        return 1
    if zeta >= 0.02 and zw >= 0.05 and omega_n >= 0.4:
        return 2
    return 3 if zeta >= 0.0 and omega_n >= 0.4 else 4


def roll_mode_level(tau: float, hq_class: str, category: str) -> int:
    """MIL-F-8785C Table VII maximum roll-mode time constant [s]: class I, IV Cat A, C 1.0/
    1.4/10; class II, III Cat A, C 1.4/3.0/10; all classes Cat B 1.4/3.0/10."""
    cls, cat = _norm_class(hq_class), _norm_cat(category)
    lim = (1.0, 1.4, 10.0) if cat in ("A", "C") and cls in ("I", "IV") else (1.4, 3.0, 10.0)
    if not tau > 0:
        return 4
    for lvl, t in enumerate(lim, start=1):
        if tau <= t:
            return lvl
    return 4


def spiral_level(time_to_double: float, hq_class: str, category: str) -> int:
    """MIL-F-8785C Table VIII minimum time to double amplitude [s]: class I, IV Cat A 12/8/4;
    class I, IV Cat B, C and class II, III 20/8/4. A stable spiral is Level 1."""
    cls, cat = _norm_class(hq_class), _norm_cat(category)
    lim = (12.0, 8.0, 4.0) if cls in ("I", "IV") and cat == "A" else (20.0, 8.0, 4.0)
    for lvl, t in enumerate(lim, start=1):
        if time_to_double >= t:
            return lvl
    return 4


# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LongitudinalModes:
    """Short period (and phugoid for 4-state models), n/alpha [1/rad], CAP [1/s^2], levels."""

    short_period: Mode
    phugoid: Mode | None
    n_alpha: float
    cap: float
    levels: dict[str, int]
    eigenvalues: tuple[complex, ...]


@dataclass(frozen=True)
class LateralModes:
    """Dutch roll, roll and spiral modes with their MIL-F-8785C levels."""

    dutch_roll: Mode
    roll: Mode
    spiral: Mode
    levels: dict[str, int]
    eigenvalues: tuple[complex, ...]


def longitudinal_modes(
    a: np.ndarray,
    *,
    qbar: float,
    cla: float,
    aircraft: AircraftConstants,
    category: str = "A",
) -> LongitudinalModes:
    """Modes of a longitudinal state matrix ``a`` (2 states: short period; 4 states: short
    period + phugoid). ``qbar`` [Pa], ``cla`` [1/rad] give n/alpha."""
    lam = np.linalg.eigvals(np.asarray(a, dtype=float))
    order = sorted(lam, key=lambda v: -abs(v))
    cplx = [v for v in order if v.imag > 1e-9]
    reals = sorted([v.real for v in order if abs(v.imag) <= 1e-9], key=lambda v: -abs(v))
    if lam.size == 2:
        sp = _mode("short_period", cplx[0]) if cplx else _pair_from_reals("short_period", *reals)
        ph = None
    elif lam.size == 4:
        if len(cplx) == 2:
            sp, ph = _mode("short_period", cplx[0]), _mode("phugoid", cplx[1])
        elif len(cplx) == 1 and abs(cplx[0]) > abs(reals[0]) * 0.5:
            sp = _mode("short_period", cplx[0])
            ph = _pair_from_reals("phugoid", reals[-2], reals[-1])
        elif len(cplx) == 1:
            sp = _pair_from_reals("short_period", reals[0], reals[1])
            ph = _mode("phugoid", cplx[0])
        else:
            sp = _pair_from_reals("short_period", reals[0], reals[1])
            ph = _pair_from_reals("phugoid", reals[2], reals[3])
    else:
        raise EstimationError(f"longitudinal_modes: expected 2 or 4 states, got {lam.size}")
    n_alpha = qbar * aircraft.s * cla / (aircraft.mass * (aircraft.g or G0))
    cap = sp.omega_n**2 / n_alpha if n_alpha > 0 else math.nan
    levels = {
        "short_period_damping": short_period_damping_level(sp.zeta, category),
        "cap": cap_level(cap, category) if math.isfinite(cap) else 4,
    }
    if ph is not None:
        levels["phugoid"] = phugoid_level(ph)
    eig = tuple(complex(v) for v in lam)
    return LongitudinalModes(sp, ph, float(n_alpha), float(cap), levels, eig)


def lateral_modes(a: np.ndarray, *, hq_class: str = "I", category: str = "A") -> LateralModes:
    """Modes of a 4-state lateral-directional state matrix (beta, p, r, phi)."""
    lam = np.linalg.eigvals(np.asarray(a, dtype=float))
    if lam.size != 4:
        raise EstimationError(f"lateral_modes: expected 4 states, got {lam.size}")
    cplx = [v for v in lam if v.imag > 1e-9]
    reals = sorted([v.real for v in lam if abs(v.imag) <= 1e-9], key=lambda v: -abs(v))
    if len(cplx) != 1 or len(reals) != 2:
        raise EstimationError(
            f"lateral_modes: expected one oscillatory pair and two real roots, got {lam}"
        )
    dr = _mode("dutch_roll", cplx[0])
    roll = _mode("roll", complex(reals[0]))
    spiral = _mode("spiral", complex(reals[1]))
    levels = {
        "dutch_roll": dutch_roll_level(dr.zeta, dr.omega_n, hq_class, category),
        "roll_mode": roll_mode_level(roll.time_constant, hq_class, category),
        "spiral": spiral_level(spiral.time_to_double, hq_class, category),
    }
    return LateralModes(dr, roll, spiral, levels, tuple(complex(v) for v in lam))


def modes_from_estimates(
    model: Model,
    estimates: Mapping[str, float],
    aircraft: AircraftConstants,
    *,
    inputs: Mapping[str, float],
    x_trim: Mapping[str, float] | None = None,
    hq_class: str = "I",
    category: str = "A",
) -> LongitudinalModes | LateralModes:
    """Linearise ``model`` with ``estimates`` at the trim point and rate its modes."""
    a = linearize(model, estimates, aircraft, x_trim=x_trim, inputs=inputs)
    if set(model.states) == {"beta", "p", "r", "phi"}:
        return lateral_modes(a, hq_class=hq_class, category=category)
    if "CLa" not in estimates:
        raise EstimationError("modes_from_estimates: longitudinal model needs CLa for n/alpha")
    return longitudinal_modes(
        a, qbar=float(inputs["qbar"]), cla=float(estimates["CLa"]), aircraft=aircraft,
        category=category,
    )  # fmt: skip
