"""Catalog.require_current: the fast path without Alembic agrees with Alembic."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ftdb import catalog as catalog_mod
from ftdb import migrate
from ftdb.catalog import Catalog, CatalogError
from ftdb.settings import load_settings

REPO = Path(__file__).resolve().parents[1]


def test_plain_heads_are_alembics_heads() -> None:
    assert catalog_mod._plain_heads() == tuple(migrate.heads())


def test_require_current_empty_head_base(db_url: str, tmp_path: Path) -> None:
    cat = Catalog(load_settings(url=db_url, data=str(tmp_path / "store")))
    with pytest.raises(CatalogError, match="is empty"):
        cat.require_current()
    cat.init()
    cat.require_current()
    migrate.downgrade(cat.engine, "base")
    with pytest.raises(CatalogError, match="is empty"):
        cat.require_current()
    cat.close()


def test_a_database_at_another_revision_is_refused(db_url: str, tmp_path: Path) -> None:
    cat = Catalog(load_settings(url=db_url, data=str(tmp_path / "store")))
    cat.init()
    with cat.engine.begin() as conn:
        conn.exec_driver_sql("UPDATE alembic_version SET version_num = '0000'")
    with pytest.raises(CatalogError, match="at revision 0000"):
        cat.require_current()
    cat.close()


def test_plain_heads_follow_a_newer_script(tmp_path: Path, monkeypatch) -> None:
    versions = tmp_path / "versions"
    versions.mkdir()
    for p in catalog_mod._VERSIONS_DIR.glob("*.py"):
        (versions / p.name).write_text(p.read_text())
    head = migrate.heads()[0]
    (versions / "9999_newer.py").write_text(
        f'revision: str = "9999"\ndown_revision: str | None = "{head}"\n\n'
        "def upgrade() -> None:\n    pass\n"
    )
    monkeypatch.setattr(catalog_mod, "_VERSIONS_DIR", versions)
    assert catalog_mod._plain_heads() == ("9999",)
    # a merge revision (tuple) is left to Alembic
    (versions / "9998_merge.py").write_text(
        f'revision = "9998"\ndown_revision = ("{head}", "9999")\n'
    )
    assert catalog_mod._plain_heads() is None


def test_require_current_on_a_current_catalog_does_not_import_alembic(tmp_path: Path) -> None:
    url = f"sqlite:///{(tmp_path / 'c.db').as_posix()}"
    Catalog(load_settings(url=url, data=str(tmp_path / "store"))).init()
    code = (
        "import sys, json\nfrom ftdb.catalog import Catalog\nfrom ftdb.settings import "
        f"load_settings\nCatalog(load_settings(url={url!r}, data={str(tmp_path / 'store')!r}))"
        ".require_current()\nprint(json.dumps('alembic' in sys.modules))"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) is False
