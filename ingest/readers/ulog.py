"""PX4 ULog reader (pyulog), format name ``"ulog"``.

Each logged topic instance (``name``, ``multi_id``) is one rate group, named ``name`` for
instance 0 and ``name[<multi_id>]`` otherwise; every field except ``timestamp`` is a channel
named ``<group>.<field>`` (``vehicle_attitude.q[0]``, ``actuator_outputs[1].output[3]``;
arrays appear as ``field[i]``), so names are unique in the record. A topic with a quaternion
``q[0..3]`` (PX4: Hamilton, w first, rotating body FRD axes to NED) also gets its Euler
3-2-1 angles ``<group>.roll``, ``.pitch``, ``.yaw`` in rad (unit ``rad``, ``derived_from``
in their metadata). Time is the topic's ``timestamp`` (microseconds since boot), counted from
the log's start timestamp. ULog carries no units (``unit`` is ``None`` except for the Euler
angles).
``start_time`` (UTC) comes from GNSS time (``time_utc_usec`` of ``vehicle_gps_position`` or
``sensor_gps``) when present. Info messages, initial parameters, logged text messages and
dropouts are kept in ``metadata``; a ``SENS_BARO_QNH`` other than 1013.25 hPa is a warning
(``baro_alt_meter`` is then not pressure altitude). pyulog parses the whole file in memory.
"""

from __future__ import annotations

import contextlib
import io
import struct
from datetime import UTC, datetime, timedelta
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import check_monotonic, ensure_file, package_version
from ingest.readers._magic import is_ulog
from ingest.record import RateGroup, ReaderError, RecordData, SourceChannel

NAME = "ulog"
_MSG_TYPES = set(b"BFIMPQARDLCSO")
GPS_TOPICS = ("vehicle_gps_position", "sensor_gps")
STANDARD_QNH_HPA = 1013.25


def can_read(path: str | PathLike[str]) -> bool:
    """True for the ULog magic ``ULog 01 12 35`` at byte 0."""
    try:
        return is_ulog(path)
    except Exception:  # noqa: BLE001 - never raises
        return False


def _walk(path: Path) -> tuple[str, int]:
    """Walk the message headers (uint16 size, uint8 type) after the 16-byte file header:
    ``("end", n)`` for a clean end, ``("cut", offset)`` for a message cut by the end of file,
    ``("unknown", offset)`` at a byte that is no message type (padding before appended
    data, or corruption)."""
    data = path.read_bytes()
    n = len(data)
    if n < 16:
        return "cut", 0
    off = 16
    unpack = struct.Struct("<HB").unpack_from
    while off + 3 <= n:
        size, mtype = unpack(data, off)
        if mtype not in _MSG_TYPES:
            return "unknown", off
        if off + 3 + size > n:
            return "cut", off
        off += 3 + size
    return ("end", n) if off == n else ("cut", off)


def truncation_offset(path: Path) -> int | None:
    """Byte offset of a message cut by the end of file, ``None`` if the file ends cleanly.

    Stops without a verdict at an unknown message type (e.g. padding before appended data).
    """
    kind, off = _walk(path)
    return off if kind == "cut" else None


def _gps_start(ulog: Any) -> datetime | None:
    for d in ulog.data_list:
        if d.name in GPS_TOPICS and "time_utc_usec" in d.data:
            utc = d.data["time_utc_usec"].astype(np.int64)
            ok = np.flatnonzero(utc > 0)
            if ok.size:
                i = int(ok[0])
                boot_us = int(d.data["timestamp"][i]) - int(ulog.start_timestamp)
                start_us = int(utc[i]) - boot_us
                return datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=start_us)
    return None


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a ULog file: one rate group per topic instance."""
    from pyulog import ULog

    p = ensure_file(path)
    if not is_ulog(p):
        raise ReaderError(p, "not a ULog file (magic bytes missing)", offset=0)
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            ulog = ULog(str(p), parse_header_only=header_only)
    except Exception as e:  # noqa: BLE001 - pyulog raises several types
        raise ReaderError(p, f"corrupt ULog file: {type(e).__name__}: {e}") from None
    if ulog.file_corruption:
        note = " ".join(out.getvalue().split())[:200]
        kind, off = _walk(p)
        where = {"offset": off} if kind != "end" else {}
        if kind == "unknown":
            note = note or f"unknown message type {p.read_bytes()[off + 2]:#04x}"
        raise ReaderError(
            p, f"corrupt or truncated ULog file ({note or 'pyulog flagged corruption'})", **where
        )
    warnings: list[str] = []
    if not header_only and not ulog.data_list:
        raise ReaderError(p, "no logged data (truncated or empty ULog file)")
    if not header_only:
        cut = truncation_offset(p)
        if cut is not None:
            # a logger cut off mid-message: pyulog keeps every complete message before it
            warnings.append(f"truncated: incomplete last message at byte offset {cut} ignored")
    version = package_version("pyulog")
    start_ts = int(ulog.start_timestamp)
    groups: list[RateGroup] = []
    if header_only:
        for name, fmt in sorted(ulog.message_formats.items()):
            channels = {}
            for ftype, size, fname in fmt.fields:
                if fname.startswith("_padding") or fname == "timestamp":
                    continue
                fields = [f"{fname}[{i}]" for i in range(size)] if size else [fname]
                for f in fields:
                    n = f"{name}.{f}"
                    channels[n] = SourceChannel(n, None, None, None, {"ulog_type": ftype})
            channels.update(_euler_channels(name, channels, None))
            groups.append(RateGroup(name, channels, metadata={"ulog_format": name}))
    else:
        for d in ulog.data_list:
            gname = d.name if d.multi_id == 0 else f"{d.name}[{d.multi_id}]"
            ts = d.data["timestamp"].astype(np.int64)
            t = (ts - start_ts) * 1000
            check_monotonic(p, t, channel=f"{gname}.timestamp")
            types = {f.field_name: f.type_str for f in d.field_data}
            channels = {}
            for k, v in d.data.items():
                if k == "timestamp" or k.startswith("_padding"):
                    continue
                arr = v.astype(np.uint8) if v.dtype.kind == "b" else v
                n = f"{gname}.{k}"
                channels[n] = SourceChannel(n, arr, None, None, {"ulog_type": types.get(k)})
            channels.update(_euler_channels(gname, channels, d.data))
            groups.append(
                RateGroup(
                    gname, channels, time=t, metadata={"topic": d.name, "multi_id": d.multi_id}
                )
            )
    qnh = ulog.initial_parameters.get("SENS_BARO_QNH")
    if qnh is not None and abs(float(qnh) - STANDARD_QNH_HPA) > 0.005:
        warnings.append(
            f"SENS_BARO_QNH = {float(qnh):g} hPa: vehicle_air_data.baro_alt_meter is the altitude "
            "above that QNH, not pressure altitude"
        )
    meta: dict[str, Any] = {
        "info": {k: _plain(v) for k, v in ulog.msg_info_dict.items()},
        "initial_parameters": {k: _plain(v) for k, v in ulog.initial_parameters.items()},
        "start_timestamp_us": start_ts,
        "last_timestamp_us": int(ulog.last_timestamp),
        "warnings": warnings,
    }
    if not header_only:
        meta["messages"] = [
            {"timestamp_us": int(m.timestamp), "level": m.log_level_str(), "text": m.message}
            for m in ulog.logged_messages
        ]
        meta["dropouts"] = [
            {"timestamp_us": int(dr.timestamp), "duration_ms": int(dr.duration)}
            for dr in ulog.dropouts
        ]
        meta["changed_parameters"] = [
            (int(ts), k, _plain(v)) for ts, k, v in ulog.changed_parameters
        ]
    start = None if header_only else _gps_start(ulog)
    return RecordData(groups, meta, start, NAME, __name__, version, Path(p))


EULER = ("roll", "pitch", "yaw")


def quaternion_to_euler(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Euler 3-2-1 angles (roll, pitch, yaw) [rad] of quaternions ``q`` (N x 4, w first).

    The quaternions are normalised; an all-zero (unset) quaternion gives NaN.
    """
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        w, x, y, z = (q / norm[:, None]).T
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _euler_channels(
    group: str, channels: dict[str, SourceChannel], data: dict[str, np.ndarray] | None
) -> dict[str, SourceChannel]:
    """``<group>.roll/.pitch/.yaw`` [rad] from the group's ``q[0..3]``; {} without them.

    ``data``: the topic's fields (None for header-only groups: channels without values).
    """
    src = [f"{group}.q[{i}]" for i in range(4)]
    names = [f"{group}.{a}" for a in EULER]
    if not all(s in channels for s in src) or any(n in channels for n in names):
        return {}
    if data is None:
        values: tuple[Any, ...] = (None, None, None)
    else:
        values = quaternion_to_euler(np.column_stack([data[f"q[{i}]"] for i in range(4)]))
    desc = "Euler 3-2-1 angle from the quaternion q (w first, body FRD to NED)"
    meta = {"derived_from": src}
    return {n: SourceChannel(n, v, "rad", desc, meta) for n, v in zip(names, values, strict=True)}


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return v
