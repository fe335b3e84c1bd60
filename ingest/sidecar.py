"""Sidecar ``<stem>.flight.json`` next to a data file: who flew what, when, in which configuration.

Keys (all optional): ``aircraft`` (name), ``sortie`` (or ``flight``), ``date`` (ISO date),
``crew`` (text or list), ``notes``, ``configuration`` (a configuration name, a list of the
names flown in the sortie, or a table with ``name`` and configuration fields), ``profile``
(channel profile name or path, relative to the sidecar), ``maneuvers`` (list of
``{t_start, t_end, type, input_type, axis, name}`` in s since the record start, t_start
before t_end, labelled ``source = "sidecar"``); the record's values ``mass`` [kg],
``cg_mac`` [fraction of the MAC], ``ix``, ``iy``, ``iz``, ``ixz`` [kg m^2], ``gravity``
[m/s^2] (numbers in SI) and ``calm_air`` (true/false), checked by
:func:`ftdb.validation.check_record_values`. Other keys are kept as flight metadata.

A bad value is a :class:`SidecarError` of one line naming the file and the key.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path
from typing import Any

from ftdb.validation import (
    RECORD_FLAGS,
    RECORD_VALUES,
    STATE_WORDS,
    check_configuration,
    check_record_values,
)

__all__ = ["Sidecar", "SidecarError", "find_sidecar", "read_sidecar"]

_KNOWN = {
    "aircraft",
    "sortie",
    "flight",
    "date",
    "crew",
    "notes",
    "configuration",
    "profile",
    "maneuvers",
    *RECORD_VALUES,
    *RECORD_FLAGS,
}


class SidecarError(ValueError):
    """An unreadable or invalid sidecar; ``str()`` names the file."""


@dataclass(frozen=True)
class Sidecar:
    """The parsed sidecar of one data file."""

    path: Path | None = None
    aircraft: str | None = None
    sortie: str | None = None
    date: date | None = None
    crew: str = ""
    notes: str = ""
    configuration: str | list[str] | dict[str, Any] | None = None
    profile: str | None = None
    maneuvers: tuple[dict[str, Any], ...] = ()
    values: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def calm_air(self) -> bool:
        """True when the sidecar declares calm air (no wind: ground velocity = airspeed)."""
        return bool(self.values.get("calm_air", False))

    @property
    def configuration_name(self) -> str | None:
        """The configuration name, whichever form it was given in (None when the sortie
        lists several: each maneuver then needs its own)."""
        if isinstance(self.configuration, dict):
            name = self.configuration.get("name")
            return None if name is None else str(name)
        if isinstance(self.configuration, list):
            return str(self.configuration[0]) if len(self.configuration) == 1 else None
        return self.configuration


def find_sidecar(path: str | Path) -> Path | None:
    """``<stem>.flight.json`` beside ``path`` (also ``<name>.flight.json``), if it exists."""
    p = Path(path)
    for cand in (p.with_name(p.stem + ".flight.json"), p.with_name(p.name + ".flight.json")):
        if cand.is_file():
            return cand
    return None


def read_sidecar(path: str | Path) -> Sidecar:
    """Parse a sidecar file (SidecarError when it is not valid)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SidecarError(f"{p}: cannot read sidecar: {exc}") from None
    if not isinstance(data, dict):
        raise SidecarError(f"{p}: sidecar must be a JSON object")
    d = None
    if data.get("date"):
        try:
            d = date.fromisoformat(str(data["date"])[:10])
        except ValueError:
            raise SidecarError(f"{p}: 'date' {data['date']!r} is not an ISO date") from None
    crew = data.get("crew", "")
    if isinstance(crew, list):
        crew = ", ".join(str(c) for c in crew)
    cfg = data.get("configuration")
    if isinstance(cfg, list):
        cfg = [str(c) for c in cfg]
    elif isinstance(cfg, dict):
        from ftdb.guards import CONFIGURATION_KEYS

        bad = [k for k in cfg if k not in CONFIGURATION_KEYS]
        if bad:
            known = ", ".join(CONFIGURATION_KEYS)
            raise SidecarError(f"{p}: configuration.{bad[0]}: unknown key; known: {known}")
        try:
            check_configuration(cfg)
        except ValueError as exc:
            raise SidecarError(f"{p}: configuration.{exc}") from None
        # gear and speed brake stored as their words, as aircraft definitions store them
        cfg = {k: STATE_WORDS[k][v] if isinstance(v, bool) and k in STATE_WORDS else v
               for k, v in cfg.items()}  # fmt: skip
    elif cfg is not None and not isinstance(cfg, str):
        raise SidecarError(f"{p}: 'configuration' must be a name, a list of names or an object")
    mans = data.get("maneuvers", [])
    if not isinstance(mans, list) or not all(
        isinstance(m, dict) and "t_start" in m and "t_end" in m for m in mans
    ):
        raise SidecarError(f"{p}: 'maneuvers' must be a list of objects with t_start and t_end")
    for i, m in enumerate(mans):
        _check_maneuver(p, i, m)
    try:
        values = check_record_values(data)
    except ValueError as exc:
        raise SidecarError(f"{p}: {exc}") from None
    sortie = data.get("sortie", data.get("flight"))
    prof = data.get("profile")
    if prof is not None:
        prof = _profile_ref(p, prof)
    return Sidecar(
        path=p,
        aircraft=None if data.get("aircraft") is None else str(data["aircraft"]),
        sortie=None if sortie is None else str(sortie),
        date=d,
        crew=str(crew),
        notes=str(data.get("notes", "")),
        configuration=cfg,
        profile=None if prof is None else str(prof),
        maneuvers=tuple(mans),
        values=values,
        extra={k: v for k, v in data.items() if k not in _KNOWN}
        | ({"configurations": cfg} if isinstance(cfg, list) else {}),
    )


def _profile_ref(p: Path, prof: Any) -> str:
    """A sidecar's profile: a built-in profile name, or a file in the sidecar's folder or
    below it. Any other path (absolute, or leaving the folder) is refused without looking at
    it, so a sidecar (or an uploaded one) cannot probe the server's files."""
    from ingest.profiles import builtin_profiles

    if not isinstance(prof, str) or not prof.strip():
        raise SidecarError(f"{p}: profile: must be a profile name or a file name, got {prof!r}")
    if prof in builtin_profiles():
        return prof
    ref = Path(prof)
    folder = p.parent.resolve()
    target = (folder / ref).resolve()
    if ref.is_absolute() or not target.is_relative_to(folder):
        raise SidecarError(
            f"{p}: profile: {prof!r} is outside the sidecar's folder; name a built-in "
            "profile or a profile file next to the sidecar"
        )
    if not target.is_file():
        raise SidecarError(
            f"{p}: profile: {prof!r} is neither a built-in profile nor a file next to the "
            f"sidecar; built-ins: {sorted(builtin_profiles())}"
        )
    return str(target)


def _check_maneuver(p: Path, i: int, m: dict[str, Any]) -> None:
    """A sidecar maneuver: numeric times [s], t_start >= 0 and before t_end, text labels."""
    where = f"{p}: maneuvers[{i}]"
    for key in ("t_start", "t_end"):
        v = m[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or v != v:
            raise SidecarError(f"{where}.{key}: must be a number of seconds, got {v!r}")
    if m["t_start"] < 0:
        raise SidecarError(f"{where}.t_start: {m['t_start']} s is before the record start")
    if m["t_start"] >= m["t_end"]:
        raise SidecarError(f"{where}: t_start {m['t_start']} s is not before t_end {m['t_end']} s")
    for key in ("type", "input_type", "axis", "name"):
        if m.get(key) is not None and not isinstance(m[key], str):
            raise SidecarError(f"{where}.{key}: must be text, got {m[key]!r}")
