"""Input signals: exact shapes, energy placement and multisine properties.

Definitions after Klein & Morelli 2006, ch. 9 (multisteps, sweeps, Schroeder-phased
orthogonal multisines) and docs/domain.md section 9.
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb.sim import inputs

DT = 0.01
T = np.arange(0.0, 40.0, DT)


def test_3211_levels_and_durations():
    u = inputs.multistep(T, t0=2.0, dt=0.5, amplitude=0.1)
    assert u[T < 2.0 - 1e-9].max() == 0.0
    levels = [(2.0, 3.5, 0.1), (3.5, 4.5, -0.1), (4.5, 5.0, 0.1), (5.0, 5.5, -0.1)]
    for a, b, lev in levels:
        sel = (a - 1e-9 <= T) & (b - 1e-9 > T)
        assert np.all(u[sel] == lev) and sel.sum() == round((b - a) / DT)
    assert np.all(u[T >= 5.5 - 1e-9] == 0.0)
    assert inputs.multistep_duration(0.5) == pytest.approx(3.5)


def test_doublet_pulse_step_ramp():
    d = inputs.doublet(T, t0=1.0, dt=0.7, amplitude=2.0)
    assert d.sum() * DT == pytest.approx(0.0, abs=1e-9)
    assert d.max() == 2.0 and d.min() == -2.0 and np.count_nonzero(d) == 140
    p = inputs.pulse(T, t0=3.0, width=1.5, amplitude=-1.0)
    assert p.sum() * DT == pytest.approx(-1.5)
    s = inputs.step(T, t0=10.0, amplitude=0.3)
    assert s[T < 10.0 - 1e-9].max() == 0.0 and s[-1] == 0.3
    r = inputs.ramp(T, t0=5.0, duration=10.0, amplitude=1.0)
    assert r[np.searchsorted(T, 10.0 - 1e-9)] == pytest.approx(0.5, abs=1e-9) and r[-1] == 1.0


def test_doublet_spectrum_peaks_near_omega_dt_2_3():
    # |U(w)| of a doublet ~ sin^2(w dt/2)/(w/2): maximum at w dt ~ 2.33 (docs/domain.md section 9)
    t = np.arange(0.0, 2.0, DT / 10)  # the doublet is zero after 2 dt = 1.6 s
    dt = 0.8
    u = inputs.doublet(t, t0=0.0, dt=dt, amplitude=1.0)
    w = np.linspace(0.2, 10.0, 2000)
    spec = np.abs(np.exp(-1j * np.outer(w, t)) @ u) * DT / 10
    assert w[np.argmax(spec)] * dt == pytest.approx(2.33, abs=0.03)


@pytest.mark.parametrize("kind", ["linear", "exponential"])
def test_sweep_instantaneous_frequency(kind):
    u = inputs.sweep(T, t0=5.0, duration=30.0, f0=0.2, f1=2.0, amplitude=1.0, kind=kind,
                     fade=2.0)  # fmt: skip
    assert np.all(u[T < 5.0] == 0.0) and np.all(u[T > 35.0] == 0.0)
    assert np.abs(u).max() <= 1.0 + 1e-12
    up = np.nonzero((u[:-1] <= 0) & (u[1:] > 0))[0]
    f_inst = 1.0 / np.diff(T[up])
    tau = 0.5 * (T[up][1:] + T[up][:-1]) - 5.0
    expected = 0.2 + 1.8 * tau / 30.0 if kind == "linear" else 0.2 * 10 ** (tau / 30.0)
    mid = (tau > 5) & (tau < 25)
    np.testing.assert_allclose(f_inst[mid], expected[mid], rtol=0.06)


def test_schroeder_multisines_are_orthogonal_low_peak_and_zero_ended():
    period = 20.0
    t = np.arange(0.0, period, DT)
    axes = inputs.multisine_axes(t, t0=0.0, period=period, harmonics=range(1, 31), n_axes=3,
                                 amplitudes=(1.0, 2.0, 0.5))  # fmt: skip
    for j, u in enumerate(axes):
        assert np.abs(u).max() == pytest.approx((1.0, 2.0, 0.5)[j], rel=1e-3)
        assert abs(u[0]) < 1e-9 and abs(np.mean(u)) < 1e-3 * np.abs(u).max()
        assert inputs.relative_peak_factor(u) < 1.6
    for i in range(3):
        for j in range(i + 1, 3):
            corr = np.dot(axes[i], axes[j]) / np.sqrt(np.dot(axes[i], axes[i]) *
                                                      np.dot(axes[j], axes[j]))  # fmt: skip
            assert abs(corr) < 1e-3
    # random phases give a clearly higher peak factor than Schroeder phases
    rng = np.random.default_rng(0)
    rpf_rand = np.median([inputs.relative_peak_factor(inputs.multisine(
        t, period=period, harmonics=range(1, 11), phases=rng.uniform(0, 2 * np.pi, 10)))
        for _ in range(20)])  # fmt: skip
    rpf_s = inputs.relative_peak_factor(inputs.multisine(t, period=period, harmonics=range(1, 11)))
    assert rpf_s < rpf_rand


def test_bank_to_bank_is_symmetric():
    u = inputs.bank_to_bank(T, t0=1.0, amplitude=0.05, roll_time=2.0, hold_time=3.0)
    assert u.sum() * DT == pytest.approx(0.0, abs=1e-9)
    assert inputs.bank_to_bank_duration(2.0, 3.0) == 14.0
    assert np.all(u[T >= 15.0] == 0.0) and np.all(u[(T > 3.01) & (T < 5.99)] == 0.0)
