"""Dashboard benchmark: server render time of every page on a 100,000-maneuver catalog.

The catalog is ``benchmarks/synthetic_catalog.build`` (1,000 flights, 100,000 maneuvers, a
500-point matched campaign, derivative runs with estimates and reviews; ``--quick``: 50 flights
and 5,000 maneuvers, cold renders only, in the browser ``QUICK_BROWSER_PAGES`` loaded twice)
plus ``app.dashboard.sample.fill`` on top (records with time histories, checks,
compatibility, polars, designs), on SQLite. Each page runs under streamlit.testing
``AppTest`` (the script run on the server, no browser): *cold* with every Streamlit cache
cleared before the run, *warm* with the caches filled by the previous run. The baseline is the
same page, cold, on an empty catalog. Target: median cold render <= 2 s per page.

Then the same pages in a real browser (``app.dashboard.browse``: ``ftdb app`` in a subprocess,
Playwright with headless Chromium): seconds from opening the page's URL (a new session) until
the script run has finished and the tables are drawn, the first load (server caches cold) and
the median of the next ones, against the same page on the empty catalog. Target: <= 4 s
(the 2 s server render plus the browser's drawing). ``--no-browser`` skips this part.

    python benchmarks/app.py [--quick] [--no-browser]

writes benchmarks/results/app.json (``--quick``: app_quick.json).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("STREAMLIT_LOGGER_LEVEL", "error")  # no bare-mode warnings per run

from benchmarks._common import figure, write_results  # noqa: E402

TARGET_S = 2.0
BROWSER_TARGET_S = 4.0
PAGES = (
    "overview",
    "flights",
    "maneuvers",
    "checks",
    "estimates",
    "polars",
    "aero",
    "design",
    "testpoints",
    "ingest",
)
#: ``--quick``: the pages loaded in the browser (the slowest of the full run there), each
#: once after its first load; the server renders stay every page's, cold only.
QUICK_BROWSER_PAGES = ("overview", "checks", "testpoints")


def _use(url: str, data: str) -> None:
    os.environ["FTDB_URL"] = url
    os.environ["FTDB_DATA"] = data
    os.environ.pop("FTDB_USER", None)  # the OS login, made an admin of the catalog below
    os.environ.pop("FTDB_CONFIG", None)


def _admin(cat: object) -> None:
    """The synthetic catalog's users are bulk rows (no one of them is this OS login): make the
    OS login its admin, so that sample.fill may write its runs and reviews."""
    from sqlalchemy import insert, update

    from ftdb.models import User
    from ftdb.permissions import os_login

    me = os_login()
    with cat.engine.begin() as conn:  # type: ignore[attr-defined]
        done = conn.execute(update(User).where(User.name == me).values(role="admin", login=me))
        if not done.rowcount:
            conn.execute(insert(User).values(name=me, role="admin", login=me))


def _render(name: str, *, cold: bool) -> float:
    import streamlit as st
    from streamlit.testing.v1 import AppTest

    if cold:
        st.cache_data.clear()
        st.cache_resource.clear()
    at = AppTest.from_string(
        f"from app.dashboard.views.{name} import render\nrender()", default_timeout=120
    )
    t0 = time.perf_counter()
    at.run()
    dt = time.perf_counter() - t0
    bad = [str(e.value) for e in at.exception] + [str(e.value) for e in at.error]
    if bad:
        raise RuntimeError(f"page {name} failed: {bad}")
    return dt


def _medians(repeat: int, warm: bool = True) -> dict[str, tuple[float, float | None]]:
    """(cold, warm) median render seconds per page; warm None when not ``warm``."""
    out: dict[str, tuple[float, float | None]] = {}
    for name in PAGES[:1]:
        _render(name, cold=True)  # imports and first-use costs out of the way
    for name in PAGES:
        cold = statistics.median(_render(name, cold=True) for _ in range(repeat))
        hot = statistics.median(_render(name, cold=False) for _ in range(repeat)) if warm else None
        out[name] = (cold, hot)
        print(f"  {name:11s} cold {cold:.3f} s  warm {'-' if hot is None else f'{hot:.3f}'} s",
              flush=True)  # fmt: skip
    return out


def _browser(
    url: str, data: str, repeat: int, pages: tuple[str, ...] = PAGES
) -> dict[str, tuple[float, float]]:
    """(first load, median of the next ``repeat``) seconds to idle per page in Chromium."""
    from app.dashboard import browse

    out = {}
    with browse.serve(url, data, user=None) as base, browse.browser() as page:
        browse.load_time(page, base, "design")  # static files and imports out of the way
        for name in pages:
            path = "" if name == "overview" else name
            first = browse.load_time(page, base, path)
            rest = [browse.load_time(page, base, path) for _ in range(repeat)]
            out[name] = (first, statistics.median(rest))
            print(f"  {name:11s} first {first:.3f} s  then {out[name][1]:.3f} s", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick", action="store_true", help="5,000 maneuvers, 1 repeat, 3 pages in the browser"
    )
    ap.add_argument("--repeat", type=int, default=None, help="runs per page and state")
    ap.add_argument(
        "--reuse", metavar="DIR", default=None,
        help="reuse DIR/full.db and DIR/store when they exist (built there otherwise)",
    )  # fmt: skip
    ap.add_argument("--no-browser", action="store_true", help="server render times only")
    args = ap.parse_args()
    n_flights, n_man = (50, 5_000) if args.quick else (1000, 100_000)
    repeat = args.repeat or (1 if args.quick else 5)

    from app.dashboard import sample
    from benchmarks.synthetic_catalog import build
    from ftdb.catalog import Catalog

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.reuse) if args.reuse else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        empty_url = f"sqlite:///{(root / 'empty.db').as_posix()}"
        full_url = f"sqlite:///{(root / 'full.db').as_posix()}"
        t0 = time.perf_counter()
        Catalog.open(url=empty_url, data=str(root / "store-empty")).init()
        if not (args.reuse and (root / "full.db").exists()):
            build(full_url, n_flights=n_flights, n_maneuvers=n_man, seed=0)
            full = Catalog.open(url=full_url, data=str(root / "store"))
            _admin(full)
            sample.fill(full, n_flights=2, n_maneuvers=200, n_runs=20, seed=0)
        full = Catalog.open(url=full_url, data=str(root / "store"))
        counts = __import__("app.dashboard.queries", fromlist=["counts"]).counts(full)
        full.close()
        print(f"catalog built in {time.perf_counter() - t0:.1f} s: {counts}", flush=True)

        print("empty catalog:")
        _use(empty_url, str(root / "store-empty"))
        base = _medians(repeat, warm=not args.quick)
        print(f"catalog with {counts['maneuvers']:,} maneuvers:")
        _use(full_url, str(root / "store"))
        big = _medians(repeat, warm=not args.quick)
        web_base = web_big = None
        if not args.no_browser:
            loads, pages = (1, QUICK_BROWSER_PAGES) if args.quick else (max(repeat, 3), PAGES)
            print("browser, empty catalog:")
            web_base = _browser(empty_url, str(root / "store-empty"), loads, pages)
            print(f"browser, catalog with {counts['maneuvers']:,} maneuvers:")
            web_big = _browser(full_url, str(root / "store"), loads, pages)

    figures = []
    for name in PAGES:
        cold, warm = big[name]
        figures.append(
            figure(
                f"page {name}: server render, cold caches, {counts['maneuvers']:,} maneuvers",
                cold,
                "s",
                base[name][0],
                f"<= {TARGET_S} s",
                cold <= TARGET_S,
                warm_s=warm,
                baseline_is="same page, cold, empty catalog",
            )
        )
    for name in web_big if web_big and web_base else ():
        first, then = web_big[name]
        figures.append(
            figure(
                f"page {name}: browser load to idle, {counts['maneuvers']:,} maneuvers",
                then,
                "s",
                web_base[name][1],
                f"<= {BROWSER_TARGET_S} s",
                then <= BROWSER_TARGET_S and first <= BROWSER_TARGET_S,
                first_load_s=first,
                baseline_is="same page in the browser, empty catalog (median of next loads)",
                server_render_cold_s=big[name][0],
            )
        )
    worst = max(big[n][0] for n in PAGES)
    figures.append(
        figure(
            "slowest page, cold", worst, "s", max(base[n][0] for n in PAGES),
            f"<= {TARGET_S} s", worst <= TARGET_S,
        )
    )  # fmt: skip
    write_results(
        "app_quick" if args.quick else "app",
        figures,
        quick=args.quick,
        repeat=repeat,
        catalog=counts,
        backend="sqlite",
        cpu_count=os.cpu_count(),
        load_average_1_5_15_min=[round(x, 1) for x in os.getloadavg()],
    )


if __name__ == "__main__":
    main()
