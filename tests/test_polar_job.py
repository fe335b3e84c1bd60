"""Polar job (analysis.jobs.polar): catalog maneuvers in, a recorded run with polars out.

Truth: ftdb.sim 6-DOF (ftdb-jet clean) roller coaster and windup turn stored as records with
the throttle channel only (thrust comes from the aircraft's [thrust] table in the catalog).
Done criteria as for the estimator (CD0 within 3 %, k within 5 %; Klein & Morelli 2006).
"""

from __future__ import annotations

import numpy as np
import pytest

from analysis.jobs.lookup import parse_maneuver_spec
from analysis.jobs.polar import run_polar
from analysis.polar import PolarError
from analysis.polar.simulate import simulate_6dof_maneuver
from ftdb.models import AnalysisRun, DragPolar
from ftdb.query import ManeuverFilter
from ftdb.runs import run_summary
from tests.catalog_fill import add_maneuver_record
from tests.cli_run import run_cli

UNITS = {"ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2", "alpha": "rad", "beta": "rad",
         "qbar": "Pa", "mach": "1", "p": "rad/s", "q": "rad/s", "r": "rad/s", "phi": "rad",
         "theta": "rad", "vtas": "m/s", "h": "m", "throttle": "1"}  # fmt: skip


def _aircraft_definition() -> dict:
    from ftdb.sim import get_aircraft

    ac = get_aircraft("ftdb-jet")
    deck = ac.thrust
    cfg = ac.config("clean")
    return {
        "name": "ftdb-jet",
        "geometry": {"s": ac.s, "b": ac.b, "cbar": ac.cbar},
        "thrust": {"mach": list(deck.mach), "altitude": list(deck.altitude),
                   "throttle": list(deck.throttle), "thrust": deck.table().tolist(),
                   "uncertainty": deck.uncertainty, "tilt": deck.tilt},
        "configurations": [{"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": cfg.mass}],
    }  # fmt: skip


@pytest.fixture(scope="module")
def flown() -> dict[str, tuple[object, dict[str, np.ndarray]]]:
    """Simulated maneuvers and their recorded channels (shared; do not modify)."""
    from analysis.polar.simulate import thrust_table_of
    from ftdb.sim import get_aircraft

    table = thrust_table_of(get_aircraft("ftdb-jet"))
    grid = np.linspace(0, 1, 401)
    out = {}
    for i, kind in enumerate(("roller_coaster", "windup_turn")):
        sm = simulate_6dof_maneuver(kind, rng=np.random.default_rng(40 + i))
        chans = {n: getattr(sm.data, n) for n in UNITS if n != "throttle"}
        # throttle as flown: invert the (monotonic in throttle) deck at the flown Mach/altitude
        chans["throttle"] = np.array([np.interp(t, table(m, h, grid), grid)
                                      for t, m, h in zip(sm.clean.thrust, sm.clean.mach,
                                                         sm.clean.h, strict=True)])  # fmt: skip
        out[kind] = (sm, chans)
    return out


@pytest.fixture
def filled(catalog, flown):
    catalog.add_aircraft(_aircraft_definition())
    sims = {}
    for i, (kind, (sm, chans)) in enumerate(flown.items()):
        d = sm.data
        add_maneuver_record(catalog, "ftdb-jet", f"S{i}", d.time, chans, UNITS, kind)
        sims[kind] = sm
    return catalog, sims


def test_direct_job_writes_run_polar_estimates_and_points(filled) -> None:
    catalog, sims = filled
    res = run_polar(catalog, "type=roller_coaster,windup_turn aircraft=ftdb-jet")
    truth = sims["roller_coaster"]
    assert len(res.maneuver_ids) == 2 and len(res.bands) == 1
    band = res.bands[0]
    assert abs(band["cd0"] / truth.cd0 - 1) < 0.03
    assert abs(band["k"] / truth.k - 1) < 0.05
    summary = run_summary(catalog, res.run_id)
    assert summary["status"] == "done" and summary["kind"] == "polar"
    assert {i["maneuver_id"] for i in summary["inputs"]} == set(res.maneuver_ids)
    est = {e["parameter"]: e for e in summary["estimates"]}
    assert set(est) == {"CD0", "k", "e"}
    # the catalog's uncertainty is the total one: statistics and the deck's 4 % thrust sigma
    assert est["CD0"]["std_error"] == pytest.approx(band["cd0_total_se"])
    assert est["CD0"]["std_error"] > band["cd0_se"]
    with catalog.session() as s:
        polars = s.query(DragPolar).filter_by(run_id=res.run_id).all()
        assert len(polars) == 1
        assert polars[0].cd0 == pytest.approx(band["cd0"])
        assert polars[0].points_path == res.points_path
    pts = catalog.store.read_frame(res.points_path, ["maneuver_id", "cl", "cd", "flags"])
    assert len(pts) == sum(sm.data.n for sm in sims.values())
    assert set(pts["maneuver_id"].unique()) == set(map(float, res.maneuver_ids))
    used = pts["flags"].to_numpy() == 0
    assert np.nanmax(pts["cl"].to_numpy()[used]) > 0.5  # the windup turn reaches CL 0.58


def test_model_job_and_ids(filled) -> None:
    catalog, sims = filled
    first = run_polar(catalog, "type=roller_coaster")
    res = run_polar(catalog, list(first.maneuver_ids), method="model")
    assert res.method == "model"
    assert abs(res.bands[0]["cd0"] / sims["roller_coaster"].cd0 - 1) < 0.03
    assert res.bands[0]["model"]["converged"]


def test_failure_is_recorded_with_the_error(filled) -> None:
    catalog, _ = filled
    with catalog.session() as s:  # the aircraft loses its thrust table: no thrust data
        ac = catalog.aircraft(s, "ftdb-jet")
        ac.thrust = {}
    with pytest.raises(PolarError, match="no thrust data"):
        run_polar(catalog, "type=roller_coaster")
    with catalog.session() as s:
        run = s.query(AnalysisRun).order_by(AnalysisRun.id.desc()).first()
        assert run.status == "failed" and "no thrust data" in run.error


def test_parse_maneuver_spec() -> None:
    assert parse_maneuver_spec("3, 5,7-9") == [3, 5, 7, 8, 9]
    f = parse_maneuver_spec("type=slowdown,windup_turn mach=0.5:0.6 config.name=clean")
    assert isinstance(f, ManeuverFilter)
    assert f.type == ["slowdown", "windup_turn"]
    assert f.conditions == {"mach": (0.5, 0.6)}
    assert f.config == {"name": "clean"}
    with pytest.raises(Exception, match="unknown maneuver query key"):
        parse_maneuver_spec("colour=red")


_cli = run_cli


def test_cli_analyze_polar(filled, capsys) -> None:
    import json

    code, out, err = _cli(capsys, "analyze", "polar", "-m", "type=roller_coaster", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["method"] == "direct" and len(data["bands"]) == 1
    code, out, _ = _cli(capsys, "analyze", "polar", "--maneuvers", "type=roller_coaster")
    assert code == 0 and "CD0" in out
    code, _, err = _cli(capsys, "analyze", "polar", "-m", "1", "--method", "nope")
    assert code == 2 and err.startswith("error: --method must be one of direct, model")
    code, _, err = _cli(capsys, "analyze", "polar", "-m", "type=slowdown")
    assert code == 1 and "no maneuvers match" in err


def test_compatibility_corrections_are_applied(filled) -> None:
    from ftdb.models import CheckResult, Maneuver

    catalog, sims = filled
    with catalog.session() as s:
        m = s.query(Maneuver).filter_by(type="roller_coaster").one()
        s.add(CheckResult(record_id=m.record_id, maneuver_id=m.id, name="compatibility",
                          verdict="pass", figures={"parameters": [
                              {"name": "ax_bias", "value": 0.05, "channel": "ax"},
                              {"name": "ax_scale", "value": 1.0, "channel": "ax"}]}))  # fmt: skip
    plain = run_polar(catalog, "type=roller_coaster", use_compatibility=False).bands[0]
    corrected = run_polar(catalog, "type=roller_coaster")
    # ax 0.05 m/s^2 lower -> CD higher by m * 0.05 / (qbar S) on every sample
    d = sims["roller_coaster"].data
    expected = float(np.mean(d.mass * 0.05 / (d.qbar * sims["roller_coaster"].s)))
    assert corrected.bands[0]["cd0"] - plain["cd0"] == pytest.approx(expected, rel=0.1)
    summary = run_summary(catalog, corrected.run_id)
    assert summary["parameters"]["corrections"] == {"ax_bias": 0.05, "ax_scale": 1.0}


def test_sidecar_mass_takes_the_configuration_mass_place(catalog, flown) -> None:
    """An aircraft file with a configuration mass 20 % low and the flown mass in each record's
    sidecar values: the polar is the true one; without the sidecar values it is not (so the
    first half can fail)."""
    from ftdb.models import Record

    definition = _aircraft_definition()
    true_mass = definition["configurations"][0]["mass"]
    definition["configurations"][0]["mass"] = 0.8 * true_mass
    catalog.add_aircraft(definition)
    sm, chans = flown["roller_coaster"]
    rec = add_maneuver_record(catalog, "ftdb-jet", "W0", sm.data.time, chans, UNITS,
                              "roller_coaster")  # fmt: skip
    low = run_polar(catalog, "type=roller_coaster aircraft=ftdb-jet").bands[0]
    assert abs(low["k"] / sm.k - 1) > 0.2  # CL 20 % low: k 1/0.8^2 too high
    with catalog.session() as s:
        r = s.get(Record, rec)
        r.meta = {**(r.meta or {}), "values": {"mass": true_mass}}
    band = run_polar(catalog, "type=roller_coaster aircraft=ftdb-jet").bands[0]
    assert abs(band["cd0"] / sm.cd0 - 1) < 0.03
    assert abs(band["k"] / sm.k - 1) < 0.05
