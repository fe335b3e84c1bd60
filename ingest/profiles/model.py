"""Channel profile: how one aircraft's (or instrumentation system's) channels map to ftdb.

A profile is a TOML file (see ``docs/ingest.md``) with a name, a version and tables for the
time channel, channel mappings (source name -> canonical name, unit, scale, offset, sign,
physical range), sensor positions relative to the CG (m, body axes x forward, y right, z down),
data-compatibility limits and free parameters, and bare-matrix column lists for headerless
files. Its ``content_hash`` (SHA-256 of the canonical JSON of its contents) is stored with every
record ingested through it.

Mapping order for a mapped channel: ``canonical = sign * to_si(scale * raw + offset, unit)``;
scale and offset act in the source unit, before the unit conversion.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "TIME_FORMATS",
    "ChannelMap",
    "MatrixSpec",
    "Profile",
    "ProfileError",
    "TimeSpec",
]

TIME_FORMATS: dict[str, str] = {
    "s": "numeric seconds since the file's time origin",
    "ms": "numeric milliseconds",
    "us": "numeric microseconds",
    "ns": "integer nanoseconds",
    "iso": "ISO 8601 timestamp text (UTC unless an offset is given)",
    "irig": "IRIG day-of-year time text DDD:HH:MM:SS.ffffff",
    "hms": "time of day text HH:MM:SS.fff",
}
_TIME_ALIASES = {
    "seconds": "s",
    "sec": "s",
    "milliseconds": "ms",
    "microseconds": "us",
    "nanoseconds": "ns",
    "iso8601": "iso",
}

_SENSORS = ("alpha_vane", "beta_vane", "accelerometer", "pitot", "gps_antenna")


class ProfileError(ValueError):
    """An invalid profile; ``str()`` is one line naming the profile source and the key."""

    def __init__(self, source: str, message: str) -> None:
        self.source = source
        self.message = " ".join(str(message).split())
        super().__init__(f"{source}: {self.message}")


@dataclass(frozen=True)
class TimeSpec:
    """The time channel: its source name (None: the reader looks for usual names) and format.

    ``format`` is a key of ``TIME_FORMATS`` (None: the reader uses the file's unit or seconds).
    """

    channel: str | None = None
    format: str | None = None

    @property
    def name(self) -> str | None:
        """Alias of ``channel`` (the attribute readers look for)."""
        return self.channel


@dataclass(frozen=True)
class ChannelMap:
    """One source channel's mapping.

    ``canonical``: name in ``ftdb.vocab`` (None: kept under its source name, unit converted).
    ``unit``: the source unit (overrides the unit found in the file). ``scale``/``offset``: in
    the source unit, before conversion. ``sign``: +1 or -1 to reach the canonical convention.
    ``range``: physical range in SI (overrides the built-in range for the canonical channel).
    ``optional``: absence from a file is not an error.
    """

    source: str
    canonical: str | None = None
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    sign: float = 1.0
    range: tuple[float, float] | None = None
    optional: bool = False
    description: str | None = None

    @property
    def target(self) -> str:
        """Name the channel is stored under."""
        return self.canonical or self.source


@dataclass(frozen=True)
class MatrixSpec:
    """Column names (and units) for headerless bare-matrix files, in column order."""

    columns: tuple[str, ...] = ()
    units: tuple[str | None, ...] = ()


@dataclass(frozen=True)
class Profile:
    """A parsed, validated channel profile (see module docstring)."""

    name: str
    version: str
    description: str = ""
    time: TimeSpec = field(default_factory=TimeSpec)
    channels: Mapping[str, ChannelMap] = field(default_factory=dict)
    positions: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    compatibility: Mapping[str, Any] = field(default_factory=dict)
    quality: Mapping[str, Any] = field(default_factory=dict)
    matrix: MatrixSpec = field(default_factory=MatrixSpec)
    delimiter: str | None = None
    interface: Mapping[str, Any] = field(default_factory=dict)
    sign_convention: Mapping[str, str] = field(default_factory=dict)  # ingest/conventions.py
    source: str = "<dict>"
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def content_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the profile's contents."""
        text = json.dumps(self.raw, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    @property
    def label(self) -> str:
        """``name@version``."""
        return f"{self.name}@{self.version}"

    def by_canonical(self) -> dict[str, ChannelMap]:
        """Mapped channels keyed by canonical name."""
        return {m.canonical: m for m in self.channels.values() if m.canonical}

    def source_for(self, canonical: str) -> str | None:
        """Source name mapped to ``canonical``, or None."""
        m = self.by_canonical().get(canonical)
        return m.source if m else None

    def position(self, sensor: str) -> tuple[float, float, float] | None:
        """Position [m] of ``sensor`` relative to the CG in body axes, or None."""
        return self.positions.get(sensor)

    # Accessors readers may use for headerless files.
    @property
    def columns(self) -> list[tuple[str, str | None]]:
        """Bare-matrix ``(name, unit)`` pairs in column order (empty when not given)."""
        units = self.matrix.units or (None,) * len(self.matrix.columns)
        return list(zip(self.matrix.columns, units, strict=True))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> Profile:
        """Validate a parsed TOML document and build the profile (ProfileError when invalid)."""
        from ftdb.vocab import CHANNELS_BY_NAME
        from ingest import units

        def err(msg: str) -> ProfileError:
            return ProfileError(source, msg)

        known = {
            "name",
            "version",
            "description",
            "time",
            "channels",
            "positions",
            "compatibility",
            "quality",
            "matrix",
            "delimiter",
            "interface",
            "sign_convention",
        }
        extra = sorted(set(data) - known)
        if extra:
            raise err(f"unknown top-level key(s) {extra}; allowed: {sorted(known)}")
        name = data.get("name")
        if not isinstance(name, str) or not name.strip():
            raise err("'name' (text) is required")
        version = data.get("version")
        if version is None or isinstance(version, bool) or str(version).strip() == "":
            raise err("'version' is required")

        t = data.get("time", {})
        if isinstance(t, str):
            t = {"channel": t}
        if not isinstance(t, Mapping):
            raise err("[time] must be a table")
        bad = sorted(set(t) - {"channel", "format"})
        if bad:
            raise err(f"[time]: unknown key(s) {bad}; allowed: ['channel', 'format']")
        tformat = t.get("format")
        if tformat is not None:
            tformat = _TIME_ALIASES.get(str(tformat), str(tformat))
            if tformat not in TIME_FORMATS:
                raise err(f"[time] format {tformat!r} unknown; one of {sorted(TIME_FORMATS)}")
        tchan = t.get("channel")
        time = TimeSpec(channel=None if tchan is None else str(tchan), format=tformat)

        chans: dict[str, ChannelMap] = {}
        seen_canonical: dict[str, str] = {}
        raw_channels = data.get("channels", {})
        if not isinstance(raw_channels, Mapping):
            raise err("[channels] must be a table of source name = {...}")
        ckeys = {"to", "unit", "scale", "offset", "sign", "range", "optional", "description"}
        for src, spec in raw_channels.items():
            where = f"channels.{src!r}"
            if isinstance(spec, str):
                spec = {"to": spec}
            if not isinstance(spec, Mapping):
                raise err(f"{where} must be a table or a canonical name")
            bad = sorted(set(spec) - ckeys)
            if bad:
                raise err(f"{where}: unknown key(s) {bad}; allowed: {sorted(ckeys)}")
            canonical = spec.get("to")
            if canonical is not None:
                canonical = str(canonical)
                if canonical not in CHANNELS_BY_NAME:
                    raise err(f"{where}: 'to' = {canonical!r} is not a canonical channel")
                if canonical == "time":
                    raise err(f"{where}: map the time channel in [time], not [channels]")
                if canonical in seen_canonical:
                    raise err(
                        f"{where}: canonical {canonical!r} already mapped from "
                        f"{seen_canonical[canonical]!r}"
                    )
                seen_canonical[canonical] = str(src)
            unit = spec.get("unit")
            if unit is not None:
                unit = str(unit)
                target = CHANNELS_BY_NAME[canonical].unit if canonical else None
                try:
                    units.conversion(unit, target)
                except units.UnitError as exc:
                    raise err(f"{where}: {exc}") from None
            sign = float(spec.get("sign", 1.0))
            if sign not in (1.0, -1.0):
                raise err(f"{where}: sign must be 1 or -1, got {sign}")
            rng = spec.get("range")
            if rng is not None:
                if not isinstance(rng, list | tuple) or len(rng) != 2 or rng[0] >= rng[1]:
                    raise err(f"{where}: range must be [min, max] with min < max")
                rng = (float(rng[0]), float(rng[1]))
            try:
                scale = float(spec.get("scale", 1.0))
                offset = float(spec.get("offset", 0.0))
            except (TypeError, ValueError):
                raise err(f"{where}: scale and offset must be numbers") from None
            if scale == 0.0:
                raise err(f"{where}: scale must not be 0")
            chans[str(src)] = ChannelMap(
                source=str(src),
                canonical=canonical,
                unit=unit,
                scale=scale,
                offset=offset,
                sign=sign,
                range=rng,
                optional=bool(spec.get("optional", False)),
                description=spec.get("description"),
            )

        positions: dict[str, tuple[float, float, float]] = {}
        raw_pos = data.get("positions", {})
        if not isinstance(raw_pos, Mapping):
            raise err("[positions] must be a table")
        for sensor, xyz in raw_pos.items():
            if sensor not in _SENSORS:
                raise err(f"positions.{sensor}: unknown sensor; one of {list(_SENSORS)}")
            if not isinstance(xyz, list | tuple) or len(xyz) != 3:
                raise err(f"positions.{sensor} must be [x, y, z] in m (body axes, from the CG)")
            positions[sensor] = (float(xyz[0]), float(xyz[1]), float(xyz[2]))

        m = data.get("matrix", {})
        if not isinstance(m, Mapping):
            raise err("[matrix] must be a table")
        cols = tuple(str(c) for c in m.get("columns", ()))
        mu = tuple(None if u in (None, "") else str(u) for u in m.get("units", ()))
        if mu and len(mu) != len(cols):
            raise err(f"[matrix] has {len(cols)} columns but {len(mu)} units")
        named = [c for c in cols if c.strip()]  # blank names: unused columns, skipped
        if len(set(named)) != len(named):
            raise err("[matrix] columns has duplicate names")
        for u in mu:
            if u is not None and not units.is_known(u):
                raise err(f"[matrix] unknown unit {u!r}")

        comp = data.get("compatibility", {})
        qual = data.get("quality", {})
        if not isinstance(comp, Mapping) or not isinstance(qual, Mapping):
            raise err("[compatibility] and [quality] must be tables")
        sharing = comp.get("sharing", {})
        if not isinstance(sharing, Mapping) or not all(
            isinstance(v, str) for v in sharing.values()
        ):
            raise err(
                "[compatibility.sharing] must be a table of sensor group = scope "
                '(e.g. vanes = "flight"; docs/compatibility.md)'
            )
        if not isinstance(comp.get("joint", False), bool):
            raise err("[compatibility] joint must be true or false")
        iface = data.get("interface", {})
        if not isinstance(iface, Mapping):
            raise err("[interface] must be a table (the bus interface definition, docs/formats.md)")
        delim = data.get("delimiter")
        return cls(
            name=name.strip(),
            version=str(version),
            description=str(data.get("description", "")),
            time=time,
            channels=chans,
            positions=positions,
            compatibility=dict(comp),
            quality=dict(qual),
            matrix=MatrixSpec(cols, mu),
            delimiter=None if delim is None else str(delim),
            interface=dict(iface),
            sign_convention=_sign_convention(data.get("sign_convention", {}), err),
            source=source,
            raw=dict(data),
        )


def _sign_convention(table: Any, err: Any) -> dict[str, str]:
    """The profile's ``[sign_convention]`` (vocabulary of ftdb.vocab.SIGN_CONVENTIONS)."""
    from ftdb.validation import check_sign_conventions

    try:
        return check_sign_conventions(table)
    except ValueError as exc:
        raise err(str(exc)) from None
