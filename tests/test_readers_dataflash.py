"""ArduPilot DataFlash reader on a known-truth log written here (tests/dataflash_samples.py),
on the shared sample written by ArduPilot (pymavlink's tests/test.BIN), and end to end
through the ingest pipeline with the built-in ``ardupilot`` profile.

Truth: every value of the written log is known (format multipliers, FMTU multipliers and
float32 rounding applied in the writer); times are exact integers (us -> ns).
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from ingest.readers import dataflash as df
from ingest.readers import registry
from ingest.record import ReaderError
from tests import dataflash_samples as ds
from tests.readers_samples import SHARED_FORMATS, write_all

SHARED_BIN = SHARED_FORMATS / "dataflash" / "test.BIN"


def test_registry_lists_the_reader_before_the_text_reader() -> None:
    order = registry.DETECTION_ORDER
    assert registry.READERS["dataflash"] == ("pymavlink", "ingest.readers.dataflash")
    assert order.index("dataflash") < order.index("csv")


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ds.Truth]:
    p = tmp_path_factory.mktemp("df") / "flight.BIN"
    return p, ds.write_dataflash(p)


def test_groups_times_and_values_match_the_written_log(log) -> None:
    p, truth = log
    rec = df.read(p)
    assert rec.format == "dataflash" and rec.reader == "ingest.readers.dataflash"
    assert {g.name for g in rec.groups} == set(truth.groups)
    for g in rec.groups:
        t, cols = truth.groups[g.name]
        assert g.is_loaded
        np.testing.assert_array_equal(g.time, t, err_msg=g.name)
        assert set(g.channels) == set(cols), g.name
        for name, ch in g.channels.items():
            np.testing.assert_allclose(ch.values, cols[name], rtol=1e-12, atol=0, err_msg=name)
    # two IMU instances are two groups, 100 Hz each, 250 us apart; ATT 50 Hz, RCOU 25 Hz
    imu0, imu1 = rec.group("IMU[0]"), rec.group("IMU[1]")
    assert imu0.n_rows == imu1.n_rows == 200
    assert imu0.nominal_rate_hz() == pytest.approx(100.0)
    assert rec.group("ATT").nominal_rate_hz() == pytest.approx(50.0)
    assert rec.group("RCOU").nominal_rate_hz() == pytest.approx(25.0)
    np.testing.assert_array_equal(imu1.time - imu0.time, 250_000)
    assert imu1.metadata["instance"] == "1" and imu1.metadata["instance_field"] == "I"
    assert "IMU[1].I" not in imu1.channels  # the instance is the group, not a channel
    # time zero is the first stamp of the log (an IMU[0] message at boot + 12.345678 s)
    assert imu0.time[0] == 0 and rec.metadata["time_origin_us"] == ds.T0_US


def test_multipliers_applied_once_and_units_spelled_for_ftdb(log) -> None:
    p, _ = log
    rec = df.read(p)
    ch = {n: c for g in rec.groups for n, c in g.channels.items()}
    # format 'c' (x0.01) with FMTU multiplier B (1e-2): applied once, not twice
    assert ch["ATT.Roll"].values[25] == pytest.approx(10.0)  # sin peak: 1000 cdeg
    assert ch["ATT.Yaw"].values[0] == pytest.approx(90.0)
    # 'L' x1e-7 degrees, 'e' x0.01 m, FMTU-only multiplier C on int16 milligauss
    assert ch["GPS[0].Lat"].values[0] == pytest.approx(47.397742, abs=1e-9)
    assert ch["GPS[0].Alt"].values[0] == pytest.approx(488.50)
    assert ch["MAG[0].MagX"].values[0] == pytest.approx(0.210)
    assert ch["GPS[0].GMS"].values[4] == pytest.approx(302_400.4)  # ms x1e-3 -> s
    units = {
        "ATT.Roll": "deg",
        "ATT.Yaw": "deg",  # degheading
        "IMU[0].GyrX": "rad/s",
        "IMU[1].AccZ": "m/s^2",  # m/s/s
        "GPS[0].Lat": "deg",  # deglatitude
        "GPS[0].GMS": "s",
        "GPS[0].Spd": "m/s",
        "GPS[0].NSats": "satellites",  # unknown to ftdb: kept as given
        "GPS[0].Status": None,  # '-' no unit
        "BARO[0].Press": "Pa",
        "BARO[0].Temp": "degC",
        "MAG[0].MagX": "Gauss",
        "RCOU.C1": "us",
        "CTUN.NavRoll": None,  # no FMTU for CTUN
    }
    assert {n: ch[n].unit for n in units} == units
    assert ch["ATT.Yaw"].metadata["dataflash_unit"] == "degheading"
    # unscaled integers keep their type; scaled and float fields are float64
    assert ch["RCOU.C1"].values.dtype == np.uint16 and ch["ATT.AEKF"].values.dtype == np.uint8
    assert ch["ATT.Roll"].values.dtype == ch["IMU[0].GyrX"].values.dtype == np.float64


def test_start_time_parameters_and_messages(log) -> None:
    p, truth = log
    rec = df.read(p)
    assert rec.start_time == truth.start_time
    # pymavlink's own clock agrees (its GPS time base, float seconds)
    from pymavlink.DFReader import DFReader_binary

    ref = DFReader_binary(str(p))
    ref_start = ref.clock.timebase + ds.T0_US * 1e-6
    assert rec.start_time.timestamp() == pytest.approx(ref_start, abs=1e-6)
    ref.close()
    params = rec.metadata["parameters"]
    assert params.keys() == truth.params.keys()
    for k, v in truth.params.items():
        assert params[k] == pytest.approx(v, rel=1e-7)
    name, value = ds.CHANGED
    assert rec.metadata["parameter_changes"] == [(1_000_000_000, name, value)]
    assert [m["text"] for m in rec.metadata["messages"]] == list(truth.texts)
    assert [m["time_ns"] for m in rec.metadata["messages"]] == [0, 1_000_000_000]
    fmt = rec.metadata["formats"]["IMU"]
    assert fmt["format"] == "QBffffff" and fmt["units"] == "s#EEEooo"
    assert rec.metadata["units"]["o"] == "m/s/s" and rec.metadata["multipliers"]["B"] == 0.01
    assert rec.metadata["warnings"] == []


def test_large_logs_stream_each_group_in_bounded_chunks(log, monkeypatch) -> None:
    p, truth = log
    loaded = df.read(p)
    sizes: list[int] = []
    real = df._records

    def spy(path, offsets, dtype):
        sizes.append(int(offsets.size))
        return real(path, offsets, dtype)

    monkeypatch.setattr(df, "LOAD_LIMIT_VALUES", 0)
    lazy = df.read(p)
    monkeypatch.setattr(df, "_records", spy)
    for g in lazy.groups:
        assert not g.is_loaded and g.n_rows == truth.groups[g.name][0].size
        chunks = list(g.iter_chunks(7))
        assert all(c.n_rows <= 7 for c in chunks)
        ref = loaded.group(g.name)
        np.testing.assert_array_equal(np.concatenate([c.time for c in chunks]), ref.time)
        for name in g.channels:
            got = np.concatenate([c.values[name] for c in chunks])
            np.testing.assert_array_equal(got, ref.channels[name].values)
    assert sizes and max(sizes) <= 7  # never more than one chunk of messages decoded at once


def test_header_only_lists_groups_channels_and_units(log) -> None:
    p, truth = log
    rec = df.read(p, header_only=True)
    assert {g.name: g.n_rows for g in rec.groups} == {k: v[0].size for k, v in truth.groups.items()}
    g = rec.group("IMU[1]")
    assert g.time is None and g.channels["IMU[1].GyrX"].unit == "rad/s"


def test_can_read_claims_only_dataflash(log, tmp_path) -> None:
    p, _ = log
    assert df.can_read(p)
    others = write_all(tmp_path)
    assert not any(df.can_read(q) for q, _, _ in others.values())
    noise = tmp_path / "noise.BIN"
    noise.write_bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    assert not df.can_read(noise) and not df.can_read(tmp_path / "absent.BIN")
    # no other reader claims the DataFlash log
    for name in registry.DETECTION_ORDER:
        if name != "dataflash" and registry.available(name):
            assert not registry.get_reader(name).can_read(p), name


def test_truncated_log_before_any_data_message_fails_in_one_line(log, tmp_path) -> None:
    p, _ = log
    cut = tmp_path / "cut.BIN"
    cut.write_bytes(p.read_bytes()[:1000])  # inside the FMT records
    with pytest.raises(ReaderError) as exc:
        df.read(cut)
    assert str(exc.value) == (
        f"{cut}, byte offset 1000: no data messages (the log holds only FMT/FMTU/UNIT/MULT/"
        "PARM/MSG records or ends before its first data message)"
    )


def test_log_cut_inside_a_message_keeps_the_complete_ones(log, tmp_path) -> None:
    p, truth = log
    at = truth.offsets["ATT"][40]
    cut = tmp_path / "cut.BIN"
    cut.write_bytes(p.read_bytes()[: at + 9])
    rec = df.read(cut)
    assert rec.metadata["warnings"] == [
        f"truncated: incomplete last message at byte offset {at} ignored"
    ]
    assert rec.group("ATT").n_rows == 40
    np.testing.assert_array_equal(rec.group("ATT").time, truth.groups["ATT"][0][:40])


@pytest.mark.parametrize(
    ("insert", "message"),
    [
        (b"\x01\x02\x03\x04", "corrupt DataFlash log: bytes 01 02 03 are not a message header"),
        (b"\xa3\x95\x07" + bytes(8), "corrupt DataFlash log: message type 7 has no FMT record"),
    ],
)
def test_corrupt_bytes_mid_log_name_the_byte_offset(log, tmp_path, insert, message) -> None:
    p, truth = log
    at = truth.offsets["IMU[0]"][50]
    data = p.read_bytes()
    bad = tmp_path / "bad.BIN"
    bad.write_bytes(data[:at] + insert + data[at:])
    with pytest.raises(ReaderError) as exc:
        df.read(bad)
    assert str(exc.value) == f"{bad}, byte offset {at}: {message}"


def test_not_a_log_and_decreasing_time(log, tmp_path) -> None:
    p, truth = log
    other = tmp_path / "x.BIN"
    other.write_bytes(b"ULog\x01\x12\x35" + bytes(100))
    with pytest.raises(ReaderError, match="byte offset 0: not a DataFlash log"):
        df.read(other)
    # ATT message 30 stamped before message 29
    data = bytearray(p.read_bytes())
    o29, o30 = truth.offsets["ATT"][29], truth.offsets["ATT"][30]
    data[o30 + 3 : o30 + 11] = data[o29 + 3 : o29 + 11]
    data[o30 + 3] -= 1
    bad = tmp_path / "time.BIN"
    bad.write_bytes(bytes(data))
    with pytest.raises(ReaderError) as exc:
        df.read(bad)
    assert str(exc.value) == (
        f"{bad}, channel 'ATT.TimeUS', row 30, byte offset {o30}: non-monotonic time (decreasing)"
    )


def test_ardupilot_profile_maps_to_canonical_si(log, catalog, monkeypatch) -> None:
    from ingest.pipeline import ingest_path

    p, truth = log
    res = ingest_path(catalog, p, profile="ardupilot")
    assert res.status == "ingested" and res.format == "dataflash"
    chans = {c["name"]: c for c in catalog.record_detail(res.record_id)["channel_list"]}
    expect = {
        "phi": ("rad", "ATT.Roll"),
        "theta": ("rad", "ATT.Pitch"),
        "psi": ("rad", "ATT.Yaw"),
        "p": ("rad/s", "IMU[0].GyrX"),
        "az": ("m/s^2", "IMU[0].AccZ"),
        "vd": ("m/s", "GPS[0].VZ"),
        "h_gps": ("m", "GPS[0].Alt"),
        "ps": ("Pa", "BARO[0].Press"),
        "vcas": ("m/s", "ARSP[0].Airspeed"),
    }
    for name, (unit, source) in expect.items():
        assert (chans[name]["unit"], chans[name]["source_name"]) == (unit, source), name
    assert chans["RCOU.C1"]["unit"] == "s"  # unmapped PWM: us converted, name kept
    assert chans["IMU[1].GyrX"]["unit"] == "rad/s"  # second IMU kept under its own name
    data = catalog.read_channels(res.record_id, ["phi", "az", "vcas", "IMU[1].AccX"])
    frames = {k: v for df_ in data.values() for k, v in df_.items()}
    np.testing.assert_allclose(
        frames["phi"].to_numpy(), np.radians(truth.groups["ATT"][1]["ATT.Roll"]), rtol=1e-12
    )
    np.testing.assert_allclose(
        frames["az"].to_numpy(), truth.groups["IMU[0]"][1]["IMU[0].AccZ"], rtol=1e-12
    )
    np.testing.assert_allclose(
        frames["vcas"].to_numpy(), truth.groups["ARSP[0]"][1]["ARSP[0].Airspeed"], rtol=1e-12
    )


needs_shared = pytest.mark.skipif(not SHARED_BIN.is_file(), reason="shared test.BIN absent")


@needs_shared
def test_shared_log_written_by_ardupilot() -> None:
    rec = df.read(SHARED_BIN)
    rows = {g.name: g.n_rows for g in rec.groups}
    assert len(rows) == 44
    assert {k: rows[k] for k in ("ATT", "IMU", "IMU2", "GPS", "BARO", "RCOU")} == {
        "ATT": 24,
        "IMU": 45,
        "IMU2": 45,
        "GPS": 5,
        "BARO": 8,
        "RCOU": 23,
    }
    # the file is cut at 64 KiB, inside its last message
    assert rec.metadata["warnings"] == [
        "truncated: incomplete last message at byte offset 65512 ignored"
    ]
    att = rec.group("ATT")
    np.testing.assert_allclose(att.channels["ATT.Roll"].values[:3], [-7.18, -7.37, -7.31])
    assert att.time[0] == 1_001_000  # 81795644 us, 1.001 ms after the first stamp
    assert att.channels["ATT.Roll"].unit is None  # a 2017 log: no FMTU, no units
    # GPS week/ms time: the same start as pymavlink's clock
    assert rec.start_time == datetime(2017, 10, 29, 1, 47, 9, 939172, tzinfo=UTC)
    params = rec.metadata["parameters"]
    assert len(params) == 809 and params["FORMAT_VERSION"] == 13 and params["SYSID_MYGCS"] == 255
    assert rec.metadata["messages"][0]["text"] == "ArduPlane V3.8.2-dev (8178ab40)"


@needs_shared
def test_shared_log_values_match_pymavlink_and_axes_are_frd() -> None:
    from pymavlink.DFReader import DFReader_binary

    rec = df.read(SHARED_BIN)
    ref = DFReader_binary(str(SHARED_BIN))
    msgs: dict[str, list] = {}
    while (m := ref.recv_match(type=["ATT", "IMU", "GPS", "NKF1"])) is not None:
        msgs.setdefault(m.get_type(), []).append(m)
    for name, ms in msgs.items():
        g = rec.group(name)
        for ch in g.channels:
            want = np.array([getattr(m, ch.split(".", 1)[1]) for m in ms], dtype=np.float64)
            np.testing.assert_allclose(g.channels[ch].values, want, rtol=1e-12, err_msg=ch)
    # at rest (GPS speed < 0.3 m/s) the accelerometers measure -g in FRD body axes:
    # ax = g sin(theta), az = -g cos(phi) cos(theta), ay of the sign of -sin(phi)
    imu, att = rec.group("IMU"), rec.group("ATT")
    theta = np.radians(np.interp(imu.time, att.time, att.channels["ATT.Pitch"].values))
    phi = np.radians(np.interp(imu.time, att.time, att.channels["ATT.Roll"].values))
    g0 = 9.80665
    assert np.max(rec.group("GPS").channels["GPS.Spd"].values) < 0.3
    assert np.mean(imu.channels["IMU.AccX"].values) == pytest.approx(
        np.mean(g0 * np.sin(theta)), abs=0.15
    )
    assert np.mean(imu.channels["IMU.AccZ"].values) == pytest.approx(
        np.mean(-g0 * np.cos(phi) * np.cos(theta)), abs=0.25
    )
    assert np.mean(imu.channels["IMU.AccY"].values) > 0 > np.mean(phi)
    ref.close()


def test_a_type_whose_fmt_contradicts_its_format_is_skipped(log, tmp_path) -> None:
    p, truth = log
    # FMT says 20 bytes for 'Qf' (15 bytes): the messages are walked by the FMT length and
    # the type is listed as skipped, the rest of the log is read
    bad = ds.MsgType(150, "BAD", "Qf", "TimeUS,X")
    fmt = ds.pack(ds.FMT, bad.type, 20, bad.name, bad.fmt, bad.columns)
    msg = ds.HEAD + bytes([bad.type]) + bytes(17)
    q = tmp_path / "badfmt.BIN"
    q.write_bytes(p.read_bytes() + fmt + msg)
    rec = df.read(q)
    assert "does not match format 'Qf'" in rec.metadata["skipped_types"]["BAD"]
    assert {g.name for g in rec.groups} == set(truth.groups)


def test_streamed_log_ingests_like_a_loaded_one(log, catalog, monkeypatch) -> None:
    from ingest.pipeline import ingest_path

    p, truth = log
    monkeypatch.setattr(df, "LOAD_LIMIT_VALUES", 0)  # every group lazy, streamed in chunks
    res = ingest_path(catalog, p, profile="ardupilot", config={"chunk_rows": 16})
    data = catalog.read_channels(res.record_id, ["q", "theta"])
    frames = {k: v for df_ in data.values() for k, v in df_.items()}
    np.testing.assert_allclose(
        frames["q"].to_numpy(), truth.groups["IMU[0]"][1]["IMU[0].GyrY"], rtol=1e-12
    )
    np.testing.assert_allclose(
        frames["theta"].to_numpy(), np.radians(truth.groups["ATT"][1]["ATT.Pitch"]), rtol=1e-12
    )
