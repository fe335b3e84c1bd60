"""Joint flight-path reconstruction over several maneuvers (ingest/compatibility/joint.py).

Truth: kinematically exact 20-s maneuvers (``kinematic_flight``: pitch, roll and yaw pulses,
a speed change, constant wind 3 / -2 / 0 m/s) with known sensor errors and default sensor
noise (vanes 0.002 rad, airspeed 0.3 m/s, GNSS velocity 0.1 m/s; exact inertial inputs).
Tolerances: every shared estimate within 3 standard errors of its truth (about 1 in 400
per parameter for a correct bound; the seeds are fixed); six maneuvers sharing a value give
standard errors at most 0.6 of the best single maneuver's (1/sqrt(6) = 0.41 for equal
maneuvers; theirs differ in excitation).
"""

from __future__ import annotations

import numpy as np
import pytest

from ingest.compatibility import CompatibilityConfig, CompatibilityError, reconstruct
from ingest.compatibility.estimator import Problem, information_matrix
from ingest.compatibility.joint import JointManeuver, fit_joint
from ingest.compatibility.joint_solver import Block, damped_step
from ingest.compatibility.reconstruct import (
    sensor_start,
    setup_maneuver,
    start_locals,
    window_segment,
)
from ingest.compatibility.sharing import ManeuverKey, Sharing, parse_sharing
from ingest.compatibility.synthetic import kinematic_flight

ERRORS = {
    "alpha_bias": 0.02,
    "alpha_scale": 1.05,
    "beta_bias": -0.015,
    "beta_scale": 0.95,
    "q_bias": 0.002,
    "p_bias": -0.003,
    "az_bias": 0.1,
}


def _truth(name: str, errors=ERRORS) -> float:
    return errors.get(name, 1.0 if name.endswith("_scale") else 0.0)


def _maneuvers(n: int, errors=ERRORS, flight=lambda i: 1, record=lambda i: 1 + i // 3):
    out = []
    for i in range(n):
        err = errors(i) if callable(errors) else errors
        f = kinematic_flight(
            duration=20.0, errors=err, seed=10 + i, amplitude=0.6 + 0.2 * (i % 3),
            wind=(3.0, -2.0, 0.0), heading=0.4 * i,
        )  # fmt: skip
        key = ManeuverKey(i + 1, record_id=record(i), flight_id=flight(i))
        out.append(JointManeuver(f.t, f.measured, key))
    return out


@pytest.fixture(scope="module")
def six():
    return _maneuvers(6)


@pytest.fixture(scope="module")
def joint(six):
    return fit_joint(six, config=CompatibilityConfig())


def test_joint_recovers_shared_errors_with_smaller_errors(six, joint):
    assert joint.converged
    singles = [reconstruct(m.t, m.channels, config=CompatibilityConfig()) for m in six]
    theta = float(np.mean([np.mean(m.channels["theta"]) for m in six]))
    for p in joint.shared:
        assert p.free and p.key == "campaign"
        assert abs(p.value - _truth(p.name)) < 3 * p.std_error, p.name
        if p.group == "attitude":  # no single check estimates them (default set)
            continue
        best = min(s.std_error(p.name) for s in singles if s.parameter(p.name).free)
        like = joint.single_fit_std_error(p.name, theta)  # what the single fits estimate
        assert like <= 0.6 * best, (p.name, like, best)
        # each maneuver's share of the information, summing to one
        assert set(p.information) == {f"maneuver {i}" for i in range(1, 7)}
        assert sum(p.information.values()) == pytest.approx(1.0)
    groups = {g.group: g for g in joint.groups}
    assert set(groups) == {"vanes", "airspeed", "accelerometers", "gyros", "attitude"}
    assert groups["vanes"].maneuver_ids == (1, 2, 3, 4, 5, 6)
    assert groups["vanes"].record_ids == (1, 2)
    # corrections for a maneuver: the shared values
    assert joint.sensor_values(2)["alpha_bias"] == joint.estimate("alpha_bias").value


def test_block_step_equals_dense_solve(six):
    """The Schur-complement step is the dense Gauss-Newton step of the assembled problem."""
    cfg = CompatibilityConfig()
    shared = ("alpha_bias", "beta_bias", "q_bias", "az_bias")
    own = ("u0", "v0", "w0", "phi0", "theta0", "psi0", "h0", "wind_n", "wind_e", "wind_d")
    blocks, lin = [], []
    for m in six[:3]:
        p = setup_maneuver(m.t, m.channels, cfg)
        seg = window_segment(p, slice(None), cfg)
        start = {**sensor_start(cfg), **start_locals(seg.outputs, sensor_start(cfg), {})}
        prob = Problem([seg], [start], shared, own, cfg.geometry, cfg.gravity)
        blocks.append(Block(prob, np.arange(len(shared))))
        rvar = {o: 1.0 for o in seg.outputs}
        a, g, _ = information_matrix(prob, prob.initial_vector(), rvar)
        lin.append((a, g))
    ns, nl = len(shared), len(own)
    size = ns + 3 * nl
    m_full, g_full = np.zeros((size, size)), np.zeros(size)
    for k, (a, g) in enumerate(lin):
        idx = np.r_[np.arange(ns), ns + k * nl + np.arange(nl)]
        m_full[np.ix_(idx, idx)] += a
        g_full[idx] += g
    dense = np.linalg.solve(m_full, g_full)
    step_s, steps_l, _ = damped_step(blocks, lin, ns, 0.0)
    block = np.concatenate([step_s, *steps_l])
    assert np.allclose(block, dense, rtol=1e-6, atol=1e-9 * np.abs(dense).max())


def test_sharing_rules_per_flight_and_per_record():
    """Vanes per flight (two flights with different vane biases), accelerometers per record."""

    def errors(i):
        return {**ERRORS, "alpha_bias": 0.02 if i < 3 else -0.01}

    ms = _maneuvers(6, errors=errors, flight=lambda i: 1 + i // 3, record=lambda i: 1 + i // 2)
    sharing = parse_sharing({"vanes": "flight", "accelerometers": "record"})
    res = fit_joint(ms, config=CompatibilityConfig(), sharing=sharing)
    a1, a2 = res.estimate("alpha_bias", "flight 1"), res.estimate("alpha_bias", "flight 2")
    assert abs(a1.value - 0.02) < 3 * a1.std_error and abs(a2.value + 0.01) < 3 * a2.std_error
    assert set(a1.maneuvers) == {"maneuver 1", "maneuver 2", "maneuver 3"}
    keys = {p.key for p in res.shared if p.name == "az_bias"}
    assert keys == {"record 1", "record 2", "record 3"}
    assert {p.key for p in res.shared if p.name == "q_bias"} == {"campaign"}
    vane_groups = [g for g in res.groups if g.group == "vanes"]
    assert [g.key for g in vane_groups] == ["flight 1", "flight 2"]
    assert res.sensor_values(4)["alpha_bias"] == a2.value


def test_wind_shared_per_record_and_bad_rules(six):
    res = fit_joint(six[:3], config=CompatibilityConfig(), sharing=Sharing(wind="record"))
    wn = res.estimate("wind_n", "record 1")
    assert abs(wn.value - 3.0) < 3 * wn.std_error
    assert not any(p.name == "wind_n" for p in res.maneuvers[0].parameters)
    # the vertical wind: held at 0 by default (reported so), one value per flight on request
    held = {p.name: p for p in res.maneuvers[0].parameters}["wind_d"]
    assert (held.value, held.free) == (0.0, False)
    flight = fit_joint(six[:3], config=CompatibilityConfig(), sharing=Sharing(wind_d="flight"))
    wd = flight.estimate("wind_d", "flight 1")
    assert abs(wd.value) < 3 * wd.std_error and wd.scope == "flight"
    with pytest.raises(ValueError, match="unknown sensor group 'vane'"):
        parse_sharing({"vane": "flight"})
    with pytest.raises(ValueError, match="wind = 'campaign'"):
        parse_sharing({"wind": "campaign"})


def test_joint_with_calm_air_holds_wind(six):
    res = fit_joint(six[:1], config=CompatibilityConfig(calm_air=True))
    winds = [p for p in res.maneuvers[0].parameters if p.name.startswith("wind_")]
    assert [(p.value, p.free) for p in winds] == [(0.0, False)] * 3


def test_an_inconsistent_maneuver_is_named(joint):
    """Consistent maneuvers: the chi-square statistics average their degrees of freedom
    (30 tests: six maneuvers, five groups; 0.5-2 allows for the spread of a mean of 30
    chi-square variables and the tests' approximations). One maneuver whose alpha vane reads
    0.01 rad more (a sensor change, 30 standard errors) is named on the vanes, and not on
    the gyros."""
    tests = [t for g in joint.groups for t in g.consistency]
    assert len(tests) == 30
    assert 0.5 < sum(x for _, x, _, _ in tests) / sum(n for _, _, n, _ in tests) < 2.0

    def errors(i):
        return {**ERRORS, "alpha_bias": 0.03} if i == 2 else ERRORS

    res = fit_joint(_maneuvers(4, errors=errors), config=CompatibilityConfig())
    groups = {g.group: g for g in res.groups}
    (check,) = [c for c in groups["vanes"].checks if c.kind == "consistency"]
    assert "maneuver 3 (chi2" in check.message
    # with the vertical wind fixed (default) no per-maneuver wind hides the jump: the alpha
    # residuals of maneuver 3 (0.01 rad against 0.002 noise) fail the pooled RMS limit
    fails = {c.name for c in groups["vanes"].checks if c.verdict == "fail"}
    assert fails == {"alpha_rms"} and groups["vanes"].verdict == "fail"
    assert not [c for c in groups["gyros"].checks if c.kind == "consistency"]


def test_docs_worked_example_runs():
    """docs/compatibility.md: the worked joint example (the python block after its marker)
    runs and its results hold."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "compatibility.md").read_text()
    block = text.split("<!-- tested: tests/test_compat_joint.py -->", 1)[1]
    code = block.split("```python", 1)[1].split("```", 1)[0]
    ns: dict = {}
    exec(compile(code, "docs/compatibility.md joint example", "exec"), ns)  # noqa: S102
    assert set(ns["az"]) == {"record 1", "record 2"}
    assert sum(ns["shares"].values()) == pytest.approx(1.0)
    assert ns["corrections"]["alpha_scale"] == ns["scale"].value


def test_filter_error_stage_for_turbulent_maneuvers(six):
    """``auto``: output error first, then filter error for a maneuver marked turbulent (in
    calm air the filter's gust intensity goes to its floor and the estimates stay those of
    output error within their standard errors)."""
    import dataclasses

    ms = [dataclasses.replace(six[0], turbulent=True), six[1], six[2]]
    oe = fit_joint(ms, config=CompatibilityConfig(method="output_error"))
    fe = fit_joint(ms, config=CompatibilityConfig(method="auto"))
    assert fe.method == "output_error, then filter_error" and oe.method == "output_error"
    assert [m.method for m in fe.maneuvers] == ["filter_error", "output_error", "output_error"]
    assert fe.converged
    for p in fe.shared:
        q = oe.estimate(p.name, p.key)
        assert abs(p.value - _truth(p.name)) < 3 * p.std_error, p.name
        assert abs(p.value - q.value) < q.std_error, p.name


def test_default_rules_estimate_attitude_biases_with_the_vertical_wind_fixed():
    """Pitch and bank attitude biases (-0.003, 0.002 rad) on six maneuvers. The default
    rules (vertical wind fixed at its true 0, attitude biases estimated) recover every
    injected error within 3 standard errors, the attitude biases included. The former
    defaults (attitude biases left out, vertical wind per maneuver) put the pitch bias into
    ax_bias as -g theta_bias (0.029 m/s^2 for a true 0, within 10 %)."""
    errors = {**ERRORS, "theta_bias": -0.003, "phi_bias": 0.002}
    ms = _maneuvers(6, errors=errors)
    res = fit_joint(ms, config=CompatibilityConfig())
    assert res.converged and not res.warnings
    names = {p.name for p in res.shared if p.free}
    assert {"theta_bias", "phi_bias"} <= names and "wind_d" not in names
    for p in res.shared:
        assert abs(p.value - _truth(p.name, errors)) < 3 * p.std_error, p.name
    old = fit_joint(ms, config=CompatibilityConfig(),
                    sharing=Sharing(groups={"attitude": "fixed"}, wind_d="maneuver"))  # fmt: skip
    ax = old.estimate("ax_bias")
    assert "theta_bias" not in {p.name for p in old.shared}
    assert abs(ax.value - 9.80665 * 0.003) < 0.1 * 9.80665 * 0.003
    assert abs(ax.value) > 10 * ax.std_error
    with pytest.raises(CompatibilityError, match="sharing scope is 'fixed'"):
        fit_joint(ms[:2], config=CompatibilityConfig(free=("alpha_bias", "wind_d", "u0")))


def test_air_data_errors_drawn_from_turbulent_maneuvers_warn(six):
    """Vane and airspeed errors whose information comes mostly (> 50 %) from maneuvers flagged
    turbulent get a warn naming them (the gust response biases them); one turbulent maneuver of
    three does not, and the other sensor groups never do."""
    import dataclasses

    config = CompatibilityConfig(method="output_error")
    rough = [dataclasses.replace(m, turbulent=True) for m in six[:3]]
    res = fit_joint(rough, config=config)
    vanes = next(g for g in res.groups if g.group == "vanes")
    (check,) = [c for c in vanes.checks if c.kind == "turbulence"]
    assert vanes.verdict in ("warn", "fail") and check.verdict == "warn"
    assert "alpha_scale (100%)" in check.message and check.value == pytest.approx(1.0)
    assert not [c for g in res.groups if g.group not in ("vanes", "airspeed")
                for c in g.checks if c.kind == "turbulence"]  # fmt: skip
    calm = fit_joint([rough[0], six[1], six[2]], config=config)
    assert not [c for g in calm.groups for c in g.checks if c.kind == "turbulence"]
