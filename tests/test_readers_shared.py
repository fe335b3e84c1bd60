"""Readers on sample files written by other software (../shared/fixtures/formats).

See that folder's PROVENANCE.md. Skipped when the folder is absent (a fresh clone).
"""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from ingest.readers import detect, read
from ingest.record import ReaderError
from tests.readers_samples import SHARED_FORMATS

pytestmark = pytest.mark.skipif(
    not SHARED_FORMATS.is_dir(), reason="shared sample files not present"
)


def shared(rel: str):
    p = SHARED_FORMATS / rel
    if not p.is_file():
        pytest.skip(f"{rel} not present")
    return p


def _check_groups(rec):
    for g in rec.groups:
        assert g.is_loaded
        if g.n_rows > 1:
            assert np.all(np.diff(g.time) >= 0), g.name
        for c in g.channels.values():
            assert c.values.shape == g.time.shape


def test_ulog_topics_are_rate_groups():
    from pyulog import ULog

    p = shared("ulog/sample_log_small.ulg")
    rec = read(p)
    ref = ULog(str(p))
    assert rec.format == "ulog" and len(rec.groups) == len(ref.data_list)
    d = ref.data_list[0]
    g = rec.group(d.name)
    expected = (d.data["timestamp"].astype(np.int64) - ref.start_timestamp) * 1000
    np.testing.assert_array_equal(g.time, expected)
    assert set(g.channels) == {f"{d.name}.{k}" for k in d.data if k != "timestamp"}
    # GNSS time gives the absolute start; the log is from April 2021
    assert rec.start_time is not None and rec.start_time.date().isoformat() == "2021-04-21"
    assert rec.metadata["info"]["sys_name"] == "PX4"
    assert any("Takeoff" in m["text"] for m in rec.metadata["messages"])
    _check_groups(rec)


def test_ulog_multi_instance_topics_are_separate_groups():
    rec = read(shared("ulog/sample_appended_multiple.ulg"))
    names = [g.name for g in rec.groups]
    assert "actuator_outputs" in names and "actuator_outputs[1]" in names
    assert len(set(names)) == len(names)
    _check_groups(rec)


def test_mdf4_samples_written_by_other_tools():
    rec = read(shared("mdf4/test_batch.mf4"))
    assert rec.start_time == datetime(2018, 3, 13, 19, 24, 42, tzinfo=UTC)
    (g,) = rec.groups
    assert g.n_rows == 1051 and len(g.channels) == 3
    assert g.nominal_rate_hz() == pytest.approx(100.0)
    meta = read(shared("mdf4/test_metadata.mf4"))
    assert [g.name for g in meta.groups] == ["100ms_sync", "Engine_1"]
    eng = meta.group("Engine_1")
    # value-to-text channels keep raw numbers and carry their conversion
    vtab = eng.channels["ASAM.M.SCALAR.UBYTE.VTAB_RANGE_NO_DEFAULT_VALUE"]
    assert vtab.values.dtype.kind in "iu" and "value_to_text" in vtab.metadata
    assert eng.channels["ASAM.M.SCALAR.UBYTE.HYPERBOLIC"].unit == "km/h"
    _check_groups(meta)


def test_ch10_time_tmats_and_1553_raw_words():
    rec = read(shared("ch10/sample.c10"))
    assert rec.metadata["tmats"].startswith(("G\\", "COMMENT"))
    assert rec.metadata["time_packets"] == 1 and rec.start_time is not None
    groups = [g for g in rec.groups if g.name.startswith("1553/")]
    assert groups and all(n.startswith(f"{g.name}/w") for g in groups for n in g.channels)
    # the shared file is cut at 1 MiB: the incomplete last packet is reported, not fatal
    assert any("truncated" in w for w in rec.metadata["warnings"])
    _check_groups(rec)


def test_ch10_discrete_and_year_override():
    p = shared("ch10/discrete.c10")
    rec = read(p)
    assert {"discrete/ch54", "discrete/ch55"} <= {g.name for g in rec.groups}
    assert rec.metadata["time_packets"] == 61 and rec.metadata["time_year_assumed"]
    assert rec.metadata["tmats_attributes"]["G\\106"] == "11"
    fixed = read(p, profile={"interface": {"year": 2018}})
    assert fixed.start_time is not None and fixed.start_time.year == 2018
    assert not fixed.metadata["time_year_assumed"]
    _check_groups(rec)


@pytest.mark.parametrize("rel", ["mat/pymatreader_v7.mat", "mat/pymatreader_v73.mat"])
def test_matlab_files_without_time_fail_in_one_line(rel):
    p = shared(rel)
    assert detect(p) == ("mat73" if "v73" in rel else "mat")
    with pytest.raises(ReaderError, match="no time vector") as exc:
        read(p)
    assert "a_matrix (100 x 100)" in str(exc.value) and "\n" not in str(exc.value)


def test_matlab_matrix_named_by_profile_columns():
    # pymatreader's a_matrix is random: naming it by the profile reads it, and its random
    # first column fails the time check at a named row
    p = shared("mat/pymatreader_v7.mat")
    cols = [("time", "s")] + [(f"c{k}", None) for k in range(1, 100)]
    with pytest.raises(ReaderError, match="non-monotonic time") as exc:
        read(p, profile={"columns": cols})
    assert exc.value.row is not None and exc.value.channel == "time"


def test_dataflash_is_claimed():
    p = shared("dataflash/test.BIN")
    assert detect(p) == "dataflash"
    rec = read(p)
    assert rec.format == "dataflash" and rec.group("ATT").n_rows == 24
    _check_groups(rec)
