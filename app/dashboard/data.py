"""The dashboard's data layer: one Catalog per process (st.cache_resource), cached queries.

Every read in :mod:`app.dashboard.queries` is wrapped here with ``st.cache_data``, keyed on the
catalog URL and the catalog *version* (max id and row count of the main tables and the audit
log, one cheap SQL statement per script run), so a new ingest, a relabel or a review shows up on
the next rerun while unchanged data comes from the cache. Writes go straight to ``queries``.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any, TypeVar

import streamlit as st

from ftdb.catalog import Catalog
from ftdb.settings import load_settings

from . import queries

F = TypeVar("F", bound=Callable[..., Any])


@st.cache_resource(show_spinner=False)
def _open(url: str, data: str) -> Catalog:
    cat = Catalog.open(url=url, data=data)
    cat.require_current()
    return cat


def catalog() -> Catalog:
    """The catalog of the current settings (FTDB_URL / FTDB_DATA / ftdb.toml), opened once."""
    s = load_settings()
    return _open(s.url, s.data)


#: Seconds a computed catalog version is reused (one page run calls version() for each
#: cached query); writes through this module reset it at once.
VERSION_TTL_S = 1.0
_version_memo: dict[str, tuple[float, tuple]] = {}


def version() -> tuple:
    """The catalog version (queries.version), reused for VERSION_TTL_S seconds."""
    cat = catalog()
    now = time.monotonic()
    hit = _version_memo.get(cat.settings.url)
    if hit is not None and now - hit[0] < VERSION_TTL_S:
        return hit[1]
    ver = queries.version(cat)
    _version_memo[cat.settings.url] = (now, ver)
    return ver


def forget_version() -> None:
    """Make the next version() call read the catalog again (after a write)."""
    _version_memo.clear()


@st.cache_data(show_spinner=False, max_entries=512, ttl=3600)
def _cached(_fn: Callable[..., Any], name: str, url: str, ver: tuple, args: tuple, kw: tuple):
    return _fn(catalog(), *args, **dict(kw))


def cached(fn: F) -> F:
    """Wrap a ``queries`` function f(cat, ...) into g(...) cached on (url, version, args)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kw: Any) -> Any:
        cat = catalog()
        key = f"{fn.__module__}.{fn.__qualname__}"
        return _cached(fn, key, cat.settings.url, version(), args, tuple(sorted(kw.items())))

    return wrapper  # type: ignore[return-value]


# Cached reads (same signatures as in queries, without the catalog argument).
counts = cached(queries.counts)
recent_records = cached(queries.recent_records)
recent_runs = cached(queries.recent_runs)
checks = cached(queries.checks)
check_verdict_counts = cached(queries.check_verdict_counts)
check_names = cached(queries.check_names)
check_figures = cached(queries.check_figures)
compatibility_checks = cached(queries.compatibility_checks)
filter_options = cached(queries.filter_options)
flights = cached(queries.flights)
records = cached(queries.records)
record_detail = cached(queries.record_detail)
record_flight = cached(queries.record_flight)
record_maneuvers = cached(queries.record_maneuvers)
record_span = cached(queries.record_span)
time_history = cached(queries.time_history)
maneuvers = cached(queries.maneuvers)
count_maneuvers = cached(queries.count_maneuvers)
maneuver_histories = cached(queries.maneuver_histories)
channel_names = cached(queries.channel_names)
maneuver_record_ids = cached(queries.maneuver_record_ids)
maneuver_runs = cached(queries.maneuver_runs)
runs = cached(queries.runs)
run_kinds = cached(queries.run_kinds)
run_detail = cached(queries.run_detail)
run_series = cached(queries.run_series)
parameters = cached(queries.parameters)
estimates_across = cached(queries.estimates_across)
predicted_curve = cached(queries.predicted_curve)
polars = cached(queries.polars)
polar_points = cached(queries.polar_points)
campaigns = cached(queries.campaigns)
coverage = cached(queries.coverage)
test_points = cached(queries.test_points)
aircraft_list = cached(queries.aircraft_list)
aircraft_definition = cached(queries.aircraft_definition)
input_designs = cached(queries.input_designs)


# Writes: never cached; the version changes with them, so the next run reads fresh data.
def add_review(*args: Any, **kw: Any) -> int:
    try:
        return queries.add_review(catalog(), *args, **kw)
    finally:
        forget_version()


def relabel(*args: Any, **kw: Any) -> dict[str, Any]:
    try:
        return queries.relabel(catalog(), *args, **kw)
    finally:
        forget_version()


def save_design(**kw: Any) -> int:
    try:
        return queries.save_design(catalog(), **kw)
    finally:
        forget_version()
