"""Reviews of analysis runs: verdicts checked before they are stored, the reviews of a run with
names (reviewer, estimate parameter) and the roll-up of run- and estimate-level verdicts into one
run status such as ``"accepted, 1 estimate rejected"``.

Rules (all enforced here, so the CLI and the dashboard refuse the same requests):

- a verdict is one of :data:`REVIEW_VERDICTS`; rejecting (or asking for a repeat) needs a comment;
- a comment is at most :data:`MAX_COMMENT` characters;
- only a run that finished can be accepted: ``done``, or ``warn`` with the comment saying why
  its warnings do not matter (never ``running``, ``failed`` or ``abandoned``);
- rejecting or asking for a repeat needs an engineer, accepting a reviewer (ftdb.permissions),
  and a run's author cannot accept it or its estimates (four eyes).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from ftdb.catalog import Catalog, CatalogError, RequestError
from ftdb.models import AnalysisRun, Estimate, Review, User

REVIEW_VERDICTS = ("accepted", "rejected", "repeat")
#: Verdicts that must say why.
NEEDS_COMMENT = ("rejected", "repeat")
#: Run statuses whose results can be accepted.
ACCEPTABLE = ("done", "warn")
#: Longest comment stored [characters].
MAX_COMMENT = 2000
#: Longest maneuver notes stored by ftdb.maneuvers.relabel [characters].
MAX_NOTES = 2000


def check_text(field: str, value: str | None, limit: int) -> str:
    """``value`` stripped; RequestError (one line) when it is longer than ``limit`` characters."""
    text = (value or "").strip()
    if len(text) > limit:
        raise RequestError(f"{field} has {len(text):,} characters; shorten it to at most {limit:,}")
    return text


def check_review(status: str, verdict: str, comment: str | None) -> str:
    """The comment to store for ``verdict`` on a run of ``status``; RequestError when the review
    cannot be right (unknown verdict, no reason for a rejection, comment too long, accepting a
    run that did not finish)."""
    if verdict not in REVIEW_VERDICTS:
        raise RequestError(f"verdict must be one of {', '.join(REVIEW_VERDICTS)}, not {verdict!r}")
    text = check_text("comment", comment, MAX_COMMENT)
    if verdict in NEEDS_COMMENT and not text:
        raise RequestError(f"a {verdict!r} verdict needs a comment saying why (--comment)")
    if verdict == "accepted" and status not in ACCEPTABLE:
        raise RequestError(
            f"run status is {status!r}: only a done or warn run can be accepted "
            "(reject it or run the analysis again)"
        )
    if verdict == "accepted" and status == "warn" and not text:
        raise RequestError(
            "the run finished with warnings: accepting it needs a comment saying why they "
            "do not matter (--comment; see `ftdb runs show`)"
        )
    return text


def add_review(
    catalog: Catalog,
    run_id: int,
    verdict: str,
    comment: str = "",
    *,
    estimate_id: int | None = None,
    user: str | None = None,
) -> int:
    """Record a reviewer's verdict on a run (or one of its estimates), audited; returns its
    id. ``user``: act for that user (an admin only, ftdb.permissions)."""
    from ftdb.permissions import check_four_eyes, require

    with catalog.session() as s:
        run = s.get(AnalysisRun, run_id)
        if run is None:
            raise CatalogError(f"no analysis run {run_id}")
        text = check_review(run.status, verdict, comment)
        if estimate_id is not None:
            est = s.get(Estimate, estimate_id)
            if est is None or est.run_id != run_id:
                raise RequestError(f"run {run_id} has no estimate {estimate_id}")
        reviewer = require(catalog, s, "accept" if verdict == "accepted" else "flag", user=user)
        if verdict == "accepted":
            check_four_eyes(s, run.created_by, reviewer, f"run {run_id}")
        review = Review(
            run_id=run_id,
            estimate_id=estimate_id,
            verdict=verdict,
            reviewer_id=reviewer.id,
            comment=text,
        )
        s.add(review)
        s.flush()
        catalog.audit(
            s,
            "review",
            review.id,
            "create",
            {"run_id": run_id, "estimate_id": estimate_id, "verdict": verdict, "comment": text},
            user=user,
        )
        return review.id


def rollup(run_verdict: str | None, estimate_verdicts: Iterable[str]) -> str:
    """One run status from the latest run-level verdict and the latest verdict of each reviewed
    estimate: ``"accepted"``, ``"accepted, 1 estimate rejected"``, ``"2 estimates rejected"``;
    ``""`` when nothing is reviewed. Estimate verdicts equal to the run's add nothing."""
    counts = Counter(v for v in estimate_verdicts if v != run_verdict)
    parts = [run_verdict] if run_verdict else []
    for verdict in REVIEW_VERDICTS:
        if n := counts.get(verdict):
            parts.append(f"{n} estimate{'s' if n > 1 else ''} {verdict}")
    return ", ".join(parts)


def review_status(s: Session, run_ids: Sequence[int]) -> dict[int, str]:
    """Run id -> rolled-up review status (see :func:`rollup`) for the reviewed runs among
    ``run_ids``; the newest review of the run and of each estimate counts."""
    if not run_ids:
        return {}
    latest: dict[int, dict[int | None, str]] = {}
    rows = s.execute(
        select(Review.run_id, Review.estimate_id, Review.verdict)
        .where(Review.run_id.in_(list(run_ids)))
        .order_by(Review.id)
    ).tuples()
    for run_id, estimate_id, verdict in rows:
        latest.setdefault(run_id, {})[estimate_id] = verdict
    return {
        rid: rollup(v.get(None), [x for k, x in v.items() if k is not None])
        for rid, v in latest.items()
    }


def list_reviews(s: Session, run_id: int) -> list[dict[str, Any]]:
    """The reviews of a run, newest first, with the reviewer's name and what they apply to
    (``"run"`` or :func:`estimate_name`)."""
    rows = s.execute(
        select(Review, User.name, Estimate.parameter, Estimate.extra)
        .join(User, User.id == Review.reviewer_id)
        .outerjoin(Estimate, Estimate.id == Review.estimate_id)
        .where(Review.run_id == run_id)
        .order_by(Review.id.desc())
    ).tuples()
    return [
        {
            "id": r.id,
            "verdict": r.verdict,
            "applies_to": "run" if r.estimate_id is None else estimate_name(parameter, extra),
            "comment": r.comment,
            "reviewer": name,
            "created_at": r.created_at,
        }
        for r, name, parameter, extra in rows
    ]


def estimate_name(parameter: str, extra: dict[str, Any] | None = None) -> str:
    """An estimate as a reviewer reads it: ``"estimate Cma"``, or with the Mach band a polar
    estimate belongs to, ``"estimate CD0 (M 0.30-0.40)"``."""
    lo, hi = (extra or {}).get("mach_lo"), (extra or {}).get("mach_hi")
    known = all(isinstance(v, int | float) and math.isfinite(v) for v in (lo, hi))
    band = f" (M {lo:.2f}-{hi:.2f})" if known else ""
    return f"estimate {parameter}{band}"
