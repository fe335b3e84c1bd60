"""Integration accuracy of output error against known truth (issue 19).

The estimators integrate the model by RK4 at the data rate with the inputs at the step
midpoints interpolated from the samples (``analysis.estimation.simulation``: linear by
default, or a 4-point cubic). Noise-free data whose truth is known exactly must return it:

- a textbook linear lateral model (docs/models.md, ``structure = "linear"``) driven by a
  multisine, its response the exact periodic solution sampled at 50 Hz: cubic midpoints return
  every derivative within 0.005 % (measured: 0.0008 % at worst, Ydr), at least 20 times
  closer than linear ones (measured: 0.26 %, Ydr);
- the 6-DOF simulator (ftdb.sim, RK4 at the demo's step of 0.02 s, ideal sensors at the CG)
  through the built-in lateral model, a rudder and an aileron doublet together, by the
  default (linear) midpoints: every derivative within 0.25 % of its truth or 0.25 of its
  standard error with the demo's sensor noise (measured: Cnp 1.4 % = 0.11 SE, the rest
  within 0.11 %).
"""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import Maneuver, linear_model, output_error
from analysis.estimation.errors import EstimationError
from analysis.estimation.simulation import midpoints, prepare, stack_prepared

TRUE = {"Yb": -0.25, "Yr": -0.99, "Ydr": 0.03, "Lb": -12.0, "Lp": -3.0, "Lr": 1.2,
        "Lda": -18.0, "Ldr": 2.0, "Nb": 4.0, "Np": -0.2, "Nr": -0.5, "Nda": 0.6,
        "Ndr": -3.5}  # fmt: skip
G_V = 9.81 / 100.0  # g / V [1/s]
STATES = ("beta", "p", "r", "phi")


def _textbook():
    """beta' = Yb beta + (Yr) r + g/V phi + Ydr dr; p', r' in L, N; phi' = p."""
    return linear_model(
        "textbook_lateral", states=STATES, inputs=["da", "dr"],
        A=[["Yb", 0, "Yr", G_V], ["Lb", "Lp", "Lr", 0], ["Nb", "Np", "Nr", 0], [0, 1, 0, 0]],
        B=[[0, "Ydr"], ["Lda", "Ldr"], ["Nda", "Ndr"], [0, 0]], values=TRUE,
    )  # fmt: skip


def _multisine_maneuver(rate: float = 50.0, duration: float = 8.0) -> Maneuver:
    """The exact periodic response x = Re(X e^{jwt}), X = (jw - A)^-1 B U, to a sum of sines
    on each surface (no integration: exact to rounding), sampled at ``rate``."""
    v = TRUE
    a = np.array([[v["Yb"], 0.0, v["Yr"], G_V], [v["Lb"], v["Lp"], v["Lr"], 0.0],
                  [v["Nb"], v["Np"], v["Nr"], 0.0], [0.0, 1.0, 0.0, 0.0]])  # fmt: skip
    b = np.array([[0.0, v["Ydr"]], [v["Lda"], v["Ldr"]], [v["Nda"], v["Ndr"]], [0.0, 0.0]])
    t = np.arange(int(round(duration * rate)) + 1) / rate
    x = np.zeros((t.size, 4))
    u = np.zeros((t.size, 2))
    for j, (amp, scale, phase) in enumerate(((0.01, 1.0, 1.3), (0.012, 0.8, 2.1))):
        for i, f in enumerate((0.3, 0.7, 1.1, 1.7, 2.3)):
            w = 2.0 * np.pi * f * scale
            e = amp * np.exp(1j * (w * t + i * phase))
            u[:, j] += e.real
            x += (e[:, None] * np.linalg.solve(1j * w * np.eye(4) - a, b[:, j])).real
    sig = {k: x[:, i] for i, k in enumerate(STATES)}
    sig["da"], sig["dr"] = u[:, 0], u[:, 1]
    return Maneuver(t, sig, "multisine")


def _with_noise(m: Maneuver, sigma: float, seed: int) -> Maneuver:
    """Output noise (a noise-free fit has a singular R); the inputs stay exact."""
    rng = np.random.default_rng(seed)
    sig = {k: (s + sigma * rng.standard_normal(s.size) if k in STATES else s)
           for k, s in m.signals.items()}  # fmt: skip
    return Maneuver(m.t, sig, m.name)


def test_midpoints_are_exact_for_their_polynomial_degree():
    t = np.arange(12) * 0.02
    mid = t[:-1] + 0.01
    cubic = 1.0 - 3.0 * t + 40.0 * t**2 - 500.0 * t**3
    assert np.allclose(midpoints(cubic, "cubic")[1:-1], np.polyval([-500, 40, -3, 1], mid[1:-1]),
                       rtol=0, atol=1e-12)  # fmt: skip
    line = 2.0 - 5.0 * t
    for kind in ("cubic", "linear"):
        assert np.allclose(midpoints(line, kind), 2.0 - 5.0 * mid, rtol=0, atol=1e-12), kind
    assert np.array_equal(midpoints(cubic, "hold"), cubic[:-1])
    # linear is second order only: off by dt^2 u''/8 on the quadratic part
    lin = midpoints(cubic, "linear")
    assert np.max(np.abs(lin - np.polyval([-500, 40, -3, 1], mid))) > 1e-3


def test_unknown_interpolation_is_refused():
    m = _multisine_maneuver(duration=1.0)
    with pytest.raises(EstimationError, match="linear, cubic, hold"):
        prepare(_textbook(), m, interpolation="spline")


def test_textbook_model_from_a_multisine_returns_the_truth():
    man = _with_noise(_multisine_maneuver(), 1e-7, 1)
    worst = {}
    for interp in ("cubic", "linear"):
        res = output_error(_textbook(), man, start=TRUE, interpolation=interp, bias_free=False)
        worst[interp] = max(abs(res.estimates[k] / v - 1.0) for k, v in TRUE.items())
    assert worst["cubic"] < 5e-5, worst
    assert worst["linear"] > 20.0 * worst["cubic"], worst


def test_six_dof_simulator_lateral_doublets_return_the_truth():
    sim = pytest.importorskip("ftdb.sim")
    from analysis.estimation.data import AircraftConstants
    from analysis.estimation.models import get_model
    from ftdb.sim.sensors import demo_errors

    ac = sim.get_aircraft("ftdb-jet")
    tp = sim.trim(ac, altitude=6000.0, vtas=190.0)
    u = {"dr": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.9, amplitude=0.035),
         "da": lambda t: sim.inputs.doublet(t, t0=11.0, dt=1.0, amplitude=0.009)}  # fmt: skip
    res = sim.simulate(ac, tp, duration=20.0, inputs=u, dt=0.02, rate=50.0)
    tr = res.true
    cfg = next(c for c in ac.configurations if c.name == "clean")
    c = AircraftConstants(s=ac.s, b=ac.b, cbar=ac.cbar, mass=float(np.mean(tr["mass"])),
                          ix=cfg.ix, iy=cfg.iy, iz=cfg.iz, ixz=cfg.ixz)  # fmt: skip
    truth = ac.aero_for("clean").as_dict()
    model = get_model("lateral")
    fixed = {k: truth.get(k, 0.0) for k in model.parameter_names
             if k.endswith("0") or model.parameter(k).status != "free"}  # fmt: skip
    model = model.with_parameters(fixed=fixed)
    sig = {
        k: np.asarray(tr[k], float)
        for k in ("beta", "p", "r", "phi", "ay", "alpha", "theta", "q", "da", "dr", "qbar", "vtas")
    }
    noise = demo_errors()
    start = {k: truth[k] for k in model.free}
    fits = {}
    for scale, seed in ((1e-6, 2), (1.0, 3)):  # 1e-6 of the demo's noise: R is not singular
        rng = np.random.default_rng(seed)
        noisy = dict(sig)
        for k in model.outputs:
            e = noise["beta_vane" if k == "beta" else k].noise
            noisy[k] = sig[k] + scale * e * rng.standard_normal(sig[k].size)
        fits[scale] = output_error(model, Maneuver(res.t, noisy, "dr+da"), c, start=start,
                                   bias_free=("beta", "ay"))  # fmt: skip
    for k in model.free:
        err = fits[1e-6].estimates[k] - truth[k]
        assert abs(err) < 2.5e-3 * abs(truth[k]) or abs(err) < 0.25 * fits[1.0].std_errors[k], (
            k,
            fits[1e-6].estimates[k],
            truth[k],
            fits[1.0].std_errors[k],
        )


def test_a_batch_takes_the_interpolation_its_maneuvers_were_prepared_with():
    m = _multisine_maneuver(duration=1.0)
    for interp in ("linear", "cubic", "hold"):
        prep = prepare(_textbook(), m, interpolation=interp)
        st = stack_prepared([prep, prep], [1, 2])  # two maneuvers: rebuilt per batch row
        da = np.array([row["da"][0] for row in st.mid_inputs])
        assert np.allclose(da, midpoints(m["da"], interp), rtol=0, atol=1e-15), interp
