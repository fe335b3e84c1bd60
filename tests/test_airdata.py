"""Air data against published tables, and the derivation table that plans ingest's routes.

Tables: ICAO Standard Atmosphere (Doc 7488) at 5, 11, 15 and 20 km; NACA Report 1135
(isentropic p/p0 at M = 0.5 and 1, normal-shock pitot p02/p1 at M = 2 and 3). CAS 100 kt at
sea level against the incompressible q with the compressibility series 1 + M^2/4 + M^4/40.
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb import atmosphere as isa
from ftdb.derivations import derivation_hint, missing_channels_hint, plan_derivations
from ingest.derived import (
    Derivation,
    air_data_from_velocity,
    assumption_checks,
    compute,
    plan_for_groups,
)

KT = 0.514444  # m/s


@pytest.mark.parametrize(
    ("h", "t", "p", "rho"),
    [
        (5000.0, 255.65, 54019.9, 0.736116),
        (11000.0, 216.65, 22632.0, 0.363918),
        (15000.0, 216.65, 12044.6, 0.193674),
        (20000.0, 216.65, 5474.89, 0.0880349),
    ],
)
def test_isa_table(h: float, t: float, p: float, rho: float) -> None:
    assert isa.temperature(h) == pytest.approx(t, abs=0.01)
    assert isa.pressure(h) == pytest.approx(p, rel=2e-5)
    assert isa.density(h) == pytest.approx(rho, rel=2e-5)
    assert isa.pressure_altitude(isa.pressure(h)) == pytest.approx(h, abs=0.01)


@pytest.mark.parametrize(
    ("mach", "pt_over_ps"),
    [(0.5, 1.0 / 0.84302), (1.0, 1.0 / 0.52828), (2.0, 5.6404), (3.0, 12.061)],
)
def test_pitot_pressure_ratio_naca1135(mach: float, pt_over_ps: float) -> None:
    ps = 30000.0
    qc = isa.impact_pressure(mach, ps)
    assert (qc + ps) / ps == pytest.approx(pt_over_ps, rel=1e-4)
    assert isa.mach_from_pressures(qc, ps) == pytest.approx(mach, abs=1e-9)


def test_cas_qc_subsonic_and_supersonic() -> None:
    v = 100 * KT
    m = v / isa.A0
    q_series = 0.5 * isa.RHO0 * v**2 * (1 + m**2 / 4 + m**4 / 40)
    assert isa.qc_from_cas(v) == pytest.approx(q_series, abs=0.5)  # 1630.3 Pa
    # at CAS = a0 both formulas give p0 (1.2^3.5 - 1)
    assert isa.qc_from_cas(isa.A0) == pytest.approx(isa.P0 * 0.89293, rel=1e-5)
    assert isa.qc_from_cas(isa.A0 * (1 + 1e-9)) == pytest.approx(isa.P0 * 0.89293, rel=1e-5)
    cas = np.array([60.0, 200.0, 340.0, 341.0, 450.0, 700.0]) * 1.0
    assert np.allclose(isa.cas_from_qc(isa.qc_from_cas(cas)), cas, atol=1e-8)
    # supersonic CAS: M = 2 at sea level is the Rayleigh pitot formula
    assert isa.qc_from_cas(2 * isa.A0) == pytest.approx(isa.P0 * (5.6404 - 1), rel=1e-4)


def test_tas_eas_cas_at_5km() -> None:
    sigma = 0.736116 / 1.225  # ICAO density ratio at 5 km
    ad = isa.air_data_from_airspeed(h=np.array([5000.0]), vtas=np.array([150.0]))
    assert ad["veas"][0] == pytest.approx(150.0 * np.sqrt(sigma), abs=0.01)
    assert ad["mach"][0] == pytest.approx(150.0 / 320.529, abs=1e-5)
    assert ad["qbar"][0] == pytest.approx(0.5 * 0.736116 * 150.0**2, rel=1e-4)
    assert ad["rho"][0] == pytest.approx(0.736116, rel=2e-5)
    # every airspeed gives the same air data back
    for key in ("veas", "vcas", "mach"):
        back = isa.air_data_from_airspeed(h=np.array([5000.0]), **{key: ad[key]})
        assert back["vtas"][0] == pytest.approx(150.0, abs=1e-6), key
    # a measured temperature wins over ISA: sat, or tt with the recovery of a total probe
    hot = isa.air_data_from_airspeed(h=5000.0, vtas=150.0, sat=265.65)
    assert hot["mach"] == pytest.approx(150.0 / isa.speed_of_sound(265.65), abs=1e-9)
    tt = isa.total_temperature(265.65, hot["mach"])
    from_tt = isa.air_data_from_airspeed(h=5000.0, vtas=150.0, tt=tt)
    assert from_tt["sat"] == pytest.approx(265.65, abs=1e-6)
    assert isa.air_data_from_airspeed(h=5000.0, vcas=hot["vcas"], tt=tt)["vtas"] == (
        pytest.approx(150.0, abs=1e-6)
    )


def test_ground_velocity_minus_wind() -> None:
    wind = (np.full(3, 10.0), np.full(3, -5.0), np.zeros(3))  # air mass moving N and W
    air = np.array([[120.0, 0.0, 2.0], [0.0, 100.0, 0.0], [80.0, 60.0, -3.0]])
    ground = air + np.stack(wind, axis=1)
    out = air_data_from_velocity(*ground.T, wind=wind, h=np.full(3, 1000.0))
    assert np.allclose(out["vtas"], np.linalg.norm(air, axis=1), atol=1e-12)


def test_plan_from_tas_and_altitude_says_isa() -> None:
    have = {"vtas", "h", "theta", "phi", "p", "q", "r", "ax", "ay", "az", "de"}
    (only,) = plan_derivations(have)
    assert only.route == "airspeed"
    assert set(only.outputs) == {"ps", "qc", "mach", "vcas", "veas", "qbar", "rho"}
    assert only.label == "vtas, h; ISA temperature at h"
    with_sat = plan_derivations(have | {"sat", "tt"})[0]
    assert with_sat.label == "vtas, h, sat" and "sat" not in with_sat.outputs
    with_tt = plan_derivations(have | {"tt"})[0]
    assert with_tt.label == "vtas, h, tt" and "sat" in with_tt.outputs


def test_plan_chains_air_data_into_flow_angles_across_groups() -> None:
    have = {"ps": "slow", "qc": "slow", "alpha_vane": "fast", "p": "fast", "q": "fast"}
    have["r"] = "fast"
    air, flow = plan_for_groups(have)
    assert (air.kind, air.host) == ("pressures", "slow")
    assert (flow.kind, flow.host) == ("flow_angles", "fast")
    assert flow.inputs["vtas"] == ("aux", "vtas") and flow.outputs == ["alpha"]
    assert "sat" not in air.outputs and "ISA temperature at h" in air.label


def test_ground_velocity_needs_wind_or_calm_air() -> None:
    have = {"vn", "ve", "vd", "h"}
    assert plan_derivations(have) == []
    (gv,) = plan_derivations(have, calm_air=True)
    assert gv.route == "ground_velocity" and "vtas" in gv.outputs
    assert gv.assumptions == ("calm air (sidecar calm_air)", "ISA temperature at h")
    (windy,) = plan_derivations(have | {"wind_n", "wind_e"})
    assert windy.inputs == ("vn", "ve", "vd", "h", "wind_n", "wind_e")
    assert windy.assumptions == ("ISA temperature at h",)


def test_compute_runs_the_planned_route() -> None:
    d = Derivation("airspeed", "g", {"vcas": ("local", "vcas"), "h": ("local", "h")}, ["qbar"])
    cols = {"vcas": np.array([100 * KT]), "h": np.array([0.0])}
    out = compute(d, cols.__getitem__)
    assert out["qbar"][0] == pytest.approx(0.5 * 1.225 * (100 * KT) ** 2, rel=1e-7)  # rho0 1.225


def test_hints_name_the_profile_entries() -> None:
    q = derivation_hint("qbar")
    assert "ps and qc" in q and "vtas (or vcas, veas, mach) with h" in q and "calm_air" in q
    t = derivation_hint("theta")
    assert t.startswith("theta: not derived") and "pitch attitude" in t
    line = missing_channels_hint(["qbar", "theta", "qbar"])
    assert line.startswith("lacks channel(s) qbar, theta (qbar: in the profile map qbar")
    assert "\n" not in line
    assert missing_channels_hint([]) == ""


def test_assumptions_are_warnings() -> None:
    tas = plan_for_groups({"vtas": "g", "h": "g"})
    (w,) = assumption_checks(tas)
    assert (w.name, w.verdict, w.channel) == ("air_data_temperature", "warn", "qc")
    assert "qbar" in w.figures["channels"] and "3.5 %" in w.message
    (c,) = assumption_checks(plan_for_groups({"vcas": "g", "h": "g"}))
    assert c.figures["channels"] == ["vtas", "rho"] and "1.7 %" in c.message
    assert assumption_checks(plan_for_groups({"vtas": "g", "h": "g", "sat": "g"})) == []
    assert assumption_checks(plan_for_groups({"ps": "g", "qc": "g"})) == []
    calm = assumption_checks(plan_for_groups({"vn": "g", "ve": "g", "vd": "g", "h": "g",
                                              "tt": "g"}, calm_air=True))  # fmt: skip
    assert [r.name for r in calm] == ["air_data_wind"]
