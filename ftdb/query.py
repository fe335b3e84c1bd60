"""Maneuver query: filter by type, flight condition ranges, configuration, quality, aircraft,
flight; returns a pandas DataFrame (SI units: m, m/s, Pa, rad; times in s since record start).

Example::

    query_maneuvers(cat, type="short_period", mach=(0.5, 0.7), altitude=(3000, 6000),
                    config={"flaps": "0", "gear": "up"}, quality=(0.7, None))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sqlalchemy import ColumnElement, Float, Integer, Select, Text, and_, cast, func, select

from ftdb.catalog import Catalog, RequestError, superseded_records
from ftdb.guards import CONFIG_VALUES, check_choice, check_limit, check_range, unknown
from ftdb.models import (
    Aircraft,
    Configuration,
    Flight,
    Maneuver,
    Record,
    RunInput,
)
from ftdb.vocab import MANEUVER_TYPES

if TYPE_CHECKING:  # pandas (~0.3 s) loads when a query makes its frame, not with the module
    import pandas as pd

    from ftdb.frames import Kind

SOURCES = ("auto", "sidecar", "manual")

Range = tuple[float | None, float | None]

# Query keys for configuration filters -> (column, is numeric).
CONFIG_KEYS: dict[str, tuple[Any, bool]] = {
    "name": (Configuration.name, False),
    "flaps": (Configuration.flaps_deg, True),
    "flaps_deg": (Configuration.flaps_deg, True),
    "slats": (Configuration.slats, False),
    "gear": (Configuration.gear, False),
    "speed_brake": (Configuration.speed_brake, False),
    "stores": (Configuration.stores, False),
    "control_law": (Configuration.control_law, False),
}

# Condition ranges: query key -> column.
CONDITION_KEYS: dict[str, Any] = {
    "mach": Maneuver.mach,
    "altitude": Maneuver.altitude,
    "vcas": Maneuver.vcas,
    "vtas": Maneuver.vtas,
    "qbar": Maneuver.qbar,
    "alpha_trim": Maneuver.alpha_trim,
    "load_factor": Maneuver.load_factor,
    "mass": Maneuver.mass,
    "cg_mac": Maneuver.cg_mac,
}

COLUMNS = (
    "id",
    "aircraft",
    "flight_id",
    "sortie",
    "record_id",
    "t_start",
    "t_end",
    "type",
    "input_type",
    "axis",
    "source",
    "quality",
    "quality_flags",
    "configuration",
    "flaps_deg",
    "gear",
    "test_point_id",
    *CONDITION_KEYS,
    "veas",
)


def parse_range(text: str | None, what: str = "range") -> Range | None:
    """Parse 'lo:hi', 'lo:' or ':hi' into a (lo, hi) tuple; None stays None. An inverted or
    malformed range is a RequestError naming ``what`` (e.g. the option)."""
    if text is None or text == "":
        return None
    lo, sep, hi = text.partition(":")
    if not sep:
        raise RequestError(f"{what} {text!r} must be LO:HI, LO: or :HI")
    try:
        rng = (float(lo) if lo.strip() else None, float(hi) if hi.strip() else None)
    except ValueError:
        raise RequestError(f"{what} {text!r}: bounds must be numbers (LO:HI)") from None
    check_range(what, rng)
    return rng


def _in_range(col: Any, rng: Range | None) -> list[ColumnElement[bool]]:
    if rng is None:
        return []
    lo, hi = rng
    out = []
    if lo is not None:
        out.append(col >= lo)
    if hi is not None:
        out.append(col <= hi)
    return out


@dataclass(frozen=True)
class ManeuverFilter:
    """The filters of a maneuver query; every one is optional."""

    type: str | Sequence[str] | None = None
    aircraft: str | None = None
    flight: int | str | None = None
    record: int | None = None
    ids: Sequence[int] | None = None
    quality: Range | None = None
    config: Mapping[str, str] | None = None
    conditions: Mapping[str, Range] | None = None
    source: str | None = None
    test_point: int | None = None
    limit: int | None = None
    all_versions: bool = False

    def __post_init__(self) -> None:
        """Refuse values that cannot match anything (unknown vocabulary, inverted ranges, a
        limit below 1), before any query runs."""
        for t in [self.type] if isinstance(self.type, str) else list(self.type or []):
            check_choice("maneuver type", t, MANEUVER_TYPES)
        if self.source is not None:
            check_choice("maneuver source", self.source, SOURCES)
        check_limit(self.limit)
        check_range("quality", self.quality)
        for key, rng in (self.conditions or {}).items():
            check_choice("condition", key, CONDITION_KEYS)
            check_range(key, rng)
        for key, value in (self.config or {}).items():
            check_choice("configuration key", key, CONFIG_KEYS)
            if key in CONFIG_VALUES:
                check_choice(f"configuration {key}", str(value), CONFIG_VALUES[key])
            elif CONFIG_KEYS[key][1]:
                try:
                    float(value)
                except ValueError:
                    raise RequestError(f"configuration {key}={value!r} must be a number") from None

    def check_names(self, conn: Any) -> None:
        """Refuse an aircraft, flight or record the catalog does not have (one lookup each)."""
        known = select(_A.c.id).where(_A.c.name == self.aircraft)
        if self.aircraft and conn.scalar(known) is None:
            names = conn.scalars(select(_A.c.name).order_by(_A.c.name)).all()
            raise RequestError(unknown("aircraft", self.aircraft, names))
        if self.flight is not None:
            fl = str(self.flight)
            col = _F.c.id if fl.isdigit() else _F.c.sortie
            if conn.scalar(select(_F.c.id).where(col == (int(fl) if fl.isdigit() else fl))) is None:
                raise RequestError(f"no flight {fl!r} (an id or a sortie; see `ftdb flights list`)")
        if self.record is not None:
            r = Record.__table__
            if conn.scalar(select(r.c.id).where(r.c.id == self.record)) is None:
                raise RequestError(f"no record {self.record} (see `ftdb records list`)")

    def statement(self) -> Select[Any]:
        """The SELECT for these filters (with the columns of COLUMNS)."""
        return self._filtered(_select(with_runs=False, flags_text=False))

    def _filtered(self, stmt: Select[Any]) -> Select[Any]:
        """``stmt`` (a select of the joined tables) with these filters, ordered by id."""
        where = self._where()
        if where:
            stmt = stmt.where(and_(*where))
        stmt = stmt.order_by(_M.c.id)
        if self.limit:
            stmt = stmt.limit(self.limit)
        return stmt

    def _where(self) -> list[ColumnElement[bool]]:
        where: list[ColumnElement[bool]] = []
        if self.type:
            types = [self.type] if isinstance(self.type, str) else list(self.type)
            where.append(_M.c.type.in_(types))
        if self.aircraft:
            where.append(_A.c.name == self.aircraft)
        if self.flight is not None:
            fl = str(self.flight)
            where.append(_M.c.flight_id == int(fl) if fl.isdigit() else _F.c.sortie == fl)
        if self.record is not None:
            where.append(_M.c.record_id == self.record)
        if self.ids is not None:
            where.append(_M.c.id.in_(list(self.ids)))
        if self.source:
            where.append(_M.c.source == self.source)
        if self.test_point is not None:
            where.append(_M.c.test_point_id == self.test_point)
        if not (self.all_versions or self.ids is not None or self.record is not None):
            where.append(_M.c.record_id.not_in(superseded_records()))
        where += _in_range(_M.c.quality, self.quality)
        for key, rng in (self.conditions or {}).items():
            where += _in_range(_M.c[CONDITION_KEYS[key].key], rng)
        config: list[ColumnElement[bool]] = []
        for key, value in (self.config or {}).items():
            col, numeric = CONFIG_KEYS[key]
            col = _C.c[col.key]
            config.append(col == float(value) if numeric else col == str(value))
        if config:  # as IN (ids): SQLite then scans the maneuver index once, not once per id
            where.append(_M.c.configuration_id.in_(select(_C.c.id).where(*config)))
        return where


_M, _C, _F, _A = (t.__table__ for t in (Maneuver, Configuration, Flight, Aircraft))
_RI = RunInput.__table__
_SELECTS: dict[tuple[bool, bool], Select[Any]] = {}


def _select(*, with_runs: bool, flags_text: bool) -> Select[Any]:
    """The unfiltered SELECT of COLUMNS (built once per variant): ``flags_text`` gives
    quality_flags as its JSON text, ``with_runs`` adds ``runs``, the comma-joined ids of the
    runs that used the maneuver (NULL for none; from ix_run_inputs_maneuver)."""
    variant = (with_runs, flags_text)
    if variant not in _SELECTS:
        flags = cast(_M.c.quality_flags, Text) if flags_text else _M.c.quality_flags
        runs = (
            select(func.aggregate_strings(cast(_RI.c.run_id, Text), ","))
            .where(_RI.c.maneuver_id == _M.c.id)
            .scalar_subquery()
        )
        _SELECTS[variant] = (
            select(
                _M.c.id,
                _A.c.name.label("aircraft"),
                _M.c.flight_id,
                _F.c.sortie,
                _M.c.record_id,
                _M.c.t_start,
                _M.c.t_end,
                _M.c.type,
                _M.c.input_type,
                _M.c.axis,
                _M.c.source,
                _M.c.quality,
                flags.label("quality_flags"),
                _C.c.name.label("configuration"),
                _C.c.flaps_deg,
                _C.c.gear,
                _M.c.test_point_id,
                *(_M.c[col.key].label(key) for key, col in CONDITION_KEYS.items()),
                _M.c.veas,
                *([runs.label("runs")] if with_runs else []),
            )
            .select_from(_M)
            .outerjoin(_C, _C.c.id == _M.c.configuration_id)
            .outerjoin(_F, _F.c.id == _M.c.flight_id)
            .outerjoin(_A, _A.c.id == _M.c.aircraft_id)
        )
    return _SELECTS[variant]


def _kind(col: Any) -> Kind:
    if col.name == "quality_flags":
        return "json"
    if isinstance(col.type, Integer):
        return "int"
    return "float" if isinstance(col.type, Float) else "object"


# How each column of COLUMNS is typed in the DataFrame (see ftdb.frames).
KINDS: tuple[Kind, ...] = tuple(
    _kind(c) for c in _select(with_runs=False, flags_text=False).selected_columns
)


def query_maneuvers(
    catalog: Catalog, filt: ManeuverFilter | None = None, *, with_runs: bool = True, **kw: Any
) -> pd.DataFrame:
    """Maneuvers matching the filter (or keyword filters, see ManeuverFilter) as a DataFrame.

    Maneuvers of superseded record versions are left out unless ``all_versions`` (or the
    filter names the record or the maneuver ids). An unknown aircraft, flight or record is
    a RequestError.

    With ``with_runs`` a column ``runs`` lists the ids of analysis runs that used each maneuver
    (sorted). One SELECT (the runs as a correlated subquery), run in autocommit: a single
    statement sees one snapshot, and no BEGIN/COMMIT round trips.
    """
    filt = filt or ManeuverFilter(**kw)
    stmt = filt._filtered(_select(with_runs=with_runs, flags_text=True))
    with catalog.engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        filt.check_names(conn)
        rows = conn.execute(stmt).all()
    import pandas as pd

    from ftdb.frames import frame_from_columns

    names = [*COLUMNS, "runs"] if with_runs else list(COLUMNS)
    if not rows:  # as pandas makes it: object columns
        df = pd.DataFrame([], columns=list(COLUMNS))
        if with_runs:
            df["runs"] = []
        return df
    kinds: list[Kind] = [*KINDS, "ids"] if with_runs else list(KINDS)
    return frame_from_columns(list(zip(*rows, strict=True)), names, kinds)


def explain(catalog: Catalog, filt: ManeuverFilter, *, with_runs: bool = True) -> str:
    """The database's plan (EXPLAIN QUERY PLAN / EXPLAIN) of the SELECT query_maneuvers runs
    for a filter."""
    sqlite = catalog.engine.dialect.name == "sqlite"
    stmt = filt._filtered(_select(with_runs=with_runs, flags_text=True))
    with catalog.engine.connect() as conn:
        compiled = stmt.compile(conn, compile_kwargs={"literal_binds": True})
        # literal_binds leaves the aggregate separator as a parameter
        params = {k: v for k, v in compiled.params.items() if k.startswith("aggregate_strings")}
        prefix = "EXPLAIN QUERY PLAN " if sqlite else "EXPLAIN "
        args = tuple(params.values()) if sqlite else params
        rows = conn.exec_driver_sql(prefix + str(compiled), args).all()
    return "\n".join(" ".join(str(c) for c in r) for r in rows)
