"""Derivatives job (analysis.jobs.derivatives) and `ftdb analyze derivatives`: catalog
maneuvers in, a recorded run with estimates, fit and MIL-F-8785C levels out. Truth: ftdb.sim
6-DOF (ftdb-light clean) short-period maneuvers, exact flown channels plus seeded noise."""

from __future__ import annotations

import json

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.estimation import EstimationError  # noqa: E402
from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.maneuvers import ManeuverSpec, add_maneuvers  # noqa: E402
from ftdb.models import AnalysisRun, Record  # noqa: E402
from ftdb.runs import run_summary  # noqa: E402
from tests.catalog_fill import add_maneuver_record, add_record_with_data  # noqa: E402
from tests.cli_run import run_cli  # noqa: E402

UNITS = {"alpha": "rad", "q": "rad/s", "az": "m/s^2", "de": "rad", "qbar": "Pa",
         "vtas": "m/s", "theta": "rad", "phi": "rad", "thrust": "N"}  # fmt: skip
NOISE = {"alpha": np.radians(0.1), "q": np.radians(0.1), "az": 0.03}


def _definition(with_inertia: bool = True) -> dict:
    ac = sim.get_aircraft("ftdb-light")
    cfg = ac.config("clean")
    c = {"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": cfg.mass}
    if with_inertia:
        c.update(ix=cfg.ix, iy=cfg.iy, iz=cfg.iz, ixz=cfg.ixz)
    return {
        "name": "ftdb-light",
        "hq_class": "I",
        "geometry": {"s": ac.s, "b": ac.b, "cbar": ac.cbar},
        "configurations": [c],
    }


def short_period_fixed(aero) -> dict[str, float]:
    """The terms the short-period model fixes at the aircraft's prediction, at the
    simulator's truth (the test aircraft has no [predicted]: left out, runs warn): CLq,
    CLadot, Cmadot and the drag CD0 + CDa alpha of its polar linearised at alpha 0."""
    drag = {"CD0": aero.CD0 + aero.k * aero.CL0**2, "CDa": 2 * aero.k * aero.CL0 * aero.CLa}
    return {"CLq": aero.CLq, "CLadot": aero.CLadot, "Cmadot": aero.Cmadot, **drag}


def noisy_short_period(
    ac, tp, *, t0: float, dt: float, duration: float, seed: int, noise_seed: int
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A 3211 elevator maneuver of ``ac`` from trim ``tp`` (step ``dt`` [s] from ``t0``),
    50 Hz, with the sensor noise ``NOISE`` added: time [s] and channels (SI)."""
    de = {"de": lambda t: sim.inputs.multistep(t, t0=t0, dt=dt, amplitude=0.03)}
    res = sim.simulate(ac, tp, duration=duration, inputs=de, dt=0.005, rate=50.0, seed=seed)
    rng = np.random.default_rng(noise_seed)
    ch = {k: np.asarray(res.true[k], float) for k in UNITS}
    for k, s in NOISE.items():
        ch[k] = ch[k] + s * rng.standard_normal(ch[k].size)
    return res.t, ch


@pytest.fixture
def filled(catalog):
    catalog.add_aircraft(_definition())
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    for i in range(2):
        t, ch = noisy_short_period(ac, tp, t0=2.0, dt=0.45 + 0.1 * i, duration=15.0, seed=i,
                                   noise_seed=10 + i)  # fmt: skip
        add_maneuver_record(catalog, "ftdb-light", f"S{i}", t, ch, UNITS, "short_period")
    return catalog, ac.aero_for("clean")


def test_job_records_run_with_estimates_and_levels(filled):
    catalog, aero = filled
    res = run_derivatives(
        catalog, "type=short_period", model="short_period",
        fixed=short_period_fixed(aero),
    )  # fmt: skip
    assert len(res.maneuver_ids) == 2
    for k in ("CLa", "Cma", "Cmq", "Cmde"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k
        assert res.std_errors[k] > 0
    assert res.modes["levels"]["short_period_damping"] in (1, 2, 3, 4)
    assert res.modes["short_period"]["omega_n"] > 0
    assert not {"CLa", "Cma", "Cmq", "Cmde"} & set(res.poorly_identified)
    summary = run_summary(catalog, res.run_id)
    assert summary["status"] == "done"
    names = {e["parameter"] for e in summary["estimates"]}
    assert {"CLa", "Cma", "Cmq", "Cmde"} <= names


def test_job_failure_is_recorded(catalog):
    catalog.add_aircraft(_definition(with_inertia=False))
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    res = sim.simulate(ac, tp, duration=6.0, dt=0.005, rate=50.0, seed=0)
    ch = {k: np.asarray(res.true[k], float) for k in UNITS}
    rec_id = add_record_with_data(catalog, "ftdb-light", "S9", res.t, ch, UNITS)
    with catalog.session() as s:
        add_maneuvers(s, s.get(Record, rec_id),
                      [ManeuverSpec(t_start=0.0, t_end=5.0, type="short_period")])  # fmt: skip
    with pytest.raises(EstimationError, match="iy"):
        run_derivatives(catalog, "type=short_period")
    with pytest.raises(EstimationError, match="method"):
        run_derivatives(catalog, "type=short_period", method="magic")
    with catalog.session() as s:
        runs = s.query(AnalysisRun).all()
    assert runs == []  # failed before the run started: inertia missing is a bad request


def test_maneuver_without_configuration_gets_none_of_several(catalog):
    """No silent fallback: a maneuver without a configuration takes the aircraft's only one,
    but of two it takes neither, and the estimate that needs the inertias says why."""
    from analysis.jobs.lookup import maneuver_aircraft

    two = _definition()
    clean = two["configurations"][0]
    two["configurations"] = [clean, {**clean, "name": "gear_down", "gear": "down",
                                     "mass": clean["mass"] + 50.0}]  # fmt: skip
    catalog.add_aircraft(two)
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    t, ch = noisy_short_period(ac, tp, t0=1.0, dt=0.5, duration=8.0, seed=0, noise_seed=1)
    rec_id = add_record_with_data(catalog, "ftdb-light", "S9", t, ch, UNITS)
    with catalog.session() as s:
        add_maneuvers(s, s.get(Record, rec_id),
                      [ManeuverSpec(t_start=0.0, t_end=8.0, type="short_period")])  # fmt: skip
        aircraft_id = catalog.aircraft(s, "ftdb-light").id
    info = maneuver_aircraft(catalog, 1, aircraft_id, None)
    assert info.configuration is None and info.mass is None and info.iy is None
    with pytest.raises(EstimationError, match=r"maneuver 1 .*no configuration.*'clean', "
                       r"'gear_down'.*lacks mass, iy \("):  # fmt: skip
        run_derivatives(catalog, [1])
    with catalog.session() as s:
        assert s.query(AnalysisRun).count() == 0
    one = {**two, "name": "one-config", "configurations": [clean]}
    catalog.add_aircraft(one)
    with catalog.session() as s:
        only = maneuver_aircraft(catalog, 1, catalog.aircraft(s, "one-config").id, None)
    assert only.configuration == "clean" and only.iy == clean["iy"]
    assert "only configuration" in only.describe()


_cli = run_cli


def test_cli_analyze_derivatives(filled, capsys):
    code, out, err = _cli(capsys, "analyze", "derivatives", "-m", "type=short_period",
                          "--method", "ee", "--json")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert data["method"] == "ee" and "Cma" in data["estimates"]
    code, _, err = _cli(capsys, "analyze", "derivatives", "-m", "1", "--method", "nope")
    assert code == 2 and "--method must be one of" in err
