"""Derived channels computed at ingest (marked ``derived`` in the store and the catalog, with
their inputs as the channel's source name).

The routes and their order are the table of :mod:`ftdb.derivations`:

* Air data (ps, h, qc, Mach, CAS, TAS, EAS, qbar, density rho; sat from a measured tt) from
  static and impact (or total) pressure (:func:`ftdb.atmosphere.air_data`), else from one
  airspeed with the pressure altitude, else from the ground velocity minus the wind
  (:func:`ftdb.atmosphere.air_data_from_airspeed`); the static temperature is sat, else from
  tt, else the ISA temperature at h (said in the inputs).
* Angle of attack and sideslip moved from the vanes to the CG with the vane lever arms
  (Klein & Morelli 2006, sec. 10.2, eqs. for alpha_v and beta_v; exact rigid-body form here):
  the airflow at a sensor at r (body axes, from the CG) is ``V_cg + omega x r``.

All inputs and outputs SI (Pa, K, m, m/s, rad, rad/s). Pure functions on numpy arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ftdb import atmosphere
from ftdb.derivations import AIR_DATA, CALM_AIR, ISA_TEMPERATURE, plan_derivations
from ingest.quality import CheckResult

__all__ = [
    "AIR_DATA_OUTPUTS",
    "MIN_AIRSPEED",
    "Derivation",
    "air_data_channels",
    "assumption_checks",
    "compute",
    "flow_angles_at_cg",
    "flow_angles_at_sensor",
    "plan_for_groups",
]

AIR_DATA_OUTPUTS = AIR_DATA
MIN_AIRSPEED = 10.0  # m/s; below it the lever-arm correction is not applied


def air_data_channels(
    ps: np.ndarray,
    *,
    qc: np.ndarray | None = None,
    pt: np.ndarray | None = None,
    tt: np.ndarray | None = None,
    sat: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Air data from ps [Pa] and qc [Pa] (or pt [Pa]) with optional sat or tt [K].

    Returns h [m], qc [Pa], mach, vcas, vtas, veas [m/s], qbar [Pa], rho [kg/m^3]; ``sat``
    [K] only when sat or tt is given (else TAS and rho use the ISA temperature at h).
    """
    ps = np.asarray(ps, dtype=np.float64)
    if qc is None:
        if pt is None:
            raise ValueError("air data need qc or pt besides ps")
        qc = np.asarray(pt, dtype=np.float64) - ps
    with np.errstate(invalid="ignore", divide="ignore"):
        if sat is None:
            ad = atmosphere.air_data(ps, qc, tt)
        else:
            ad = atmosphere.air_data_from_airspeed(
                ps=ps, mach=atmosphere.mach_from_pressures(qc, ps), sat=sat
            )
    if sat is None and tt is None:
        del ad["sat"]
    del ad["ps"]
    return ad


def air_data_from_velocity(
    vn: np.ndarray,
    ve: np.ndarray,
    vd: np.ndarray,
    *,
    wind: tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float] = (0.0, 0.0, 0.0),
    h: np.ndarray | None = None,
    ps: np.ndarray | None = None,
    sat: np.ndarray | None = None,
    tt: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Air data from the ground velocity [m/s] (NED) minus the wind [m/s] (NED, air-mass
    velocity), with h [m] or ps [Pa] and optional sat or tt [K]; includes ``vtas``."""
    vel = (vn, ve, vd)
    un, ue, ud = (np.asarray(v, dtype=np.float64) - w for v, w in zip(vel, wind, strict=True))
    vtas = np.sqrt(un * un + ue * ue + ud * ud)
    with np.errstate(invalid="ignore", divide="ignore"):
        return atmosphere.air_data_from_airspeed(h=h, ps=ps, vtas=vtas, sat=sat, tt=tt)


@dataclass
class Derivation:
    """One planned route on one rate group (``host``): its inputs, where each one comes from
    (``"local"`` this group, ``"aux"`` another group's samples interpolated, ``"derived"``
    an earlier route on this group), the outputs and the label stored with them."""

    kind: str  # a route of ftdb.derivations.ROUTES
    host: str  # group name
    inputs: dict[str, tuple[str, str]]  # canonical -> ("local"|"aux"|"derived", name)
    outputs: list[str]
    label: str = ""
    assumptions: tuple[str, ...] = ()


def plan_for_groups(have: Mapping[str, str], *, calm_air: bool = False) -> list[Derivation]:
    """Derivations for the mapped channels ``have`` (canonical name -> its rate group): each
    route runs on the group of its first input (the vane group for flow angles)."""
    out: list[Derivation] = []
    made_in: dict[str, str] = {}
    for pd in plan_derivations(have, calm_air=calm_air):
        host = have.get(pd.inputs[0]) or made_in[pd.inputs[0]]
        inputs: dict[str, tuple[str, str]] = {}
        for name in pd.inputs:
            if name in have:
                inputs[name] = ("local" if have[name] == host else "aux", name)
            else:
                inputs[name] = ("derived" if made_in[name] == host else "aux", name)
        out.append(Derivation(pd.route, host, inputs, list(pd.outputs), pd.label, pd.assumptions))
        made_in.update(dict.fromkeys(pd.outputs, host))
    return out


Position = tuple[float, float, float] | None


def compute(
    d: Derivation,
    get: Callable[[str], np.ndarray],
    positions: Callable[[str], Position] = lambda _s: None,
) -> dict[str, np.ndarray]:
    """Run one derivation on one chunk: ``get(name)`` returns an input on the chunk's times,
    ``positions(sensor)`` a vane position [m] (body axes, from the CG)."""

    def opt(name: str) -> np.ndarray | None:
        return get(name) if name in d.inputs else None

    if d.kind == "pressures":
        res = air_data_channels(get("ps"), qc=opt("qc"), pt=opt("pt"), tt=opt("tt"), sat=opt("sat"))
    elif d.kind == "airspeed":
        with np.errstate(invalid="ignore", divide="ignore"):
            keys = ("h", "ps", "vtas", "vcas", "veas", "mach", "sat", "tt")
            res = atmosphere.air_data_from_airspeed(**{k: opt(k) for k in keys})
    elif d.kind == "ground_velocity":
        wind = tuple(opt(w) if w in d.inputs else 0.0 for w in ("wind_n", "wind_e", "wind_d"))
        res = air_data_from_velocity(
            get("vn"), get("ve"), get("vd"), wind=wind,  # type: ignore[arg-type]
            h=opt("h"), ps=opt("ps"), sat=opt("sat"), tt=opt("tt"),
        )  # fmt: skip
    else:
        res = flow_angles_at_cg(
            vtas=get("vtas"),
            p=get("p"),
            q=get("q"),
            r=get("r"),
            alpha_vane=opt("alpha_vane"),
            beta_vane=opt("beta_vane"),
            alpha_pos=positions("alpha_vane"),
            beta_pos=positions("beta_vane"),
        )
    return {k: res[k] for k in d.outputs}


def _cross(
    p: np.ndarray, q: np.ndarray, r: np.ndarray, pos: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """omega x pos for omega = (p, q, r) [rad/s] and pos [m]: velocity components [m/s]."""
    x, y, z = pos
    return q * z - r * y, r * x - p * z, p * y - q * x


def flow_angles_at_sensor(
    alpha: np.ndarray,
    beta: np.ndarray,
    vtas: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    pos: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Angle of attack and sideslip [rad] seen at a sensor at ``pos`` [m] given the CG values.

    Forward model used to test :func:`flow_angles_at_cg` and by simulations.
    """
    u = vtas * np.cos(alpha) * np.cos(beta)
    v = vtas * np.sin(beta)
    w = vtas * np.sin(alpha) * np.cos(beta)
    du, dv, dw = _cross(p, q, r, pos)
    us, vs, ws = u + du, v + dv, w + dw
    vs_mag = np.sqrt(us * us + vs * vs + ws * ws)
    return np.arctan2(ws, us), np.arcsin(np.clip(vs / vs_mag, -1.0, 1.0))


def flow_angles_at_cg(
    *,
    vtas: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    alpha_vane: np.ndarray | None = None,
    beta_vane: np.ndarray | None = None,
    alpha_pos: tuple[float, float, float] | None = None,
    beta_pos: tuple[float, float, float] | None = None,
    min_airspeed: float = MIN_AIRSPEED,
) -> dict[str, np.ndarray]:
    """Alpha and beta [rad] at the CG from vane angles [rad], TAS [m/s] and body rates [rad/s].

    Each vane is corrected with its own position (m, body axes, from the CG); a missing
    position means no correction. The flow direction at a vane comes from its reading and the
    other vane's reading (else zero); its speed follows from ``|V_vane - omega x r| = vtas``
    (vtas taken as the CG airspeed), so the correction is exact when both vanes sit together.
    Below ``min_airspeed`` the vane value passes unchanged (on the ground it is meaningless).
    """
    out: dict[str, np.ndarray] = {}
    vtas = np.asarray(vtas, dtype=np.float64)
    slow = ~(vtas >= min_airspeed)
    zeros = None

    def other(arr: np.ndarray | None) -> np.ndarray:
        nonlocal zeros
        if arr is not None:
            return np.nan_to_num(arr, nan=0.0)
        if zeros is None:
            zeros = np.zeros_like(vtas)
        return zeros

    def at_cg(av: np.ndarray, bv: np.ndarray, pos: tuple[float, float, float]):
        # direction of the airflow at the sensor, and omega x r there
        dx, dy, dz = np.cos(av) * np.cos(bv), np.sin(bv), np.sin(av) * np.cos(bv)
        cx, cy, cz = _cross(p, q, r, pos)
        # |V_sensor| = s with |s d - c| = vtas (vtas taken at the CG): the positive root
        dc = dx * cx + dy * cy + dz * cz
        with np.errstate(invalid="ignore"):
            s = dc + np.sqrt(np.maximum(dc * dc - (cx * cx + cy * cy + cz * cz) + vtas * vtas, 0))
        return s * dx - cx, s * dy - cy, s * dz - cz

    if alpha_vane is not None:
        av = np.asarray(alpha_vane, dtype=np.float64)
        if alpha_pos is None:
            out["alpha"] = av.copy()
        else:
            u, _v, w = at_cg(av, other(beta_vane), alpha_pos)
            out["alpha"] = np.where(slow, av, np.arctan2(w, u))
    if beta_vane is not None:
        bv = np.asarray(beta_vane, dtype=np.float64)
        if beta_pos is None:
            out["beta"] = bv.copy()
        else:
            u, v, w = at_cg(other(alpha_vane), bv, beta_pos)
            with np.errstate(invalid="ignore", divide="ignore"):
                b = np.arcsin(np.clip(v / np.sqrt(u * u + v * v + w * w), -1.0, 1.0))
            out["beta"] = np.where(slow, bv, b)
    return out


# outputs that depend on the static temperature, by the airspeed the route starts from
_T_DEPENDENT = {
    "vtas": ("qc", "mach", "vcas", "veas", "qbar", "rho"),  # rho = ps / (R T)
    "other": ("vtas", "rho"),  # CAS, EAS, Mach give qbar and Mach without T
}


def assumption_checks(derivations: list[Derivation]) -> list[CheckResult]:
    """``warn`` results for air data derived from an airspeed on assumptions: the ISA
    temperature (no sat or tt mapped) and calm air (no wind)."""
    out: list[CheckResult] = []
    for d in derivations:
        if d.kind not in ("airspeed", "ground_velocity"):
            continue
        base = "vtas" if d.kind == "ground_velocity" or "vtas" in d.inputs else "other"
        hit = [o for o in d.outputs if o in _T_DEPENDENT[base]]
        if ISA_TEMPERATURE in d.assumptions and hit:
            per = "3.5 % (qbar)" if base == "vtas" else "1.7 % (vtas)"
            out.append(
                CheckResult(
                    "air_data_temperature",
                    "warn",
                    {"route": d.kind, "inputs": list(d.inputs), "channels": hit},
                    f"{', '.join(hit)} use the ISA temperature at h (no sat or tt mapped): "
                    f"about {per} off per 10 K from standard; map sat or tt in the profile",
                    channel=hit[0],
                    group=d.host,
                )
            )
        if CALM_AIR in d.assumptions:
            out.append(
                CheckResult(
                    "air_data_wind",
                    "warn",
                    {"route": d.kind, "inputs": list(d.inputs)},
                    "vtas is the ground speed (calm air declared in the sidecar): any wind "
                    "goes into the air data; map wind_n, wind_e where a wind estimate exists",
                    channel="vtas",
                    group=d.host,
                )
            )
    return out
