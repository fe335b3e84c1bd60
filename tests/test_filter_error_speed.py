"""The fast paths of filter error (analysis.estimation.filter_error, .kalman) against the
reference computations they replace: the gains of the perturbed rows by Newton steps from the
nominal against ``solve_continuous_are`` per row, maneuvers whose sample intervals differ by
rounding in one batch against one batch each, outputs without the state equations against
with them, and a whole estimate against one made with all three reference paths."""

from __future__ import annotations

import numpy as np
import pytest

import analysis.estimation.filter_error as fe_mod
import analysis.estimation.kalman as kalman
from analysis.estimation.data import Maneuver
from analysis.estimation.filter_error import filter_error
from analysis.estimation.simulation import constants_dict, prepare
from analysis.estimation.synthetic import (
    AIRCRAFT,
    lateral_maneuver,
    turbulent_short_period_maneuver,
)

GUST, CORR_TIME = np.radians(0.5), 0.5


def _system(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A lateral-like stable A (4 x 4), C (5 x 4: the states and one combination), f, R."""
    a = np.array([[-0.3, 0.05, -1.0, 0.18], [-20.0, -6.0, 1.5, 0.0], [4.0, -0.3, -0.6, 0.0],
                  [0.0, 1.0, 0.05, 0.0]])  # fmt: skip
    a = a + 0.01 * rng.standard_normal((4, 4))
    c = np.vstack([np.eye(4), [[-9.0, 0.0, 0.4, 0.0]]])
    f = np.array([0.004, 0.02, 0.01, 0.0])  # one state without process noise
    r = np.diag([2e-5, 3e-5, 2e-5, 1e-5, 4e-3])
    return a, c, f, r


def test_newton_gains_equal_the_riccati_solution_and_its_differences():
    """Rows near the nominal (A, C and f perturbed by 1e-5 relative, as the finite differences
    of filter_error, and by 1e-2): K and P equal ``steady_gain``'s to 1e-9 of their largest
    element, and the central differences of K over the small perturbations to 1e-5."""
    rng = np.random.default_rng(3)
    a0, c0, f0, r = _system(rng)
    dt = 0.02
    g0 = kalman.steady_gain(a0, c0, f0, r, dt)
    rows_a, rows_c, rows_f = [], [], []
    for h in (1e-5, -1e-5, 1e-2):
        da = h * np.abs(a0) * rng.choice([-1.0, 1.0], size=a0.shape)
        rows_a += [a0 + da, a0, a0]
        rows_c += [c0, c0 + h * np.abs(c0), c0]
        rows_f += [f0, f0, f0 + abs(h) * np.array([0.01, 0.02, 0.01, 0.01])]
    near = kalman.steady_gains_near(np.array(rows_a), np.array(rows_c), np.array(rows_f), r, dt,
                                    (a0, c0, f0, g0.p))  # fmt: skip
    exact = [
        kalman.steady_gain(a, c, f, r, dt) for a, c, f in zip(rows_a, rows_c, rows_f, strict=True)
    ]
    for g, e in zip(near, exact, strict=True):
        assert np.max(np.abs(g.p - e.p)) <= 1e-9 * np.max(np.abs(e.p))
        assert np.max(np.abs(g.k - e.k)) <= 1e-9 * np.max(np.abs(e.k))
    for j in range(3):  # rows j (+h) and 3 + j (-h): the central difference of K
        d_near = near[j].k - near[3 + j].k
        d_exact = exact[j].k - exact[3 + j].k
        assert np.max(np.abs(d_near - d_exact)) <= 1e-5 * np.max(np.abs(d_exact)), j


def test_one_batch_for_intervals_equal_to_rounding_and_outputs_without_xdot():
    """Two lateral maneuvers whose dt differ by rounding (1e-15 relative, as in the demo)
    filtered as one batch give the innovations of one batch each; skipping the state equations
    for outputs that do not use xdot gives those of evaluating them; an output that does use
    xdot (pdot) is detected."""
    m1, model, truth = lateral_maneuver(np.random.default_rng(1), duration=6.0)
    m2, _, _ = lateral_maneuver(np.random.default_rng(2), duration=5.0, order="rudder_first")
    m2 = Maneuver(m2.t * (1.0 + 1e-15), dict(m2.signals), "rounded")  # as the demo's
    assert m1.dt != m2.dt and round(m1.dt, 9) == round(m2.dt, 9)
    c = constants_dict(AIRCRAFT)
    preps = [prepare(model, m, constants=c) for m in (m1, m2)]
    flt = kalman.Filter(model, preps, c)
    p = {k: float(v) for k, v in model.values().items()} | truth
    f = np.array([0.002, 0.01, 0.01, 0.001])
    r = np.diag([1e-5, 2e-5, 2e-5, 1e-5, 1e-3])
    k = np.array([flt.gain(i, p, f, r).k for i in (0, 1)])
    bias = np.zeros((2, len(model.outputs)))
    both = flt.run([0, 1], [1, 1], p, k, bias)
    alone = [flt.run([i], [1], p, k[i : i + 1], bias[:1])[0] for i in (0, 1)]
    for b, a in zip(both, alone, strict=True):
        assert b.shape == a.shape
        assert np.max(np.abs(b - a)) <= 1e-12 * np.max(np.abs(a))
    x0 = preps[0].x0[None]
    tp = model.param_transform(p) if model.param_transform else p
    assert not kalman.output_needs_xdot(model, x0, preps[0].step_inputs, tp, c)
    with_dot = lateral_maneuver(duration=2.0, outputs=("beta", "p", "r", "phi", "pdot"))[1]
    tp2 = with_dot.param_transform(p) if with_dot.param_transform else p
    assert kalman.output_needs_xdot(with_dot, x0, preps[0].step_inputs, tp2, c)
    full = kalman.output_needs_xdot
    try:
        kalman.output_needs_xdot = lambda *args: True
        ref = flt.run([0], [1], p, k[:1], bias[:1])[0]
    finally:
        kalman.output_needs_xdot = full
    assert np.max(np.abs(ref - alone[0])) <= 1e-12 * np.max(np.abs(ref))


def _reference(monkeypatch: pytest.MonkeyPatch) -> None:
    """The computation before the fast paths: every gain by ``steady_gain``, one batch per
    exact dt, the state equations evaluated for the outputs."""

    def gains(self, i, p_rows, f_rows, r, gg=None):
        nb = f_rows.shape[0]
        a, cm = kalman.linearise_rows(self.model, self.preps[i], p_rows, nb, self.c)
        return [kalman.steady_gain(a[b], cm[b], f_rows[b], r, self.preps[i].dt)
                for b in range(nb)]  # fmt: skip

    init = fe_mod._Problem.__init__

    def split(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.groups = {}
        for i, prep in enumerate(self.preps):
            self.groups.setdefault(prep.dt, []).append(i)

    monkeypatch.setattr(kalman.Filter, "gains", gains)
    monkeypatch.setattr(fe_mod._Problem, "__init__", split)
    monkeypatch.setattr(kalman, "output_needs_xdot", lambda *args: True)


def test_estimate_equals_the_reference_computation(monkeypatch):
    """Two turbulent short periods (dt equal to rounding): the same iterations, estimates
    within 1e-3 of their standard errors, standard errors and process noise within 1e-4
    relative of the reference computation. (A realisation whose convergence test flips under
    1e-14 relative changes of the data, as seeds 11/12 here, would not do: there either
    computation may stall where the other converges.)"""
    m1, model, _ = turbulent_short_period_maneuver(
        np.random.default_rng(21), duration=8.0, gust_alpha=GUST, corr_time=CORR_TIME
    )
    m2, _, _ = turbulent_short_period_maneuver(
        np.random.default_rng(22), duration=6.0, gust_alpha=GUST, corr_time=CORR_TIME
    )
    m2 = Maneuver(m2.t * (1.0 + 1e-15), dict(m2.signals), "second")
    assert m1.dt != m2.dt
    fast = filter_error(model, [m1, m2], AIRCRAFT, bias_free=("q", "az"))
    _reference(monkeypatch)
    ref = filter_error(model, [m1, m2], AIRCRAFT, bias_free=("q", "az"))
    assert fast.converged and ref.converged
    assert fast.iterations == ref.iterations
    for k in ref.names:
        assert abs(fast.estimates[k] - ref.estimates[k]) <= 1e-3 * ref.std_errors[k], k
        assert fast.std_errors[k] == pytest.approx(ref.std_errors[k], rel=1e-4), k
    for s, v in ref.process_noise.items():
        assert fast.process_noise[s] == pytest.approx(v, rel=1e-4, abs=1e-9), s
