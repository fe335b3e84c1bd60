"""Each reader on files written by the format's own library: values, times, units, groups.

Truth is what the writer put in the file (tests/readers_samples.py); tolerances are those of the
file's number formatting (text: 6 decimals) or exact for binary formats.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ingest.readers import detect, read
from ingest.record import RecordData
from tests import readers_samples as rs

BARE_PROFILE = {"columns": [("time", "s"), ("alpha", "deg"), ("q", "deg/s"), ("de", "deg")]}


@pytest.fixture(scope="module")
def samples(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, str, rs.Truth]]:
    return rs.write_all(tmp_path_factory.mktemp("readers"))


def _profile(name: str):
    if name == "bare_matrix.dat":
        return BARE_PROFILE
    if name == "bus.c10":
        return {"interface": rs.ch10_interface()}
    return None


def assert_matches(rec: RecordData, truth: rs.Truth, atol: float = 0.0) -> None:
    """Every truth group and channel is in the record with the same time and values."""
    for gname, (t, chans) in truth.groups.items():
        g = rec.group(gname)
        assert g.is_loaded
        np.testing.assert_array_equal(g.time, t)  # ns, exact
        for c, v in chans.items():
            np.testing.assert_allclose(g.channels[c].values, v, rtol=0, atol=atol, err_msg=c)
            if c in truth.units and truth.units[c] is not None:
                assert g.channels[c].unit == truth.units[c], c
    if truth.start_time is not None:
        assert rec.start_time == truth.start_time


@pytest.mark.parametrize("name", list(rs.WRITERS))
def test_reader_recovers_what_was_written(samples, name):
    path, fmt, truth = samples[name]
    assert detect(path) == fmt
    rec = read(path, profile=_profile(name))
    assert rec.format == fmt
    assert rec.reader.startswith("ingest.readers.")
    assert rec.reader_version and rec.reader_version != "unknown"
    # text: 6 decimals written; scaled bus integers: float rounding of raw * scale + offset
    atol = {"csv": 5e-7, "ch10": 1e-9}.get(fmt, 0.0)
    assert_matches(rec, truth, atol=atol)


@pytest.mark.parametrize("name", list(rs.WRITERS))
def test_header_only_lists_channels_without_samples(samples, name):
    path, fmt, truth = samples[name]
    head = read(path, profile=_profile(name), header_only=True)
    names = set(head.channel_names())
    if fmt != "ch10":  # Chapter 10 groups come from the bus traffic, read only in full
        for _, chans in truth.groups.values():
            assert set(chans) <= names
    for g in head.groups:
        assert g.time is None
        assert all(c.values is None for c in g.channels.values())
        with pytest.raises(ValueError, match="no samples"):
            next(g.iter_chunks())


@pytest.mark.parametrize("name", list(rs.WRITERS))
def test_chunks_concatenate_to_the_whole(samples, name):
    path, _, _ = samples[name]
    rec = read(path, profile=_profile(name))
    for g in rec.groups:
        chunks = list(g.iter_chunks(max_rows=37))
        assert all(c.n_rows <= 37 for c in chunks)
        assert [c.start_row for c in chunks] == list(range(0, g.n_rows, 37))
        np.testing.assert_array_equal(np.concatenate([c.time for c in chunks]), g.time)
        for cname, ch in g.channels.items():
            np.testing.assert_array_equal(
                np.concatenate([c.values[cname] for c in chunks]), ch.values
            )


def test_csv_units_from_header_forms(samples):
    for name in ("csv_units_row.csv", "csv_brackets.tsv"):
        rec = read(samples[name][0])
        assert rec.group("main").channels["alpha"].unit == "deg"
        assert rec.group("10Hz").channels["h"].unit == "ft"
        assert rec.metadata["time_unit"] == "s"
    assert read(samples["csv_brackets.tsv"][0]).metadata["delimiter"] == "\t"


def test_csv_slow_channel_is_its_own_rate_group(samples):
    rec = read(samples["csv_units_row.csv"][0])
    main, slow = rec.group("main"), rec.group("10Hz")
    assert main.nominal_rate_hz() == pytest.approx(rs.FAST_HZ)
    assert slow.nominal_rate_hz() == pytest.approx(rs.FAST_HZ / rs.SLOW_EVERY)
    assert "h" not in main.channels


def _counting_parses(monkeypatch) -> list[int]:
    """Count the parses of the text reader (calls of its parser generator)."""
    from ingest.readers import text

    calls: list[int] = []
    real = text._iter_raw

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(text, "_iter_raw", counted)
    return calls


@pytest.mark.parametrize(
    ("stash_limit", "base_first", "spill_fails", "parses"),
    [
        (10**9, True, False, 1),
        (0, True, False, 2),
        (10**9, False, False, 1),  # the base group's values spilled to a temporary file
        (0, False, False, 2),
        (10**9, False, True, 3),  # no space for the spill: every group parses on its own
    ],
)
def test_csv_lazy_streaming_path_equals_loaded(
    samples, monkeypatch, stash_limit, base_first, spill_fails, parses
):
    """Large-file path: one parse for all groups — read base group first, the sparse groups'
    samples are kept on the way; a sparse group first, the base values go to a temporary
    file. Over the stash limit, or without room for the spill, groups take parses of their
    own. Either way the samples equal the loaded read."""
    import tempfile

    from ingest.readers import text

    if spill_fails:

        class Full:
            def write(self, _data):
                raise OSError(28, "No space left on device")

            def close(self):
                pass

        monkeypatch.setattr(tempfile, "TemporaryFile", lambda **_kw: Full())

    path = samples["csv_units_row.csv"][0]
    loaded = read(path)
    monkeypatch.setattr(text, "LOAD_LIMIT_BYTES", 0)
    monkeypatch.setattr(text, "BLOCK_BYTES", 2048)  # many pyarrow blocks
    monkeypatch.setattr(text, "SLICE_BLOCKS", 2)  # many parse slices, cut at line ends
    monkeypatch.setattr(text, "HEAD_ROWS", 100)  # planned from half the file
    monkeypatch.setattr(text, "STASH_LIMIT_VALUES", stash_limit)
    calls = _counting_parses(monkeypatch)
    lazy = read(path)
    assert [g.name for g in lazy.groups] == [g.name for g in loaded.groups] == ["main", "10Hz"]
    assert not any(g.is_loaded for g in lazy.groups)
    order = lazy.groups if base_first else lazy.groups[::-1]
    for g in order:
        full = g.load()
        ref = loaded.group(g.name)
        assert list(full.channels) == list(ref.channels)
        np.testing.assert_array_equal(full.time, ref.time)
        for c in ref.channels:
            np.testing.assert_array_equal(full.channels[c].values, ref.channels[c].values)
    assert len(calls) == parses


def test_csv_large_file_error_past_the_head_is_raised_while_streaming(tmp_path, monkeypatch):
    """Large-file path: read() plans from the head; a time error further on is raised, with
    its row, when the base group is iterated."""
    from ingest.readers import text
    from ingest.record import ReaderError

    p = tmp_path / "late_error.csv"
    rows = [f"{k * 0.01:.2f},{k}" for k in range(300)]
    rows[250] = "2.40,250"  # time goes back at data row 251 (line 252)
    p.write_text("time,alpha\n" + "\n".join(rows) + "\n")
    monkeypatch.setattr(text, "LOAD_LIMIT_BYTES", 0)
    monkeypatch.setattr(text, "BLOCK_BYTES", 512)
    monkeypatch.setattr(text, "HEAD_ROWS", 20)
    rec = read(p)
    with pytest.raises(ReaderError) as info:
        rec.group("main").load()
    assert info.value.row == 252 and "non-monotonic" in info.value.message


def test_csv_large_file_sparse_group_keeps_a_dropout_as_nan(tmp_path, monkeypatch):
    """Large-file path: two 10 Hz channels sampled together in the head stay one group when one
    of them drops out later (NaN there); the loaded read splits them by exact pattern."""
    from ingest.readers import text

    n = 400
    p = tmp_path / "dropout.csv"
    with open(p, "w") as f:
        f.write("time,alpha,h,fuel\n")
        for k in range(n):
            h = fuel = ""
            if k % 10 == 0:
                h = f"{1000 + k}"
                fuel = "" if 200 <= k < 300 else f"{500 - k * 0.1:.1f}"
            f.write(f"{k * 0.01:.2f},{k * 0.1:.1f},{h},{fuel}\n")
    exact = read(p)
    assert [g.name for g in exact.groups] == ["main", "10Hz", "10Hz_2"]
    monkeypatch.setattr(text, "LOAD_LIMIT_BYTES", 0)
    monkeypatch.setattr(text, "BLOCK_BYTES", 512)
    monkeypatch.setattr(text, "HEAD_ROWS", 100)
    rec = read(p)
    assert [g.name for g in rec.groups] == ["main", "10Hz"]
    rec.group("main").load()
    g = rec.group("10Hz").load()
    k = np.arange(0, n, 10)
    np.testing.assert_array_equal(g.time, k * 10_000_000)
    np.testing.assert_array_equal(g.channels["h"].values, 1000 + k)
    fuel = g.channels["fuel"].values
    gap = (k >= 200) & (k < 300)
    assert np.isnan(fuel[gap]).all()
    np.testing.assert_allclose(fuel[~gap], 500 - k[~gap] * 0.1)


def test_csv_iso_and_irig_time(tmp_path):
    iso = tmp_path / "iso.csv"
    iso.write_text(
        "utc,alpha\n2024-05-06T12:00:00.000Z,1.0\n2024-05-06T12:00:00.020Z,2.0\n"
        "2024-05-06T12:00:00.040Z,3.0\n"
    )
    rec = read(iso)
    assert rec.start_time is not None and rec.start_time.isoformat() == "2024-05-06T12:00:00+00:00"
    np.testing.assert_array_equal(rec.group("main").time, [0, 20_000_000, 40_000_000])
    irig = tmp_path / "irig.csv"
    irig.write_text("time,alpha\n127:12:00:00.000,1\n127:12:00:00.010,2\n127:12:00:00.020,3\n")
    rec = read(irig)
    np.testing.assert_array_equal(rec.group("main").time, [0, 10_000_000, 20_000_000])


def test_csv_time_unit_and_name_from_profile(tmp_path):
    p = tmp_path / "ms.csv"
    p.write_text("clock,alpha\n0,1\n20,2\n40,3\n")
    rec = read(p, profile={"time": {"name": "clock", "format": "ms"}})
    np.testing.assert_array_equal(rec.group("main").time, [0, 20_000_000, 40_000_000])


def test_real_profile_object_is_accepted(samples):
    from ingest.profiles.model import Profile

    prof = Profile.from_dict(
        {
            "name": "bare",
            "version": "1",
            "time": {"channel": "time", "format": "s"},
            "matrix": {
                "columns": ["time", "alpha", "q", "de"],
                "units": ["s", "deg", "deg/s", "deg"],
            },
        }
    )
    path, _, truth = samples["bare_matrix.dat"]
    assert_matches(read(path, profile=prof), truth, atol=5e-7)


def test_matlab_scalars_and_v73_labels(samples):
    rec = read(samples["vars.mat"][0])
    assert rec.metadata["scalars"]["mass"] == pytest.approx(1043.5)
    assert rec.metadata["strings"]["tail"] == ["D-EFTB"]
    for name in ("sidpac.mat", "sidpac73.mat"):
        rec = read(samples[name][0])
        assert rec.metadata["layout"] == "matrix"
        assert rec.group("main").channels["q"].unit == "deg/s"


def test_mat_profile_columns_name_an_unlabelled_matrix(tmp_path):
    import scipy.io as sio

    t, fast, _, _ = rs.signals()
    p = tmp_path / "nolabels.mat"
    sio.savemat(p, {"dat": np.column_stack([t, fast["alpha"], fast["q"], fast["de"]])})
    rec = read(p, profile=BARE_PROFILE)
    np.testing.assert_array_equal(rec.group("main").channels["alpha"].values, fast["alpha"])


def test_mdf4_conversion_applied_and_groups_not_merged(samples):
    rec = read(samples["groups.mf4"][0])
    fast, slow = rec.group("fast"), rec.group("slow")
    assert fast.n_rows == rs.N and slow.n_rows == rs.N // rs.SLOW_EVERY
    assert slow.channels["h"].unit == "ft"


def test_ch10_decodes_interface_and_keeps_raw_words(samples):
    path, _, truth = samples["bus.c10"]
    rec = read(path, profile={"interface": rs.ch10_interface()})
    assert "R-1\\ID" in rec.metadata["tmats_attributes"]
    assert rec.metadata["time_year_assumed"] is False
    raw = read(path)  # no interface: every message as raw words
    g = raw.group("1553/ch3/RT14-R-SA11")
    words = [f"1553/ch3/RT14-R-SA11/w{k:02d}" for k in range(1, 5)]
    assert list(g.channels) == words
    assert g.channels[words[0]].values.dtype == np.uint16


def test_parquet_float_seconds_and_timestamp_time(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = tmp_path / "sec.parquet"
    pq.write_table(pa.table({"t": [0.0, 0.02, 0.04], "alpha": [1.0, 2.0, 3.0]}), p)
    np.testing.assert_array_equal(read(p).group("main").time, [0, 20_000_000, 40_000_000])
    p2 = tmp_path / "ts.parquet"
    ts = pa.array([0, 10, 20], type=pa.int64()).cast(pa.timestamp("ms", tz="UTC"))
    pq.write_table(pa.table({"timestamp": ts, "q": [0.1, 0.2, 0.3]}), p2)
    rec = read(p2)
    assert rec.start_time is not None and rec.start_time.year == 1970
    np.testing.assert_array_equal(rec.group("main").time, [0, 10_000_000, 20_000_000])


def test_ch10_analog_subchannels_scaled_and_timed(tmp_path):
    """Two interleaved analog subchannels at 100 Hz, int16 counts, decoded by the interface."""
    import struct

    from chapter10.analog import AnalogF1
    from chapter10.time import TimeF1

    rate, n_per_packet, r0 = 100.0, 20, 5_000_000
    tp = TimeF1(channel_id=1, data_type=0x11, rtc=r0, date_format=1)
    tp.time = rs.CH10_START.replace(tzinfo=None)
    out = bytes(tp)
    rng = np.random.default_rng(11)
    counts = rng.integers(-3000, 3000, size=(2, 2 * n_per_packet))
    for k in range(2):
        rtc = r0 + int(k * n_per_packet / rate * 1e7)
        pk = AnalogF1(
            channel_id=21,
            data_type=0x21,
            rtc=rtc,
            length=16,
            mode=0,
            subchannel=0,
            subchannel_count=2,
            same=1,
            factor=0,
        )
        for i in range(n_per_packet):
            for sub in range(2):
                c = int(counts[sub, k * n_per_packet + i])
                pk.append(AnalogF1.Message(data=struct.pack("<h", c)))
        out += bytes(pk)
    p = tmp_path / "analog.c10"
    p.write_bytes(out)
    iface = {
        "parameters": [
            {
                "name": "nz",
                "bus": "analog",
                "channel_id": 21,
                "subchannel": 1,
                "rate_hz": rate,
                "scale": 0.0005,
                "offset": 1.0,
                "unit": "g",
            },
            {
                "name": "de_pot",
                "bus": "analog",
                "channel_id": 21,
                "subchannel": 2,
                "rate_hz": rate,
                "scale": 0.01,
                "unit": "deg",
            },
        ]
    }
    rec = read(p, profile={"interface": iface})
    nz = rec.group("analog/ch21/sub1")
    np.testing.assert_allclose(nz.channels["nz"].values, counts[0] * 0.0005 + 1.0, atol=1e-12)
    np.testing.assert_allclose(
        rec.group("analog/ch21/sub2").channels["de_pot"].values, counts[1] * 0.01, atol=1e-12
    )
    np.testing.assert_array_equal(
        nz.time, np.round(np.arange(2 * n_per_packet) * 1e7).astype(np.int64)
    )
    assert nz.channels["nz"].unit == "g" and rec.start_time == rs.CH10_START
    # without the interface the analog packets are only counted
    assert not read(p).groups and read(p).metadata["packets"] == {
        "time F1 ch1": 1,
        "analog F1 ch21": 2,
    }


@pytest.mark.parametrize(
    ("name", "module", "limit"),
    [
        ("store_like.parquet", "parquet", "LOAD_LIMIT_VALUES"),
        ("channels.h5", "hdf5", "LOAD_LIMIT_VALUES"),
        ("sidpac73.mat", "mat73", "LOAD_LIMIT_VALUES"),
        ("groups.mf4", "mdf4", "LOAD_LIMIT_VALUES"),
    ],
)
def test_large_file_path_streams_the_same_samples(samples, monkeypatch, name, module, limit):
    import importlib

    path, _, truth = samples[name]
    mod = importlib.import_module(f"ingest.readers.{module}")
    monkeypatch.setattr(mod, limit, 0)  # every file counts as large: groups stay lazy
    rec = read(path)
    assert all(not g.is_loaded for g in rec.groups)
    for gname, (t, chans) in truth.groups.items():
        g = rec.group(gname)
        chunks = list(g.iter_chunks(max_rows=16))
        assert max(c.n_rows for c in chunks) <= 16
        np.testing.assert_array_equal(np.concatenate([c.time for c in chunks]), t)
        for c, v in chans.items():
            np.testing.assert_array_equal(np.concatenate([k.values[c] for k in chunks]), v)


def test_csv_comments_and_blank_separated_header(tmp_path):
    t, fast, _, _ = rs.signals()
    p = tmp_path / "export.asc"
    with open(p, "w") as f:
        f.write("# flight 042, sortie 2\n# exported by DAS v3\n")
        f.write("Time(s)   alpha(deg)   q(deg/s)\n")
        for k in range(rs.N):
            f.write(f"{t[k]:8.3f} {fast['alpha'][k]:12.6f} {fast['q'][k]:12.6f}\n")
    rec = read(p)
    assert rec.metadata["comments"] == ["# flight 042, sortie 2", "# exported by DAS v3"]
    assert rec.metadata["delimiter"] == " "
    g = rec.group("main")
    assert g.channels["alpha"].unit == "deg" and g.channels["q"].unit == "deg/s"
    np.testing.assert_allclose(g.channels["alpha"].values, fast["alpha"], atol=5e-7)
    np.testing.assert_array_equal(g.time, np.round(t * 1e9).astype(np.int64))


def test_csv_two_slow_rates_and_dropout_in_fast_channel(tmp_path):
    """10 Hz and 5 Hz channels in a 50 Hz file become two groups; a fast dropout stays NaN."""
    t, fast, _, _ = rs.signals()
    p = tmp_path / "rates.csv"
    with open(p, "w") as f:
        f.write("time,alpha,h,fuel\n")
        for k in range(rs.N):
            a = "" if k == 57 else f"{fast['alpha'][k]:.6f}"
            h = f"{1000 + k}" if k % 5 == 0 else ""
            fu = f"{500 - k}" if k % 10 == 3 else ""
            f.write(f"{t[k]:.4f},{a},{h},{fu}\n")
    rec = read(p)
    main = rec.group("main")
    assert main.n_rows == rs.N and np.isnan(main.channels["alpha"].values[57])
    h, fuel = rec.group("10Hz"), rec.group("5Hz")
    assert list(h.channels) == ["h"] and h.nominal_rate_hz() == pytest.approx(10.0)
    assert list(fuel.channels) == ["fuel"] and fuel.nominal_rate_hz() == pytest.approx(5.0)
    np.testing.assert_array_equal(fuel.time, np.round(t[3::10] * 1e9).astype(np.int64))


def test_csv_large_file_base_channels_from_the_head(tmp_path, monkeypatch):
    """Large-file path: a channel dense in the first HEAD_ROWS rows stays a base channel after
    a long dropout; one absent from them (dense later) is base too; a 10 Hz one is a group."""
    from ingest.readers import text

    n = 200
    p = tmp_path / "head.csv"
    with open(p, "w") as f:
        f.write("time,alpha,dead,late,h\n")
        for k in range(n):
            dead = f"{k * 0.5:.1f}" if k < 60 else ""  # dense for 30 % of the rows, then blank
            late = f"{k * 2.0:.1f}" if k >= 30 else ""
            h = f"{1000 + k}" if k % 5 == 0 else ""
            f.write(f"{k * 0.02:.2f},{k * 0.1:.1f},{dead},{late},{h}\n")
    monkeypatch.setattr(text, "LOAD_LIMIT_BYTES", 0)
    monkeypatch.setattr(text, "BLOCK_BYTES", 512)
    monkeypatch.setattr(text, "SLICE_BLOCKS", 2)
    monkeypatch.setattr(text, "HEAD_ROWS", 20)
    rec = read(p)
    assert [g.name for g in rec.groups] == ["main", "10Hz"]
    main = rec.group("main").load()
    assert list(main.channels) == ["alpha", "dead", "late"] and main.n_rows == n
    dead = main.channels["dead"].values
    np.testing.assert_array_equal(dead[:60], np.arange(60) * 0.5)
    assert np.isnan(dead[60:]).all()
    late = main.channels["late"].values
    assert np.isnan(late[:30]).all()
    np.testing.assert_array_equal(late[30:], np.arange(30, n) * 2.0)
    np.testing.assert_array_equal(main.channels["alpha"].values, np.round(np.arange(n) * 0.1, 1))
    h = rec.group("10Hz").load()
    np.testing.assert_array_equal(h.channels["h"].values, 1000 + np.arange(0, n, 5))
    np.testing.assert_array_equal(h.time, np.arange(0, n, 5) * 20_000_000)


def test_ulog_header_only_lists_formats():
    p = rs.SHARED_FORMATS / "ulog" / "sample_log_small.ulg"
    if not p.is_file():
        pytest.skip("shared ULog sample not present")
    head = read(p, header_only=True)
    g = head.group("vehicle_attitude")
    assert "vehicle_attitude.q[0]" in g.channels and g.time is None
    assert g.channels["vehicle_attitude.roll"].unit == "rad"


@pytest.mark.parametrize(
    ("name", "data"),
    [
        ("bom.csv", "\ufefftime,alpha\ns,deg\n0,1.5\n0.1,2.5\n".encode()),
        ("latin1.csv", "time,alpha\ns,°\n0,1.5\n0.1,2.5\n".encode("latin-1")),
        ("trailing.csv", b"time,alpha,\ns,deg,\n0,1.5,\n0.1,2.5,\n"),
        ("comments_blank.csv", b"# c1\n\n# c2\ntime,alpha\n0,1.5\n0.1,2.5\n"),
        ("crlf.csv", b"time,alpha\r\ns,deg\r\n0,1.5\r\n0.1,2.5\r\n"),
        ("quoted.csv", b'"time [s]","alpha [deg]"\n0,1.5\n0.1,2.5\n'),
    ],
)
def test_csv_dialects(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    rec = read(p)
    (g,) = rec.groups
    assert list(g.channels) == ["alpha"]
    np.testing.assert_array_equal(g.time, [0, 100_000_000])
    np.testing.assert_array_equal(g.channels["alpha"].values, [1.5, 2.5])


def test_ch10_short_message_gives_nan_for_missing_words(tmp_path):
    import struct

    from chapter10.ms1553 import MS1553F1
    from chapter10.time import TimeF1

    tp = TimeF1(channel_id=1, data_type=0x11, rtc=0, date_format=1)
    tp.time = rs.CH10_START.replace(tzinfo=None)
    pk = MS1553F1(channel_id=3, data_type=0x19, rtc=0)
    for k, wc in enumerate((4, 1, 4)):  # the middle message carries only word 1
        cmd = (rs.CH10_RT << 11) | (rs.CH10_SA << 5) | wc
        words = [1000 + k, 0, 5000, 0][:wc]
        data = struct.pack(f"<{wc + 2}H", cmd, *words, rs.CH10_RT << 11)
        pk.append(MS1553F1.Message(data=data, ipts=k * 100_000, length=len(data)))
    pk.count = 3
    p = tmp_path / "short.c10"
    p.write_bytes(bytes(tp) + bytes(pk))
    rec = read(p, profile={"interface": rs.ch10_interface()})
    g = rec.group(f"1553/ch3/RT{rs.CH10_RT}-R-SA{rs.CH10_SA}")
    np.testing.assert_allclose(g.channels["alpha"].values, [1.0, 1.001, 1.002])
    h = g.channels["h"].values
    assert np.isnan(h[1]) and np.allclose(h[[0, 2]], 5000 * 0.01 - 100.0)
    np.testing.assert_array_equal(g.time, [0, 10_000_000, 20_000_000])


def test_ch10_pcm_unpacked_minor_frames(tmp_path):
    """PCM F1, unpacked 16-bit words with intra-packet headers: 8-word minor frames at 200 Hz."""
    import struct

    from chapter10.pcm import PCMF1
    from chapter10.time import TimeF1

    tp = TimeF1(channel_id=1, data_type=0x11, rtc=0, date_format=1)
    tp.time = rs.CH10_START.replace(tzinfo=None)
    rng = np.random.default_rng(5)
    n = 30
    egt = rng.integers(0, 4096, n)  # 12-bit counts in word 5
    pitch = rng.integers(-2000, 2000, n)  # signed 16-bit in word 6
    pk = PCMF1(channel_id=7, data_type=0x09, rtc=0, iph=1, unpacked=1, alignment=0)
    stamps = np.arange(n) * 50_000  # 10 MHz counts: 5 ms frames
    for k in range(n):
        words = [0xFE6B, 0x2840, k, 0, int(egt[k]) | 0xF000, int(pitch[k]) & 0xFFFF, 0, 0]
        pk.append(PCMF1.Message(data=struct.pack("<8H", *words), ipts=int(stamps[k])))
    p = tmp_path / "pcm.c10"
    p.write_bytes(bytes(tp) + bytes(pk))
    iface = {
        "parameters": [
            {
                "name": "egt",
                "bus": "pcm",
                "channel_id": 7,
                "frame_words": 8,
                "word": 5,
                "bits": 12,
                "scale": 0.25,
                "unit": "degC",
            },
            {
                "name": "pitch",
                "bus": "pcm",
                "channel_id": 7,
                "frame_words": 8,
                "word": 6,
                "signed": True,
                "scale": 0.01,
                "unit": "deg",
            },
            {"name": "sfid", "bus": "pcm", "channel_id": 7, "frame_words": 8, "word": 3},
        ]
    }
    g = read(p, profile={"interface": iface}).group("pcm/ch7")
    np.testing.assert_allclose(g.channels["egt"].values, egt * 0.25)
    np.testing.assert_allclose(g.channels["pitch"].values, pitch * 0.01, atol=1e-12)
    np.testing.assert_array_equal(g.channels["sfid"].values, np.arange(n))
    np.testing.assert_array_equal(g.time, stamps * 100)
    assert g.nominal_rate_hz() == pytest.approx(200.0)


def test_names_in_two_groups_are_qualified_when_streamed_too(samples, monkeypatch):
    from ingest.readers import hdf5

    path, _, truth = samples["channels.h5"]
    monkeypatch.setattr(hdf5, "LOAD_LIMIT_VALUES", 0)  # lazy groups, read in chunks
    g = read(path).group("table")
    assert not g.is_loaded and list(g.channels) == ["table/h", "flag"]
    chunks = list(g.iter_chunks(7))
    assert all(set(c.values) == {"table/h", "flag"} for c in chunks)
    h = np.concatenate([c.values["table/h"] for c in chunks])
    np.testing.assert_array_equal(h, truth.groups["table"][1]["table/h"])


def test_mdf4_name_in_two_groups_is_qualified(tmp_path):
    from asammdf import MDF, Signal

    p = tmp_path / "twice.mf4"
    t1, t2 = np.arange(50) * 0.02, np.arange(10) * 0.1
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t1), t1, name="alpha", unit="deg")], acq_name="fast")
    mdf.append(
        [Signal(np.cos(t2), t2, name="alpha", unit="deg"), Signal(t2, t2, name="h", unit="ft")],
        acq_name="slow",
    )
    mdf.save(p, overwrite=True)
    mdf.close()
    rec = read(p)
    assert list(rec.group("fast").channels) == ["fast/alpha"]
    assert list(rec.group("slow").channels) == ["slow/alpha", "h"]
    np.testing.assert_allclose(rec.group("slow").channels["slow/alpha"].values, np.cos(t2))
