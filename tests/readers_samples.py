"""Test helper: small files in every reader's format, written by each format's own library.

Every writer returns the path and the truth it wrote (time in ns, channel values in the file's
unit). The signal is a short-period-like response (elevator 3211 input through a second-order
pitch model, seeded noise) at 50 Hz, with a slower altitude channel at 10 Hz, so the files look
like flight-test records (Klein & Morelli 2006, ch. 9 input design; the values only need to be
known, not realistic).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

FAST_HZ = 50.0
SLOW_EVERY = 5  # the slow channel is sampled every 5th fast sample (10 Hz)
N = 200
SHARED_FORMATS = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "formats"


@dataclass
class Truth:
    """What a sample file holds: time [ns] and values by channel, per rate group."""

    groups: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = field(default_factory=dict)
    units: dict[str, str | None] = field(default_factory=dict)
    start_time: datetime | None = None


def signals(seed: int = 7) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """(t_s, fast channels, slow t_s, slow h) with seeded noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FAST_HZ
    dt = 1.0 / FAST_HZ
    de = np.zeros(N)
    k0 = 20
    for amp, length in ((1.0, 3), (-1.0, 2), (1.0, 1), (-1.0, 1)):
        de[k0 : k0 + length * 10] = amp * 2.0  # deg
        k0 += length * 10
    wn, zeta = 3.0, 0.5
    alpha = np.zeros(N)
    alpha_dot = 0.0
    for k in range(1, N):
        acc = -2 * zeta * wn * alpha_dot - wn**2 * (alpha[k - 1] - 3.0) - 0.8 * wn**2 * de[k - 1]
        alpha_dot += acc * dt
        alpha[k] = alpha[k - 1] + alpha_dot * dt
    alpha[0] = 3.0
    alpha += rng.normal(0, 0.02, N)
    q = np.gradient(alpha, dt) + rng.normal(0, 0.1, N)
    fast = {"alpha": np.round(alpha, 6), "q": np.round(q, 6), "de": np.round(de, 6)}
    ts = t[::SLOW_EVERY]
    h = np.round(1500.0 + 0.5 * np.arange(ts.size) + rng.normal(0, 0.3, ts.size), 4)
    return t, fast, ts, h


def _ns(t_s: np.ndarray) -> np.ndarray:
    return np.round(t_s * 1e9).astype(np.int64)


UNITS = {"alpha": "deg", "q": "deg/s", "de": "deg", "h": "ft"}


def write_csv(path: Path, *, units_row: bool = True, delimiter: str = ",") -> Truth:
    """CSV with a units row (or ``name [unit]`` headers) and a blank-celled 10 Hz channel."""
    t, fast, ts, h = signals()
    names = ["time", *fast, "h"]
    with open(path, "w", newline="") as f:
        if units_row:
            f.write(delimiter.join(names) + "\n")
            f.write(delimiter.join(["s", *[UNITS[n] for n in names[1:]]]) + "\n")
        else:
            f.write(delimiter.join(["time [s]", *[f"{n} [{UNITS[n]}]" for n in names[1:]]]) + "\n")
        for k in range(N):
            row = [f"{t[k]:.4f}", *[f"{fast[n][k]:.6f}" for n in fast]]
            row.append(f"{h[k // SLOW_EVERY]:.4f}" if k % SLOW_EVERY == 0 else "")
            f.write(delimiter.join(row) + "\n")
    tr = Truth(units={"time": "s", **UNITS})
    tr.groups["main"] = (_ns(t), fast)
    tr.groups["10Hz"] = (_ns(ts), {"h": h})
    return tr


def write_bare_matrix(path: Path) -> Truth:
    """Headerless blank-separated numeric matrix (classic flight-test ASCII export)."""
    t, fast, _, _ = signals()
    with open(path, "w") as f:
        for k in range(N):
            f.write(f"  {t[k]:10.4f} " + " ".join(f"{fast[n][k]:12.6f}" for n in fast) + "\n")
    tr = Truth(units={"time": "s", **UNITS})
    tr.groups["main"] = (_ns(t), fast)
    return tr


def write_parquet(path: Path) -> Truth:
    """Parquet with an int64 ns time column and ``unit`` field metadata (store convention)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t, fast, _, _ = signals()
    fields = [pa.field("time", pa.int64())]
    fields += [pa.field(n, pa.float64(), metadata={"unit": UNITS[n]}) for n in fast]
    schema = pa.schema(fields, metadata={"aircraft": "demo"})
    table = pa.Table.from_arrays(
        [pa.array(_ns(t)), *[pa.array(fast[n]) for n in fast]], schema=schema
    )
    pq.write_table(table, path, row_group_size=64)
    tr = Truth(units=dict(UNITS))
    tr.groups["main"] = (_ns(t), fast)
    return tr


def write_mat5(path: Path) -> Truth:
    """MATLAB v5 .mat with variables as channels at two rates (t, t_slow)."""
    import scipy.io as sio

    t, fast, ts, h = signals()
    sio.savemat(
        path,
        {
            "t": t[:, None],
            **{n: v[:, None] for n, v in fast.items()},
            "t_slow": ts,
            "h_slow": h,
            "mass": 1043.5,
            "tail": "D-EFTB",
        },
    )
    tr = Truth()
    tr.groups["main"] = (_ns(t), fast)
    tr.groups["slow"] = (_ns(ts), {"h_slow": h})
    return tr


def write_mat5_sidpac(path: Path) -> Truth:
    """MATLAB v5 .mat in the SIDPAC layout: ``fdata`` matrix with a ``varlab`` label matrix."""
    import scipy.io as sio

    t, fast, _, _ = signals()
    labels = ["time (s)", "alpha (deg)", "q (deg/s)", "de (deg)"]
    width = max(len(s) for s in labels)
    varlab = np.array([s.ljust(width) for s in labels])
    fdata = np.column_stack([t, fast["alpha"], fast["q"], fast["de"]])
    sio.savemat(path, {"fdata": fdata, "varlab": varlab})
    tr = Truth(units={"time": "s", **UNITS})
    tr.groups["main"] = (_ns(t), fast)
    return tr


MAT73_HEADER = (
    b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 "
    b"HDF5 schema 1.00 ."
)


def write_mat73(path: Path) -> Truth:
    """A v7.3-style .mat: HDF5 with a 512-byte user block holding the MATLAB header.

    Arrays are stored transposed as MATLAB does (an N x 1 vector is HDF5 shape (1, N); the
    N x k ``fdata`` matrix is HDF5 (k, N)); ``varlab`` is a uint16 char matrix.
    """
    import h5py

    t, fast, _, _ = signals()
    labels = ["time (s)", "alpha (deg)", "q (deg/s)", "de (deg)"]
    fdata = np.column_stack([t, fast["alpha"], fast["q"], fast["de"]])
    with h5py.File(path, "w", userblock_size=512) as f:
        d = f.create_dataset("fdata", data=fdata.T)
        d.attrs["MATLAB_class"] = np.bytes_("double")
        width = max(len(s) for s in labels)
        chars = np.array([[ord(c) for c in s.ljust(width)] for s in labels], dtype=np.uint16)
        v = f.create_dataset("varlab", data=chars.T)
        v.attrs["MATLAB_class"] = np.bytes_("char")
        v.attrs["MATLAB_int_decode"] = np.int32(2)
    header = MAT73_HEADER.ljust(116) + b"\0" * 8 + struct.pack("<H", 0x0200) + b"IM"
    with open(path, "r+b") as f:
        f.write(header.ljust(512, b"\0"))
    tr = Truth(units={"time": "s", **UNITS})
    tr.groups["main"] = (_ns(t), fast)
    return tr


def write_hdf5(path: Path) -> Truth:
    """HDF5 with one group of datasets per rate (units in attributes) and a compound table."""
    import h5py

    t, fast, ts, h = signals()
    with h5py.File(path, "w") as f:
        f.attrs["aircraft"] = "demo"
        g = f.create_group("fast")
        g.create_dataset("time", data=t).attrs["units"] = "s"
        for n, v in fast.items():
            g.create_dataset(n, data=v).attrs["unit"] = UNITS[n]
        s = f.create_group("slow")
        s.create_dataset("t", data=ts)
        s.create_dataset("h", data=h).attrs["units"] = "ft"
        rec = np.zeros(ts.size, dtype=[("time", "f8"), ("h", "f8"), ("flag", "i4")])
        rec["time"], rec["h"], rec["flag"] = ts, h, np.arange(ts.size) % 2
        tab = f.create_dataset("table", data=rec)
        tab.attrs["units"] = [b"s", b"ft", b""]
    tr = Truth(units=dict(UNITS))
    tr.groups["fast"] = (_ns(t), fast)
    # h is in two rate groups: each is named by its group
    tr.groups["slow"] = (_ns(ts), {"slow/h": h})
    flag = (np.arange(ts.size) % 2).astype(np.int32)
    tr.groups["table"] = (_ns(ts), {"table/h": h, "flag": flag})
    return tr


def write_mdf4(path: Path) -> Truth:
    """MDF 4.10 written by asammdf: two channel groups at 50 Hz and 10 Hz, one linear conversion."""
    from asammdf import MDF, Signal

    t, fast, ts, h = signals()
    start = datetime(2024, 5, 6, 12, 30, 0, tzinfo=UTC)
    mdf = MDF(version="4.10")
    mdf.header.start_time = start
    sigs = [Signal(fast[n], t, name=n, unit=UNITS[n]) for n in fast]
    mdf.append(sigs, acq_name="fast", comment="fast group")
    # h stored as raw counts with a linear conversion h = 0.5 * raw + 1000 (ft)
    raw = np.round((h - 1000.0) / 0.5).astype(np.int32)
    conv = {"a": 0.5, "b": 1000.0}
    mdf.append(
        [Signal(raw, ts, name="h", unit="ft", conversion=conv)], acq_name="slow", comment="slow"
    )
    mdf.save(path, overwrite=True)
    mdf.close()
    tr = Truth(units=dict(UNITS), start_time=start)
    tr.groups["fast"] = (_ns(t), fast)
    tr.groups["slow"] = (_ns(ts), {"h": raw * 0.5 + 1000.0})
    return tr


# ---------------------------------------------------------------- Chapter 10 (pychapter10)

CH10_START = datetime(2024, 5, 6, 12, 0, 0, tzinfo=UTC)
CH10_RTC0 = 1_000_000
CH10_RT, CH10_SA = 14, 11


def ch10_interface() -> dict:
    """Interface definition matching ``write_ch10``: alpha (signed, 0.001 deg/LSB), h (2 words)."""
    return {
        "year": 2024,
        "parameters": [
            {
                "name": "alpha",
                "rt": CH10_RT,
                "subaddress": CH10_SA,
                "word": 1,
                "signed": True,
                "scale": 0.001,
                "unit": "deg",
            },
            {
                "name": "h",
                "rt": CH10_RT,
                "subaddress": CH10_SA,
                "word": 2,
                "words": 2,
                "scale": 0.01,
                "offset": -100.0,
                "unit": "ft",
            },
            {"name": "gear", "rt": CH10_RT, "subaddress": CH10_SA, "word": 4, "lsb": 3, "bits": 1},
        ],
    }


def write_ch10(path: Path, n_messages: int = 50, rate_hz: float = 20.0) -> Truth:
    """Chapter 10 file written with pychapter10: TMATS, a time packet, 1553 BC-to-RT messages.

    Each message (RT 14, receive, SA 11, 4 data words) carries alpha (int16, 0.001 deg/LSB),
    h (uint32 over two words, 0.01 ft/LSB - 100 ft) and a gear bit (word 4, bit 3). A second
    message (RT 5, transmit, SA 2) is not in the interface and stays as raw words.
    """
    from chapter10.computer import ComputerF1
    from chapter10.ms1553 import MS1553F1
    from chapter10.time import TimeF1

    rng = np.random.default_rng(3)
    alpha = np.round(rng.normal(3.0, 1.0, n_messages), 3)
    h = np.round(1500 + np.cumsum(rng.normal(0, 1, n_messages)), 2)
    gear = (np.arange(n_messages) >= n_messages // 2).astype(float)
    tmats = b"G\\106:07;\r\nG\\DSI\\N:1;\r\nR-1\\ID:TEST;\r\nR-1\\N:2;\r\n"
    out = bytes(ComputerF1(channel_id=0, data_type=0x01, rtc=CH10_RTC0, data=tmats))
    tp = TimeF1(channel_id=1, data_type=0x11, rtc=CH10_RTC0, date_format=1)
    tp.time = CH10_START.replace(tzinfo=None)
    out += bytes(tp)
    pk = MS1553F1(channel_id=3, data_type=0x19, rtc=CH10_RTC0)
    stamps = CH10_RTC0 + np.round(np.arange(n_messages) * 1e7 / rate_hz).astype(np.int64)
    for k in range(n_messages):
        cmd = (CH10_RT << 11) | (0 << 10) | (CH10_SA << 5) | 4
        a_raw = int(round(alpha[k] / 0.001)) & 0xFFFF
        h_raw = int(round((h[k] + 100.0) / 0.01))
        w4 = 0x8000 | (int(gear[k]) << 3) | 0x0001
        status = CH10_RT << 11
        data = struct.pack("<6H", cmd, a_raw, h_raw >> 16, h_raw & 0xFFFF, w4, status)
        pk.append(MS1553F1.Message(data=data, ipts=int(stamps[k]), length=len(data), bus=0))
        cmd2 = (5 << 11) | (1 << 10) | (2 << 5) | 2
        data2 = struct.pack("<5H", cmd2, 5 << 11, 0x1234, k, 0)
        pk.append(MS1553F1.Message(data=data2[:8], ipts=int(stamps[k]) + 500, length=8, bus=1))
    pk.count = 2 * n_messages
    out += bytes(pk)
    path.write_bytes(out)
    t = (stamps - CH10_RTC0) * 100
    tr = Truth(start_time=CH10_START, units={"alpha": "deg", "h": "ft", "gear": None})
    tr.groups["1553/ch3/RT14-R-SA11"] = (t, {"alpha": alpha, "h": h, "gear": gear})
    tr.groups["1553/ch3/RT5-T-SA2"] = (
        t + 500 * 100,
        {
            "1553/ch3/RT5-T-SA2/w01": np.full(n_messages, 0x1234),
            "1553/ch3/RT5-T-SA2/w02": np.arange(n_messages),
        },
    )
    return tr


WRITERS = {
    "csv_units_row.csv": ("csv", write_csv),
    "csv_brackets.tsv": ("csv", lambda p: write_csv(p, units_row=False, delimiter="\t")),
    "csv_semicolon.txt": ("csv", lambda p: write_csv(p, delimiter=";")),
    "bare_matrix.dat": ("csv", write_bare_matrix),
    "store_like.parquet": ("parquet", write_parquet),
    "vars.mat": ("mat", write_mat5),
    "sidpac.mat": ("mat", write_mat5_sidpac),
    "sidpac73.mat": ("mat73", write_mat73),
    "channels.h5": ("hdf5", write_hdf5),
    "groups.mf4": ("mdf4", write_mdf4),
    "bus.c10": ("ch10", write_ch10),
}

SHARED = {
    "ch10/discrete.c10": "ch10",
    "ch10/sample.c10": "ch10",
    "ulog/sample_log_small.ulg": "ulog",
    "ulog/sample_appended_multiple.ulg": "ulog",
    "mdf4/test_batch.mf4": "mdf4",
    "mdf4/test_metadata.mf4": "mdf4",
    "mat/pymatreader_v7.mat": "mat",
    "mat/pymatreader_v73.mat": "mat73",
    "dataflash/test.BIN": "dataflash",
}


def write_all(folder: Path) -> dict[str, tuple[Path, str, Truth]]:
    """Write every sample into ``folder``: name -> (path, format, truth)."""
    out = {}
    for name, (fmt, writer) in WRITERS.items():
        p = folder / name
        out[name] = (p, fmt, writer(p))
    return out
