"""Verified store reads: a damaged file is refused on read naming file and record, the data
hash follows the bytes read, and `ftdb store verify` lists every damaged or missing file with
what it affects. On a folder and on the local S3 server (``store_catalog``)."""

from __future__ import annotations

import os
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog, CatalogError
from ftdb.models import Maneuver, RecordFile
from ftdb.runs import maneuver_data
from ftdb.store_integrity import VERIFIED, StoreIntegrityError
from tests.analyze_sim import AIRCRAFT, TRUTH, UNITS, definition, fly
from tests.catalog_fill import add_maneuver_record
from tests.cli_run import run_cli

N_FLIPPED = 20


def _maneuver(cat: Catalog, sortie: str, seed: int) -> tuple[int, int, str]:
    """A short-period maneuver with an altitude channel: (maneuver id, record id, store key)."""
    if not cat.list_aircraft():
        cat.add_aircraft(definition())
    t, ch = fly(TRUTH, seed=seed)
    ch["altitude"] = 1500.0 + 3.0 * np.sin(0.7 * t)
    units = UNITS | {"altitude": "m"}
    rec = add_maneuver_record(cat, AIRCRAFT, sortie, t, ch, units, "short_period")
    with cat.session() as s:
        mid = s.scalars(select(Maneuver.id).where(Maneuver.record_id == rec)).one()
        key = s.scalars(select(RecordFile.path).where(RecordFile.record_id == rec)).one()
    return mid, rec, key


def _rewrite(cat: Catalog, key: str, data: bytes) -> None:
    """Put other bytes under a key (a file rewritten in place, an object overwritten)."""
    full = cat.store._full(key)
    if cat.store.is_local:
        with open(full, "r+b") as fh:
            fh.write(data)
            fh.truncate()
    else:
        cat.store.fs.pipe_file(full, data)


def _flip_altitude_bytes(cat: Catalog, key: str) -> None:
    """Flip N_FLIPPED bytes inside the altitude column's data pages (footer intact)."""
    data = bytearray(cat.store.fs.cat_file(cat.store._full(key)))
    pf = pq.ParquetFile(pa.BufferReader(bytes(data)))
    col = pf.metadata.row_group(0).column(pf.schema_arrow.get_field_index("altitude"))
    start = col.data_page_offset + col.total_compressed_size // 3
    for i in range(N_FLIPPED):
        data[start + i] ^= 0xFF
    _rewrite(cat, key, bytes(data))


def test_flipped_bytes_in_an_altitude_file_are_refused_naming_file_and_record(
    store_catalog: Catalog,
) -> None:
    cat = store_catalog
    mid, rec, key = _maneuver(cat, "F1", seed=1)
    good = maneuver_data(cat, mid, ["altitude"])
    _flip_altitude_bytes(cat, key)
    with pytest.raises(CatalogError) as err:
        maneuver_data(cat, mid, ["altitude"])
    msg = str(err.value)
    assert key in msg and f"record {rec}" in msg and "damaged" in msg
    # the store alone names the file too, in every mode that checks bytes
    with pytest.raises(StoreIntegrityError, match=key):
        cat.store.read(key, ["altitude"])
    assert good.data_hash  # (read fine before the damage)


def test_a_file_rewritten_with_alpha_times_1_3_is_refused_or_changes_the_data_hash(
    store_catalog: Catalog,
) -> None:
    cat = store_catalog
    mid, rec, key = _maneuver(cat, "F2", seed=2)
    before = maneuver_data(cat, mid, ["alpha", "q"])
    table = cat.store.read(key)
    i = table.schema.get_field_index("alpha")
    field = table.schema.field(i)
    alpha = pa.array(table.column("alpha").to_numpy() * 1.3)
    sink = pa.BufferOutputStream()
    pq.write_table(table.set_column(i, field, alpha), sink, compression="zstd")
    _rewrite(cat, key, sink.getvalue().to_pybytes())
    with pytest.raises(CatalogError, match=f"record {rec}.*{key}.*damaged"):
        maneuver_data(cat, mid, ["alpha", "q"])
    # read without the check, the hash still follows the bytes: provenance cannot lie
    cat.store.verify = "off"
    after = maneuver_data(cat, mid, ["alpha", "q"])
    t, a = after.channel("alpha")
    np.testing.assert_allclose(a, 1.3 * before.channel("alpha")[1], rtol=1e-12)
    assert after.data_hash != before.data_hash


def test_verified_once_per_file_and_again_when_the_file_changes(store_catalog, monkeypatch):
    import ftdb.store as store_mod

    cat = store_catalog
    mid, _rec, key = _maneuver(cat, "F3", seed=3)
    if cat.store.is_local:  # a file written a while ago (a fresh one is hashed every time)
        os.utime(cat.store._full(key), (time.time() - 3600, time.time() - 3600))
    VERIFIED.clear()
    calls = []
    real = store_mod.sha256_of
    monkeypatch.setattr(store_mod, "sha256_of", lambda fh: calls.append(1) or real(fh))
    monkeypatch.setattr(store_mod, "_BUFFER_MAX", 0)  # objects: the streamed (large) path
    for _ in range(3):
        maneuver_data(cat, mid, ["alpha"])
    assert len(calls) == 1
    data = cat.store.fs.cat_file(cat.store._full(key))
    mid_byte = len(data) // 2
    _rewrite(cat, key, data[:mid_byte] + bytes([data[mid_byte] ^ 1]) + data[mid_byte + 1 :])
    with pytest.raises(CatalogError, match=key):
        maneuver_data(cat, mid, ["alpha"])


def test_quick_mode_checks_size_and_footer(store_catalog: Catalog) -> None:
    cat = store_catalog
    _mid, _rec, key = _maneuver(cat, "F4", seed=4)
    data = cat.store.fs.cat_file(cat.store._full(key))
    cat.store.read(key, ["alpha"], verify="quick", size=len(data))
    with pytest.raises(StoreIntegrityError, match="the catalog says"):
        cat.store.read(key, ["alpha"], verify="quick", size=len(data) + 1)
    _rewrite(cat, key, data[: len(data) // 2])  # truncated
    with pytest.raises(StoreIntegrityError, match=f"{key} is unreadable"):
        cat.store.read(key, ["alpha"], verify="quick")


def test_store_verify_lists_damaged_and_missing_files_with_their_records(
    store_catalog: Catalog, capsys: pytest.CaptureFixture[str]
) -> None:
    cat = store_catalog
    _m1, rec1, key1 = _maneuver(cat, "V1", seed=5)
    _m2, rec2, key2 = _maneuver(cat, "V2", seed=6)
    _m3, rec3, _key3 = _maneuver(cat, "V3", seed=7)
    code, out, err = run_cli(capsys, "store", "verify", "--all")
    assert code == 0, out + err
    assert "checked 3 file(s)" in out and "0 problem(s)" in out
    _flip_altitude_bytes(cat, key1)
    cat.store.delete(key2)
    code, out, err = run_cli(capsys, "store", "verify", "--all")
    assert code == 1, err
    lines = out.strip().splitlines()
    damaged = [ln for ln in lines if ln.startswith(f"damaged {key1}:")]
    missing = [ln for ln in lines if ln.startswith(f"missing {key2}:")]
    assert len(damaged) == 1 and f"record {rec1} (group fast" in damaged[0]
    assert len(missing) == 1 and f"record {rec2} (group fast" in missing[0]
    assert "2 problem(s)" in lines[-1] and len(lines) == 3
    # the intact record alone passes; quick sees the missing file, not the flipped bytes
    assert run_cli(capsys, "store", "verify", str(rec3))[0] == 0
    code, out, _ = run_cli(capsys, "store", "verify", "--all", "--quick")
    assert code == 1 and f"missing {key2}" in out and key1 not in out
    code, _out, err = run_cli(capsys, "store", "verify")
    assert code == 2 and "--all" in err
    code, _out, err = run_cli(capsys, "store", "verify", str(rec3), "999")
    assert code == 2 and "no record 999" in err
