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


def _compat_checks(url: str, data: str) -> list[tuple]:
    """(maneuver start, verdict, method, estimated parameters) of every compatibility check."""
    from sqlalchemy import select

    from ftdb.models import CheckResult, Maneuver

    cat = Catalog(load_settings(url=url, data=data))
    with cat.session() as s:
        rows = s.execute(
            select(Maneuver.t_start, CheckResult.verdict, CheckResult.figures)
            .join(Maneuver, Maneuver.id == CheckResult.maneuver_id)
            .where(CheckResult.name == "compatibility")
            .order_by(Maneuver.t_start, Maneuver.id)
        ).all()
    cat.close()
    return [
        (t, v, f["method"], {p["name"]: p["value"] for p in f["parameters"] if p["free"]})
        for t, v, f in rows
    ]


def test_demo_on_one_worker_reports_each_step_and_matches_the_parallel_demo(
    demo_catalog: DemoCatalog, tmp_path: Path
) -> None:
    import re

    import pytest

    from app.demo import run_demo

    url = f"sqlite:///{(tmp_path / 'catalog.db').as_posix()}"
    data = (tmp_path / "store").as_posix()
    cat = Catalog(load_settings(url=url, data=data))
    lines: list[str] = []
    summary = run_demo(cat, tmp_path / "demo", quick=True, analyses=False, workers=1,
                       say=lines.append)  # fmt: skip
    cat.close()
    # one line per step, each with the seconds since the start
    assert all(re.match(r"\[ *\d+\.\d s\] ", line) for line in lines), lines
    text = "\n".join(lines)
    for step in ("simulate 2/2: ", "ingest 2/2: ", "compatibility "):
        assert step in text, text
    n_checks = len(re.findall(r"compatibility \d+/\d+: ", text))
    assert n_checks >= 2 and f"compatibility {n_checks}/{n_checks}: " in text
    assert {"simulate_s", "ingest_s", "compatibility_s", "total_s"} <= set(summary.timings)
    assert summary.task_s["simulate"] > 0 and summary.task_s["compatibility"] > 0
    assert summary.maneuvers == demo_catalog.summary["maneuvers"]
    # one thread here, worker processes in the session's demo: the same checks, same numbers
    one, parallel = _compat_checks(url, data), _compat_checks(demo_catalog.url, demo_catalog.data)
    assert len(one) == summary.maneuvers == len(parallel)
    for a, b in zip(one, parallel, strict=True):
        assert a[:3] == b[:3]
        assert a[3] == pytest.approx(b[3], rel=1e-9, abs=1e-12)


def test_demo_compatibility_tasks_balance_turbulent_maneuvers() -> None:
    from app.demo import _chunks

    mans = [(1, False), (2, False), (3, True), (4, False), (5, False), (6, False), (7, False)]
    # a turbulent maneuver (filter error) weighs four plain ones
    assert _chunks(mans) == [[1, 2, 3], [4, 5, 6, 7]]
    assert _chunks([(9, True), (10, True)]) == [[9], [10]]
    assert _chunks([]) == []
