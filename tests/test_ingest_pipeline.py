"""The ingest pipeline end to end on a simulated flight (truth known, seeded).

Truth: kinematics from ingest.compatibility.synthetic (Klein & Morelli 2006, ch. 10 flight-path
reconstruction model), ISA air data (docs/domain.md sec. 3). Tolerances follow from the CSV
rounding (10 significant digits) and the sensor noise of the simulation.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select

from ftdb.models import Channel, CheckResult, Flight, Maneuver, Record
from ingest.pipeline import (
    IngestContext,
    IngestError,
    IngestOptions,
    ingest_path,
    ingest_paths,
    register_post_ingest_step,
)
from tests.ingest_fixtures import AIRCRAFT, snapshot, write_flight


@pytest.fixture
def flight(tmp_path: Path):
    # noise-free vanes so that the lever-arm correction is visible
    return write_flight(tmp_path / "data", duration=30.0, noise={"alpha": 0.0, "beta": 0.0})


def test_ingest_maps_converts_derives_and_checks(catalog, flight) -> None:
    csv, prof, truth = flight
    res = ingest_path(catalog, csv, profile=prof)
    assert res.status == "ingested" and res.version == 1 and res.format == "csv"
    assert res.duration_s == pytest.approx(30.0)
    detail = catalog.record_detail(res.record_id)
    chans = {c["name"]: c for c in detail["channel_list"]}
    # mapped, SI, with source name and unit kept
    assert chans["ps"]["unit"] == "Pa" and chans["ps"]["source_name"] == "PS"
    assert chans["ps"]["source_unit"] == "hPa"
    assert chans["tt"]["sample_rate_hz"] == pytest.approx(10.0)
    assert chans["q"]["sample_rate_hz"] == pytest.approx(100.0)
    # unmapped channels keep source names; known units converted, unknown kept
    assert chans["BUS_V"]["unit"] == "V" and chans["COUNTER"]["unit"] == "cnt"
    # derived channels are marked
    for name in ("h", "mach", "vcas", "vtas", "veas", "qbar", "sat", "alpha", "beta"):
        assert chans[name]["derived"] is True, name
    assert chans["ps"]["derived"] is False
    data = catalog.read_channels(res.record_id, ["ps", "de", "h", "mach", "vtas", "alpha", "tt"])
    main = next(df for df in data.values() if "ps" in df)
    np.testing.assert_allclose(main["ps"].to_numpy(), truth["ps"], rtol=1e-9)
    np.testing.assert_allclose(main["de"].to_numpy(), truth["de"], atol=1e-10)  # sign -1
    np.testing.assert_allclose(main["h"].to_numpy(), truth["h"], atol=0.01)
    np.testing.assert_allclose(main["mach"].to_numpy(), truth["mach"], rtol=1e-6)
    # TAS from the 10 Hz total temperature interpolated onto the 100 Hz air data
    np.testing.assert_allclose(main["vtas"].to_numpy(), truth["vtas"], rtol=2e-4)
    # alpha moved from the vane to the CG: exact up to the CSV rounding
    raw = np.abs(truth["measured"]["alpha_vane"] - truth["alpha"])
    cg = np.abs(main["alpha"].to_numpy() - truth["alpha"])
    assert raw.max() > 1e-3
    assert cg.max() < 1e-6
    # check results stored, every named check present, verdicts from the vocabulary
    with catalog.session() as s:
        rows = s.scalars(select(CheckResult).where(CheckResult.record_id == res.record_id)).all()
        rec = s.get(Record, res.record_id)
        assert rec.profile_name == "test-flight" and len(rec.profile_hash) == 64
    names = {r.name for r in rows}
    assert names >= {"time_monotonic", "sample_jitter", "gaps", "nan_inf", "spikes", "range"}
    assert sum(res.checks.values()) == len(rows)
    assert {r.verdict for r in rows} <= {"pass", "warn", "fail"}
    bus = [r for r in rows if r.channel == "COUNTER" and r.name == "frozen"]
    assert bus and bus[0].verdict == "pass"


def test_same_file_skipped_force_makes_a_new_version(catalog, flight) -> None:
    csv, prof, _ = flight
    first = ingest_path(catalog, csv, profile=prof)
    again = ingest_path(catalog, csv, profile=prof)
    assert again.status == "skipped" and again.record_id == first.record_id
    forced = ingest_path(catalog, csv, profile=prof, force=True)
    assert forced.status == "ingested" and forced.version == 2
    assert forced.record_id != first.record_id
    with catalog.session() as s:
        versions = s.scalars(select(Record.version).where(Record.sha256 == first.sha256)).all()
    assert sorted(versions) == [1, 2]


def test_duplicate_stops_the_read_and_leaves_catalog_and_store_unchanged(catalog, flight) -> None:
    # the hash runs beside the read; a duplicate found mid-stream stops it, before any
    # store file gets an address, and deletes the partial file
    csv, prof, _ = flight
    first = ingest_path(catalog, csv, profile=prof)
    before = snapshot(catalog)
    seen: list[str] = []
    again = ingest_path(
        catalog,
        csv,
        profile=prof,
        config={"chunk_rows": "64"},
        progress=lambda _p, _f, msg: seen.append(msg),
    )
    assert again.status == "skipped" and again.record_id == first.record_id
    assert again.sha256 == first.sha256 and seen[-1] == "already ingested"
    assert snapshot(catalog) == before and catalog.store.partials() == []


def test_duplicate_with_a_bad_profile_is_skipped_not_failed(catalog, flight, tmp_path) -> None:
    # as when the hash came first: a file already ingested is recognised whatever else fails
    csv, prof, _ = flight
    first = ingest_path(catalog, csv, profile=prof)
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nversion = "1"\n[channels]\nNOPE = { to = "q" }\n')
    again = ingest_path(catalog, csv, profile=bad)
    assert again.status == "skipped" and again.record_id == first.record_id
    with pytest.raises(IngestError, match="NOPE"):
        ingest_path(catalog, csv, profile=bad, force=True)


def test_sidecar_gives_flight_and_maneuvers(catalog, flight) -> None:
    csv, prof, _ = flight
    catalog.add_aircraft(AIRCRAFT)
    sidecar = {
        "aircraft": "test-ac",
        "sortie": "S-042",
        "date": "2026-05-04",
        "crew": ["pilot A", "FTE B"],
        "notes": "test sortie",
        "configuration": "clean",
        "profile": prof.name,
        "maneuvers": [
            {"t_start": 2.0, "t_end": 12.0, "type": "short_period", "input_type": "3211"},
            {"t_start": 14.0, "t_end": 28.0, "type": "dutch_roll", "axis": "yaw"},
        ],
        "weather": "CAVOK",
    }
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
    res = ingest_path(catalog, csv)  # profile from the sidecar
    assert res.status == "ingested"
    with catalog.session() as s:
        rec = s.get(Record, res.record_id)
        fl = s.get(Flight, rec.flight_id)
        assert fl.sortie == "S-042" and fl.crew == "pilot A, FTE B"
        assert fl.date.isoformat() == "2026-05-04" and fl.meta == {"weather": "CAVOK"}
        mans = s.scalars(select(Maneuver).where(Maneuver.record_id == rec.id)).all()
        assert [(m.type, m.source) for m in mans] == [
            ("short_period", "sidecar"),
            ("dutch_roll", "sidecar"),
        ]
        assert all(m.configuration_id is not None for m in mans)
    # explicit arguments win over the sidecar
    res2 = ingest_path(catalog, csv, flight="S-043", force=True)
    with catalog.session() as s:
        assert s.get(Flight, s.get(Record, res2.record_id).flight_id).sortie == "S-043"


def test_compatibility_per_maneuver_estimates_the_known_bias(catalog, tmp_path) -> None:
    csv, prof, _ = write_flight(
        tmp_path / "c", duration=40.0, errors={"az_bias": 0.2, "alpha_bias": 0.02}
    )
    sidecar = {"maneuvers": [{"t_start": 0.0, "t_end": 40.0, "type": "multisine"}]}
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
    res = ingest_path(catalog, csv, profile=prof, config={"compat": "on"})
    comp = [c for c in res.check_results if c.name == "compatibility"]
    assert len(comp) == 1, res.notes
    with catalog.session() as s:
        row = s.scalars(select(CheckResult).where(CheckResult.name == "compatibility")).one()
        assert row.maneuver_id is not None
    params = {p["name"]: p for p in comp[0].figures["parameters"]}
    assert params["az_bias"]["value"] == pytest.approx(0.2, abs=0.02)


def test_chunked_streaming_gives_the_same_record(catalog, flight) -> None:
    csv, prof, _ = flight
    a = ingest_path(catalog, csv, profile=prof)
    b = ingest_path(catalog, csv, profile=prof, force=True, config={"chunk_rows": "777"})
    da = catalog.read_channels(a.record_id)
    db = catalog.read_channels(b.record_id)
    assert da.keys() == db.keys()
    for g in da:
        np.testing.assert_array_equal(da[g].to_numpy(), db[g].to_numpy())
    va = {(c.name, c.channel, c.verdict) for c in a.check_results if c.name != "spikes"}
    vb = {(c.name, c.channel, c.verdict) for c in b.check_results if c.name != "spikes"}
    assert va == vb


def test_folder_ingest_goes_on_past_a_bad_file(catalog, tmp_path) -> None:
    folder = tmp_path / "many"
    write_flight(folder / "a", name="one", duration=5.0, seed=1)
    write_flight(folder / "b", name="two", duration=5.0, seed=2)
    (folder / "a" / "broken.csv").write_text("time,x\ns,m\n0,1\n0.1,oops\n")
    results = ingest_paths(catalog, [folder], profile=folder / "a" / "profile.toml")
    status = {Path(r.path).name: r.status for r in results if r.path.endswith(".csv")}
    assert status == {"one.csv": "ingested", "two.csv": "ingested", "broken.csv": "failed"}
    bad = next(r for r in results if r.path.endswith("broken.csv"))
    assert "broken.csv" in bad.error and "channel 'x'" in bad.error and "row 4" in bad.error


def test_post_ingest_hook_runs_in_the_transaction(catalog, flight, monkeypatch) -> None:
    import ingest.post_steps as pl

    csv, prof, _ = flight
    seen: list[int] = []

    def step(ctx: IngestContext) -> None:
        seen.append(ctx.record.id)
        t, cols = ctx.read_window(["q", "tt"], 1.0, 2.0)
        assert t[0] == pytest.approx(1.0) and np.isfinite(cols["tt"]).all()
        raise RuntimeError("segmentation failed")

    monkeypatch.setattr(pl, "POST_INGEST_STEPS", list(pl.POST_INGEST_STEPS))
    register_post_ingest_step("segment", step, before="compatibility")
    assert [n for n, _ in pl.POST_INGEST_STEPS] == [
        "sidecar_maneuvers",
        "segment",
        "compatibility",
    ]
    before = snapshot(catalog)
    with pytest.raises(RuntimeError, match="segmentation failed"):
        ingest_path(catalog, csv, profile=prof)
    assert seen and snapshot(catalog) == before  # rolled back, store files removed


def test_options_and_argument_errors(catalog, flight) -> None:
    csv, prof, _ = flight
    assert IngestOptions.from_config({"compat": "on", "chunk_rows": "100"}).compat
    assert IngestOptions.from_config({"segment": "off"}).disabled_steps == {"segment"}
    with pytest.raises(IngestError, match="unknown --config key"):
        ingest_path(catalog, csv, profile=prof, config={"bogus": "1"})
    with pytest.raises(IngestError, match="expected on or off"):
        ingest_path(catalog, csv, profile=prof, config={"compat": "maybe"})
    with pytest.raises(IngestError, match="aircraft 'nope'"):
        ingest_path(catalog, csv, profile=prof, aircraft="nope")
    with pytest.raises(IngestError, match="needs an aircraft"):
        ingest_path(catalog, csv, profile=prof, flight="S1")
    with catalog.session() as s:
        assert s.scalar(select(Channel.id)) is None


def test_slow_channel_inside_a_fast_parquet_group_feeds_air_data(catalog, tmp_path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    _csv, prof, truth = write_flight(tmp_path / "pq", duration=10.0)
    n = truth["t"].size
    tt = np.full(n, np.nan)
    tt[::10] = truth["tt"][::10]  # 10 Hz in a 100 Hz table, NaN between
    fields = {
        "time": (truth["t"], "s"),
        "ps": (truth["ps"], "Pa"),
        "qc": (truth["qc"], "Pa"),
        "tt": (tt, "K"),
    }
    table = pa.table(
        [pa.array(v) for v, _u in fields.values()],
        schema=pa.schema(
            [pa.field(k, pa.float64(), metadata={"unit": u}) for k, (_v, u) in fields.items()]
        ),
    )
    path = tmp_path / "air.parquet"
    pq.write_table(table, path)
    res = ingest_path(catalog, path)
    assert res.status == "ingested", res
    df = next(iter(catalog.read_channels(res.record_id, ["vtas", "sat"]).values()))
    assert np.isfinite(df["vtas"].to_numpy()).all()
    # zero-order hold of tt over 0.1 s: TAS error far below 0.1 %
    np.testing.assert_allclose(df["vtas"].to_numpy(), truth["vtas"], rtol=1e-3)
    nan_check = next(c for c in res.check_results if c.name == "nan_inf" and c.channel == "tt")
    assert nan_check.verdict == "pass" and nan_check.figures["stride"] == 10


def test_headerless_matrix_with_profile_columns(catalog, tmp_path) -> None:
    prof = tmp_path / "matrix.toml"
    prof.write_text(
        'name = "matrix"\nversion = "1"\n[time]\nchannel = "T"\nformat = "s"\n'
        '[channels]\nQDEG = { to = "q" }\nELEV = { to = "de", sign = -1 }\n'
        '[matrix]\ncolumns = ["T", "QDEG", "ELEV"]\nunits = ["s", "deg/s", "deg"]\n'
    )
    t = np.arange(500) / 50.0
    q = 2.0 * np.sin(t)
    data = tmp_path / "bare.dat"
    np.savetxt(data, np.column_stack([t, q, -q]), fmt="%.8f", delimiter=",")
    res = ingest_path(catalog, data, profile=prof)
    assert res.status == "ingested", res
    df = next(iter(catalog.read_channels(res.record_id, ["q", "de"]).values()))
    np.testing.assert_allclose(df["q"].to_numpy(), np.radians(q), atol=1e-9)
    np.testing.assert_allclose(df["de"].to_numpy(), np.radians(q), atol=1e-9)
