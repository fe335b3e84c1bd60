"""docs/api.md: every ```python block runs, in order, on a copy of the quick demo catalog.

The blocks share one namespace (as in a session). Beyond running, the test checks what they
leave behind against the catalog itself: the estimates table holds the run the tutorial made.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def _blocks() -> list[str]:
    return BLOCK.findall(DOC.read_text(encoding="utf-8"))


def test_api_doc_has_the_tutorial_blocks() -> None:
    text = "\n".join(_blocks())
    for call in ("Catalog.open()", "query_maneuvers(", "maneuver_data(", "run_derivatives(",
                 "estimates_frame(", "runs_frame("):  # fmt: skip
        assert call in text, call


def test_api_doc_snippets_run_in_order(demo_catalog, tmp_path: Path, monkeypatch) -> None:
    root = tmp_path / "demo"
    shutil.copytree(demo_catalog.root, root, ignore=shutil.ignore_patterns("demo"))
    monkeypatch.setenv("FTDB_URL", f"sqlite:///{(root / 'catalog.db').as_posix()}")
    monkeypatch.setenv("FTDB_DATA", (root / "store").as_posix())
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "docs_api"}
    for i, code in enumerate(_blocks()):
        try:
            exec(compile(code, f"docs/api.md block {i + 1}", "exec"), ns)  # noqa: S102
        except Exception as exc:  # noqa: BLE001 - name the failing block
            pytest.fail(f"docs/api.md block {i + 1} failed: {type(exc).__name__}: {exc}")
    # the short-period run the tutorial made is in the estimates table, at its maneuver's Mach
    cma = ns["cma"]
    assert isinstance(cma, pd.DataFrame)
    mine = cma[cma["run_id"] == ns["res"].run_id]
    assert len(mine) == 1 and mine["maneuvers"].iloc[0] == (ns["mid"],)
    want = ns["sp"].set_index("id").loc[ns["mid"], "mach"]
    assert mine["mach"].iloc[0] == pytest.approx(want, rel=1e-12)
    assert mine["estimate"].iloc[0] == pytest.approx(ns["res"].estimates["Cma"], rel=1e-12)
    assert ns["res"].run_id in ns["runs"].index
