"""The joint compatibility fit against the catalog: ``ftdb records compat --joint``, the
stored per-group results, the ingest step and the corrections the analyses apply.

Truth: the quick demo's light-aircraft sortie (``ftdb demo --quick``: short period, Dutch
roll and roller coaster in calm air, constant wind, the demo sensors' injected errors in its
truth file). With attitude biases free (as the whole-record test of
tests/test_compat_catalog.py) every injected sensor error must lie within 3 standard errors
of the joint estimate. The ingest case uses the kinematic flight of tests/ingest_fixtures.py
(az bias 0.2 m/s^2, alpha bias 0.02 rad) cut into two sidecar maneuvers.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from sqlalchemy import select

from ftdb.models import CheckResult, Maneuver
from ftdb.runs import recorded_corrections, sensor_corrections
from ingest.compatibility import CompatibilityError
from ingest.compatibility.joint_step import CHECK_NAME, run_joint
from ingest.pipeline import ingest_path
from tests.ingest_fixtures import COMPAT_PARAM_SOURCE, write_flight
from tests.test_compat_catalog import _run, demo  # noqa: F401 - the copied demo catalog


def test_cli_joint_over_the_sortie(demo, capsys) -> None:  # noqa: F811
    cat, record_id, truth = demo
    errors = truth["sensors"]["errors"]
    args = ["records", "compat", str(record_id), "--joint", "--set", "attitude_biases=on"]
    code, out, err = _run([*args, "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    with cat.session() as s:
        mids = sorted(s.scalars(select(Maneuver.id).where(Maneuver.record_id == record_id)))
    assert sorted(data["maneuvers"]) == mids and data["records"] == [record_id]
    groups = {c["group"]: c for c in data["checks"]}
    assert {"vanes", "airspeed", "accelerometers", "gyros", "attitude"} <= set(groups)
    params = {}
    for c in data["checks"]:
        f = c["figures"]
        assert f["joint"] and f["records"] == [record_id] and sorted(f["maneuvers"]) == mids
        assert c["verdict"] in ("pass", "warn"), [k["message"] for k in f["checks"]]
        for p in f["parameters"]:
            params[p["name"]] = p
            assert sum(p["information"].values()) == pytest.approx(1.0, abs=1e-4)
            assert set(p["information"]) == {str(m) for m in mids}
    for name, (channel, attr) in COMPAT_PARAM_SOURCE.items():
        p, true = params[name], float(errors[channel][attr])
        assert p["free"], name
        assert abs(p["value"] - true) < 3.0 * p["std_error"], (name, p["value"], true)
    # the analyses apply the joint values, and say so
    corr = sensor_corrections(cat, record_id, mids[0])  # the CLI's JSON: 12 digits
    assert corr["alpha_scale"] == pytest.approx(params["alpha_scale"]["value"], rel=1e-10)
    rec = recorded_corrections(cat, record_id, mids[0])
    ids = sorted(c["id"] for c in data["checks"])
    assert sorted(rec["compat_source"]["joint_checks"]) == ids
    # the table form
    code, out, err = _run(args, capsys)
    assert code == 0, err
    assert "vanes" in out and "alpha_scale" in out


def test_joint_takes_precedence_over_single_checks(demo) -> None:  # noqa: F811
    cat, record_id, _ = demo
    from ingest.compatibility import run_on_record

    run_on_record(cat, record_id, whole_record=True)
    with cat.session() as s:
        mid = s.scalars(select(Maneuver.id).where(Maneuver.record_id == record_id)).first()
    single = sensor_corrections(cat, record_id, mid)
    run = run_joint(cat, record_ids=[record_id], sharing={"gyros": "maneuver"})
    after = recorded_corrections(cat, record_id, mid)
    vanes = next(c for c in run.checks if c["group"] == "vanes")
    p = {q["name"]: q["value"] for q in vanes["figures"]["parameters"]}
    assert after["alpha_scale"] == p["alpha_scale"] != single["alpha_scale"]
    # gyros per maneuver: this maneuver's own values
    gyro = next(c for c in run.checks if c["group"] == "gyros" and c["key"] == f"maneuver {mid}")
    q_bias = next(q for q in gyro["figures"]["parameters"] if q["name"] == "q_bias")
    assert q_bias["maneuver_id"] == mid and after["q_bias"] == q_bias["value"]
    assert after["compat_source"]["checks"]  # the whole-record check gives what is left
    # an analysis applies them and records where they came from
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.runs import run_summary

    with cat.session() as s:
        q = select(Maneuver.id).where(Maneuver.record_id == record_id)
        sp = s.scalars(q.where(Maneuver.type == "short_period")).first()
    res = run_derivatives(cat, [sp], method="ee")
    p = run_summary(cat, res.run_id)["parameters"]
    used = p["corrections_by_maneuver"][str(sp)]
    assert p["corrected"] and used["alpha_scale"] == pytest.approx(after["alpha_scale"])
    assert set(used["compat_source"]["joint_checks"]) <= {c["id"] for c in run.checks}


def test_bad_joint_requests_are_refused(demo, capsys) -> None:  # noqa: F811
    cat, record_id, _ = demo
    with cat.session() as s:  # the demo's own joint checks
        before = len(s.scalars(select(CheckResult).where(CheckResult.name == CHECK_NAME)).all())
    code, _, err = _run(["records", "compat", str(record_id), str(record_id)], capsys)
    assert code != 0 and "add --joint" in err
    args = ["records", "compat", str(record_id), "--joint", "--share", "vane=flight"]
    code, _, err = _run(args, capsys)
    assert code != 0 and "unknown sensor group 'vane'" in err
    with pytest.raises(CompatibilityError, match="give one of"):
        run_joint(cat)
    with pytest.raises(CompatibilityError, match="no flight 'nope'"):
        run_joint(cat, flight="nope")
    with cat.session() as s:
        after = s.scalars(select(CheckResult).where(CheckResult.name == CHECK_NAME)).all()
    assert len(after) == before  # refused requests store nothing


def test_joint_fit_at_ingest(catalog, tmp_path: Path) -> None:
    csv, prof, _ = write_flight(
        tmp_path / "j", duration=40.0, errors={"az_bias": 0.2, "alpha_bias": 0.02}
    )
    prof.write_text(prof.read_text() + '\n[compatibility]\njoint = true\n\n'
                    '[compatibility.sharing]\nvanes = "flight"\n')  # fmt: skip
    sidecar = {
        "maneuvers": [
            {"t_start": 1.0, "t_end": 20.0, "type": "multisine"},
            {"t_start": 20.0, "t_end": 39.0, "type": "multisine"},
        ],
        "calm_air": True,
    }
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
    res = ingest_path(catalog, csv, profile=prof, config={"compat": "on"})
    assert res.status == "ingested", res.error
    with catalog.session() as s:
        rows = s.scalars(select(CheckResult).where(CheckResult.name == CHECK_NAME)).all()
        figs = {r.channel: dict(r.figures) for r in rows}
    assert {"vanes", "accelerometers", "gyros"} <= set(figs)
    assert figs["vanes"]["scope"] == "flight" and figs["vanes"]["run"] == "ingest"
    assert len(figs["vanes"]["maneuvers"]) == 2
    p = {q["name"]: q for q in figs["accelerometers"]["parameters"]}
    assert abs(p["az_bias"]["value"] - 0.2) < 3 * p["az_bias"]["std_error"]
    per = figs["vanes"]["fit"]["per_maneuver"][0]["parameters"]
    assert per["wind_n"] == [0.0, None]  # sidecar calm_air: wind held at zero
