"""Maneuver query: results equal a brute-force filter of the same data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from sqlalchemy import select, update

from ftdb.catalog import Catalog, CatalogError
from ftdb.models import AnalysisRun, Maneuver, RunInput
from ftdb.query import COLUMNS, ManeuverFilter, explain, parse_range, query_maneuvers
from tests.catalog_fill import TYPES, fill


def _brute(df, f: ManeuverFilter):
    keep = np.ones(len(df), bool)
    if f.type:
        keep &= df["type"].isin([f.type] if isinstance(f.type, str) else f.type).to_numpy()
    if f.aircraft:
        keep &= (df["aircraft"] == f.aircraft).to_numpy()
    for key, (lo, hi) in (f.conditions or {}).items():
        col = df[key].to_numpy(dtype=float)
        if lo is not None:
            keep &= col >= lo
        if hi is not None:
            keep &= col <= hi
    if f.quality:
        lo, hi = f.quality
        q = df["quality"].to_numpy(dtype=float)
        keep &= (q >= lo if lo is not None else True) & (q <= hi if hi is not None else True)
    for key, val in (f.config or {}).items():
        if key in ("flaps", "flaps_deg"):
            keep &= (df["flaps_deg"] == float(val)).to_numpy()
        else:
            keep &= (df[key if key != "name" else "configuration"] == val).to_numpy()
    return sorted(df["id"][keep].tolist())


def test_query_equals_brute_force(catalog: Catalog) -> None:
    fill(catalog, n_maneuvers=600)
    everything = query_maneuvers(catalog)
    assert len(everything) == 600
    rng = np.random.default_rng(3)
    for _ in range(25):
        lo = float(rng.uniform(0.1, 0.6))
        alo = float(rng.uniform(500, 6000))
        f = ManeuverFilter(
            type=str(rng.choice(TYPES)) if rng.random() < 0.8 else None,
            aircraft=str(rng.choice(["ac-a", "ac-b"])) if rng.random() < 0.5 else None,
            conditions={"mach": (lo, lo + 0.2), "altitude": (alo, None)},
            quality=(float(rng.uniform(0, 0.8)), None) if rng.random() < 0.5 else None,
            config={"flaps": "0", "gear": "up"} if rng.random() < 0.5 else None,
        )
        got = sorted(query_maneuvers(catalog, f)["id"].tolist())
        assert got == _brute(everything, f)
        assert got, "filters too tight to test anything"  # the random data covers every case


def test_range_parsing_and_bad_keys(catalog: Catalog) -> None:
    assert parse_range("0.5:0.7") == (0.5, 0.7)
    assert parse_range("0.7:") == (0.7, None)
    assert parse_range(":3000") == (None, 3000.0)
    with pytest.raises(CatalogError, match="LO:HI"):
        parse_range("0.5")
    with pytest.raises(CatalogError, match="numbers"):
        parse_range("a:b")
    with pytest.raises(CatalogError, match="unknown configuration key 'wing'"):
        query_maneuvers(catalog, config={"wing": "x"})


def test_query_plan_uses_indexes(catalog: Catalog) -> None:
    fill(catalog, n_maneuvers=60)
    plan = explain(
        catalog,
        ManeuverFilter(type="short_period", conditions={"mach": (0.5, 0.7)}),
    ).lower()
    assert "ix_" in plan or "index" in plan, plan


def _pandas_frame(catalog: Catalog, f: ManeuverFilter, with_runs: bool) -> pd.DataFrame:
    """The frame as pandas infers it from the rows of ``f.statement()`` (JSON decoded per row),
    with the runs of each maneuver from a second query."""
    with catalog.session() as s:
        df = pd.DataFrame(s.execute(f.statement()).all(), columns=list(COLUMNS))
        if with_runs:
            runs: dict[int, list[int]] = {}
            for mid, rid in s.execute(select(RunInput.maneuver_id, RunInput.run_id)):
                runs.setdefault(mid, []).append(rid)
            df["runs"] = [sorted(runs.get(i, [])) for i in df["id"]]
    return df


def test_frame_equals_pandas_inference(catalog: Catalog) -> None:
    """Same rows, columns, dtypes, order and cell values (types included) as pandas makes of
    the rows, with NULLs in every nullable column, columns of NULLs only, JSON flags and runs."""
    fill(catalog, n_maneuvers=60)
    with catalog.session() as s:
        ids = list(s.scalars(select(Maneuver.id).order_by(Maneuver.id)))
        bare = ids[:5]  # no flight, aircraft, configuration or quality
        s.execute(
            update(Maneuver)
            .where(Maneuver.id.in_(bare))
            .values(flight_id=None, aircraft_id=None, configuration_id=None, quality=None)
        )
        for k, flags in enumerate((["spike:alpha"], [{"flat": "q", "n": 3}], ["a", "b"])):
            s.execute(update(Maneuver).where(Maneuver.id == ids[7 + k]).values(quality_flags=flags))
        runs = [AnalysisRun(kind="derivatives") for _ in range(3)]
        s.add_all(runs)
        s.flush()
        # run_inputs rows of maneuver ids[9] not in run id order
        for run, mid in ((2, 9), (0, 9), (1, 9), (0, 7), (2, 1)):
            s.add(RunInput(run_id=runs[run].id, maneuver_id=ids[mid]))
            s.flush()
    cases = [
        ManeuverFilter(),
        ManeuverFilter(ids=bare),  # flaps, gear, aircraft, sortie and quality NULL only
        ManeuverFilter(ids=ids[6:12], conditions={"mach": (0.0, 1.0)}),
        ManeuverFilter(type="phugoid", limit=4),
        ManeuverFilter(conditions={"mach": (5.0, 6.0)}),  # empty
    ]
    for f in cases:
        for with_runs in (True, False):
            got = query_maneuvers(catalog, f, with_runs=with_runs)
            want = _pandas_frame(catalog, f, with_runs)
            pd.testing.assert_frame_equal(got, want, check_exact=True)
            assert list(got.dtypes) == list(want.dtypes)
            for col in got.columns[got.dtypes == np.dtype(object)]:
                assert [type(v) for v in got[col]] == [type(v) for v in want[col]], col
                assert got[col].tolist() == want[col].tolist(), col
    everything = query_maneuvers(catalog)
    assert everything.loc[everything["id"] == ids[9], "runs"].item() == [r.id for r in runs]
    assert everything.loc[everything["id"] == ids[8], "quality_flags"].item() == [
        {"flat": "q", "n": 3}
    ]
    for f in (ManeuverFilter(config={"gear": "up"}), ManeuverFilter(config={"flaps": "30"})):
        got = query_maneuvers(catalog, f)["id"].tolist()  # no configuration: never matches
        assert got == _brute(everything, f) and got and not set(got) & set(bare)
    assert everything["test_point_id"].dtype == object  # no test points: None only
    assert query_maneuvers(catalog, ids=bare)["quality"].dtype == object


def test_plan_uses_run_inputs_index(catalog: Catalog) -> None:
    fill(catalog, n_maneuvers=60)
    plan = explain(catalog, ManeuverFilter(type="short_period")).lower()
    assert "ix_run_inputs_maneuver" in plan, plan
    assert (
        "ix_run_inputs_maneuver"
        not in explain(catalog, ManeuverFilter(type="short_period"), with_runs=False).lower()
    )
