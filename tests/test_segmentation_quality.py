"""Quality flags of segmentation on purpose-made maneuvers flown in the 6-DOF simulation.

Each case is a short ``ftdb.sim.simulate`` record (demo sensor errors, seeded noise) holding one
maneuver; a good case must raise no flag, each bad case the flag made for it (docs/domain.md §10;
Klein & Morelli 2006, ch. 9 on input design and data quality).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftdb.sim import demo_sensors, get_aircraft, inputs, simulate, trim
from ftdb.sim.linear import modes
from ingest.segmentation.segment import segment

DEG = math.pi / 180.0
AC = get_aircraft("ftdb-light")
TP = trim(AC, altitude=1500.0, vtas=60.0)
OMEGA_SP = modes(AC, TP).short_period.omega_n
DT_3211 = 1.6 / OMEGA_SP
LIMITS = {k: (a.lower, a.upper) for k, a in AC.actuators.items()}


def _fly(duration: float, ins: dict, *, seed: int = 3, turbulence=None):
    res = simulate(AC, TP, duration=duration, inputs=ins, dt=0.02, rate=50.0,
                   sensors=demo_sensors(AC.name), seed=seed, turbulence=turbulence)  # fmt: skip
    t, ch = res.measured["fast"]
    return t, {k: np.asarray(v, float).copy() for k, v in ch.items()}


def _one(t, ch, **kw):
    seg = segment(t, ch, limits=LIMITS, **kw)
    assert len(seg.maneuvers) == 1, [(m.type, m.t_start, m.t_end) for m in seg.maneuvers]
    return seg.maneuvers[0]


def _3211(amp: float, t0: float = 6.0):
    return {"de": lambda t: inputs.multistep(t, t0=t0, dt=DT_3211, amplitude=amp)}


@pytest.fixture(scope="module")
def good():
    return _fly(20.0, _3211(1.0 * DEG))


def test_good_short_period_raises_no_flag(good) -> None:
    t, ch = good
    m = _one(t, ch)
    assert m.type == "short_period" and m.input_type == "3211" and m.axis == "pitch"
    assert m.quality_flags == () and m.quality == 1.0
    assert abs(m.t_input_start - 6.0) < 0.15
    # flight condition at trim (docs/domain.md §3) against the trim point; sensor biases of the
    # demo model are 6 m on h, 0.4 m/s + 1 % on TAS
    assert m.condition["altitude"] == pytest.approx(TP.altitude, abs=10.0)
    assert m.condition["vtas"] == pytest.approx(TP.vtas, rel=0.02)
    assert m.condition["mach"] == pytest.approx(TP.mach, abs=0.002)
    assert m.condition["load_factor"] == pytest.approx(1.0, abs=0.02)


def test_no_trim_before_the_input(good) -> None:
    t, ch = _fly(14.0, _3211(1.0 * DEG, t0=0.3))
    m = _one(t, ch)
    assert "trim_not_steady" in m.quality_flags and m.quality < 1.0


def test_tiny_input_with_a_noisy_gyro() -> None:
    t, ch = _fly(20.0, _3211(0.25 * DEG))
    rng = np.random.default_rng(5)
    ch["q"] = ch["q"] + rng.normal(0.0, 0.3 * DEG, len(t))
    m = _one(t, ch)
    assert "amplitude_too_small" in m.quality_flags
    assert "amplitude_too_small" not in _one(*good_case()).quality_flags


def good_case():
    return _fly(20.0, _3211(1.0 * DEG))


def test_saturated_elevator() -> None:
    amp = 30.0 * DEG  # beyond the -28/+23 deg elevator stops
    t, ch = _fly(16.0, {"de": lambda t: inputs.doublet(t, t0=6.0, dt=1.0, amplitude=amp)})
    m = _one(t, ch)
    assert "saturation" in m.quality_flags


def test_dropouts(good) -> None:
    t, ch = good
    ch = {k: v.copy() for k, v in ch.items()}
    sel = (t > 8.0) & (t < 8.4)
    ch["q"][sel] = np.nan
    ch["de"][sel] = np.nan
    m = _one(t, ch)
    assert "dropouts" in m.quality_flags


def test_spectrum_misses_the_short_period() -> None:
    dt = 8.0 / OMEGA_SP  # a doublet far too slow for the mode (design: 2.3 / omega)
    t, ch = _fly(30.0, {"de": lambda t: inputs.doublet(t, t0=6.0, dt=dt, amplitude=0.6 * DEG)})
    m = _one(t, ch)
    assert "spectrum_misses_mode" in m.quality_flags


def test_correlated_inputs() -> None:
    f = lambda t: inputs.multistep(t, t0=6.0, dt=DT_3211, amplitude=1.0 * DEG)  # noqa: E731
    t, ch = _fly(20.0, {"de": f, "da": lambda t: 2.0 * f(t)})
    m = _one(t, ch)
    assert "correlated_inputs" in m.quality_flags


def test_turbulence() -> None:
    t, ch = _fly(20.0, _3211(1.0 * DEG), turbulence=1.5)
    m = _one(t, ch)
    assert "turbulence" in m.quality_flags


def test_thrust_doublet_is_a_thrust_input() -> None:
    t, ch = _fly(30.0, {"throttle": lambda t: inputs.doublet(t, t0=6.0, dt=3.0, amplitude=0.15)})
    m = _one(t, ch)
    assert (m.type, m.input_type, m.axis) == ("thrust_input", "doublet", "thrust")
    assert abs(m.t_input_start - 6.0) < 0.3
