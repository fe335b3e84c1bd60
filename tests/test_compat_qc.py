"""Impact-pressure calibration in the compatibility check, against the 6-DOF simulation.

The simulation (ftdb.sim) flies the demo jet; its sensors inject a qc scale factor and bias
(the demo's 1.005 and -8 Pa unless said otherwise). The check models qc from the
reconstructed airspeed, ps and the static temperature (compressible) and must recover the
injected errors; the derivatives job's qbar from the corrected qc must match the
simulator's true qbar.
"""

from __future__ import annotations

import numpy as np
import pytest

from analysis.jobs.derivatives_setup import label_uses_qc, qbar_with_corrected_qc
from ingest.compatibility import CompatibilityConfig, SensorGeometry, reconstruct
from ingest.compatibility.kinematics import impact, impact_slope

sim = pytest.importorskip("ftdb.sim")

WIND = (5.0, -3.0, 0.0)
NAMES = ("ax", "ay", "az", "p", "q", "r", "alpha_vane", "beta_vane", "vtas", "phi", "theta",
         "psi", "h", "ps", "qc")  # fmt: skip


def _flight(noise: bool, excite: bool = True, exact_air: bool = False, seed: int = 3):
    """30 s of the jet at 6000 m, 190 m/s: channels, geometry, sensors, true signals.
    ``exact_air``: ps and tt without errors (the qc errors are then the only air-data ones
    the qc model sees)."""
    ac = sim.get_aircraft("ftdb-jet")
    tp = sim.trim(ac, altitude=6000.0, vtas=190.0)
    inp = sim.inputs
    inputs = {}
    if excite:
        inputs = {
            "de": lambda t: (
                inp.multistep(t, t0=2.0, dt=0.5, amplitude=0.02)
                + inp.doublet(t, t0=20.0, dt=1.0, amplitude=0.015)
            ),
            "da": lambda t: inp.doublet(t, t0=8.0, dt=1.0, amplitude=0.05),
            "dr": lambda t: inp.doublet(t, t0=14.0, dt=1.0, amplitude=0.05),
            "throttle": lambda t: inp.pulse(t, t0=5.0, width=15.0, amplitude=0.3),
        }
    base = sim.demo_sensors("ftdb-jet")
    errors = dict(base.errors)
    if exact_air:
        errors["ps"] = sim.ChannelError(noise=errors["ps"].noise)
        errors["tt"] = sim.ChannelError(noise=errors["tt"].noise)
    if not noise:
        errors = {k: sim.ChannelError(bias=e.bias, scale=e.scale) for k, e in errors.items()}
    sensors = sim.SensorModel(
        errors=errors,
        alpha_vane_position=base.alpha_vane_position,
        beta_vane_position=base.beta_vane_position,
        accel_position=base.accel_position,
    )
    res = sim.simulate(ac, tp, duration=30.0, inputs=inputs, sensors=sensors, seed=seed,
                       wind=WIND)  # fmt: skip
    tf, fast = res.measured["fast"]
    channels = {k: fast[k] for k in NAMES}
    tg, gps = res.measured["gps"]
    idx = np.searchsorted(tf, tg)
    for k in ("vn", "ve", "vd"):
        a = np.full(len(tf), np.nan)
        a[idx] = gps[k]
        channels[k] = a
    t_tt, temp = res.measured["temperature"]
    channels["tt"] = np.interp(tf, t_tt, temp["tt"])
    geometry = SensorGeometry(
        alpha_vane=sensors.alpha_vane_position,
        beta_vane=sensors.beta_vane_position,
        accelerometer=sensors.accel_position,
    )
    true = {k: np.interp(tf, res.t, v) for k, v in res.true.items() if k in ("qbar", "sat")}
    return tf, channels, geometry, sensors, true


def test_impact_slope_is_the_derivative_of_impact():
    v = np.array([60.0, 190.0, 300.0, 400.0])  # sub- and supersonic at 250 K
    ps, sat = np.full(4, 47000.0), np.full(4, 250.0)
    fd = (impact(v + 1e-3, ps, sat) - impact(v - 1e-3, ps, sat)) / 2e-3
    assert np.allclose(impact_slope(v, ps, sat), fd, rtol=1e-6)


KNOWN_WIND = {"wind_n": WIND[0], "wind_e": WIND[1], "wind_d": WIND[2]}


@pytest.mark.parametrize("noise", [False, True])
def test_check_recovers_the_injected_qc_errors(noise):
    """With the wind known (a single 30-s maneuver cannot tell it from the airspeed errors to
    better than 0.1 m/s: that is the joint fit's job) and exact ps and tt. On one maneuver
    bias and scale correlate -0.9997 (qc varies 3 %): each within 3 standard errors (seeds
    3-6: |z| 0.3-2.8), the calibration at the mean qc within 0.05 % of the truth."""
    t, ch, geo, sensors, _ = _flight(noise, exact_air=True)
    config = CompatibilityConfig(geometry=geo, estimate_wind=False, values=KNOWN_WIND)
    res = reconstruct(t, ch, config=config)
    assert res.converged
    err = sensors.error("qc")
    for name, truth in (("qc_scale", err.scale), ("qc_bias", err.bias)):
        p = res.parameter(name)
        assert p.free and p.channel == "qc" and p.unit == ("Pa" if name == "qc_bias" else "1")
        if noise:  # noise-free, the standard errors are the model's own floor (below)
            assert abs(p.value - truth) < 3.0 * p.std_error, (name, p.value, truth, p.std_error)
    qc_m = float(np.nanmean(ch["qc"]))  # the calibration where the maneuver flew
    true_at = qc_m
    est_at = (qc_m - err.bias) / err.scale * res.value("qc_scale") + res.value("qc_bias")
    assert abs(est_at / true_at - 1.0) < 5e-4, est_at / true_at - 1.0
    if not noise:
        assert abs(res.value("qc_scale") - err.scale) < 3e-4
        assert abs(res.value("qc_bias") - err.bias) < 10.0
    judged = {c.name: c.verdict for c in res.checks}
    assert judged["qc_scale"] == "pass" and judged["qc_bias"] == "pass"
    assert "qc" in {f.name for f in res.fits}
    assert np.allclose(res.corrected["qc"], (ch["qc"] - res.value("qc_bias"))
                       / res.value("qc_scale"))  # fmt: skip


def test_steady_flight_holds_the_qc_scale():
    """Trimmed flight: qc varies at its noise level, so its scale factor is held at 1 with
    the reason, not fitted to noise."""
    t, ch, geo, _, _ = _flight(True, excite=False)
    res = reconstruct(t, ch, config=CompatibilityConfig(geometry=geo))
    p = res.parameter("qc_scale")
    assert not p.free and p.value == 1.0
    assert "not identifiable" in (p.reason or "")


def test_without_ps_or_when_off_qc_is_not_fitted():
    t, ch, geo, _, _ = _flight(False)
    for chans, cfg in (
        ({k: v for k, v in ch.items() if k != "ps"}, CompatibilityConfig(geometry=geo)),
        (ch, CompatibilityConfig(geometry=geo, qc_calibration=False)),
    ):
        res = reconstruct(t, chans, config=cfg)
        assert "qc_scale" not in {p.name for p in res.parameters}
        assert "qc" not in {f.name for f in res.fits}


def test_qbar_from_the_corrected_qc_matches_the_simulator():
    """The demo sensors (ps bias 15 Pa, tt bias 0.4 K included), no noise: qbar from the raw
    qc is 0.4 % high; from the qc the check calibrated, within 0.05 % of the true qbar."""
    t, ch, geo, _, true = _flight(False)
    res = reconstruct(t, ch, config=CompatibilityConfig(geometry=geo))
    corr = {n: res.value(n) for n in ("qc_bias", "qc_scale")}
    raw = qbar_with_corrected_qc(ch["ps"], ch["qc"], {})
    fixed = qbar_with_corrected_qc(ch["ps"], ch["qc"], corr)
    before = float(np.median(raw / true["qbar"] - 1.0))
    after = float(np.median(fixed / true["qbar"] - 1.0))
    assert 0.003 < before < 0.006, before
    assert abs(after) < 5e-4, after


def test_qbar_route_label():
    assert label_uses_qc("ps, qc, tt") and label_uses_qc("ps, qc; ISA temperature at h")
    assert not label_uses_qc("vtas, h; ISA temperature at h") and not label_uses_qc("ps, pt")


def test_qc_is_left_out_when_the_airspeed_errors_are_held():
    """qc is calibrated against the reconstructed airspeed: with vtas_scale (vtas_bias) held
    by the identifiability rule, qc_scale (qc_bias) rests on the held value."""
    from ingest.compatibility.pitot import held_with_airspeed

    default = ("vtas_bias", "vtas_scale", "qc_bias", "qc_scale")
    outputs = {"vtas": np.ones(3), "qc": np.ones(3)}
    held = held_with_airspeed(("vtas_bias", "qc_bias", "qc_scale"), default, outputs)
    assert set(held) == {"qc_scale"} and "vtas_scale is held" in held["qc_scale"]
    assert held_with_airspeed(default, default, outputs) == {}
    # vtas_scale fixed by the request (not in the default set): qc is calibrated against it
    assert held_with_airspeed(("vtas_bias", "qc_bias", "qc_scale"), default[:1] + default[2:],
                              outputs) == {}  # fmt: skip
