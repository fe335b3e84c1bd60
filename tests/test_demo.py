"""`ftdb demo --quick` end to end: simulated files, catalog, ingest, maneuvers, analyses."""

from __future__ import annotations

import json
from pathlib import Path

from ftdb.catalog import Catalog
from ftdb.settings import load_settings
from tests.conftest import DemoCatalog
from tests.test_cli_core import run


def test_demo_quick_builds_a_catalog(demo_catalog: DemoCatalog) -> None:
    summary = demo_catalog.summary
    assert sorted(summary["aircraft"]) == ["ftdb-jet", "ftdb-light"]
    assert {r["status"] for r in summary["ingested"]} == {"ingested"}
    cat = Catalog(load_settings(url=demo_catalog.url, data=demo_catalog.data))
    truth = sorted((demo_catalog.demo_dir / "truth").glob("*.truth.json"))
    flights = cat.list_flights()
    assert len(flights) == len(truth) >= 2
    assert all(f["records"] == 1 for f in flights)
    # the truth stays out of the catalog: ingest never read it
    assert not any("truth" in r["source_name"] for r in cat.list_records())
    # every simulated maneuver was found (segmentation runs inside ingest)
    n_truth = sum(len(json.loads(f.read_text())["maneuvers"]) for f in truth)
    assert summary["maneuvers"] == n_truth
    # planned test points: the flown ones are matched, the extra one stays planned
    for counts in summary["coverage"].values():
        assert counts["planned"] >= 1 and counts["flown"] + counts["accepted"] >= 1
    # analyses wrote their runs back
    assert summary["runs"] and all(r["status"] in ("done", "warn") for r in summary["runs"])
    assert all(r["warnings"] for r in summary["runs"] if r["status"] == "warn")
    cat.close()


def test_demo_command_recognises_files_already_ingested(
    demo_catalog: DemoCatalog, settings_env: str, tmp_path: Path, capsys
) -> None:
    code, stdout, err = run(
        capsys, "demo", "--quick", "--no-analyses", "--data-dir", str(tmp_path / "demo"), "--json"
    )
    assert code == 0, err
    first = json.loads(stdout)
    assert {r["status"] for r in first["ingested"]} == {"ingested"}
    # the same seed writes the same bytes: the files of the session's demo are recognised too
    code, stdout, _ = run(capsys, "ingest", str(demo_catalog.demo_dir / "flights"), "--json")
    assert code == 0
    assert {r["status"] for r in json.loads(stdout)["results"]} == {"skipped"}
