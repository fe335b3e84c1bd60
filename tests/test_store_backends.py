"""An ingest and an analysis on each store kind: a local folder and a bucket on the local S3
server (``store_catalog``). The samples read back are the file's, the run's inputs carry the
data hash of what was read, and `ftdb store verify` finds every file intact."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog
from ftdb.models import AnalysisRun, RecordFile
from ftdb.runs import run_summary
from ingest.pipeline import ingest_path
from tests.analyze_sim import AIRCRAFT, TRUTH, UNITS, definition, fly, within
from tests.catalog_fill import add_maneuver_record
from tests.cli_run import run_cli
from tests.ingest_fixtures import write_flight


def test_ingest_writes_verified_files_and_reads_back_the_samples(
    store_catalog: Catalog, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cat = store_catalog
    csv, prof, _ = write_flight(tmp_path / "d", duration=20.0)
    res = ingest_path(cat, csv, profile=prof)
    assert res.status == "ingested"
    with cat.session() as s:
        files = s.scalars(select(RecordFile).where(RecordFile.record_id == res.record_id)).all()
        keys = {f.path: (f.sha256, f.size_bytes) for f in files}
    assert keys and set(keys) <= set(cat.store.keys()) and cat.store.partials() == []
    for key, (sha, size) in keys.items():
        assert key.endswith(f"{sha}.parquet")
        assert len(cat.store.fs.cat_file(cat.store._full(key))) == size
    # the pitch rate column of the CSV (deg/s; second row: units) comes back in rad/s
    src = pd.read_csv(csv, skiprows=[1])
    frame = next(iter(cat.read_channels(res.record_id, ["q"]).values()))
    want = np.radians(src["Q"].to_numpy(dtype=float))
    np.testing.assert_allclose(frame["q"].to_numpy(), want[np.isfinite(want)], rtol=1e-9)
    assert ingest_path(cat, csv, profile=prof).status == "skipped"
    code, out, err = run_cli(capsys, "store", "verify", "--all")
    assert code == 0, out + err


def test_derivatives_on_a_small_maneuver_read_from_the_store(
    store_catalog: Catalog, capsys: pytest.CaptureFixture[str]
) -> None:
    cat = store_catalog
    cat.add_aircraft(definition())
    t, ch = fly(TRUTH, seed=11)
    add_maneuver_record(cat, AIRCRAFT, "S1", t, ch, UNITS, "short_period")
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--model",
                             "short_period", "--outputs", "alpha,q", "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    assert not within(res["estimates"], res["std_errors"], TRUTH, k=3.0)
    summary = run_summary(cat, res["run_id"])
    assert summary["status"] in ("done", "warn")
    hashes = {i["data_hash"] for i in summary["inputs"]}
    assert len(hashes) == 1 and all(len(h) == 64 for h in hashes)
    with cat.session() as s:
        store_path = s.get(AnalysisRun, res["run_id"]).store_path
    assert store_path and cat.store.exists(store_path)  # the fit's time histories
    assert cat.store.read(store_path).num_rows == len(t)
    code, out, err = run_cli(capsys, "store", "verify", "--all")
    assert code == 0 and "checked 2 file(s)" in out, out + err
