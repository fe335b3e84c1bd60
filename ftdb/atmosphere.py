"""International Standard Atmosphere (ICAO Doc 7488, to 20 km) and air-data relations.

All inputs and outputs are SI: m, Pa, K, kg/m^3, m/s. Functions accept numpy arrays.
Impact pressure and Mach: isentropic (St Venant) below Mach 1, the Rayleigh pitot formula
(normal shock ahead of the probe) above it; calibrated airspeed likewise against the sea-level
speed of sound (NACA Report 1135 eqs. 44 and 100 for gamma = 1.4).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

T0 = 288.15  # K
P0 = 101325.0  # Pa
RHO0 = 1.225  # kg/m^3
R_AIR = 287.05287  # J/(kg K)
GAMMA = 1.4
G0 = 9.80665  # m/s^2
LAPSE = -0.0065  # K/m, troposphere
H_TROPO = 11000.0  # m
T_TROPO = 216.65  # K
A0 = float(np.sqrt(GAMMA * R_AIR * T0))  # 340.294 m/s
P_TROPO = P0 * (T_TROPO / T0) ** (-G0 / (LAPSE * R_AIR))


def temperature(h: ArrayLike) -> np.ndarray:
    """ISA static temperature [K] at pressure altitude h [m] (valid to 20 km)."""
    h = np.asarray(h, dtype=float)
    return np.where(h < H_TROPO, T0 + LAPSE * h, T_TROPO)


def pressure(h: ArrayLike) -> np.ndarray:
    """ISA static pressure [Pa] at pressure altitude h [m]."""
    h = np.asarray(h, dtype=float)
    tropo = P0 * (1.0 + LAPSE * h / T0) ** (-G0 / (LAPSE * R_AIR))
    strato = P_TROPO * np.exp(-G0 * (h - H_TROPO) / (R_AIR * T_TROPO))
    return np.where(h < H_TROPO, tropo, strato)


def density(h: ArrayLike) -> np.ndarray:
    """ISA density [kg/m^3] at pressure altitude h [m]."""
    return pressure(h) / (R_AIR * temperature(h))


def speed_of_sound(t: ArrayLike) -> np.ndarray:
    """Speed of sound [m/s] at static temperature t [K]."""
    return np.sqrt(GAMMA * R_AIR * np.asarray(t, dtype=float))


def pressure_altitude(ps: ArrayLike) -> np.ndarray:
    """Pressure altitude [m] whose ISA pressure equals static pressure ps [Pa]."""
    ps = np.asarray(ps, dtype=float)
    tropo = T0 / LAPSE * ((ps / P0) ** (-LAPSE * R_AIR / G0) - 1.0)
    strato = H_TROPO - R_AIR * T_TROPO / G0 * np.log(ps / P_TROPO)
    return np.where(ps > P_TROPO, tropo, strato)


_E = (GAMMA - 1.0) / GAMMA
# Rayleigh pitot: pt2/ps = RAYLEIGH * M^7 / (7 M^2 - 1)^2.5 for gamma = 1.4, M >= 1
RAYLEIGH = 1.2**3.5 * 6.0**2.5  # 166.9216
QC_SONIC = (1.0 + 0.5 * (GAMMA - 1.0)) ** (GAMMA / (GAMMA - 1.0)) - 1.0  # qc/ps at M = 1


def _pitot_ratio(m: np.ndarray) -> np.ndarray:
    """qc/ps for Mach m: isentropic below 1, Rayleigh pitot formula at and above 1."""
    sub = (1.0 + 0.5 * (GAMMA - 1.0) * m**2) ** (GAMMA / (GAMMA - 1.0)) - 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        sup = RAYLEIGH * m**7 / np.maximum(7.0 * m**2 - 1.0, 1e-12) ** 2.5 - 1.0
    return np.where(m < 1.0, sub, sup)


def _mach_from_ratio(ratio: np.ndarray) -> np.ndarray:
    """Mach whose qc/ps is ``ratio`` (inverse of :func:`_pitot_ratio`); NaN stays NaN."""
    ratio = np.clip(ratio, 0.0, None)
    sub = np.sqrt(2.0 / (GAMMA - 1.0) * ((ratio + 1.0) ** _E - 1.0))
    sup_mask = ratio > QC_SONIC
    if not np.any(sup_mask):
        return sub
    # fixed point M = 0.881285 sqrt((qc/ps + 1) (1 - 1/(7 M^2))^2.5), from the subsonic guess
    k = 7.0**2.5 / RAYLEIGH
    r1 = np.where(sup_mask, ratio + 1.0, 1.0)
    m = np.maximum(np.where(sup_mask, sub, 1.0), 1.0)
    for _ in range(60):
        m_new = np.sqrt(k * r1 * (1.0 - 1.0 / (7.0 * m**2)) ** 2.5)
        m_new = np.maximum(m_new, 1.0)
        done = not np.any(np.abs(m_new - m) > 1e-13)  # NaN compares False
        m = m_new
        if done:
            break
    return np.where(sup_mask, m, sub)


def mach_from_pressures(qc: ArrayLike, ps: ArrayLike) -> np.ndarray:
    """Mach number from impact pressure qc [Pa] and static pressure ps [Pa] (sub/supersonic)."""
    qc = np.asarray(qc, dtype=float)
    ps = np.asarray(ps, dtype=float)
    return _mach_from_ratio(qc / ps)


def impact_pressure(mach: ArrayLike, ps: ArrayLike) -> np.ndarray:
    """Impact pressure qc [Pa] from Mach and static pressure ps [Pa] (sub/supersonic)."""
    m = np.asarray(mach, dtype=float)
    return np.asarray(ps, dtype=float) * _pitot_ratio(m)


def cas_from_qc(qc: ArrayLike) -> np.ndarray:
    """Calibrated airspeed [m/s] from impact pressure qc [Pa] (sea-level reference)."""
    return A0 * mach_from_pressures(qc, P0)


def qc_from_cas(vcas: ArrayLike) -> np.ndarray:
    """Impact pressure qc [Pa] for calibrated airspeed vcas [m/s]."""
    return impact_pressure(np.asarray(vcas, dtype=float) / A0, P0)


def density_from(ps: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Air density [kg/m^3] from static pressure [Pa] and static temperature [K]."""
    return np.asarray(ps, dtype=float) / (R_AIR * np.asarray(t, dtype=float))


def total_temperature(t: ArrayLike, mach: ArrayLike, recovery: float = 1.0) -> np.ndarray:
    """Total temperature [K] from static temperature t [K] and Mach."""
    m = np.asarray(mach, dtype=float)
    return np.asarray(t, dtype=float) * (1.0 + recovery * 0.5 * (GAMMA - 1.0) * m**2)


def static_temperature(tt: ArrayLike, mach: ArrayLike, recovery: float = 1.0) -> np.ndarray:
    """Static temperature [K] from total temperature tt [K] and Mach."""
    m = np.asarray(mach, dtype=float)
    return np.asarray(tt, dtype=float) / (1.0 + recovery * 0.5 * (GAMMA - 1.0) * m**2)


def dynamic_pressure(ps: ArrayLike, mach: ArrayLike) -> np.ndarray:
    """Dynamic pressure qbar = (gamma/2) ps M^2 [Pa]."""
    return 0.5 * GAMMA * np.asarray(ps, dtype=float) * np.asarray(mach, dtype=float) ** 2


def eas_from_tas(vtas: ArrayLike, rho: ArrayLike) -> np.ndarray:
    """Equivalent airspeed [m/s] from true airspeed [m/s] and density [kg/m^3]."""
    return np.asarray(vtas, dtype=float) * np.sqrt(np.asarray(rho, dtype=float) / RHO0)


def tas_from_eas(veas: ArrayLike, rho: ArrayLike) -> np.ndarray:
    """True airspeed [m/s] from equivalent airspeed [m/s] and density [kg/m^3]."""
    return np.asarray(veas, dtype=float) * np.sqrt(RHO0 / np.asarray(rho, dtype=float))


CP_AIR = GAMMA * R_AIR / (GAMMA - 1.0)  # J/(kg K)


def _from_mach(
    ps: np.ndarray,
    mach: np.ndarray,
    t: np.ndarray,
    *,
    h: np.ndarray | None = None,
    qc: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Every air-data quantity from static pressure [Pa], Mach and static temperature [K]
    (``h`` and ``qc`` when the caller has them already)."""
    vtas = mach * speed_of_sound(t)
    rho = density_from(ps, t)
    qc = impact_pressure(mach, ps) if qc is None else np.asarray(qc, dtype=float)
    return {
        "ps": ps,
        "h": pressure_altitude(ps) if h is None else np.asarray(h, dtype=float),
        "qc": qc,
        "mach": mach,
        "vcas": cas_from_qc(qc),
        "qbar": dynamic_pressure(ps, mach),
        "sat": t,
        "rho": rho,
        "vtas": vtas,
        "veas": eas_from_tas(vtas, rho),
    }


def air_data(ps: ArrayLike, qc: ArrayLike, tt: ArrayLike | None = None) -> dict[str, np.ndarray]:
    """Air data from static pressure [Pa], impact pressure [Pa] and optional total
    temperature [K]: ps, h, qc, mach, vcas, qbar, sat, rho, vtas, veas (SI). Without tt, sat
    is the ISA temperature at the pressure altitude."""
    ps = np.asarray(ps, dtype=float)
    mach = mach_from_pressures(qc, ps)
    h = pressure_altitude(ps)
    t = temperature(h) if tt is None else static_temperature(tt, mach)
    return _from_mach(ps, mach, t, h=h, qc=qc)


def air_data_from_airspeed(
    *,
    h: ArrayLike | None = None,
    ps: ArrayLike | None = None,
    vtas: ArrayLike | None = None,
    vcas: ArrayLike | None = None,
    veas: ArrayLike | None = None,
    mach: ArrayLike | None = None,
    sat: ArrayLike | None = None,
    tt: ArrayLike | None = None,
) -> dict[str, np.ndarray]:
    """Air data from one airspeed (mach, vcas, veas or vtas, first given wins) [m/s] and
    pressure altitude h [m] (or static pressure ps [Pa]), with the static temperature sat [K]
    or the total temperature tt [K] where given, else the ISA temperature at h.

    Mach follows from Mach, CAS or EAS and pressure alone; TAS needs the temperature. Returns
    the keys of :func:`air_data`.
    """
    if ps is None:
        if h is None:
            raise ValueError("air data from an airspeed need h (pressure altitude) or ps")
        ps = pressure(h)
    ps = np.asarray(ps, dtype=float)
    t_isa = temperature(pressure_altitude(ps) if h is None else h)
    qc = None
    if mach is not None:
        m = np.asarray(mach, dtype=float)
    elif vcas is not None:
        qc = qc_from_cas(vcas)
        m = mach_from_pressures(qc, ps)
    elif veas is not None:
        m = np.asarray(veas, dtype=float) * np.sqrt(RHO0 / (GAMMA * ps))
    elif vtas is not None:
        v = np.asarray(vtas, dtype=float)
        if sat is not None:
            t = np.asarray(sat, dtype=float)
        elif tt is not None:
            t = np.asarray(tt, dtype=float) - v * v / (2.0 * CP_AIR)
        else:
            t = t_isa
        return _from_mach(ps, v / speed_of_sound(t), t, h=h)
    else:
        raise ValueError("air data from an airspeed need mach, vcas, veas or vtas")
    if sat is not None:
        t = np.asarray(sat, dtype=float)
    elif tt is not None:
        t = static_temperature(tt, m)
    else:
        t = t_isa
    return _from_mach(ps, m, t, h=h, qc=qc)
