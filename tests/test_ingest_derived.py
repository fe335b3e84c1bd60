"""Derived channels: air data from ISA truth, CG flow angles from simulated vanes.

References: ISA and air-data relations as in docs/domain.md sec. 3 (standard atmosphere, subsonic
compressible flow); vane lever-arm kinematics in Klein & Morelli, *Aircraft System
Identification* (AIAA 2006), sec. 10.2 (alpha_v = alpha - x_v q / V + y_v p / V, first order).
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb import atmosphere as isa
from ingest.derived import air_data_channels, flow_angles_at_cg, flow_angles_at_sensor


def _truth(n: int = 2000, seed: int = 3):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.0, 15000.0, n)
    mach = rng.uniform(0.1, 0.9, n)
    t = isa.temperature(h)
    ps = isa.pressure(h)
    qc = isa.impact_pressure(mach, ps)
    tt = isa.total_temperature(t, mach)
    return h, mach, t, ps, qc, tt


def test_air_data_recovers_isa_truth() -> None:
    h, mach, t, ps, qc, tt = _truth()
    out = air_data_channels(ps, qc=qc, tt=tt)
    np.testing.assert_allclose(out["h"], h, atol=1e-3)
    np.testing.assert_allclose(out["mach"], mach, rtol=1e-10)
    np.testing.assert_allclose(out["sat"], t, rtol=1e-10)
    vtas = mach * np.sqrt(1.4 * 287.05287 * t)
    np.testing.assert_allclose(out["vtas"], vtas, rtol=1e-9)
    rho = ps / (287.05287 * t)
    np.testing.assert_allclose(out["qbar"], 0.5 * rho * vtas**2, rtol=1e-9)
    np.testing.assert_allclose(out["veas"], vtas * np.sqrt(rho / 1.225), rtol=1e-9)
    # CAS equals TAS at sea level in ISA
    sl = air_data_channels(np.array([101325.0]), qc=isa.impact_pressure(np.array([0.5]), 101325.0))
    assert sl["vcas"][0] == pytest.approx(sl["vtas"][0], rel=1e-9)


def test_air_data_from_total_pressure_and_without_tt() -> None:
    h, mach, _t, ps, qc, _tt = _truth(500)
    out = air_data_channels(ps, pt=ps + qc)
    np.testing.assert_allclose(out["qc"], qc, rtol=1e-12)
    np.testing.assert_allclose(out["mach"], mach, rtol=1e-9)
    assert "sat" not in out  # no measured temperature: ISA temperature used, not reported
    with pytest.raises(ValueError, match="qc or pt"):
        air_data_channels(ps)


def test_vane_to_cg_recovers_simulated_flow_angles() -> None:
    rng = np.random.default_rng(11)
    n = 5000
    alpha = rng.uniform(-0.1, 0.3, n)
    beta = rng.uniform(-0.1, 0.1, n)
    vtas = rng.uniform(40.0, 250.0, n)
    p, q, r = (rng.uniform(-1.5, 1.5, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-0.5, 0.5, n))
    pos_a = (4.2, 0.3, -0.4)
    pos_b = (4.0, -0.3, -0.5)
    av, _ = flow_angles_at_sensor(alpha, beta, vtas, p, q, r, pos_a)
    _, bv = flow_angles_at_sensor(alpha, beta, vtas, p, q, r, pos_b)
    raw_err = np.abs(av - alpha).max()
    assert raw_err > 0.01  # the lever arm matters at these rates
    out = flow_angles_at_cg(
        vtas=vtas, p=p, q=q, r=r, alpha_vane=av, beta_vane=bv, alpha_pos=pos_a, beta_pos=pos_b
    )
    # residual error only from reading the other flow angle at the other vane
    assert np.abs(out["alpha"] - alpha).max() < 2e-4
    assert np.abs(out["beta"] - beta).max() < 2e-4
    assert np.abs(out["alpha"] - alpha).max() < 0.1 * raw_err
    # both vanes at one place: exact
    av2, bv2 = flow_angles_at_sensor(alpha, beta, vtas, p, q, r, pos_a)
    out2 = flow_angles_at_cg(
        vtas=vtas, p=p, q=q, r=r, alpha_vane=av2, beta_vane=bv2, alpha_pos=pos_a, beta_pos=pos_a
    )
    np.testing.assert_allclose(out2["alpha"], alpha, atol=1e-12)
    np.testing.assert_allclose(out2["beta"], beta, atol=1e-12)
    # first-order textbook form agrees for small rates
    a1 = av + (pos_a[0] * q - pos_a[1] * p) / vtas
    assert np.median(np.abs(out["alpha"] - a1)) < 1e-3


def test_vane_correction_passes_through_at_low_speed_and_without_position() -> None:
    n = 10
    av = np.full(n, 0.1)
    rates = np.full(n, 0.5)
    out = flow_angles_at_cg(vtas=np.full(n, 3.0), p=rates, q=rates, r=rates, alpha_vane=av,
                            alpha_pos=(5.0, 0.0, 0.0))  # fmt: skip
    np.testing.assert_array_equal(out["alpha"], av)
    out = flow_angles_at_cg(vtas=np.full(n, 80.0), p=rates, q=rates, r=rates, alpha_vane=av)
    np.testing.assert_array_equal(out["alpha"], av)
