"""In a real browser (Playwright, Debian's headless chromium): `ftdb app` on a catalog whose
users have dashboard passwords; two people sign in, each in their own browser session, and
review; the reviews and their audit entries carry their names, not the server's login."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import select

from tests.test_dashboard_browser import ARGS, CHROMIUM, SHOTS

PASSWORD = "correct horse battery"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed"),
]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, object, object]]:
    """`ftdb app` on a small sample catalog with two reviewers who have passwords."""
    from app.dashboard import browse, sample
    from ftdb.catalog import Catalog
    from ftdb.users import add_user

    root = tmp_path_factory.mktemp("team-browser")
    url = f"sqlite:///{(root / 'catalog.db').as_posix()}"
    data = (root / "store").as_posix()
    cat = Catalog.open(url=url, data=data)
    cat.init()
    ids = sample.fill(cat, n_flights=1, n_maneuvers=10, n_runs=3)
    for name in ("alice", "bob"):
        add_user(cat, name, "reviewer", password=PASSWORD)
    try:  # the server runs as the OS login: the catalog's admin, acting for who signs in
        with browse.serve(url, data, log=root / "server.log", cwd=root) as base:
            yield base, cat, ids
    finally:
        cat.close()


def _sign_in_and_review(browser, base: str, name: str, verdict: str, comment: str) -> None:
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    page.set_default_timeout(60_000)
    page.goto(f"{base}/estimates")
    page.get_by_label("User name").fill(name)
    page.get_by_role("textbox", name="Password").fill(PASSWORD)
    page.get_by_role("button", name="Sign in").click()
    page.get_by_text(f"Signed in as {name}").first.wait_for()
    try:
        page.get_by_role("button", name="Submit review").wait_for()
        page.locator('[data-testid="stRadio"]').get_by_text(verdict, exact=True).click()
        page.get_by_label("Comment").fill(comment)
        page.get_by_role("button", name="Submit review").click()
        page.get_by_text(f"saved: {verdict}, the whole run").first.wait_for()
        assert page.locator('[data-testid="stException"]').count() == 0
    finally:
        SHOTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(SHOTS / f"team-{name}.png"))
        context.close()


def test_two_people_sign_in_and_their_reviews_carry_their_names(server) -> None:
    sync_api = pytest.importorskip("playwright.sync_api")
    from ftdb.models import AuditEntry, Review, User
    from ftdb.permissions import os_login

    base, cat, ids = server
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        try:
            page = browser.new_page()
            page.goto(f"{base}/estimates")  # no page without signing in
            page.get_by_role("button", name="Sign in").wait_for()
            assert page.get_by_role("button", name="Submit review").count() == 0
            page.close()
            _sign_in_and_review(browser, base, "alice", "accepted", "fits well")
            _sign_in_and_review(browser, base, "bob", "rejected", "Cma bound too wide")
        finally:
            browser.close()
    with cat.session() as s:
        rows = s.execute(
            select(Review.run_id, Review.verdict, User.name)
            .join(User, User.id == Review.reviewer_id)
            .where(User.name.in_(("alice", "bob")))
            .order_by(Review.id)
        ).all()
        audit = s.scalars(select(AuditEntry).where(AuditEntry.entity == "review")).all()
    newest = ids.run_ids[-1]  # the page opens on the newest run
    assert [tuple(r) for r in rows] == [(newest, "accepted", "alice"), (newest, "rejected", "bob")]
    assert [(a.user_name, a.login) for a in audit[-2:]] == [
        ("alice", os_login()),  # the dashboard's own login acted for them
        ("bob", os_login()),
    ]
