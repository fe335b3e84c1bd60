"""A small simulated flight set for the aero-database tests, built once per test session.

One ftdb-light sortie (demo sensors, calm air) at three clean flight conditions (1500 m at
66, 60 and 52 m/s): a 3-2-1-1 short period at each, a Dutch roll at 60 m/s; held out for the
proof of match: a short-period doublet at 60 m/s and an aileron doublet at 52 m/s.
The derivatives job runs one output-error run per build maneuver and a reviewer accepts each.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

AIRCRAFT = "ftdb-light"
FLIGHT = "FTL-AERO"
#: The reviewer who accepts the runs (the catalog's creator is their author).
REVIEWER = "aero-reviewer"
BUILD_MODEL = {"short_period_3211": "short_period", "dutch_roll": "lateral"}


@dataclass(frozen=True)
class AeroSet:
    """Where the set lives, its run ids and maneuver ids, and the simulator's truth."""

    root: Path
    url: str
    data: str
    runs: dict[int, str]
    build_maneuvers: list[int]
    held_out: list[int]
    truth: dict[str, Any]


_CACHE: dict[str, AeroSet] = {}


def aero_set(root: Path) -> AeroSet:
    """The set under ``root`` (built on first call in the process)."""
    if "set" in _CACHE:
        return _CACHE["set"]
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.catalog import Catalog
    from ftdb.query import query_maneuvers
    from ftdb.reviews import add_review
    from ftdb.settings import load_settings
    from ftdb.sim import demo as sim_demo
    from ftdb.sim.definition import aircraft_toml
    from ftdb.sim.fleet import AIRCRAFT as FLEET
    from ftdb.sim.sortie import Leg, SortiePlan
    from ftdb.users import add_user
    from ingest.pipeline import ingest_paths

    for sub in ("aircraft", "flights", "truth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    ac_file = root / "aircraft" / f"{AIRCRAFT}.toml"
    ac_file.write_text(aircraft_toml(FLEET[AIRCRAFT], sim_demo.sensor_positions(AIRCRAFT)))
    plan = SortiePlan(
        FLIGHT,
        (Leg(1500.0, 66.0, "clean", ("short_period_3211",)),
         Leg(1500.0, 60.0, "clean", ("short_period_3211", "dutch_roll", "short_period_doublet")),
         Leg(1500.0, 52.0, "clean", ("short_period_3211", "aileron_doublet"))),
        wind=(3.0, -2.0, 0.0), crew=("A. Pilot",), notes="aero database test set",
    )  # fmt: skip
    if hasattr(sim_demo, "write_flight"):
        sim_demo.write_flight(sim_demo.FlightJob(root, 0, AIRCRAFT, plan, None, 11))
    else:  # the older private name
        sim_demo._flight_job((root, 0, AIRCRAFT, plan, None, 11))
    truth = json.loads((root / "truth" / f"{FLIGHT}.truth.json").read_text())
    url = f"sqlite:///{(root / 'catalog.db').as_posix()}"
    data = (root / "store").as_posix()
    cat = Catalog(load_settings(url=url, data=data))
    cat.init()
    cat.add_aircraft_file(ac_file, replace=True)
    results = ingest_paths(cat, [root / "flights"], config={"compat": "on"})
    assert all(r.status == "ingested" for r in results), [r.error for r in results]
    mans = query_maneuvers(cat, with_runs=False).sort_values("t_start")
    kinds = [m["kind"] for m in truth["maneuvers"]]
    assert len(mans) == len(kinds), (list(mans["type"]), kinds)
    add_user(cat, REVIEWER, "reviewer")  # accepts the runs (four eyes: not their author)
    runs, build, held = {}, [], []
    for mid, kind, found in zip(mans["id"], kinds, mans["type"], strict=True):
        assert found == sim_demo_type(kind), (int(mid), kind, found)
        if kind not in BUILD_MODEL:
            held.append(int(mid))
            continue
        res = run_derivatives(cat, [int(mid)], model=BUILD_MODEL[kind], method="oe")
        add_review(cat, res.run_id, "accepted", "test set", user=REVIEWER)
        runs[res.run_id] = BUILD_MODEL[kind]
        build.append(int(mid))
    cat.close()
    _CACHE["set"] = AeroSet(root, url, data, runs, build, held, truth)
    return _CACHE["set"]


def sim_demo_type(kind: str) -> str:
    """The maneuver type segmentation gives a demo maneuver kind."""
    from app.demo import KIND_TYPE

    return KIND_TYPE.get(kind, kind)


def catalog_copy(src: AeroSet, dest: Path) -> tuple[str, str]:
    """(url, data) of a copy of the set's catalog file (same store) under ``dest``."""
    import shutil

    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(src.root / "catalog.db", dest / "catalog.db")
    return f"sqlite:///{(dest / 'catalog.db').as_posix()}", src.data


def truth_clean(st: AeroSet) -> dict[str, float]:
    """The simulator's exact aerodynamic terms of the clean configuration."""
    return dict(st.truth["aero"]["clean"])
