"""Test helper: ArduPilot DataFlash (.BIN) logs written with struct from the FMT layout.

pymavlink has a DataFlash reader but no writer, so the messages are packed here the way
ArduPilot's AP_Logger writes them: ``A3 95 <type>`` then the fields little-endian, packed,
as the message's FMT record declares (format characters as in ArduPilot's LogStructure.h and
pymavlink's ``FORMAT_TO_STRUCT``). The log has FMT, UNIT, MULT and FMTU records, parameters,
text messages and data messages at several rates, two IMU instances, GPS time, format
multipliers (``c``, ``L``, ``e``) and FMTU multipliers (MAG in milligauss), a type without
FMTU (no units) and RCOU servo outputs; every value is known.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

HEAD = b"\xa3\x95"
STRUCT = {
    "a": "32h",
    "b": "b",
    "B": "B",
    "g": "e",
    "h": "h",
    "H": "H",
    "i": "i",
    "I": "I",
    "f": "f",
    "n": "4s",
    "N": "16s",
    "Z": "64s",
    "c": "h",
    "C": "H",
    "e": "i",
    "E": "I",
    "L": "i",
    "d": "d",
    "M": "B",
    "q": "q",
    "Q": "Q",
}
T0_US = 12_345_678  # boot time of the first message [us]
GPS_WEEK = 2300
GPS_LEAP_S = 18
GPS_EPOCH = datetime(1980, 1, 6, tzinfo=UTC)

UNITS = {
    "s": "s",
    "#": "instance",
    "-": "",
    "d": "deg",
    "h": "degheading",
    "E": "rad/s",
    "o": "m/s/s",
    "n": "m/s",
    "m": "m",
    "P": "Pa",
    "O": "degC",
    "G": "Gauss",
    "Y": "us",
    "D": "deglatitude",
    "U": "deglongitude",
    "S": "satellites",
}
MULTS = {"-": 0.0, "?": 1.0, "0": 1.0, "B": 1e-2, "C": 1e-3, "F": 1e-6, "G": 1e-7}


@dataclass(frozen=True)
class MsgType:
    """One message type: id, name, format characters, columns, FMTU unit and mult ids."""

    type: int
    name: str
    fmt: str
    columns: str
    units: str | None = None
    mults: str | None = None

    @property
    def struct(self) -> str:
        return "<" + "".join(STRUCT[c] for c in self.fmt)

    @property
    def length(self) -> int:
        return 3 + struct.calcsize(self.struct)


FMT = MsgType(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
UNIT = MsgType(129, "UNIT", "QbZ", "TimeUS,Id,Label")
MULT = MsgType(130, "MULT", "Qbd", "TimeUS,Id,Mult")
FMTU = MsgType(131, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")
PARM = MsgType(132, "PARM", "QNf", "TimeUS,Name,Value", "s--", "F--")
MSG = MsgType(133, "MSG", "QZ", "TimeUS,Message", "s-", "F-")
ATT = MsgType(
    134,
    "ATT",
    "QccccCCCCB",
    "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF",
    "sddddhhdh-",
    "FBBBBBBBB-",
)
IMU = MsgType(
    135, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ", "s#EEEooo", "F-000000"
)
GPS = MsgType(
    136,
    "GPS",
    "QBBIHBcLLeffff",
    "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw",
    "s#-s-S-DUmnhnh",
    "F--C--BGGB0000",
)
BARO = MsgType(137, "BARO", "QBffc", "TimeUS,I,Alt,Press,Temp", "s#mPO", "F-00B")
ARSP = MsgType(138, "ARSP", "QBff", "TimeUS,I,Airspeed,DiffPress", "s#nP", "F-00")
MAG = MsgType(139, "MAG", "QBhhh", "TimeUS,I,MagX,MagY,MagZ", "s#GGG", "F-CCC")
RCOU = MsgType(140, "RCOU", "QHHHH", "TimeUS,C1,C2,C3,C4", "sYYYY", "F----")
CTUN = MsgType(141, "CTUN", "Qff", "TimeUS,NavRoll,ThO")  # no FMTU: no units
TYPES = (FMT, UNIT, MULT, FMTU, PARM, MSG, ATT, IMU, GPS, BARO, ARSP, MAG, RCOU, CTUN)
PARAMS = {"ARSPD_RATIO": 1.9936, "INS_ACCEL_FILTER": 20.0, "SERVO1_MIN": 1100.0}
CHANGED = ("INS_ACCEL_FILTER", 10.0)  # set again after arming
TEXTS = ("ArduPlane V4.5.0 (12345678)", "Armed")


def pack(mt: MsgType, *values: object) -> bytes:
    """One message: header, type id, fields packed as the format says."""
    vals = [v.encode("ascii") if isinstance(v, str) else v for v in values]
    return HEAD + bytes([mt.type]) + struct.pack(mt.struct, *vals)


def fmt_record(mt: MsgType) -> bytes:
    """The FMT record declaring ``mt``."""
    return pack(FMT, mt.type, mt.length, mt.name, mt.fmt, mt.columns)


@dataclass
class Truth:
    """What the log holds, as the reader should return it (multipliers applied)."""

    groups: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = field(default_factory=dict)
    units: dict[str, str | None] = field(default_factory=dict)
    start_time: datetime | None = None
    params: dict[str, float] = field(default_factory=dict)
    texts: tuple[str, ...] = ()
    offsets: dict[str, list[int]] = field(default_factory=dict)  # group -> message offsets
    size: int = 0


def _f32(x: float) -> float:
    return float(np.float32(x))


def write_dataflash(path: Path, *, seconds: float = 2.0) -> Truth:
    """A known-truth ArduPilot log of ``seconds`` (see the module docstring)."""
    events: list[tuple[int, int, bytes, str | None, dict[str, float]]] = []
    seq = [0]

    def add(t_us: int, mt: MsgType, group: str | None, vals: dict[str, float], *raw) -> None:
        seq[0] += 1
        events.append((t_us, seq[0], pack(mt, *raw), group, vals))

    n_att = round(seconds * 50)
    for k in range(n_att):  # ATT 50 Hz, centidegrees
        t_us = T0_US + 2000 + k * 20_000
        ts = k / 50.0
        roll = round(1000 * np.sin(2 * np.pi * 0.5 * ts))
        pitch = round(300 + 200 * np.cos(2 * np.pi * 0.5 * ts))
        yaw = (9000 + 10 * k) % 36000
        vals = {"DesRoll": roll / 100, "Roll": roll / 100, "DesPitch": pitch / 100}
        vals |= {"Pitch": pitch / 100, "DesYaw": yaw / 100, "Yaw": yaw / 100}
        vals |= {"ErrRP": 0.02, "ErrYaw": 0.05, "AEKF": 3}
        add(t_us, ATT, "ATT", vals, t_us, roll, roll, pitch, pitch, yaw, yaw, 2, 5, 3)
    for k in range(round(seconds * 100)):  # IMU 100 Hz, two instances
        ts = k / 100.0
        for inst in (0, 1):
            t_us = T0_US + k * 10_000 + inst * 250
            gyr = [0.1 * np.sin(2 * np.pi * ts) + 0.01 * inst, -0.05 + 0.001 * k, 0.02]
            acc = [0.5 + inst, 0.1 * np.cos(2 * np.pi * ts), -9.80665 + 0.01 * k]
            vals = {n: _f32(v) for n, v in zip(("GyrX", "GyrY", "GyrZ"), gyr, strict=True)}
            vals |= {n: _f32(v) for n, v in zip(("AccX", "AccY", "AccZ"), acc, strict=True)}
            add(t_us, IMU, f"IMU[{inst}]", vals, t_us, inst, *gyr, *acc)
    n10 = round(seconds * 10)
    for k in range(n10):  # 10 Hz: GPS (time from the 5th fix on), BARO, ARSP, MAG, CTUN
        t_us = T0_US + 5000 + k * 100_000
        week = GPS_WEEK if k >= 4 else 0
        gms = 302_400_000 + k * 100 if k >= 4 else 0
        lat, lng, alt = 473_977_420 + 10 * k, 85_455_940 - 5 * k, 48_850 + k
        spd, crs, vz = 20.0 + 0.1 * k, 45.0, -0.5
        vals = {"Status": 3 if k >= 4 else 1, "GMS": gms / 1000, "GWk": week, "NSats": 12}
        vals |= {"HDop": 0.75, "Lat": lat / 1e7, "Lng": lng / 1e7, "Alt": alt / 100}
        vals |= {"Spd": _f32(spd), "GCrs": crs, "VZ": vz, "Yaw": 0.0}
        raw = (t_us, 0, int(vals["Status"]), gms, week, 12, 75, lat, lng, alt, spd, crs, vz, 0.0)
        add(t_us, GPS, "GPS[0]", vals, *raw)
        tb = t_us + 1000
        b_alt, press, temp = 100.0 + 0.25 * k, 100_000.0 - 3.0 * k, 2512 + k
        vals = {"Alt": b_alt, "Press": press, "Temp": temp / 100}
        add(tb, BARO, "BARO[0]", vals, tb, 0, b_alt, press, temp)
        ta = t_us + 2000
        aspd, dp = 22.0 + 0.2 * k, 300.0 + 5.0 * k
        add(ta, ARSP, "ARSP[0]", {"Airspeed": _f32(aspd), "DiffPress": dp}, ta, 0, aspd, dp)
        tm = t_us + 3000
        mag = (210 + k, -35 - k, 400)
        vals = {"MagX": mag[0] / 1000, "MagY": mag[1] / 1000, "MagZ": mag[2] / 1000}
        add(tm, MAG, "MAG[0]", vals, tm, 0, *mag)
        tc = t_us + 4000
        add(tc, CTUN, "CTUN", {"NavRoll": _f32(1.5 * k), "ThO": 55.0}, tc, 1.5 * k, 55.0)
    for k in range(round(seconds * 25)):  # RCOU 25 Hz, PWM microseconds
        t_us = T0_US + 7000 + k * 40_000
        pwm = (1500 + k % 400, 1500 - k % 400, 1100 + 10 * k % 800, 1500)
        vals = {f"C{i + 1}": float(v) for i, v in enumerate(pwm)}
        add(t_us, RCOU, "RCOU", vals, t_us, *pwm)
    # parameters and texts: at the start; one parameter changed and one text after arming
    for name, value in PARAMS.items():
        add(T0_US, PARM, None, {}, T0_US, name, value)
    add(T0_US, MSG, None, {}, T0_US, TEXTS[0])
    t_arm = T0_US + 1_000_000
    add(t_arm, PARM, None, {}, t_arm, CHANGED[0], CHANGED[1])
    add(t_arm, MSG, None, {}, t_arm, TEXTS[1])
    events.sort(key=lambda e: (e[0], e[1]))

    head = b"".join(fmt_record(mt) for mt in TYPES)
    head += b"".join(pack(UNIT, 0, ord(k), v) for k, v in UNITS.items())
    head += b"".join(pack(MULT, 0, ord(k), v) for k, v in MULTS.items())
    head += b"".join(pack(FMTU, 0, mt.type, mt.units, mt.mults) for mt in TYPES if mt.units)
    body = bytearray(head)
    truth = Truth(params={**PARAMS}, texts=TEXTS)
    rows: dict[str, tuple[list[int], dict[str, list[float]]]] = {}
    for t_us, _, buf, group, vals in events:
        if group is not None:
            ts, cols = rows.setdefault(group, ([], {}))
            ts.append((t_us - T0_US) * 1000)
            for k, v in vals.items():
                cols.setdefault(k, []).append(v)
            truth.offsets.setdefault(group, []).append(len(body))
        body += buf
    path.write_bytes(bytes(body))
    truth.size = len(body)
    for group, (ts, cols) in rows.items():
        truth.groups[group] = (
            np.asarray(ts, dtype=np.int64),
            {f"{group}.{k}": np.asarray(v, dtype=np.float64) for k, v in cols.items()},
        )
    for mt in TYPES[6:]:
        for i, col in enumerate(mt.columns.split(",")):
            if col in ("TimeUS", "I"):
                continue
            unit = UNITS[mt.units[i]] if mt.units else None
            for g in truth.groups:
                if g.split("[")[0] == mt.name:
                    truth.units[f"{g}.{col}"] = unit
    # GPS time of the 5th fix (row 4) minus its time since the first stamp
    gps_t = truth.groups["GPS[0]"][0][4]
    gps_utc = GPS_EPOCH + timedelta(weeks=GPS_WEEK, milliseconds=302_400_000 + 400)
    truth.start_time = (
        gps_utc - timedelta(seconds=GPS_LEAP_S) - timedelta(microseconds=int(gps_t) // 1000)
    )
    return truth
