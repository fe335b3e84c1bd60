"""Time-history store: exact window/subset reads, bit-exact floats, atomic writes, gc.

Each test runs on a local folder and on a bucket of the local S3 server (``store_url``)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from ftdb.catalog import Catalog
from ftdb.store import ROW_GROUP_ROWS, ChannelMeta, TimeHistoryStore, make_table, seconds_to_ns

REPO = Path(__file__).resolve().parents[1]


def _data(n: int = 300_000, rate: float = 100.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = seconds_to_ns(np.arange(n) / rate)
    cols = {f"c{i}": rng.normal(size=n) * 10.0 ** rng.integers(-300, 300) for i in range(4)}
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, np.finfo(float).max])
    cols["c0"][: special.size] = special
    return t, cols


def test_window_and_subset_read_exact(store_url: str) -> None:
    store = TimeHistoryStore(store_url)
    t, cols = _data(n=300_000 if store.is_local else 140_000)
    meta = {"c1": ChannelMeta(unit="rad", source_name="AOA", source_unit="deg")}
    f = store.write(make_table(t, cols, meta))
    t0, t1 = seconds_to_ns(1234.56), seconds_to_ns(1300.0)
    assert t[-1] > t1
    table = store.read(f.path, ["c1", "c3"], t0, t1)
    sel = (t >= t0) & (t <= t1)
    assert table.column_names == ["time", "c1", "c3"]
    np.testing.assert_array_equal(table.column("time").to_numpy(), t[sel])
    for c in ("c1", "c3"):
        got = table.column(c).to_numpy()
        assert got.tobytes() == cols[c][sel].tobytes()  # bit-exact
    assert store.channel_meta(f.path)["c1"] == meta["c1"]


def test_floats_round_trip_bit_exact(store_url: str) -> None:
    store = TimeHistoryStore(store_url)
    t, cols = _data(n=5000)
    f = store.write(make_table(t, cols))
    table = store.read(f.path)
    for c, v in cols.items():
        assert table.column(c).to_numpy().view(np.uint64).tobytes() == v.view(np.uint64).tobytes()


def test_window_read_touches_only_overlapping_row_groups(tmp_path: Path) -> None:
    store = TimeHistoryStore(tmp_path.as_posix())
    t, cols = _data()
    f = store.write(make_table(t, cols))
    pf = pq.ParquetFile(store.fs.open(store._full(f.path), "rb"))
    assert pf.metadata.num_row_groups == int(np.ceil(t.size / ROW_GROUP_ROWS))
    groups = store._row_groups(pf, seconds_to_ns(10.0), seconds_to_ns(20.0))
    assert groups == [0]


def test_file_layout(store_url: str) -> None:
    store = TimeHistoryStore(store_url)
    t, cols = _data(n=1000)
    f = store.write(make_table(t, cols))
    md = pq.ParquetFile(store.fs.open(store._full(f.path), "rb")).metadata
    col = md.row_group(0).column(1)
    assert col.compression == "ZSTD"
    assert "BYTE_STREAM_SPLIT" in col.encodings
    assert "RLE_DICTIONARY" not in col.encodings and "PLAIN_DICTIONARY" not in col.encodings
    assert f.path == f"{f.sha256[:2]}/{f.sha256}.parquet"
    # same content, same address; no duplicate file
    assert store.write(make_table(t, cols)).path == f.path
    assert store.keys() == [f.path]


def test_killed_writer_leaves_no_row_and_gc_removes_orphans(store_catalog: Catalog) -> None:
    catalog = store_catalog
    script = textwrap.dedent(
        """
        import os, signal
        import numpy as np
        from ftdb.catalog import Catalog
        from ftdb.models import Record
        from ftdb.store import make_table, seconds_to_ns
        cat = Catalog.open()
        t = seconds_to_ns(np.arange(1000) / 50.0)
        cat.store.write(make_table(t, {"a": np.ones(1000)}))      # complete, not yet cataloged
        w = cat.store.open_writer(make_table(t, {"b": np.ones(1000)}).schema)
        w.write(make_table(t, {"b": np.ones(1000)}))                # partial file
        with cat.session() as s:
            s.add(Record(source_name="x.csv", format="csv", size_bytes=1, sha256="0" * 64))
            s.flush()
            os.kill(os.getpid(), signal.SIGKILL)                    # dies before commit
        """
    )
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-c", script], env=env, cwd=REPO, timeout=120)
    assert proc.returncode == -9
    from ftdb.models import Record

    with catalog.session() as s:
        assert s.query(Record).count() == 0
    assert len(catalog.store.keys()) == 1
    partials = 1 if catalog.store.is_local else 0  # an S3 upload shows once complete
    assert len(catalog.store.partials()) == partials
    removed = catalog.gc_store()
    assert len(removed) == 1 + partials
    assert catalog.store.keys() == [] and catalog.store.partials() == []


def test_gc_keeps_referenced_files(store_catalog: Catalog) -> None:
    catalog = store_catalog
    from ftdb.models import Record, RecordFile

    t = seconds_to_ns(np.arange(10) / 10.0)
    kept = catalog.store.write(make_table(t, {"a": np.arange(10.0)}))
    catalog.store.write(make_table(t, {"a": np.arange(10.0) + 1}))
    with catalog.session() as s:
        rec = Record(source_name="x", format="csv", size_bytes=1, sha256="1" * 64)
        rec.files.append(
            RecordFile(
                group="g",
                n_samples=10,
                t_first_ns=0,
                t_last_ns=int(t[-1]),
                path=kept.path,
                sha256=kept.sha256,
                size_bytes=kept.size_bytes,
            )
        )
        s.add(rec)
    assert catalog.gc_store(dry_run=True) != []
    catalog.gc_store()
    assert catalog.store.keys() == [kept.path]


def test_time_channel_name_is_reserved() -> None:
    with pytest.raises(ValueError, match="time"):
        make_table(np.arange(3), {"time": np.zeros(3)})


def test_content_address_is_the_sha256_of_the_file_bytes(store_url: str) -> None:
    import hashlib

    store = TimeHistoryStore(store_url)
    t, cols = _data(n=200_000)
    with store.open_writer(make_table(t[:1], {k: v[:1] for k, v in cols.items()}).schema) as w:
        for lo in range(0, t.size, 70_000):  # several batches, several row groups
            w.write(
                make_table(t[lo : lo + 70_000], {k: v[lo : lo + 70_000] for k, v in cols.items()})
            )
    data = store.fs.cat_file(store._full(w.result.path))
    assert w.result.sha256 == hashlib.sha256(data).hexdigest()
    assert w.result.size_bytes == len(data) and w.result.n_rows == t.size
    table = store.read(w.result.path)
    assert table.column("c2").to_numpy().tobytes() == cols["c2"].tobytes()


def test_writer_hash_and_abort_on_local_and_fsspec_stores(store_url: str) -> None:
    # a local folder is written by Arrow and hashed by reading back; other fsspec stores are
    # written through Python: both give the SHA-256 of the bytes, and abort leaves nothing
    import hashlib

    store = TimeHistoryStore(store_url)
    assert store.is_local == store_url.startswith("/")
    t, cols = _data(n=150_000)
    schema = make_table(t[:1], {k: v[:1] for k, v in cols.items()}).schema
    with store.open_writer(schema) as w:
        for lo in range(0, t.size, 40_000):
            w.write(
                make_table(t[lo : lo + 40_000], {k: v[lo : lo + 40_000] for k, v in cols.items()})
            )
    data = store.fs.cat_file(store._full(w.result.path))
    assert w.result.sha256 == hashlib.sha256(data).hexdigest() and w.result.size_bytes == len(data)
    before = store.keys()
    w2 = store.open_writer(schema)
    w2.write(make_table(t[:1000], {k: v[:1000] for k, v in cols.items()}))
    # object storage has no partial objects: an upload shows only once it is complete
    assert len(store.partials()) == (1 if store.is_local else 0)
    w2.abort()
    assert store.partials() == [] and store.keys() == before
    if not store.is_local:
        store.fs.rm(store.root, recursive=True)
