"""`ftdb store gc`: remove the store files no catalog row points to, safely while others work.

A file is kept when a catalog row references it, when it is younger than the grace period
(default :data:`DEFAULT_GRACE_S`), or when a live lease (``ftdb.leases``) covers it: ingests,
analysis runs and compatibility checks hold one from before their first file until the row that
points to it is committed. The order makes the check sound: the files are listed first, then the
leases, then the references; a file seen in the listing was written under a lease taken before
it, which is either still live (protected) or released after its transaction ended (the file is
referenced, or it is an orphan of a rollback).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ftdb.leases import LeaseInfo, live_leases, protect_since

#: Files younger than this [s] are never removed (``ftdb store gc --grace``).
DEFAULT_GRACE_S = 3600.0


@dataclass
class GcReport:
    """What gc removed (or would), what it kept and why, and the leases it honoured."""

    removed: list[str]
    kept: dict[str, str] = field(default_factory=dict)
    leases: list[LeaseInfo] = field(default_factory=list)
    dry_run: bool = False


def collect_garbage(
    catalog: Any, *, grace_s: float = DEFAULT_GRACE_S, dry_run: bool = False
) -> GcReport:
    """Remove unreferenced store files and partials that no protection covers."""
    if grace_s < 0:
        raise ValueError(f"grace period {grace_s:g} s: must be 0 or more")
    if not dry_run:  # removing files is a delete (ftdb.permissions): not for a viewer
        from ftdb.permissions import check

        check(catalog, "delete")
    store = catalog.store
    listing = store.listing()
    leases = live_leases(catalog.engine)
    since = protect_since(leases)
    referenced = catalog.referenced_store_keys()
    plan = store.gc_plan(referenced, grace_s=grace_s, protect_since=since, listing=listing)
    removed = (
        plan.remove
        if dry_run
        else store.remove_unless_protected(plan.remove, grace_s=grace_s, protect_since=since)
    )
    return GcReport(removed, plan.kept, leases, dry_run)
