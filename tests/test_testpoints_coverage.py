"""Coverage (ftdb.testpoints.coverage, SQL aggregates) equals a brute-force evaluation of the
documented rules over every maneuver, run and review loaded with the ORM."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sqlalchemy import select, update

from ftdb.catalog import Catalog, CatalogError
from ftdb.models import AnalysisRun, Estimate, Maneuver, Review, RunInput, TestPoint
from ftdb.testpoints import QUALITY_THRESHOLD, coverage, import_matrix, match
from tests.catalog_fill import TYPES, fill

VERDICTS = ("accepted", "rejected", "repeat")


def _campaign(catalog: Catalog, name: str, aircraft: str, rng: np.random.Generator) -> None:
    points = []
    for k in range(40):
        point: dict[str, Any] = {
            "name": f"{name}-{k}",
            "maneuver_type": TYPES[k % len(TYPES)],
            "altitude": float(rng.uniform(500, 9000)),
            "altitude_tol": 1500.0,
            "config": [{}, {"gear": "up"}, {"flaps": "30", "gear": "down"}][k % 3],
        }
        if k % 4 == 3:  # CAS points
            point |= {"vcas": float(rng.uniform(40, 200)), "vcas_tol": 25.0}
        else:
            point |= {"mach": float(rng.uniform(0.1, 0.8)), "mach_tol": 0.1}
        points.append(point)
    import_matrix(catalog, name, points, aircraft=aircraft)


def _random_runs(catalog: Catalog, rng: np.random.Generator) -> None:
    """Runs over 1-3 random maneuvers (matched or not), with 0-3 run-level reviews and some
    estimate-level reviews that must not count."""
    with catalog.session() as s:
        user = catalog.get_user(s, "rev")
        mids = list(s.scalars(select(Maneuver.id)))
        matched = list(s.scalars(select(Maneuver.id).where(Maneuver.test_point_id.is_not(None))))
        for _ in range(150):
            pool = matched if rng.uniform() < 0.8 else mids
            chosen = {int(m) for m in rng.choice(pool, int(rng.integers(1, 4)))}
            run = AnalysisRun(kind="derivatives", status="done")
            s.add(run)
            s.flush()
            for mid in chosen:
                s.add(RunInput(run_id=run.id, maneuver_id=mid))
            est = Estimate(run_id=run.id, parameter="Cma", value=-0.8)
            s.add(est)
            s.flush()
            for _ in range(int(rng.integers(0, 4))):
                s.add(Review(run_id=run.id, verdict=str(rng.choice(VERDICTS)), reviewer_id=user.id))
                s.flush()
            if rng.uniform() < 0.3:
                s.add(
                    Review(
                        run_id=run.id,
                        estimate_id=est.id,
                        verdict=str(rng.choice(VERDICTS)),
                        reviewer_id=user.id,
                    )
                )
                s.flush()


def _brute_force(catalog: Catalog, campaign: str, threshold: float) -> list[dict[str, Any]]:
    """The rules of ftdb.testpoints, evaluated over every row in Python."""
    with catalog.session() as s:
        camp = _campaign_orm(s, campaign)
        ac_name = None if camp.aircraft_id is None else catalog.aircraft(s, camp.aircraft_id).name
        maneuvers = list(s.scalars(select(Maneuver)))
        inputs = list(s.scalars(select(RunInput)))
        reviews = sorted(s.scalars(select(Review)), key=lambda r: r.id)
        latest = {r.run_id: r.verdict for r in reviews if r.estimate_id is None}
        rows = []
        for tp in sorted(camp.test_points, key=lambda t: t.id):
            ms = [m for m in maneuvers if m.test_point_id == tp.id]
            mids = {m.id for m in ms}
            runs = sorted({ri.run_id for ri in inputs if ri.maneuver_id in mids})
            verdicts = [latest.get(r) for r in runs]
            qualities = [m.quality for m in ms if m.quality is not None]
            all_low = len(qualities) == len(ms) and all(q < threshold for q in qualities)
            if not ms:
                status = "planned"
            elif "accepted" in verdicts:
                status = "accepted"
            elif all_low or (runs and all(v in ("rejected", "repeat") for v in verdicts)):
                status = "repeat"
            else:
                status = "flown"
            rows.append(
                {
                    "test_point_id": tp.id,
                    "campaign": camp.name,
                    "aircraft": ac_name,
                    "name": tp.name,
                    "maneuver_type": tp.maneuver_type,
                    "altitude": tp.altitude,
                    "mach": tp.mach,
                    "vcas": tp.vcas,
                    "configuration": tp.configuration,
                    "input_design_id": tp.input_design_id,
                    "maneuvers": sorted(mids),
                    "best_quality": max(qualities) if qualities else None,
                    "runs": runs,
                    "status": status,
                }
            )
        return rows


def _campaign_orm(s: Any, name: str) -> Any:
    from ftdb.models import Campaign

    return s.scalar(select(Campaign).where(Campaign.name == name))


@pytest.mark.parametrize("seed", [0, 1])
def test_coverage_equals_brute_force(catalog: Catalog, seed: int) -> None:
    rng = np.random.default_rng(seed)
    fill(catalog, n_maneuvers=600, seed=seed)
    _campaign(catalog, "camp-a", "ac-a", rng)
    _campaign(catalog, "camp-b", "ac-b", rng)
    match(catalog, "camp-a")
    match(catalog, "camp-b")
    with catalog.session() as s:  # some maneuvers without a quality score
        s.execute(update(Maneuver).where(Maneuver.id % 7 == 0).values(quality=None))
    _random_runs(catalog, rng)
    statuses = set()
    for name in ("camp-a", "camp-b"):
        for threshold in (QUALITY_THRESHOLD, 0.2, 0.95):
            expected = _brute_force(catalog, name, threshold)
            got = coverage(catalog, name, quality_threshold=threshold)
            assert got == expected
            statuses |= {r["status"] for r in got}
        bare = coverage(catalog, name, configuration=False)
        assert all(r["configuration"] is None for r in bare)
        full = coverage(catalog, name)
        assert [r | {"configuration": None} for r in full] == bare
        with catalog.session() as s:
            camp_id = s.scalar(select(TestPoint.campaign_id).where(TestPoint.name == f"{name}-0"))
        assert coverage(catalog, camp_id) == full  # by id as by name
    assert statuses == {"planned", "flown", "accepted", "repeat"}  # every branch was exercised


def test_coverage_of_empty_and_unknown_campaign(catalog: Catalog) -> None:
    import_matrix(catalog, "empty", [])
    assert coverage(catalog, "empty") == []
    with pytest.raises(CatalogError, match="no campaign 'nope'"):
        coverage(catalog, "nope")
    with pytest.raises(CatalogError, match="no campaign 999"):
        coverage(catalog, 999)
