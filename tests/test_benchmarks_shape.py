"""The benchmarks' common shape, without running them: every benchmark script has a
``--quick`` path, and every results file is ``{"figures": [{name, value, unit, baseline,
ratio, target, met}]}`` with ratio = value / baseline."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
KEYS = {"name", "value", "unit", "baseline", "ratio", "target", "met"}
#: Results files with a known shape fault, and why (requested of their owner).
KNOWN: dict[str, str] = {}  # results files known not to meet the shape: name -> why


def _scripts() -> list[Path]:
    """The benchmarks: benchmarks/*.py (not ``_*.py`` helpers) with a ``__main__`` block that
    name a results file or call ``run_group`` (not e.g. compat_figures.py, which draws the
    docs' figures, or a Monte-Carlo study that prints)."""
    return [
        p
        for p in sorted(BENCH.glob("*.py"))
        if not p.name.startswith("_")
        and '__name__ == "__main__"' in (text := p.read_text())
        and ("results" in text or "run_group(" in text)
    ]


def _has_quick(tree: ast.AST) -> bool:
    """Whether the module calls ``run_group`` (which adds ``--quick``) or adds ``--quick``."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        fn = node.func
        name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
        if name == "run_group":
            return True
        if name == "add_argument" and any(
            isinstance(a, ast.Constant) and a.value == "--quick" for a in node.args
        ):
            return True
    return False


def test_the_scripts_are_found() -> None:
    names = {p.stem for p in _scripts()}
    assert {"aero", "estimation_truth", "ingest", "store"} <= names, names


@pytest.mark.parametrize("path", _scripts(), ids=lambda p: p.stem)
def test_every_benchmark_has_quick(path: Path) -> None:
    assert _has_quick(ast.parse(path.read_text())), f"{path.name}: no --quick"


def _number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _results() -> list[object]:
    return [
        pytest.param(p, id=p.stem, marks=pytest.mark.xfail(reason=KNOWN[p.stem], strict=False))
        if p.stem in KNOWN
        else pytest.param(p, id=p.stem)
        for p in sorted((BENCH / "results").glob("*.json"))
    ]


@pytest.mark.parametrize("path", _results())
def test_results_shape(path: Path) -> None:
    figs = json.loads(path.read_text()).get("figures")
    assert isinstance(figs, list) and figs, f"{path.name}: no figures"
    for f in figs:
        assert set(f) >= KEYS, f"{path.name} {f.get('name')}: missing {KEYS - set(f)}"
        assert isinstance(f["name"], str) and isinstance(f["unit"], str), f
        assert f["met"] in (True, False, None), f
        v, b, r = f["value"], f["baseline"], f["ratio"]
        assert all(x is None or _number(x) for x in (v, b, r)), f"{path.name} {f['name']}"
        if _number(v) and _number(b) and b != 0 and math.isfinite(v / b):
            assert r is not None and math.isclose(r, v / b, rel_tol=1e-3), (
                f"{path.name} {f['name']}: ratio {r} is not value / baseline {v / b}"
            )
