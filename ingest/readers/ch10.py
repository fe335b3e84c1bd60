"""IRIG 106 Chapter 10 reader (pychapter10), format name ``"ch10"``.

What is read:

* the TMATS setup record (Computer-generated F1): text in ``metadata["tmats"]``, attributes
  (``CODE:VALUE;``) in ``metadata["tmats_attributes"]``;
* time packets (Time F1, IRIG-B/A/G, GPS, RTC): pairs (relative time counter, absolute time)
  that map every packet's and message's 10 MHz RTC / intra-packet time stamp to absolute time.
  ``start_time`` is the absolute time of the first time packet; group times count from it.
  IRIG day-of-year time has no year: the interface's ``year`` is used, else the current year
  (``metadata["time_year_assumed"]`` says so);
* MIL-STD-1553 F1 messages: one rate group per message (channel id, RT, T/R, subaddress),
  named ``1553/ch<id>/RT<rt>-<T|R>-SA<sa>``. Parameters listed in the interface definition
  are decoded to engineering values (word, bit field, sign, ``raw * scale + offset``, unit);
  messages the interface does not cover keep their raw data words, named by the group
  ``<group>/w01..wNN`` (``1553/ch3/RT5-T-SA2/w01``, uint16);
* Discrete F1: one group per channel, the raw 32-bit word ``discrete/ch<id>/word``;
* Analog F1: decoded only for subchannels the interface lists (with their sample rate);
* PCM F1 in unpacked mode with intra-packet headers (one minor frame per header, 16-bit word
  containers): one group per channel ``pcm/ch<id>``, one row per minor frame (time from its
  intra-packet time stamp), parameters listed in the interface decoded from their word.

Not read (counted in ``metadata["packets"]``): PCM in packed or throughput mode and
subcommutated words, ARINC-429, video, images, messages, Ethernet, UART, 1394. Mode codes are
skipped.

Interface definition (``profile.interface`` or ``profile.ch10``; mapping or object)::

    year = 2024                      # optional, for IRIG day-of-year time
    raw = true                       # keep raw words of unlisted messages (default true)
    [[interface.parameters]]
    name = "alpha_raw"               # channel name in the record
    bus = "1553"                     # "1553" (default) or "analog"
    channel_id = 3                   # optional: Chapter 10 channel id (any when absent)
    rt = 14                          # 1553 remote terminal address
    subaddress = 11
    transmit = false                 # optional T/R bit (any when absent)
    word = 1                         # 1-based data word; 32-bit values: words = 2 (MSW first)
    lsb = 0                          # optional bit field: lowest bit and number of bits
    bits = 16
    signed = true                    # two's complement on the bit field
    scale = 0.01                     # value = raw * scale + offset
    offset = 0.0
    unit = "deg"
    # analog: bus = "analog", channel_id, subchannel (1-based), rate_hz, scale, offset, unit
    # PCM: bus = "pcm", channel_id, frame_words (16-bit words per minor frame, sync included),
    #      word (1-based in the minor frame), lsb, bits, signed, scale, offset, unit
"""

from __future__ import annotations

import os
from collections import Counter, defaultdict
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import ensure_file, get_field, package_version
from ingest.readers._magic import is_ch10, is_ch10_header
from ingest.readers._profile import profile_interface
from ingest.record import RateGroup, ReaderError, RecordData, SourceChannel

NAME = "ch10"
RTC_NS = 100  # the relative time counter runs at 10 MHz
_TYPE_NAMES = {
    0x00: "computer F0",
    0x01: "TMATS",
    0x02: "event",
    0x03: "index",
    0x09: "PCM F1",
    0x11: "time F1",
    0x19: "1553 F1",
    0x1A: "1553 F2",
    0x21: "analog F1",
    0x29: "discrete F1",
    0x30: "message F0",
    0x38: "ARINC-429 F0",
    0x40: "video F0",
    0x41: "video F1",
    0x42: "video F2",
}


def can_read(path: str | PathLike[str]) -> bool:
    """True when the file starts with a Chapter 10 packet header (sync 0xEB25, checksum ok)."""
    try:
        return is_ch10(path)
    except Exception:  # noqa: BLE001 - never raises
        return False


@dataclass(frozen=True)
class Parameter:
    """One parameter of the interface definition (see the module docstring)."""

    name: str
    bus: str = "1553"
    channel_id: int | None = None
    rt: int | None = None
    subaddress: int | None = None
    transmit: bool | None = None
    word: int = 1
    words: int = 1
    lsb: int = 0
    bits: int | None = None
    signed: bool = False
    scale: float = 1.0
    offset: float = 0.0
    unit: str | None = None
    subchannel: int = 1
    rate_hz: float | None = None
    frame_words: int | None = None

    def matches(self, cid: int, rt: int, tr: int, sa: int) -> bool:
        """True when this 1553 parameter lives in message (cid, rt, tr, sa)."""
        return (
            self.bus == "1553"
            and (self.channel_id is None or self.channel_id == cid)
            and self.rt == rt
            and self.subaddress == sa
            and (self.transmit is None or int(self.transmit) == tr)
        )

    def decode(self, words: np.ndarray) -> np.ndarray:
        """Engineering values from the (n_messages, n_words) uint16 word matrix (NaN if short)."""
        n = words.shape[0]
        out = np.full(n, np.nan)
        last = self.word - 1 + self.words
        if words.shape[1] < last:
            return out
        raw = np.zeros(n, dtype=np.int64)
        for k in range(self.words):
            raw = (raw << 16) | words[:, self.word - 1 + k].astype(np.int64)
        total = 16 * self.words
        nbits = self.bits if self.bits is not None else total - self.lsb
        raw = (raw >> self.lsb) & ((1 << nbits) - 1)
        if self.signed:
            raw = np.where(raw >= (1 << (nbits - 1)), raw - (1 << nbits), raw)
        out = raw.astype(np.float64) * self.scale + self.offset
        return out


def parse_interface(path: Path, iface: Any) -> tuple[list[Parameter], dict[str, Any]]:
    """Parameters and options (``year``, ``raw``) of an interface definition."""
    if iface is None:
        return [], {"raw": True, "year": None}
    params = []
    fields = set(Parameter.__dataclass_fields__)
    for i, item in enumerate(get_field(iface, "parameters", []) or []):
        d = (
            dict(item)
            if isinstance(item, dict)
            else {k: getattr(item, k) for k in fields if hasattr(item, k)}
        )
        unknown = set(d) - fields
        if unknown or "name" not in d:
            raise ReaderError(
                path, f"interface parameter {i + 1}: unknown keys {sorted(unknown)} or no name"
            )
        p = Parameter(**d)
        if p.bus == "1553" and (p.rt is None or p.subaddress is None):
            raise ReaderError(
                path, "1553 interface parameter needs rt and subaddress", channel=p.name
            )
        params.append(p)
    names = [p.name for p in params]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ReaderError(path, "duplicate parameter name in the interface definition", channel=dup)
    raw = get_field(iface, "raw", True)
    return params, {"raw": bool(raw), "year": get_field(iface, "year")}


def _time_packet_ns(pk: Any, year: int | None) -> tuple[int, bool]:
    """Absolute UTC ns of a Time F1 packet from its BCD digits; (ns, year_assumed)."""
    g = pk.__dict__
    ms = g["Hmn"] * 100 + g["Tmn"] * 10
    sec = g["Sn"] + g["TSn"] * 10
    mins = g["Mn"] + g["TMn"] * 10
    hours = g["Hn"] + g["THn"] * 10
    assumed = False
    if not pk.date_format:
        doy = g["Dn"] + g["TDn"] * 10 + g.get("HDn", 0) * 100
        if year is None:
            year, assumed = datetime.now(UTC).year, True
        base = datetime(int(year), 1, 1, tzinfo=UTC) + timedelta(days=doy - 1)
    else:
        month = g["On"] + g["TOn"] * 10
        day = g["Dn"] + g["TDn"] * 10
        yr = g["Yn"] + g["TYn"] * 10 + g["HYn"] * 100 + g["OYn"] * 1000
        base = datetime(yr, month, day, tzinfo=UTC)
    dt = base + timedelta(hours=hours, minutes=mins, seconds=sec, milliseconds=ms)
    return int(dt.timestamp()) * 1_000_000_000 + dt.microsecond * 1000, assumed


def _tmats_attributes(text: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for entry in text.split(";"):
        entry = entry.strip()
        if ":" in entry and not entry.startswith("COMMENT"):
            k, v = entry.split(":", 1)
            out[k.strip()] = v.strip()
    return out


_CHECKSUM_WORDS = {1: np.dtype("<u1"), 2: np.dtype("<u2"), 3: np.dtype("<u4")}


def data_checksum_ok(packet: bytes, kind: int, secondary_header: bool) -> bool:
    """True when a packet's data checksum (packet flags bits 0-1: none, 8, 16 or 32 bit)
    matches: the sum of the body's bytes/words (after the 24-byte header and the 12-byte
    secondary header, filler included, the checksum itself excluded), modulo its width."""
    dtype = _CHECKSUM_WORDS.get(kind)
    if dtype is None:
        return True
    size = dtype.itemsize
    body = packet[24 + (12 if secondary_header else 0) : len(packet) - size]
    body += b"\0" * (-len(body) % size)
    total = int(np.frombuffer(body, dtype=dtype).sum(dtype=np.uint64)) % (1 << (8 * size))
    return total == int(np.frombuffer(packet[len(packet) - size :], dtype=dtype)[0])


def _check_data(
    path: Path, fd: int, start: int, length: int, kind: int, secondary: bool, channel: int | None
) -> None:
    if kind and not data_checksum_ok(os.pread(fd, length, start), kind, secondary):
        raise ReaderError(
            path,
            "corrupt packet data (data checksum mismatch)",
            channel=None if channel is None else f"ch{channel}",
            offset=start,
        )


def _stamps(p: Path, stamps: list[int], where: str) -> np.ndarray:
    """Time stamps as int64; a stamp beyond 63 bits is corrupt data, not a time."""
    if any(s < 0 or s >= 1 << 63 for s in stamps):
        raise ReaderError(p, f"corrupt time stamp in {where} (beyond 63 bits)")
    return np.asarray(stamps, dtype=np.int64)


def _next_header(fd: int, start: int, size: int, block: int = 1 << 20) -> int | None:
    """Byte offset of the next valid packet header at or after ``start``, else None."""
    at = start
    while at < size:
        buf = os.pread(fd, block + 23, at)
        i = buf.find(b"\x25\xeb")
        while 0 <= i <= len(buf) - 24:
            if is_ch10_header(buf[i : i + 24]):
                return at + i
            i = buf.find(b"\x25\xeb", i + 1)
        at += block
    return None


def _iter_packets(path: Path):
    """Yield (offset, packet); ReaderError on skipped (corrupt) bytes or a truncated end."""
    from chapter10 import C10
    from chapter10.packet import Packet

    size = os.path.getsize(path)
    with open(path, "rb") as f:
        c10 = C10(f)
        expected = 0
        while True:
            pos = c10.file.tell()
            head = os.pread(f.fileno(), 24, expected)
            if len(head) == 24 and not is_ch10_header(head):
                # pychapter10 would hunt for the next sync byte by byte (minutes on a large
                # file): the bytes where a packet must start are corrupt, say so at once
                nxt = _next_header(f.fileno(), expected + 1, size)
                where = f"; next valid packet at byte {nxt}" if nxt is not None else ""
                raise ReaderError(
                    path, f"corrupt packet (bad sync or header checksum){where}", offset=expected
                )
            try:
                pk = next(c10)
            except StopIteration:
                if pos < size:
                    f.seek(expected)
                    head = f.read(24)
                    if len(head) == 24 and is_ch10_header(head):
                        # a recorder cut off mid-packet: the complete packets before stay valid
                        yield expected, None
                        return
                    raise ReaderError(
                        path, "corrupt packet (bad sync or header checksum)", offset=expected
                    ) from None
                return
            except NotImplementedError:
                # a packet type pychapter10 does not know: skip it by its length, but only
                # when it sits where the previous packet ended (else the file is corrupt)
                cur = c10.file.tell() - 24
                if cur != expected:
                    raise ReaderError(
                        path, "corrupt packet (bad sync or header checksum)", offset=expected
                    ) from None
                c10.file.seek(cur)
                header = Packet.FORMAT.unpack(c10.file.read(24))
                _check_data(
                    path,
                    f.fileno(),
                    cur,
                    header["packet_length"],
                    int(header["data_checksum"]),
                    bool(header["secondary_header"]),
                    header.get("channel_id"),
                )
                expected = cur + header["packet_length"]
                c10.file.seek(expected)
                yield cur, header
                continue
            start = c10.file.tell() - pk.packet_length
            if start != expected:
                raise ReaderError(
                    path,
                    "corrupt packet (bad sync or header checksum); "
                    f"next valid packet at byte {start}",
                    offset=expected,
                )
            _check_data(
                path,
                f.fileno(),
                start,
                pk.packet_length,
                int(pk.data_checksum),
                bool(pk.secondary_header),
                pk.channel_id,
            )
            expected = start + pk.packet_length
            yield start, pk


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a Chapter 10 file (see the module docstring for what is decoded)."""
    p = ensure_file(path)
    if not is_ch10(p):
        raise ReaderError(p, "not a Chapter 10 file (no packet sync 0xEB25)", offset=0)
    params, opts = parse_interface(p, profile_interface(profile))
    tmats = ""
    time_refs: list[tuple[int, int]] = []
    year_assumed = False
    packets: Counter[str] = Counter()
    msgs: dict[tuple[int, int, int, int], tuple[list[int], list[np.ndarray]]] = defaultdict(
        lambda: ([], [])
    )
    discretes: dict[int, tuple[list[int], list[int]]] = defaultdict(lambda: ([], []))
    analog: dict[tuple[int, int], list[tuple[int, np.ndarray]]] = defaultdict(list)
    analog_params = {(a.channel_id, a.subchannel): a for a in params if a.bus == "analog"}
    pcm_params: dict[int, list[Parameter]] = defaultdict(list)
    for q in params:
        if q.bus == "pcm":
            if q.channel_id is None or not q.frame_words:
                raise ReaderError(
                    p, "PCM interface parameter needs channel_id and frame_words", channel=q.name
                )
            pcm_params[q.channel_id].append(q)
    pcm: dict[int, tuple[list[int], list[np.ndarray]]] = defaultdict(lambda: ([], []))
    first_rtc: int | None = None
    warnings: list[str] = []
    trunc_offset: int | None = None
    try:
        for offset, pk in _iter_packets(p):
            if pk is None:
                if not packets:
                    raise ReaderError(
                        p, "truncated Chapter 10 file: no complete packet", offset=offset
                    )
                trunc_offset = offset
                warnings.append(
                    f"truncated: incomplete last packet at byte offset {offset} ignored"
                )
                continue
            if isinstance(pk, dict):
                packets[f"type 0x{pk['data_type']:02x} (not decoded)"] += 1
                continue
            dtype = pk.data_type
            packets[f"{_TYPE_NAMES.get(dtype, hex(dtype))} ch{pk.channel_id}"] += 1
            if first_rtc is None:
                first_rtc = int(pk.rtc)
            if dtype == 0x01:
                data = getattr(pk, "data", b"")
                tmats += data.decode("latin-1").rstrip("\x00")
            elif dtype == 0x11:
                ns, assumed = _time_packet_ns(pk, opts["year"])
                year_assumed |= assumed
                time_refs.append((int(pk.rtc), ns))
            elif header_only:
                continue
            elif dtype == 0x19:
                for m in pk:
                    raw = m.data
                    if len(raw) < 2:
                        continue
                    w = np.frombuffer(raw[: len(raw) // 2 * 2], dtype="<u2")
                    cmd = int(w[0])
                    rt, tr, sa, wc = cmd >> 11, (cmd >> 10) & 1, (cmd >> 5) & 31, cmd & 31
                    if sa in (0, 31) or m.rt2rt:
                        continue  # mode codes; RT-to-RT not decoded
                    nwords = wc or 32
                    data = w[2 : 2 + nwords] if tr else w[1 : 1 + nwords]
                    key = (int(pk.channel_id), rt, tr, sa)
                    stamp = int(m.ipts) if not pk.ipts_source else int(pk.rtc)
                    msgs[key][0].append(stamp)
                    msgs[key][1].append(data.copy())
            elif dtype == 0x29:
                for m in pk:
                    discretes[int(pk.channel_id)][0].append(int(m.ipts))
                    discretes[int(pk.channel_id)][1].append(
                        int.from_bytes(m.data[:4].ljust(4, b"\0"), "little")
                    )
            elif dtype == 0x09 and int(pk.channel_id) in pcm_params:
                cid = int(pk.channel_id)
                if pk.throughput or not pk.unpacked or not pk.iph:
                    warnings.append(
                        f"PCM channel {cid}: only unpacked mode with intra-packet headers is "
                        "decoded; packet skipped"
                    )
                    continue
                nw = int(pcm_params[cid][0].frame_words or 0)
                iph = 10 if not pk.alignment else 12
                frame = iph + 2 * nw
                if pk.alignment:
                    frame += (-frame) % 4
                pk.buffer.seek(36 if pk.secondary_header else 24)
                pk.buffer.read(4)  # CSDW
                body = pk.buffer.read(pk.data_length - 4)
                for k in range(len(body) // frame):
                    f0 = k * frame
                    pcm[cid][0].append(int.from_bytes(body[f0 : f0 + 8], "little"))
                    pcm[cid][1].append(
                        np.frombuffer(body[f0 + iph : f0 + iph + 2 * nw], dtype="<u2").copy()
                    )
            elif dtype == 0x21 and analog_params:
                samples: dict[int, list[int]] = defaultdict(list)
                nsub = max(1, int(pk.subchannel_count) if pk.same else len(pk.subchannels))
                i = 0
                for m in pk:
                    if not m.data:
                        continue
                    bits = int(m.length or 64)
                    if bits % 8:
                        raise ReaderError(
                            p,
                            f"analog sample width {bits} bits is not supported (bytes only)",
                            offset=offset,
                        )
                    v = int.from_bytes(m.data[: bits // 8], "little", signed=True)
                    samples[i % nsub + 1].append(v)
                    i += 1
                for sub, vals in samples.items():
                    analog[(int(pk.channel_id), sub)].append((int(pk.rtc), np.array(vals)))
    except ReaderError:
        raise
    except Exception as e:  # noqa: BLE001 - pychapter10 raises many types on bad data
        raise ReaderError(p, f"corrupt Chapter 10 data: {type(e).__name__}: {e}") from None
    if not packets:
        raise ReaderError(p, "no Chapter 10 packets", offset=0)

    # ---- time mapping: RTC -> ns since the first time packet
    start_time = None
    if time_refs:
        rtcs = np.array([r for r, _ in time_refs], dtype=np.int64)
        abs_ns = np.array([a for _, a in time_refs], dtype=np.int64)
        origin = int(abs_ns[0])
        start_time = datetime.fromtimestamp(origin // 1_000_000_000, tz=UTC).replace(
            microsecond=(origin % 1_000_000_000) // 1000
        )

        def to_ns(stamps: np.ndarray) -> np.ndarray:
            i = np.clip(np.searchsorted(rtcs, stamps, side="right") - 1, 0, len(rtcs) - 1)
            return abs_ns[i] - origin + (stamps - rtcs[i]) * RTC_NS
    else:
        rtc0 = first_rtc or 0

        def to_ns(stamps: np.ndarray) -> np.ndarray:
            return (stamps - rtc0) * RTC_NS

    groups: list[RateGroup] = []
    for key in sorted(msgs):
        cid, rt, tr, sa = key
        stamps, words = msgs[key]
        ts = _stamps(p, stamps, f"1553 channel {cid}")
        order = np.argsort(ts, kind="stable")
        t = to_ns(ts[order])
        width = max(len(w) for w in words)
        mat = np.zeros((len(words), width), dtype=np.uint16)
        lens = np.zeros(len(words), dtype=np.int64)
        for i, w in enumerate(words):
            mat[i, : len(w)] = w
            lens[i] = len(w)
        mat = mat[order]
        lens = lens[order]
        name = f"1553/ch{cid}/RT{rt}-{'T' if tr else 'R'}-SA{sa}"
        mine = [q for q in params if q.matches(cid, rt, tr, sa)]
        channels: dict[str, SourceChannel] = {}
        for q in mine:
            v = q.decode(mat)
            v[lens < q.word + q.words - 1] = np.nan  # message too short for this parameter
            channels[q.name] = SourceChannel(
                q.name,
                v,
                q.unit,
                None,
                {"rt": rt, "subaddress": sa, "word": q.word, "scale": q.scale, "offset": q.offset},
            )
        if not mine and opts["raw"]:
            for k in range(width):
                col = mat[:, k]
                wname = f"{name}/w{k + 1:02d}"
                channels[wname] = SourceChannel(
                    wname, col, None, "raw 1553 data word", {"raw": True}
                )
        if channels:
            groups.append(
                RateGroup(
                    name,
                    channels,
                    time=t,
                    metadata={
                        "bus": "1553",
                        "channel_id": cid,
                        "rt": rt,
                        "transmit": bool(tr),
                        "subaddress": sa,
                    },
                )
            )
    for cid in sorted(discretes):
        stamps, vals = discretes[cid]
        t = to_ns(_stamps(p, stamps, f"channel {cid}"))
        dname = f"discrete/ch{cid}"
        groups.append(
            RateGroup(
                dname,
                {
                    f"{dname}/word": SourceChannel(
                        f"{dname}/word",
                        np.asarray(vals, dtype=np.uint32),
                        None,
                        "raw discrete word",
                        {"raw": True},
                    )
                },
                time=t,
                metadata={"bus": "discrete", "channel_id": cid},
            )
        )
    for cid in sorted(pcm):
        stamps, frames = pcm[cid]
        mat = np.vstack(frames)
        channels = {
            q.name: SourceChannel(
                q.name,
                q.decode(mat),
                q.unit,
                None,
                {"word": q.word, "scale": q.scale, "offset": q.offset},
            )
            for q in pcm_params[cid]
        }
        groups.append(
            RateGroup(
                f"pcm/ch{cid}",
                channels,
                time=to_ns(_stamps(p, stamps, f"channel {cid}")),
                metadata={"bus": "pcm", "channel_id": cid, "frame_words": mat.shape[1]},
            )
        )
    for (cid, sub), blocks in sorted(analog.items()):
        a = analog_params.get((cid, sub)) or analog_params.get((None, sub))
        if a is None:
            continue
        if not a.rate_hz:
            raise ReaderError(p, "analog interface parameter needs rate_hz", channel=a.name)
        ts, vs = [], []
        for rtc, vals in blocks:
            base = to_ns(np.array([rtc], dtype=np.int64))[0]
            ts.append(base + np.round(np.arange(vals.size) * 1e9 / a.rate_hz).astype(np.int64))
            vs.append(vals.astype(np.float64) * a.scale + a.offset)
        groups.append(
            RateGroup(
                f"analog/ch{cid}/sub{sub}",
                {a.name: SourceChannel(a.name, np.concatenate(vs), a.unit)},
                time=np.concatenate(ts),
                metadata={"bus": "analog", "channel_id": cid},
            )
        )
    if warnings and not groups and not header_only:
        raise ReaderError(
            p, "truncated Chapter 10 file: no complete data packet", offset=trunc_offset
        )
    missing = [q.name for q in params if q.bus == "1553" and not any(q.matches(*k) for k in msgs)]
    meta: dict[str, Any] = {
        "tmats": tmats,
        "tmats_attributes": _tmats_attributes(tmats),
        "packets": dict(packets),
        "time_packets": len(time_refs),
        "time_year_assumed": year_assumed,
        "warnings": warnings,
    }
    if missing and not header_only:
        meta["interface_parameters_not_found"] = missing
    return RecordData(groups, meta, start_time, NAME, __name__, package_version("pychapter10"), p)
