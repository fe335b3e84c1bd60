"""Joint flight-path reconstruction in turbulence: bias and honesty of the filter-error fit.

Truth: flights through ``ftdb.sim`` with Dryden turbulence and the demo sensors (injected
biases and scale factors, white noise, 10-Hz GNSS velocities interpolated as ingest reads
them). Attitude biases are estimated (the demo sensors inject them; with them left out the
accelerometer biases cannot absorb a bank or heading bias in turns, and the windup turn is
off by 20-50 standard errors in calm air too), so every shared parameter's truth is the
injected error.

* Demo sorties (full run): the demo plans' turbulent sorties FTL-002 (sigma 0.8 m/s) and
  FTJ-002 (1.0 m/s), all maneuvers of each, joint fit with ``method=filter_error``; figure:
  the largest |z| = |estimate - truth| / SE over the shared parameters (target <= 2), with
  every z listed.
* Monte Carlo: flights of three 30-s jet maneuvers (elevator multistep, aileron and rudder
  doublets with a throttle pulse, a combined one; 190 m/s at 6000 m, 5-m/s wind) at Dryden
  intensities 0.5, 1.0 and 1.5 m/s; per parameter scatter / mean SE over the seeds (target
  0.7-1.5) and |mean z| (bias in SE, target <= 2 / sqrt(seeds) * 3, i.e. a 3-sigma test of the
  seed mean).
* Control, gusts on the air data only: kinematically exact flights (``synthetic.
  kinematic_flight``, four 30-s maneuvers at 60 m/s, the demo errors of
  ``benchmarks/compat_joint.py``) whose air-data sensors see a Dryden body-axis gust field
  (``ftdb.sim.turbulence.dryden_gusts``, 1.0 m/s, L = 533 m) that does not move the aircraft.
  Its figures beside the 6-DOF ones separate the gust model (spectrum, axes) from the gust's
  effect on the motion (the inertial flow angle holds the gust the aircraft rides).
* Per-sample filter: the control and the jet at 1.0 m/s with ``filter_block_s`` 0.02 (one
  50-Hz sample a block) beside the default blocks, whose measurement update leaves out the
  gust's change within a block (innovation lag-1 autocorrelation of the flow angles about
  0.4 at the default, white at one sample).

Run: ``python benchmarks/compat_turbulent.py [--quick]`` (--quick: 2 seeds at 1.0 m/s, no
sorties or control, results/compat_turbulent_quick.json; full: 20 seeds,
results/compat_turbulent.json).
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import figure, run_group  # noqa: E402
from ingest.compatibility import CompatibilityConfig, SensorGeometry  # noqa: E402
from ingest.compatibility.joint import JointManeuver, fit_joint  # noqa: E402
from ingest.compatibility.sharing import ManeuverKey  # noqa: E402

WIND = (-5.0, 4.0, 0.0)
INTENSITIES = (0.5, 1.0, 1.5)
BLOCK_S = CompatibilityConfig().filter_block_s  # the default filter block [s]
# sensor parameter -> (sensor channel, attribute) of ftdb.sim.sensors.ChannelError
SOURCE = {
    **{f"{c}_bias": (c, "bias") for c in ("ax", "ay", "az", "p", "q", "r", "vtas", "phi",
                                         "theta", "psi")},
    "alpha_bias": ("alpha_vane", "bias"), "alpha_scale": ("alpha_vane", "scale"),
    "beta_bias": ("beta_vane", "bias"), "beta_scale": ("beta_vane", "scale"),
    "vtas_scale": ("vtas", "scale"),
}  # fmt: skip
CHANNELS = ("ax", "ay", "az", "p", "q", "r", "alpha_vane", "beta_vane", "vtas", "phi",
            "theta", "psi", "h")  # fmt: skip


def _truth(errors, name: str) -> float:
    """Injected value of a sensor parameter; ``errors`` maps channel -> {bias, scale}."""
    channel, attr = SOURCE[name]
    e = errors.get(channel)
    if e is None:
        return 1.0 if attr == "scale" else 0.0
    return float(e[attr] if isinstance(e, dict) else getattr(e, attr))


def _read(tf, fast, tg, gps, t0: float, t1: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One window's channels as ingest reads them (GNSS interpolated onto the fast rate)."""
    sel = (tf >= t0 - 1e-9) & (tf <= t1 + 1e-9)
    t = tf[sel]
    ch = {c: fast[c][sel] for c in CHANNELS}
    for c in ("vn", "ve", "vd"):
        ch[c] = np.interp(t, tg, gps[c], left=np.nan, right=np.nan)
    return t, ch


def jet_flight(seed: int, sigma: float):
    """Three 30-s jet maneuvers in Dryden turbulence of ``sigma`` [m/s]: (maneuvers, sensor
    errors, geometry)."""
    from ftdb import sim

    ac = sim.get_aircraft("ftdb-jet")
    tp = sim.trim(ac, altitude=6000.0, vtas=190.0)
    inp = sim.inputs
    sets = (
        {"de": lambda t: inp.multistep(t, t0=2.0, dt=0.4, amplitude=0.02)},
        {"da": lambda t: inp.doublet(t, t0=3.0, dt=1.0, amplitude=0.05),
         "dr": lambda t: inp.doublet(t, t0=12.0, dt=1.5, amplitude=0.04),
         "throttle": lambda t: inp.pulse(t, t0=18.0, width=8.0, amplitude=0.3)},
        {"de": lambda t: inp.doublet(t, t0=2.0, dt=1.0, amplitude=0.02),
         "da": lambda t: inp.doublet(t, t0=9.0, dt=1.0, amplitude=0.05),
         "dr": lambda t: inp.doublet(t, t0=14.0, dt=1.5, amplitude=0.04),
         "throttle": lambda t: inp.pulse(t, t0=18.0, width=8.0, amplitude=-0.3)},
    )  # fmt: skip
    sensors = sim.demo_sensors("ftdb-jet")
    out = []
    for i, inputs in enumerate(sets):
        res = sim.simulate(ac, tp, duration=30.0, inputs=inputs, sensors=sensors,
                           seed=100 * seed + i, wind=WIND, turbulence=sigma, rate=50.0,
                           dt=0.01)  # fmt: skip
        tf, fast = res.measured["fast"]
        tg, gps = res.measured["gps"]
        t, ch = _read(tf, fast, tg, gps, float(tf[0]), float(tf[-1]))
        out.append(JointManeuver(t, ch, ManeuverKey(i + 1, 1, 1), turbulent=True))
    geometry = SensorGeometry(alpha_vane=sensors.alpha_vane_position,
                              beta_vane=sensors.beta_vane_position,
                              accelerometer=sensors.accel_position)  # fmt: skip
    return out, sensors.errors, geometry


def demo_sortie(plan_name: str, seed: int = 0):
    """All maneuvers of a demo sortie: (maneuvers, injected errors, config)."""
    from ftdb.sim import fly_sortie, get_aircraft
    from ftdb.sim.demo import plans
    from ftdb.sim.sensors import demo_sensors
    from ingest.compatibility.step import config_from_profile
    from ingest.profiles import builtin_profiles, load_profile

    name, plan, sigma = next(p for p in plans() if p[1].name == plan_name)
    res = fly_sortie(get_aircraft(name), plan, seed=seed, turbulence=sigma,
                     sensors=demo_sensors(name))  # fmt: skip
    tf, fast = res.measured["fast"]
    tg, gps = res.measured["gps"]
    items = []
    for i, m in enumerate(res.maneuvers):
        t, ch = _read(tf, fast, tg, gps, m.t_start, m.t_end)
        key = ManeuverKey(i + 1, 1, 1, label=f"{m.maneuver_type} {i + 1}")
        items.append(JointManeuver(t, ch, key, turbulent=True))
    config = config_from_profile(load_profile(builtin_profiles()[name]))
    return items, res.truth["sensors"]["errors"], config


def _z(fit, errors) -> dict[str, float]:
    return {p.name: (p.value - _truth(errors, p.name)) / p.std_error
            for p in fit.shared if p.free and p.name in SOURCE}  # fmt: skip


def sortie_figures() -> list[dict]:
    """The demo's turbulent sorties, joint filter error: largest |z|."""
    figs = []
    for plan_name in ("FTL-002", "FTJ-002"):
        items, errors, config = demo_sortie(plan_name)
        config = dataclasses.replace(config, method="filter_error", attitude_biases=True)
        z = _z(fit_joint(items, config=config), errors)
        worst = max(z, key=lambda k: abs(z[k]))
        zs = {k: round(v, 2) for k, v in z.items()}
        figs.append(figure(f"{plan_name}: max |estimate - truth| / SE", abs(z[worst]), "1",
                           None, "<= 2", abs(z[worst]) <= 2.0, parameter=worst, z=zs))  # fmt: skip
    return figs


def air_data_gust_flight(seed: int, sigma: float = 1.0, speed: float = 60.0):
    """Control: four kinematically exact maneuvers whose air data see a Dryden gust that does
    not move the aircraft: (maneuvers, errors by parameter name)."""
    from benchmarks.compat_joint import NOISE, SETS
    from ftdb.sim.turbulence import Turbulence, dryden_gusts
    from ingest.compatibility.kinematics import probe_speed, vane_angles
    from ingest.compatibility.synthetic import DEFAULT_NOISE, kinematic_flight

    errors = SETS["demo"]
    noise = {**DEFAULT_NOISE, **NOISE}
    geo = SensorGeometry()
    out = []
    for i in range(4):
        f = kinematic_flight(duration=30.0, errors=errors, noise=dict.fromkeys(noise, 0.0),
                             amplitude=0.6 + 0.2 * (i % 3), wind=(3.0, -2.0, 0.0),
                             heading=0.4 * i, speed=speed)  # fmt: skip
        rng = np.random.default_rng(1000 * seed + i)
        n, tr = len(f.t), f.true
        gust = dryden_gusts(Turbulence(sigma, sigma, sigma), vtas=speed,
                            dt=float(f.t[1] - f.t[0]), n=n, rng=rng)  # fmt: skip
        al, be, vt = tr["alpha"], tr["beta"], tr["vtas"]
        ua = vt * np.cos(al) * np.cos(be) - gust[:, 0]
        va = vt * np.sin(be) - gust[:, 1]
        wa = vt * np.sin(al) * np.cos(be) - gust[:, 2]
        rates = (tr["p"], tr["q"], tr["r"])
        m = dict(f.measured)
        alpha_v = vane_angles(ua, va, wa, *rates, geo.alpha_vane)[0]
        beta_v = vane_angles(ua, va, wa, *rates, geo.beta_vane)[1]
        m["alpha_vane"] = errors["alpha_scale"] * alpha_v + errors["alpha_bias"]
        m["beta_vane"] = errors["beta_scale"] * beta_v + errors["beta_bias"]
        v_probe = probe_speed(ua, va, wa, *rates, geo.pitot)
        m["vtas"] = errors["vtas_scale"] * v_probe + errors["vtas_bias"]
        for k in m:
            m[k] = m[k] + noise.get(k.removesuffix("_vane"), 0.0) * rng.standard_normal(n)
        out.append(JointManeuver(f.t, m, ManeuverKey(i + 1, 1, 1), turbulent=True))
    return out, errors


def _runs(seeds: int, flight) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """Errors and standard errors per shared parameter of ``flight(seed)`` = (maneuvers,
    truth(name), config) over the seeds."""
    err: dict[str, list[float]] = {}
    ses: dict[str, list[float]] = {}
    for seed in range(seeds):
        items, truth, config = flight(seed)
        for p in fit_joint(items, config=config).shared:
            if p.free and p.name in SOURCE:
                err.setdefault(p.name, []).append(p.value - truth(p.name))
                ses.setdefault(p.name, []).append(p.std_error)
    return err, ses


def _jet(sigma: float, block_s: float = BLOCK_S):
    def flight(seed: int):
        items, errors, geometry = jet_flight(seed, sigma)
        config = CompatibilityConfig(geometry=geometry, method="filter_error",
                                     attitude_biases=True, filter_block_s=block_s)  # fmt: skip
        return items, lambda n: _truth(errors, n), config

    return flight


def _control(block_s: float = BLOCK_S):
    from benchmarks.compat_joint import _truth as truth

    def flight(seed: int):
        items, errors = air_data_gust_flight(seed)
        config = CompatibilityConfig(method="filter_error", attitude_biases=True,
                                     filter_block_s=block_s)  # fmt: skip
        return items, lambda n: truth(n, errors), config

    return flight


def monte_carlo(seeds: int, intensities=INTENSITIES, control: bool = False) -> list[dict]:
    """Scatter / mean SE, mean z and coverage per shared parameter over seeds: the 6-DOF jet
    per intensity, and (``control``) the air-data-only gust flights."""
    figs = []
    cases = [(f"sigma {s} m/s", _jet(s)) for s in intensities]
    if control:
        cases += [
            ("air-data gust 1.0 m/s", _control()),
            ("air-data gust 1.0 m/s, per-sample filter", _control(0.02)),
            ("sigma 1.0 m/s, per-sample filter", _jet(1.0, 0.02)),
        ]
    for label, flight in cases:
        err, ses = _runs(seeds, flight)
        for name, e in err.items():
            se = statistics.mean(ses[name])
            zs = [a / b for a, b in zip(e, ses[name], strict=True)]
            mean_z = statistics.mean(zs)
            figs.append(figure(f"{label}, {name}: mean z", mean_z, "1", None,
                               f"|.| <= {3 / math.sqrt(len(e)):.2f}",
                               abs(mean_z) <= 3 / math.sqrt(len(e)), seeds=len(e)))  # fmt: skip
            cover = float(np.mean(np.abs(zs) < 2.0))
            figs.append(figure(f"{label}, {name}: within 2 SE", cover, "fraction",
                               0.95, ">= 0.9", cover >= 0.9, seeds=len(e)))  # fmt: skip
            if len(e) >= 2:
                ratio = statistics.stdev(e) / se
                figs.append(figure(f"{label}, {name}: scatter / SE", ratio, "1",
                                   1.0, "0.7-1.5", 0.7 <= ratio <= 1.5, seeds=len(e)))  # fmt: skip
    return figs


def figures(quick: bool) -> list[dict]:
    if quick:
        return monte_carlo(2, intensities=(1.0,))
    return [*sortie_figures(), *monte_carlo(20, control=True)]


if __name__ == "__main__":
    run_group("compat_turbulent", figures, __doc__)
