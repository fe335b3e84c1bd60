"""Settings in one place: defaults, then a config file, then environment variables.

Defaults: a SQLite catalog and a local data folder under ``./ftdb-data/``.
Config file: ``$FTDB_CONFIG`` or ``./ftdb.toml`` (keys ``url``, ``data``, ``user``, ``units``,
strings; any other key, a value of another type or a file that is not TOML is refused with
:class:`SettingsError` naming the file and key).
Environment: ``FTDB_URL`` (SQLAlchemy URL of the catalog), ``FTDB_DATA`` (store URL or folder),
``FTDB_USER`` (SQLite only: a name for the OS login, see ftdb.permissions; PostgreSQL uses
the database login), ``FTDB_UNITS`` (the display unit system of
tables and CSV: one of ``UNIT_SYSTEMS``, default si).
"""

from __future__ import annotations

import getpass
import os
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

DEFAULT_HOME = Path("ftdb-data")
KEYS = ("url", "data", "user", "units")
UNIT_SYSTEMS = ("si", "us", "ft-kt-deg")  # display units (app.display.units)


# scheme://user:PASSWORD@ (the password ends at the last '@' before the host) and
# password=VALUE query parameters (libpq's form of a password in a URL)
_URL_PASSWORD = re.compile(r"(?P<head>\b[a-zA-Z][a-zA-Z0-9+.-]*://[^\s:/@]*:)[^\s/]*(?=@)")
_QUERY_PASSWORD = re.compile(r"(?P<head>[?&](?:password|passwd|secret|token)=)[^&\s]*", re.I)
MASK = "***"


def redacted_url(url: str) -> str:
    """A URL with its password shown as ``***`` (``postgresql://user:***@host/db``): the form
    every printed URL takes (banners, `ftdb config show`, errors, logs)."""
    return redact(url)


def redact(text: str, *secrets: str | None) -> str:
    """``text`` with every URL password (``scheme://user:pw@``, ``?password=pw``) and each of
    ``secrets`` (e.g. the configured catalog URL, whose password is then hidden wherever it
    appears alone) replaced by ``***``."""
    out = _URL_PASSWORD.sub(lambda m: m["head"] + MASK, str(text))
    out = _QUERY_PASSWORD.sub(lambda m: m["head"] + MASK, out)
    for secret in secrets:
        for word in _passwords(secret):
            out = out.replace(word, MASK)
    return out


def _passwords(url: str | None) -> list[str]:
    """The password of a URL (plain and percent-decoded), when it has one of 3+ characters."""
    from urllib.parse import unquote

    if not url:
        return []
    found = [m[0][len(m["head"]) :] for m in _URL_PASSWORD.finditer(url)]
    found += [m[0][len(m["head"]) :] for m in _QUERY_PASSWORD.finditer(url)]
    words = {w for p in found for w in (p, unquote(p)) if len(w) >= 3 and w != MASK}
    return sorted(words, key=len, reverse=True)


class SettingsError(ValueError):
    """A config file that cannot be right (unknown key, wrong type, not TOML): one line."""


@dataclass(frozen=True)
class Settings:
    """Where the catalog and the time-history store live, and who is working."""

    url: str
    data: str
    user: str
    config_file: str | None = None
    sources: dict[str, str] = field(default_factory=dict)
    units: str = "si"

    def as_dict(self) -> dict[str, object]:
        """The settings as a plain dict, passwords in URLs redacted (``redacted_url``)."""
        out = asdict(self)
        out["url"], out["data"] = redacted_url(self.url), redacted_url(self.data)
        return out


def _default_user() -> str:
    try:
        return getpass.getuser()
    except Exception:  # noqa: BLE001 - no login name in some containers
        return "unknown"


def _read_config(path: Path) -> dict[str, str]:
    """The config file's keys, each checked (known, a non-empty string)."""
    import difflib

    try:
        with path.open("rb") as fh:
            cfg = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{path}: not valid TOML: {exc}") from None
    for key, value in cfg.items():
        if key not in KEYS:
            near = difflib.get_close_matches(key, KEYS, n=1, cutoff=0.5)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise SettingsError(f"{path}: unknown key {key!r}{hint}; known: {', '.join(KEYS)}")
        if not isinstance(value, str) or not value.strip():
            raise SettingsError(f"{path}: {key} = {value!r}: must be a non-empty string")
    return cfg


def load_settings(
    *, url: str | None = None, data: str | None = None, config_file: str | Path | None = None
) -> Settings:
    """Resolve settings: explicit arguments > environment > config file > defaults."""
    home = DEFAULT_HOME
    values: dict[str, str] = {
        "url": f"sqlite:///{(home / 'catalog.db').as_posix()}",
        "data": (home / "store").as_posix(),
        "user": _default_user(),
        "units": "si",
    }
    sources = dict.fromkeys(values, "default")
    cfg_path = config_file or os.environ.get("FTDB_CONFIG")
    if cfg_path is None and Path("ftdb.toml").is_file():
        cfg_path = "ftdb.toml"
    if cfg_path is not None:
        path = Path(cfg_path)
        if not path.is_file():
            raise SettingsError(f"config file not found: {path} (FTDB_CONFIG)")
        cfg = _read_config(path)
        for key in values:
            if key in cfg:
                values[key] = str(cfg[key])
                sources[key] = f"file {path}"
    for key, env in (("url", "FTDB_URL"), ("data", "FTDB_DATA"), ("user", "FTDB_USER"),
                     ("units", "FTDB_UNITS")):  # fmt: skip
        if os.environ.get(env):
            values[key] = os.environ[env]
            sources[key] = f"env {env}"
    for key, val in (("url", url), ("data", data)):
        if val is not None:
            values[key] = val
            sources[key] = "argument"
    if values["units"] not in UNIT_SYSTEMS:
        raise SettingsError(
            f"units = {values['units']!r} ({sources['units']}): use one of "
            f"{', '.join(UNIT_SYSTEMS)}"
        )
    return Settings(
        url=values["url"],
        data=values["data"],
        user=values["user"],
        config_file=str(cfg_path) if cfg_path else None,
        sources=sources,
        units=values["units"],
    )
