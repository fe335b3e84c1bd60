"""The report snapshot is the same on the backend under test (PostgreSQL in CI) as on the
SQLite demo catalog it was copied from, row for row."""

from __future__ import annotations

from sqlalchemy import create_engine, insert, select, text

from app.report import data, html
from ftdb.catalog import Catalog
from ftdb.models import Base, Campaign, Flight
from ftdb.settings import load_settings


def _copy_rows(src_url: str, cat: Catalog) -> None:
    """Every row of every table from ``src_url`` into the (migrated) catalog, ids kept."""
    src = create_engine(src_url)
    try:
        with src.connect() as a, cat.engine.begin() as b:
            for t in reversed(Base.metadata.sorted_tables):
                b.execute(t.delete())
            for t in Base.metadata.sorted_tables:
                rows = [dict(r._mapping) for r in a.execute(select(t))]
                if rows:
                    b.execute(insert(t), rows)
            if cat.engine.dialect.name == "postgresql":  # sequences past the copied ids
                for t in Base.metadata.sorted_tables:
                    if "id" in t.c and t.c.id.autoincrement:
                        b.execute(text(
                            f"SELECT setval(pg_get_serial_sequence('{t.name}', 'id'), "
                            f"coalesce(max(id), 1)) FROM {t.name}"
                        ))  # fmt: skip
    finally:
        src.dispose()


def _comparable(snap: dict) -> dict:
    """The snapshot without what is not the catalog's: the time, and who asks (on
    PostgreSQL the database login)."""
    return {k: v for k, v in snap.items() if k not in ("generated_at", "user")}


def test_snapshots_equal_across_backends(demo_catalog, db_url: str) -> None:
    sqlite = Catalog(load_settings(url=demo_catalog.url, data=demo_catalog.data))
    other = Catalog(load_settings(url=db_url, data=demo_catalog.data))
    try:
        other.init()
        _copy_rows(demo_catalog.url, other)
        with sqlite.session() as s:
            sortie = s.scalars(select(Flight.sortie).order_by(Flight.id)).first()
            campaign = s.scalars(select(Campaign.name).order_by(Campaign.id)).first()
        expected = data.flight_snapshot(sqlite, sortie)
        got = data.flight_snapshot(other, sortie)
        assert expected["maneuvers"] and expected["estimates"] and expected["coverage"]
        assert _comparable(got) == _comparable(expected)
        got_c, expected_c = (data.campaign_snapshot(c, campaign) for c in (other, sqlite))
        assert _comparable(got_c) == _comparable(expected_c)
        assert html.render(got_c).count("<tr>") == html.render(expected_c).count("<tr>")
    finally:
        sqlite.close()
        other.close()
