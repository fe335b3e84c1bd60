"""The compatibility check against the catalog: stored time histories at ingest, and
`ftdb records compat` / ``run_on_record`` on records already ingested.

Truth: the demo flight's sensor errors (``ftdb demo --quick``, 6-DOF simulation, its truth
file) and the synthetic kinematic flight of tests/ingest_fixtures.py. Criterion as in
tests/test_compat_sim6dof.py (Klein & Morelli 2006, ch. 10): every injected error within 3
standard errors.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog
from ftdb.models import CheckResult, Maneuver, Record
from ftdb.runs import sensor_corrections
from ftdb.settings import load_settings
from ingest.compatibility import CompatibilityError, reconstruct, run_on_record
from ingest.compatibility.step import COMPAT_CHANNELS, config_from_profile
from ingest.pipeline import ingest_path, register_post_ingest_step
from ingest.profiles import builtin_profiles, load_profile
from tests.cli_run import run_cli
from tests.ingest_fixtures import COMPAT_PARAM_SOURCE, snapshot, write_flight


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    return run_cli(capsys, *args)


def _ingested(catalog: Catalog, tmp_path: Path, *, compat: bool) -> tuple[int, Path]:
    csv, prof, _ = write_flight(
        tmp_path / "c", duration=40.0, errors={"az_bias": 0.2, "alpha_bias": 0.02}
    )
    sidecar = {"maneuvers": [{"t_start": 2.0, "t_end": 38.0, "type": "multisine"}]}
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
    res = ingest_path(catalog, csv, profile=prof, config={"compat": "on" if compat else "off"})
    assert res.status == "ingested", res.error
    return int(res.record_id), prof


def test_stored_time_histories_are_the_reconstruction(catalog, tmp_path) -> None:
    record_id, prof = _ingested(catalog, tmp_path, compat=True)
    with catalog.session() as s:
        row = s.scalars(select(CheckResult).where(CheckResult.name == "compatibility")).one()
        m = s.get(Maneuver, row.maneuver_id)
        figures, t0, t1 = dict(row.figures), m.t_start, m.t_end
    frame = catalog.store.read_frame(figures["store_path"])
    # the pure estimator on the same samples (all compatibility channels are in one group)
    groups = catalog.read_channels(record_id, None, t0, t1)
    main_group = next(df for df in groups.values() if "ax" in df)
    chans = {c: main_group[c].to_numpy() for c in COMPAT_CHANNELS if c in main_group}
    t_ns = np.rint(main_group.index.to_numpy() * 1e9).astype(np.int64)  # as the store has it
    res = reconstruct(t_ns * 1e-9, chans, config=config_from_profile(load_profile(prof)))
    sig = res.signals()
    assert list(frame.columns) == list(sig)
    assert {"alpha_vane", "alpha_vane_reconstructed", "vtas_reconstructed"} <= set(sig)
    np.testing.assert_allclose(frame.index.to_numpy(), res.t, rtol=0, atol=1e-9)
    for name, y in sig.items():
        np.testing.assert_array_equal(frame[name].to_numpy(), y, err_msg=name)
    assert figures["parameters"] == res.summary()["parameters"]
    assert catalog.store.channel_meta(figures["store_path"])["alpha_vane"].unit == "rad"
    # the store file is referenced: gc keeps it
    assert figures["store_path"] not in catalog.gc_store(dry_run=True)


def test_ingest_failure_after_the_check_removes_its_store_files(
    catalog, tmp_path, monkeypatch
) -> None:
    import ingest.post_steps as pl

    csv, prof, _ = write_flight(tmp_path / "c", duration=20.0)
    sidecar = {"maneuvers": [{"t_start": 1.0, "t_end": 19.0, "type": "multisine"}]}
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
    seen: list[str] = []

    def after(ctx) -> None:
        seen.extend(c.figures.get("store_path") for c in ctx.extra_checks)
        raise RuntimeError("a later step failed")

    monkeypatch.setattr(pl, "POST_INGEST_STEPS", list(pl.POST_INGEST_STEPS))
    register_post_ingest_step("later", after)
    before = snapshot(catalog)
    with pytest.raises(RuntimeError, match="a later step failed"):
        ingest_path(catalog, csv, profile=prof, config={"compat": "on"})
    assert seen and all(seen)  # the check ran and wrote its file ...
    assert snapshot(catalog) == before  # ... which went with the rollback


@pytest.fixture
def demo(demo_catalog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A copy of the session's quick demo catalog as the CLI's catalog; (catalog, record id
    of the light aircraft's sortie, its truth)."""
    root = tmp_path / "demo"
    root.mkdir()
    for f in demo_catalog.root.glob("catalog.db*"):
        shutil.copy2(f, root / f.name)
    shutil.copytree(demo_catalog.data, root / "store")
    url = f"sqlite:///{(root / 'catalog.db').as_posix()}"
    monkeypatch.setenv("FTDB_URL", url)
    monkeypatch.setenv("FTDB_DATA", (root / "store").as_posix())
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    cat = Catalog(load_settings())
    with cat.session() as s:
        rec = s.scalars(select(Record).where(Record.source_name == "FTL-Q01.csv")).one()
        record_id = rec.id
    truth = json.loads((demo_catalog.demo_dir / "truth" / "FTL-Q01.truth.json").read_text())
    yield cat, record_id, truth
    cat.close()


def test_cli_whole_record_recovers_the_injected_sensor_errors(demo, capsys) -> None:
    cat, record_id, truth = demo
    errors = truth["sensors"]["errors"]
    args = ["records", "compat", str(record_id), "--whole", "--set", "attitude_biases=on"]
    code, out, err = _run([*args, "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    (check,) = data["checks"]
    assert check["maneuver_id"] is None and check["verdict"] in ("pass", "warn")
    assert len(check["figures"]["windows"]) == 3  # 180 s in 60-s windows
    params = {p["name"]: p for p in check["figures"]["parameters"] if p["window"] is None}
    for name, (channel, attr) in COMPAT_PARAM_SOURCE.items():
        p, true = params[name], float(errors[channel][attr])
        assert p["free"], name
        assert abs(p["value"] - true) < 3.0 * p["std_error"], (name, p["value"], true)
    # the analyses pick the corrections up (no maneuver check: the record's; the demo's
    # joint check of the record, which would take precedence, removed)
    joint = select(CheckResult).where(
        CheckResult.record_id == record_id, CheckResult.name == "compatibility_joint"
    )
    with cat.session() as s:
        for row in s.scalars(joint).all():
            s.delete(row)
        s.commit()
    with cat.session() as s:
        mid = s.scalars(select(Maneuver.id).where(Maneuver.record_id == record_id)).first()
    corr = sensor_corrections(cat, record_id, mid)  # the CLI's JSON: 12 significant digits
    assert corr["alpha_scale"] == pytest.approx(params["alpha_scale"]["value"], rel=1e-10)
    assert corr["q_bias"] == pytest.approx(params["q_bias"]["value"], rel=1e-10)
    frame = cat.store.read_frame(check["store_path"])
    assert {"alpha_vane", "alpha_vane_reconstructed", "vn_reconstructed"} <= set(frame.columns)
    assert check["store_path"] not in cat.gc_store(dry_run=True)
    # the table form names every check
    code, out, err = _run(args, capsys)
    assert code == 0, err
    assert "compatibility" in out and "alpha_scale" in out


def test_api_per_maneuver_with_fixed_and_explicit_free_parameters(demo) -> None:
    cat, record_id, truth = demo
    with cat.session() as s:
        mans = s.scalars(select(Maneuver).where(Maneuver.record_id == record_id)).all()
        dutch = next(m.id for m in mans if m.type == "dutch_roll")
    scale = float(truth["sensors"]["errors"]["alpha_vane"]["scale"])
    run = run_on_record(cat, record_id, maneuver_ids=[dutch], fixed={"alpha_scale": scale})
    (check,) = run.checks
    params = {p["name"]: p for p in check["figures"]["parameters"]}
    assert params["alpha_scale"] == {**params["alpha_scale"], "value": scale, "free": False}
    assert check["figures"]["fixed"] == {"alpha_scale": scale}
    free = ("ax_bias", "ay_bias", "az_bias", "p_bias", "q_bias", "r_bias", "beta_bias",
            "u0", "v0", "w0", "phi0", "theta0", "psi0", "h0")  # fmt: skip
    run = run_on_record(cat, record_id, maneuver_ids=[dutch], free=free)
    (check,) = run.checks
    got = {p["name"] for p in check["figures"]["parameters"] if p["free"]}
    assert got == set(free)
    # one check per maneuver by default, newest first for the analyses
    run = run_on_record(cat, record_id)
    assert sorted(c["maneuver_id"] for c in run.checks) == sorted(m.id for m in mans)


AIRSPEED = ("vtas_bias", "vtas_scale")


def test_priors_from_the_whole_record(demo, capsys) -> None:
    """``--priors whole``: the whole-record fit first, then each maneuver with its sensor
    estimates as priors. A maneuver that cannot identify the airspeed parameters gets them
    fixed at the record values (not nominal, as without priors); what it identifies stays
    within 3 standard errors (those include the priors' consider part) of the demo truth."""
    cat, record_id, truth = demo
    errors = truth["sensors"]["errors"]
    base = ["records", "compat", str(record_id), "--set", "attitude_biases=on", "--json"]
    code, out, err = _run([*base, "--priors", "whole"], capsys)
    assert code == 0, err
    record, *mans = json.loads(out)["checks"]
    assert record["maneuver_id"] is None and len(record["figures"]["windows"]) == 3
    assert record["store_path"] and mans and all(m["maneuver_id"] for m in mans)
    prior = {p["name"]: p for p in record["figures"]["parameters"] if p["window"] is None}
    fixed_at_prior = 0
    for m in mans:
        f = m["figures"]
        assert f["priors"] == f"record check {record['id']}", f.get("priors")
        assert f["method"] == "output_error"
        # sensors only (with the pitot calibration: the demo record has qc and ps)
        assert set(f["prior_std_errors"]) == set(COMPAT_PARAM_SOURCE) | {"qc_bias", "qc_scale"}
        for name, se in f["prior_std_errors"].items():
            assert se == prior[name]["std_error"], name
        for p in f["parameters"]:
            if p["name"] not in COMPAT_PARAM_SOURCE:
                continue
            channel, attr = COMPAT_PARAM_SOURCE[p["name"]]
            true = float(errors[channel][attr])
            if p["free"]:
                assert abs(p["value"] - true) < 3.0 * p["std_error"], (m["maneuver_id"], p)
            elif p["name"] in AIRSPEED and p["reason"]:
                assert p["value"] == prior[p["name"]]["value"], p
                fixed_at_prior += 1
    assert fixed_at_prior >= 1  # the demo's doublet cannot separate the airspeed errors
    assert prior["vtas_bias"]["value"] != 0.0 and prior["vtas_scale"]["value"] != 1.0
    # without priors nothing changes: maneuver checks only, airspeed fixed at nominal
    code, out, err = _run(base, capsys)
    assert code == 0, err
    plain = json.loads(out)["checks"]
    assert [c["maneuver_id"] for c in plain] == [m["maneuver_id"] for m in mans]
    nominal = 0
    for c in plain:
        assert "priors" not in c["figures"] and "prior_std_errors" not in c["figures"]
        for p in c["figures"]["parameters"]:
            if p["name"] in AIRSPEED and not p["free"]:
                assert p["value"] == {"vtas_bias": 0.0, "vtas_scale": 1.0}[p["name"]]
                nominal += 1
    assert nominal >= 1
    # the table names where the priors came from
    code, out, err = _run(
        base[:-1] + ["--priors", "whole", "-m", str(mans[0]["maneuver_id"])], capsys
    )
    assert code == 0, err
    assert "record check" in out


def test_priors_from_the_profile(demo) -> None:
    """``[compatibility] priors = "whole"`` in the profile does the same as the argument;
    ``priors="none"`` overrides it, and ``--whole`` ignores it."""
    cat, record_id, _ = demo
    with cat.session() as s:
        rec = s.get(Record, record_id)
        prof = load_profile(builtin_profiles()[rec.profile_name])
    prof = dataclasses.replace(prof, compatibility={**prof.compatibility, "priors": "whole"})
    run = run_on_record(cat, record_id, profile=prof)
    assert run.checks[0]["maneuver_id"] is None
    assert run.checks[1]["figures"]["priors"] == f"record check {run.checks[0]['id']}"
    run = run_on_record(cat, record_id, profile=prof, priors="none")
    assert all(c["maneuver_id"] and "priors" not in c["figures"] for c in run.checks)
    run = run_on_record(cat, record_id, profile=prof, whole_record=True)
    assert len(run.checks) == 1 and run.checks[0]["maneuver_id"] is None


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--maneuvers", "OTHER"], "belongs to record"),
        (["--free", "ax_bias,alpha_bais"], "parameters alpha_bais: unknown parameter"),
        (["--fix", "wind_x=0"], "parameters wind_x: unknown parameter"),
        (["--set", "attitude_bias=on"], "unknown setting 'attitude_bias'"),
        (["--set", "attitude_biases=maybe"], "expected on or off"),
        (["--whole", "--maneuvers", "OTHER"], "not both"),
        (["--free", "ax_bias,h0,h_bias"], ": parameters h_bias, h0: these parameters cannot"),
        (["--free", "u0", "--fix", "u0=50"], "both free and fixed"),
        (["--priors", "other"], "priors 'other': expected one of none, whole"),
        (["--priors", "whole", "--whole"], "priors from the whole record are for maneuvers"),
    ],
)
def test_bad_requests_give_one_line_and_write_nothing(demo, capsys, extra, message) -> None:
    cat, record_id, _ = demo
    with cat.session() as s:
        other = s.scalars(select(Maneuver.id).where(Maneuver.record_id != record_id)).first()
    extra = [str(other) if a == "OTHER" else a for a in extra]
    before = snapshot(cat)
    code, out, err = _run(["records", "compat", str(record_id), *extra], capsys)
    assert code == 1 and out == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert snapshot(cat) == before


def test_unknown_record_and_profile_not_built_in(catalog, tmp_path, capsys) -> None:
    before = snapshot(catalog)
    code, _, err = _run(["records", "compat", "99"], capsys)
    assert code == 1 and err == "error: no record 99\n"
    record_id, prof = _ingested(catalog, tmp_path, compat=False)
    before = snapshot(catalog)
    with pytest.raises(CompatibilityError, match="not built in: give it"):
        run_on_record(catalog, record_id)
    assert snapshot(catalog) == before
    run = run_on_record(catalog, record_id, profile=prof)
    assert len(run.checks) == 1 and run.checks[0]["store_path"]


def test_auto_falls_back_to_output_error_when_the_filter_cannot_run(demo, monkeypatch) -> None:
    """``method=auto`` on a maneuver flagged turbulent: when the filter-error fit cannot run
    (here: made to raise), the maneuver is still checked by output error and the stored
    reason says why; ``method=filter_error`` asked for explicitly stores the failure."""
    from ingest.compatibility import method as method_mod

    cat, record_id, _ = demo
    with cat.session() as s:
        m = s.scalars(select(Maneuver).where(Maneuver.record_id == record_id)).first()
        m.quality_flags = [*(m.quality_flags or []), "turbulence"]
        mid = m.id

    def cannot(*_args, **_kwargs):
        raise CompatibilityError("parameters u0, wind_n cannot be told apart")

    monkeypatch.setattr(method_mod, "run_filter_error", cannot)

    def stored() -> CheckResult:
        with cat.session() as s:
            rows = s.scalars(
                select(CheckResult)
                .where(CheckResult.maneuver_id == mid, CheckResult.name == "compatibility")
                .order_by(CheckResult.id)
            ).all()
            s.expunge_all()
            return rows[-1]

    run_on_record(cat, record_id, maneuver_ids=[mid], settings={"method": "auto"})
    row = stored()
    assert row.figures["method"] == "output_error" and "parameters" in row.figures
    assert "filter error could not run" in row.figures["method_reason"]
    assert "cannot be told apart" in row.figures["method_reason"]
    run_on_record(cat, record_id, maneuver_ids=[mid], settings={"method": "filter_error"})
    row = stored()
    assert row.verdict == "fail" and row.figures["method"] == "filter_error"
    assert "cannot be told apart" in row.figures["error"]
