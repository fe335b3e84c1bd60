"""Reviews in the core (ftdb.reviews): requests that cannot be right are refused in one line
(only a finished run can be accepted, a warn run with its warnings answered), estimate verdicts
roll up into the run status shown by `runs list`, and `runs show` lists the
reviews with reviewer names and the estimate they apply to."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog, RequestError
from ftdb.models import AnalysisRun, Estimate, Review, User
from ftdb.reviews import MAX_COMMENT, add_review, estimate_name, list_reviews, rollup
from ftdb.runs import list_runs, run_summary
from tests.cli_run import run_cli


def _run(catalog: Catalog, status: str = "done") -> tuple[int, dict[str, int]]:
    with catalog.session() as s:
        run = AnalysisRun(kind="derivatives", method="oe", model="short_period", status=status)
        run.estimates = [
            Estimate(parameter="Cma", value=-0.9, std_error=0.02),
            Estimate(parameter="Cmq", value=-11.0, std_error=0.5),
        ]
        s.add(run)
        s.flush()
        return run.id, {e.parameter: e.id for e in run.estimates}


def _count(catalog: Catalog) -> int:
    with catalog.session() as s:
        return len(s.scalars(select(Review.id)).all())


@pytest.mark.parametrize(
    ("status", "verdict", "comment", "message"),
    [
        ("done", "rejected", "  ", "'rejected' verdict needs a comment"),
        ("done", "repeat", "", "'repeat' verdict needs a comment"),
        ("done", "accepted", "x" * 50_000, "comment has 50,000 characters; shorten it to at most"),
        ("failed", "accepted", "fine", "run status is 'failed': only a done or warn run"),
        ("running", "accepted", "", "run status is 'running'"),
        ("abandoned", "accepted", "fine", "run status is 'abandoned'"),
        ("warn", "accepted", "", "finished with warnings: accepting it needs a comment"),
        ("done", "ok", "", "verdict must be one of accepted, rejected, repeat"),
    ],
)
def test_reviews_that_cannot_be_right_are_refused(
    catalog: Catalog, status: str, verdict: str, comment: str, message: str
) -> None:
    run_id, _ = _run(catalog, status)
    with pytest.raises(RequestError, match=message.replace("(", r"\(")) as err:
        add_review(catalog, run_id, verdict, comment)
    assert "\n" not in str(err.value)
    assert _count(catalog) == 0


def test_limits_are_inclusive_and_failed_runs_can_be_rejected(catalog: Catalog) -> None:
    run_id, _ = _run(catalog, "failed")
    add_review(catalog, run_id, "rejected", "y" * MAX_COMMENT)  # exactly the limit is stored
    ok_id, _ = _run(catalog, "warn")
    add_review(catalog, ok_id, "accepted", "drift warning: outside the fit window")
    assert _count(catalog) == 2  # a warn run finished: accepted with its warning answered


def test_estimate_names_carry_the_mach_band_of_a_polar() -> None:
    assert estimate_name("Cma") == "estimate Cma"
    assert estimate_name("CD0", {"mach_lo": 0.3, "mach_hi": 0.4}) == "estimate CD0 (M 0.30-0.40)"
    assert estimate_name("Cma", {"mach_lo": float("nan"), "mach_hi": None}) == "estimate Cma"


def test_rollup_words() -> None:
    assert rollup(None, []) == ""
    assert rollup("accepted", []) == "accepted"
    assert rollup("accepted", ["rejected", "accepted"]) == "accepted, 1 estimate rejected"
    assert rollup(None, ["rejected", "rejected"]) == "2 estimates rejected"
    assert rollup("rejected", ["rejected"]) == "rejected"
    assert rollup(None, ["accepted", "repeat"]) == "1 estimate accepted, 1 estimate repeat"


def test_estimate_verdicts_roll_up_in_runs_list_and_show(catalog: Catalog, capsys) -> None:
    run_id, est = _run(catalog)
    other, _ = _run(catalog)
    with catalog.session() as s:
        s.add(User(name="ann", role="reviewer"))
    add_review(catalog, run_id, "accepted", "fits well", user="ann")
    add_review(catalog, run_id, "rejected", "Cma bound too wide", estimate_id=est["Cma"])
    with pytest.raises(RequestError, match=f"run {other} has no estimate {est['Cmq']}"):
        add_review(catalog, other, "rejected", "noisy", estimate_id=est["Cmq"])
    rows = {r["id"]: r for r in list_runs(catalog)}
    assert rows[run_id]["review"] == "accepted, 1 estimate rejected"
    assert rows[other]["review"] is None  # not reviewed
    # A later verdict on the same estimate replaces the earlier one in the roll-up.
    add_review(catalog, run_id, "accepted", "bound fine after all", estimate_id=est["Cma"])
    assert run_summary(catalog, run_id)["review"] == "accepted"
    reviews = run_summary(catalog, run_id)["reviews"]
    assert [(r["applies_to"], r["verdict"], r["reviewer"]) for r in reviews] == [
        ("estimate Cma", "accepted", catalog.user),  # tester; on PostgreSQL the login
        ("estimate Cma", "rejected", catalog.user),
        ("run", "accepted", "ann"),
    ]
    with catalog.session() as s:
        assert list_reviews(s, run_id) == reviews
    code, out, _ = run_cli(capsys, "runs", "show", str(run_id))
    assert code == 0
    assert "reviews" in out and "estimate Cma" in out and "Cma bound too wide" in out
    assert "ann" in out
    code, out, _ = run_cli(capsys, "runs", "review", str(run_id), "rejected")
    assert code == 2 and "needs a comment" in out + _


def test_maneuver_notes_longer_than_the_limit_are_refused(catalog: Catalog) -> None:
    from ftdb.maneuvers import relabel
    from ftdb.models import Maneuver
    from ftdb.reviews import MAX_NOTES
    from tests.test_runs import _setup

    mid = _setup(catalog)
    with pytest.raises(RequestError, match="notes has 50,000 characters; shorten it"):
        relabel(catalog, mid, notes="n" * 50_000)
    assert relabel(catalog, mid, notes="n" * MAX_NOTES)["notes"][1] == "n" * MAX_NOTES
    with catalog.session() as s:
        assert len(s.get(Maneuver, mid).notes) == MAX_NOTES
