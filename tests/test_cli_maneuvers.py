"""`ftdb maneuvers` and `ftdb testpoints` on a filled catalog."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from ftdb.catalog import Catalog
from ftdb.query import query_maneuvers
from tests.catalog_fill import fill
from tests.test_cli_core import run


def test_query_json_csv_and_label(catalog: Catalog, capsys, tmp_path: Path) -> None:
    fill(catalog, n_maneuvers=120)
    code, out, _ = run(
        capsys,
        "maneuvers",
        "query",
        "--type",
        "short_period",
        "--mach",
        "0.2:0.6",
        "--alt",
        "1000:",
        "--config",
        "gear=up",
        "--json",
    )
    rows = json.loads(out)
    assert code == 0 and rows
    assert all(r["type"] == "short_period" and 0.2 <= r["mach"] <= 0.6 for r in rows)
    assert all(r["altitude"] >= 1000 and r["gear"] == "up" for r in rows)
    code, out, _ = run(capsys, "maneuvers", "query", "--type", "short_period", "--csv")
    n_csv = len(list(csv.DictReader(io.StringIO(out))))
    assert n_csv == len(query_maneuvers(catalog, type="short_period"))
    mid = rows[0]["id"]
    code, out, _ = run(capsys, "maneuvers", "label", str(mid), "--type", "phugoid")
    assert code == 0 and "short_period -> phugoid" in out
    code, out, _ = run(capsys, "maneuvers", "show", str(mid), "--json")
    assert json.loads(out)["type"] == "phugoid" and json.loads(out)["source"] == "manual"
    code, _, err = run(capsys, "maneuvers", "query", "--mach", "fast")
    assert code == 2 and "LO:HI" in err


def test_testpoints_import_and_coverage(catalog: Catalog, capsys, tmp_path: Path) -> None:
    fill(catalog, n_maneuvers=300)
    f = tmp_path / "m.csv"
    f.write_text(
        "name,maneuver_type,altitude,altitude_tol,mach,mach_tol,config.gear\n"
        "A,short_period,5000,3000,0.45,0.3,up\nB,dutch_roll,20000,100,0.5,0.01,up\n"
    )
    code, out, _ = run(capsys, "testpoints", "import", "camp", str(f), "--aircraft", "ac-a")
    assert code == 0 and "matched" in out
    code, out, _ = run(capsys, "testpoints", "coverage", "camp", "--json")
    data = json.loads(out)
    status = {r["name"]: r["status"] for r in data["test_points"]}
    assert status["B"] == "planned" and status["A"] in ("flown", "repeat")
    assert sum(data["summary"].values()) == 2
