"""`ftdb ingest` and `ftdb profiles`: JSON summaries, exit status, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli_run import run_cli
from tests.ingest_fixtures import write_flight


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    return run_cli(capsys, *args)


def test_ingest_json_then_skip_then_force(catalog, tmp_path: Path, capsys) -> None:
    csv, prof, _ = write_flight(tmp_path / "d", duration=5.0)
    code, out, err = _run(["ingest", str(csv), "--profile", str(prof), "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert data["ingested"] == 1 and data["failed"] == 0
    r = data["results"][0]
    assert r["status"] == "ingested" and r["channels"] > 20 and r["duration_s"] == 5.0
    assert set(r["checks"]) == {"pass", "warn", "fail"}
    code, out, _ = _run(["ingest", str(csv), "--profile", str(prof), "--json"], capsys)
    assert code == 0 and json.loads(out)["skipped"] == 1
    code, out, _ = _run(
        ["ingest", str(csv), "--profile", str(prof), "--force", "--json", "-c", "checks=off"],
        capsys,
    )
    res = json.loads(out)["results"][0]
    assert code == 0 and res["version"] == 2 and res["checks"] == {"pass": 0, "warn": 0, "fail": 0}


def test_ingest_table_and_failures(catalog, tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "250")  # rich table wide enough not to wrap file names
    csv, prof, _ = write_flight(tmp_path / "d", duration=3.0)
    bad = tmp_path / "d" / "zz_bad.csv"
    bad.write_text("time,q\ns,rad/s\n0,1\n0.01,x\n")
    code, out, err = _run(["ingest", str(tmp_path / "d"), "--profile", str(prof)], capsys)
    assert code == 1
    assert "flight.csv" in out and "ingested" in out and "failed" in out
    lines = err.strip().splitlines()
    assert lines == [f"error: {bad}, channel 'q', row 4: text in numeric column: 'x'"]


def test_ingest_usage_errors(catalog, tmp_path: Path, capsys) -> None:
    code, _out, err = _run(["ingest", str(tmp_path / "nope.csv")], capsys)
    assert code == 1 and "no such file or folder" in err and len(err.strip().splitlines()) == 1
    csv, prof, _ = write_flight(tmp_path / "d", duration=1.0)
    code, _out, err = _run(["ingest", str(csv), "--config", "novalue"], capsys)
    assert code == 2 and "KEY=VALUE" in err  # a usage error


def test_profiles_check_list_show(catalog, tmp_path: Path, capsys) -> None:
    csv, prof, _ = write_flight(tmp_path / "d", duration=1.0)
    code, out, err = _run(["profiles", "check", str(prof), str(csv), "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    status = {c["source"]: c["status"] for c in data["channels"]}
    assert status["PS"] == "mapped" and status["BUS_V"] == "unmapped"
    assert data["mapped"] == 18 and data["unmapped"] == 2 and data["missing"] == 0
    # the demo profile on this file: its channels are absent
    code, out, err = _run(["profiles", "check", "ftdb-light", str(csv), "--json"], capsys)
    assert code == 1 and "absent from the file" in err and len(err.strip().splitlines()) == 1
    listed = {c["source"]: c["status"] for c in json.loads(out)["channels"]}
    assert listed["AOA_VANE"] == "missing" and listed["PS"] == "unmapped"
    code, out, _ = _run(["profiles", "list", "--json"], capsys)
    assert {p["name"] for p in json.loads(out)} >= {"ftdb-light", "ftdb-jet"}
    code, out, _ = _run(["profiles", "show", "ftdb-jet", "--json"], capsys)
    shown = json.loads(out)
    assert code == 0 and shown["positions"]["alpha_vane"] == [7.2, 0.0, 0.35]
    # the jet records its elevator trailing edge up positive: a convention, not a sign flip
    assert shown["sign_convention"]["elevator"] == "trailing_edge_up_positive"
    assert {c["source"]: c["sign"] for c in shown["channels"]}["ELEV_POS"] == 1


@pytest.mark.parametrize("args", [["ingest", "--help"], ["profiles", "--help"]])
def test_help(args, capsys) -> None:
    code, out, _ = _run(args, capsys)
    assert code == 0 and "Usage" in out
