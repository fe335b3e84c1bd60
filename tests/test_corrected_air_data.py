"""The air data and flow angles the derivatives job feeds its models, against known truth.

* Ingest's air data against a hand computation from the textbook formulas (ISA troposphere,
  St Venant for CAS and Mach; Anderson, Introduction to Flight, ch. 3 and 4) and the
  published ISA values at 10,000 ft (3048 m: 69,682 Pa, 0.9046 kg/m^3).
* Flow angles at the CG from vanes measured by the simulator's own sensor model
  (``ftdb.sim.sensors.SensorModel``: a wing-tip vane, 6 % scale factor, biases) with the
  corrections removed first and the vanes then moved to the CG
  (``corrected_air_data``), noise-free and with the demo's noise; the old order (ingest's
  move with the raw airspeed, then the vane corrections) fails the same tolerances. The
  airspeed of a probe on the same boom moved to the CG.
* A qbar derived at ingest from the raw vtas gets the airspeed correction too.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.jobs.derivatives_setup import (
    corrected_air_data,
    label_uses_vtas,
    qbar_with_corrected_airspeed,
)
from ftdb import atmosphere
from ftdb.derivations import plan_derivations
from ftdb.runs import apply_sensor_corrections
from ftdb.sim.sensors import ChannelError, RateGroup, SensorModel
from ingest.compatibility.config import SensorGeometry
from ingest.derived import air_data_channels, flow_angles_at_cg

DEG = math.pi / 180.0
R, G, L, P0, T0 = 287.05287, 9.80665, 0.0065, 101325.0, 288.15


def _isa(h: float) -> tuple[float, float]:
    """(T [K], p [Pa]) of the ISA troposphere at h [m], by hand."""
    t = T0 - L * h
    return t, P0 * (t / T0) ** (G / (R * L))


def _tas_from_cas(vcas: float, h: float) -> tuple[float, float, float]:
    """(Mach, TAS [m/s], qbar [Pa]) for CAS [m/s] at h [m] in ISA, by hand (subsonic)."""
    t, p = _isa(h)
    a0 = math.sqrt(1.4 * R * T0)
    qc = P0 * ((1.0 + 0.2 * (vcas / a0) ** 2) ** 3.5 - 1.0)
    mach = math.sqrt(5.0 * ((qc / p + 1.0) ** (2.0 / 7.0) - 1.0))
    return mach, mach * math.sqrt(1.4 * R * t), 0.7 * p * mach**2


def test_isa_and_cas_to_tas_match_the_hand_computation() -> None:
    t, p = _isa(3048.0)
    assert p == pytest.approx(69682.0, abs=1.0)  # published ISA, 10,000 ft
    assert p / (R * t) == pytest.approx(0.9046, abs=1e-4)
    for vcas, h in ((100.0, 3048.0), (160.0, 9144.0), (55.0, 1500.0)):
        mach, vtas, qbar = _tas_from_cas(vcas, h)
        ad = atmosphere.air_data_from_airspeed(h=np.array([h]), vcas=np.array([vcas]))
        assert ad["mach"][0] == pytest.approx(mach, rel=1e-9)
        assert ad["vtas"][0] == pytest.approx(vtas, rel=1e-9)
        assert ad["qbar"][0] == pytest.approx(qbar, rel=1e-9)
        # the pressures route (ps, qc) and with a total temperature from the true Mach
        _, ps = _isa(h)
        qc = atmosphere.qc_from_cas(np.array([vcas]))
        tt = atmosphere.total_temperature(np.array([_isa(h)[0]]), mach)
        for kw in ({}, {"tt": tt}):
            out = air_data_channels(np.array([ps]), qc=qc, **kw)
            assert out["vtas"][0] == pytest.approx(vtas, rel=1e-9)
            assert out["qbar"][0] == pytest.approx(qbar, rel=1e-9)
    # 100 m/s CAS at 10,000 ft is 115.8 m/s TAS, Mach 0.353 (compressible, 16 % over CAS)
    mach, vtas, _ = _tas_from_cas(100.0, 3048.0)
    assert (round(mach, 3), round(vtas, 1)) == (0.353, 115.8)


LIGHT_VANES = ((1.8, -4.6, -0.3), (1.8, -4.6, -0.2))  # the demo light aircraft's wing tip


def _roll(n: int = 1500, rate: float = 50.0) -> dict[str, np.ndarray]:
    """A rolling, pitching, yawing flight at about 60 m/s (body air velocity, rates)."""
    t = np.arange(n) / rate
    alpha = 0.06 + 0.03 * np.sin(1.3 * t)
    beta = 0.04 * np.sin(0.9 * t + 0.4)
    v = 60.0 + 2.0 * np.sin(0.2 * t)
    return {
        "t": t,
        "u_air": v * np.cos(alpha) * np.cos(beta),
        "v_air": v * np.sin(beta),
        "w_air": v * np.sin(alpha) * np.cos(beta),
        "p": 0.6 * np.sin(1.1 * t),
        "q": 0.15 * np.cos(1.3 * t),
        "r": 0.2 * np.sin(0.9 * t + 1.0),
        "alpha": alpha,
        "beta": beta,
        "vtas": v,
    }


ERRORS = {
    "alpha_vane": (0.5 * DEG, 1.06, 0.05 * DEG),
    "beta_vane": (-0.3 * DEG, 0.97, 0.05 * DEG),
    "vtas": (0.4, 1.01, 0.15),
    "p": (0.1 * DEG, 1.0, 0.05 * DEG),
    "q": (-0.08 * DEG, 1.0, 0.05 * DEG),
    "r": (0.05 * DEG, 1.0, 0.05 * DEG),
}  # the demo sensors' (ftdb.sim.sensors.demo_errors): bias, scale, noise
CORRECTIONS = {
    "alpha_bias": ERRORS["alpha_vane"][0], "alpha_scale": ERRORS["alpha_vane"][1],
    "beta_bias": ERRORS["beta_vane"][0], "beta_scale": ERRORS["beta_vane"][1],
    "vtas_bias": 0.4, "vtas_scale": 1.01,
    "p_bias": ERRORS["p"][0], "q_bias": ERRORS["q"][0], "r_bias": ERRORS["r"][0],
}  # fmt: skip


def _measured(truth: dict[str, np.ndarray], noise: bool) -> pd.DataFrame:
    """The sensors' record of ``truth`` by the simulator's sensor model, one 50 Hz group."""
    chans = ("alpha_vane", "beta_vane", "p", "q", "r", "vtas")
    errs = {c: ChannelError(b, s, n if noise else 0.0) for c, (b, s, n) in ERRORS.items()}
    model = SensorModel(errors=errs, alpha_vane_position=LIGHT_VANES[0],
                        beta_vane_position=LIGHT_VANES[1],
                        groups=(RateGroup("fast", 50.0, chans),))  # fmt: skip
    zeros = np.zeros_like(truth["t"])
    true = {**truth, **{k: zeros for k in ("pdot", "qdot", "rdot", "ax", "ay", "az")}}
    _, rec = model.measure(truth["t"], true, 50.0, np.random.default_rng(7))["fast"]
    return pd.DataFrame(rec, index=truth["t"])


def _old_order(frame: pd.DataFrame) -> dict[str, np.ndarray]:
    """Ingest's derived alpha, beta (raw vanes moved with the raw airspeed and rates), then
    the job's corrections, as before."""
    raw = {c: frame[c].to_numpy() for c in frame.columns}
    cg = flow_angles_at_cg(vtas=raw["vtas"], p=raw["p"], q=raw["q"], r=raw["r"],
                           alpha_vane=raw["alpha_vane"], beta_vane=raw["beta_vane"],
                           alpha_pos=LIGHT_VANES[0], beta_pos=LIGHT_VANES[1])  # fmt: skip
    return apply_sensor_corrections(cg, CORRECTIONS)


@pytest.mark.parametrize("noise", [False, True])
def test_flow_angles_at_the_cg_from_corrected_vanes(noise: bool) -> None:
    truth = _roll()
    frame = _measured(truth, noise)
    geom = SensorGeometry(alpha_vane=LIGHT_VANES[0], beta_vane=LIGHT_VANES[1])
    new = corrected_air_data(frame, CORRECTIONS, geom)
    old = _old_order(frame)
    p = truth["p"]
    for ch in ("alpha", "beta"):
        err_new, err_old = new[ch] - truth[ch], old[ch] - truth[ch]
        if not noise:
            assert np.max(np.abs(err_new)) < 1e-8  # exact inversion of the sensor model
            assert np.max(np.abs(err_old)) > (2e-3 if ch == "alpha" else 1e-4)
            continue
        # with noise: no error left in step with the roll rate (old alpha: 1 - 1 / (1.06 *
        # 1.016) of p y / V = -0.0053 rad per rad/s); mean within 4 SE of zero
        slope_new = np.polyfit(p, err_new, 1)[0]
        slope_old = np.polyfit(p, err_old, 1)[0]
        tol = 4 * 0.05 * DEG / (np.std(p) * np.sqrt(p.size))  # 4 SE of the slope
        assert abs(slope_new) < max(tol, 2e-4), (ch, slope_new)
        if ch == "alpha":
            assert slope_old < -0.004, slope_old
        assert abs(np.mean(err_new)) < 4 * 0.06 * DEG / np.sqrt(p.size)


def test_flow_angles_below_the_minimum_airspeed_pass_corrected() -> None:
    truth = _roll(n=50)
    frame = _measured(truth, False)
    frame["vtas"] = 3.0  # on the ground: no lever-arm correction
    geom = SensorGeometry(alpha_vane=LIGHT_VANES[0], beta_vane=LIGHT_VANES[1])
    out = corrected_air_data(frame, CORRECTIONS, geom)
    b, s = ERRORS["alpha_vane"][:2]
    assert np.allclose(out["alpha"], (frame["alpha_vane"].to_numpy() - b) / s, atol=1e-15)
    assert np.all(np.isfinite(out["beta"]))


def test_qbar_derived_from_vtas_gets_the_airspeed_correction() -> None:
    h = np.full(200, 1500.0)
    v_true = np.linspace(50.0, 70.0, 200)
    v_raw = 1.01 * v_true + 0.4
    true = atmosphere.air_data_from_airspeed(h=h, vtas=v_true)
    raw = atmosphere.air_data_from_airspeed(h=h, vtas=v_raw)  # ingest: the airspeed route
    assert np.max(np.abs(raw["qbar"] / true["qbar"] - 1)) > 0.02  # twice the 1 % error
    fixed = qbar_with_corrected_airspeed(raw["qbar"], v_raw, {"vtas_bias": 0.4, "vtas_scale": 1.01})
    assert np.allclose(fixed, true["qbar"], rtol=1e-12)
    # which derived qbar is 0.5 rho vtas^2: the labels ingest stores with the channel
    cases = {
        ("vtas", "h"): True,
        ("vn", "ve", "vd", "h", "wind_n", "wind_e"): True,
        ("vcas", "h", "tt"): False,  # the vtas correction may be the temperature's
        ("ps", "qc", "tt"): False,  # qbar from the pressures, vtas a sensor of its own
        ("vtas", "ps", "qc"): False,
    }
    for have, expected in cases.items():
        label = next(d.label for d in plan_derivations(have) if "qbar" in d.outputs)
        assert label_uses_vtas(label) is expected, label


def test_airspeed_corrections_from_single_checks_warn() -> None:
    from analysis.jobs.derivatives_setup import correction_warnings

    single = {"checks": [3, 2], "joint_checks": []}
    lateral = ("beta", "p", "r", "phi", "ay", "vtas", "qbar", "da", "dr")
    (none,) = correction_warnings({"alpha_bias": 0.01, "compat_source": single}, lateral)
    assert none.startswith("vtas not corrected") and "--joint" in none
    (pooled,) = correction_warnings({"vtas_bias": 1.6, "compat_source": single}, lateral)
    assert pooled.startswith("vtas corrected from single-maneuver checks")
    joint = {"checks": [], "joint_checks": [7, 8]}
    assert correction_warnings({"vtas_bias": 0.5, "vtas_scale": 1.01, "compat_source": joint},
                               lateral) == []  # fmt: skip
    assert correction_warnings({}, lateral) == []  # nothing applied (--no-compat)
    assert correction_warnings({"vtas_bias": 1.6, "compat_source": single}, ("alpha",)) == []


def test_airspeed_from_a_probe_off_the_cg_is_moved_to_the_cg() -> None:
    truth = _roll()
    frame = _measured(truth, False)
    p, q, r = truth["p"], truth["q"], truth["r"]
    x, y, z = LIGHT_VANES[0]  # a pitot on the wing-tip boom: reads |V + omega x r_p|
    lever = (q * z - r * y, r * x - p * z, p * y - q * x)
    speed = np.sqrt(sum((a + b) ** 2 for a, b in zip(
        (truth["u_air"], truth["v_air"], truth["w_air"]), lever, strict=True)))  # fmt: skip
    frame["vtas"] = 1.01 * speed + 0.4
    geom = SensorGeometry(alpha_vane=LIGHT_VANES[0], beta_vane=LIGHT_VANES[1], pitot=(x, y, z))
    out = corrected_air_data(frame, CORRECTIONS, geom)
    probe_err = (frame["vtas"].to_numpy() - 0.4) / 1.01 - truth["vtas"]
    assert np.max(np.abs(probe_err)) > 0.5  # r y up to 0.9 m/s on the wing tip
    # the probe model inverted with the CG flow direction (two refinements: 1.2e-6 m/s)
    assert np.max(np.abs(out["vtas"] - truth["vtas"])) < 1e-5
    assert np.max(np.abs(out["alpha"] - truth["alpha"])) < 1e-8
    no_pitot = corrected_air_data(frame, CORRECTIONS, SensorGeometry(alpha_vane=LIGHT_VANES[0]))
    assert "vtas" not in no_pitot and set(no_pitot) == {"alpha", "beta"}
