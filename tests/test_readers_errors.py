"""Bad input: a corpus of broken files, generated here, each with its one-line error message.

Every error is a ReaderError whose str() is one line naming the file and, where it applies,
the channel, the row (1-based line in text files, 0-based sample index otherwise) or the byte
offset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ingest.readers import read
from ingest.record import ReaderError
from tests import readers_samples as rs
from tests.corrupt_samples import CORRUPT

# asammdf's MDF4.__del__ complains about half-built objects after a failed open
pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")

GOOD_HEAD = "time,alpha,q\ns,deg,deg/s\n"


def _csv(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# (file name, content, format, expected message part, channel, row)
TEXT_CASES = [
    ("empty.csv", "", "csv", "empty file", None, None),
    ("header_only.csv", GOOD_HEAD, "csv", "no data rows", None, 3),
    (
        "text_in_numeric.csv",
        GOOD_HEAD + "0,1,2\n0.1,abc,3\n",
        "csv",
        "text in numeric column: 'abc'",
        "alpha",
        4,
    ),
    (
        "truncated_row.csv",
        GOOD_HEAD + "0,1,2\n0.1,2,3\n0.2,3",
        "csv",
        "expected 3 fields, found 2 (wrong delimiter or truncated row)",
        None,
        5,
    ),
    (
        "mixed_delimiter.csv",
        GOOD_HEAD + "0,1,2\n0.1\t2\t3\n",
        "csv",
        "expected 3 fields, found 1",
        None,
        4,
    ),
    ("no_time.csv", "alpha,q\n1,2\n3,4\n", "csv", "no time column", None, None),
    ("blank_time.csv", GOOD_HEAD + "0,1,2\n,2,3\n", "csv", "missing time value", "time", 4),
    (
        "backwards.csv",
        GOOD_HEAD + "0,1,2\n0.2,2,3\n0.1,3,4\n",
        "csv",
        "non-monotonic time (decreasing)",
        "time",
        5,
    ),
    (
        "duplicate.csv",
        "time,alpha,alpha\n0,1,2\n1,2,3\n",
        "csv",
        "duplicate channel name",
        "alpha",
        None,
    ),
    ("bare_no_profile.dat", "0.0 1.0 2.0\n0.1 1.1 2.1\n", "csv", "no header row", None, 1),
    ("single_column.csv", "time\n0\n1\n2\n", "csv", "only one column found", None, 1),
    (
        "bad_time_unit.csv",
        "time,alpha\nkg,deg\n0,1\n1,2\n",
        "csv",
        "is not a time unit",
        "time",
        None,
    ),
]


@pytest.mark.parametrize(("name", "text", "fmt", "message", "channel", "row"), TEXT_CASES)
def test_text_errors(tmp_path, name, text, fmt, message, channel, row):
    p = _csv(tmp_path, name, text)
    with pytest.raises(ReaderError) as exc:
        read(p, format=fmt)
    err = exc.value
    s = str(err)
    assert "\n" not in s
    assert s.startswith(str(p))
    assert message in s
    assert err.channel == channel
    if row is not None:
        assert err.row == row and f"row {row}" in s


def test_wrong_delimiter_against_profile(tmp_path):
    p = _csv(tmp_path, "semi.csv", "time;alpha\n0;1\n1;2\n")
    with pytest.raises(
        ReaderError, match="wrong delimiter: the profile says ',' but the file is separated by ';'"
    ):
        read(p, format="csv", profile={"delimiter": ","})


def test_bare_matrix_column_count_mismatch(tmp_path):
    p = _csv(tmp_path, "bare.dat", "0.0 1.0 2.0\n0.1 1.1 2.1\n")
    with pytest.raises(ReaderError, match="profile lists 2 columns but the file has 3"):
        read(p, format="csv", profile={"columns": ["time", "alpha"]})


def test_binary_forced_as_csv(tmp_path):
    p = tmp_path / "noise.csv"
    p.write_bytes(np.random.default_rng(1).integers(0, 256, 2000, dtype=np.uint8).tobytes())
    with pytest.raises(ReaderError, match="binary content") as exc:
        read(p, format="csv")
    assert exc.value.offset == 0


def test_missing_file(tmp_path):
    with pytest.raises(ReaderError, match="does not exist"):
        read(tmp_path / "nope.csv", format="csv")


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    return rs.write_all(tmp_path_factory.mktemp("good"))


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("store_like.parquet", "truncated or corrupt Parquet file"),
        ("vars.mat", "corrupt or truncated MAT-file"),
        ("sidpac73.mat", "corrupt or truncated HDF5 content"),
        ("channels.h5", "corrupt or truncated HDF5 file"),
        ("groups.mf4", "corrupt or truncated MDF file"),
    ],
)
def test_truncated_binary_files(tmp_path, good, name, message):
    src, fmt, _ = good[name]
    data = src.read_bytes()
    p = tmp_path / f"cut_{name}"
    p.write_bytes(data[: len(data) * 2 // 3 + 13])  # +13: inside a block, not on a boundary
    with pytest.raises(ReaderError, match=message) as exc:
        read(p, format=fmt)
    assert "\n" not in str(exc.value)


def test_parquet_errors(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = tmp_path / "dup.parquet"
    pq.write_table(pa.Table.from_arrays([pa.array([0.0, 1.0])] * 3, names=["t", "a", "a"]), p)
    with pytest.raises(ReaderError, match="duplicate channel name") as exc:
        read(p)
    assert exc.value.channel == "a"
    p = tmp_path / "back.parquet"
    pq.write_table(pa.table({"time": [0.0, 0.2, 0.1], "a": [1.0, 2.0, 3.0]}), p)
    with pytest.raises(ReaderError, match="non-monotonic") as exc:
        read(p)
    assert exc.value.row == 2
    p = tmp_path / "notime.parquet"
    pq.write_table(pa.table({"alpha": [0.0, 0.2]}), p)
    with pytest.raises(ReaderError, match="no time column"):
        read(p)
    p = tmp_path / "nulltime.parquet"
    pq.write_table(pa.table({"time": pa.array([0, None, 2], pa.int64()), "a": [1.0, 2, 3]}), p)
    with pytest.raises(ReaderError, match="missing time value") as exc:
        read(p)
    assert exc.value.row == 1


def test_matlab_errors(tmp_path):
    import scipy.io as sio

    p = tmp_path / "back.mat"
    sio.savemat(p, {"t": np.array([0.0, 0.1, 0.05]), "alpha": np.ones(3)})
    with pytest.raises(ReaderError, match="non-monotonic") as exc:
        read(p)
    assert exc.value.channel == "t" and exc.value.row == 2
    p = tmp_path / "nan.mat"
    sio.savemat(p, {"time": np.array([0.0, np.nan, 0.2]), "alpha": np.ones(3)})
    with pytest.raises(ReaderError, match="missing or non-finite time") as exc:
        read(p)
    assert exc.value.row == 1
    p = tmp_path / "labels.mat"
    sio.savemat(p, {"fdata": np.zeros((3, 2)), "varlab": np.array(["time", "time"])})
    with pytest.raises(ReaderError, match="duplicate channel name") as exc:
        read(p)
    assert exc.value.channel == "time"


def test_hdf5_without_time(tmp_path):
    import h5py

    p = tmp_path / "notime.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("alpha", data=np.zeros(5))
    with pytest.raises(ReaderError, match="no time dataset or table found"):
        read(p)


def test_ulog_truncated(tmp_path):
    src = rs.SHARED_FORMATS / "ulog" / "sample_log_small.ulg"
    if not src.is_file():
        pytest.skip("shared ULog sample not present")
    data = src.read_bytes()
    p = tmp_path / "cut_defs.ulg"
    p.write_bytes(data[:3000])  # inside the definitions section
    with pytest.raises(ReaderError, match="corrupt or truncated ULog file"):
        read(p)
    p = tmp_path / "cut_data.ulg"
    p.write_bytes(data[: len(data) // 2 + 7])  # inside a data message: the rest is kept
    rec = read(p)
    (warning,) = rec.metadata["warnings"]
    assert warning.startswith("truncated: incomplete last message at byte offset")
    assert len(rec.groups) > 10
    bad = bytearray(data)
    for k in range(400_000, 400_200):
        bad[k] ^= 0x5A
    p = tmp_path / "corrupt.ulg"
    p.write_bytes(bytes(bad))
    with pytest.raises(ReaderError, match="unknown message type") as exc:
        read(p)  # the first message header inside the damaged bytes
    assert exc.value.offset is not None and 400_000 <= exc.value.offset < 400_200


def test_ch10_corrupt_and_truncated(tmp_path, good):
    src = good["bus.c10"][0]
    data = bytearray(src.read_bytes())
    p = tmp_path / "cut_first.c10"
    p.write_bytes(bytes(data[:20]))
    with pytest.raises(ReaderError, match="not a Chapter 10 file") as exc:
        read(p, format="ch10")
    assert exc.value.offset == 0
    # the second packet (time) starts after the TMATS packet; break its header checksum
    first_len = int.from_bytes(data[4:8], "little")
    bad = bytearray(data)
    bad[first_len + 22] ^= 0xFF
    p = tmp_path / "corrupt.c10"
    p.write_bytes(bytes(bad))
    with pytest.raises(ReaderError, match="corrupt packet") as exc:
        read(p)
    assert exc.value.offset == first_len
    p = tmp_path / "cut_data.c10"
    p.write_bytes(bytes(data[: len(data) - 10]))  # only the 1553 packet is incomplete
    with pytest.raises(ReaderError, match="no complete data packet"):
        read(p)


def test_ch10_bad_interface(good):
    path = good["bus.c10"][0]
    with pytest.raises(ReaderError, match="needs rt and subaddress") as exc:
        read(path, profile={"interface": {"parameters": [{"name": "x", "word": 1}]}})
    assert exc.value.channel == "x"
    with pytest.raises(ReaderError, match="unknown keys"):
        read(
            path,
            profile={
                "interface": {"parameters": [{"name": "x", "rt": 1, "subaddress": 2, "wrd": 1}]}
            },
        )


@pytest.mark.parametrize(("name", "writer", "fragments"), CORRUPT, ids=[c[0] for c in CORRUPT])
def test_library_failures_in_one_line_and_nothing_on_stderr(
    tmp_path, capfd, name, writer, fragments
):
    import gc

    p = tmp_path / name
    writer(p)
    capfd.readouterr()
    with pytest.raises(ReaderError) as exc:
        read(p)
    gc.collect()  # a half-built library object's __del__ must not print either
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(p))
    for frag in fragments:
        assert frag in msg, msg
    assert capfd.readouterr() == ("", "")


def test_library_messages_are_collected_not_printed(capfd):
    import logging
    import warnings

    from ingest.readers._common import library_messages

    log = logging.getLogger("asammdf")
    before = (log.handlers[:], log.propagate)
    with library_messages("asammdf") as got:
        logging.getLogger("asammdf").error("Expected block @0x10")
        warnings.warn("Mean of empty slice", RuntimeWarning, stacklevel=1)
        warnings.warn("old API", DeprecationWarning, stacklevel=1)
        _ = np.zeros(2) / 0.0  # a floating-point notice: ignored
    assert got == ["Expected block @0x10", "Mean of empty slice"]
    assert capfd.readouterr() == ("", "")
    assert (log.handlers, log.propagate) == before  # the logger as it was
