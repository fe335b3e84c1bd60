"""A batch plugin (imported by the batch tests and, by name, by the workers) that ends its own
worker process inside the run of one chosen maneuver, after the estimate and before the run
is written: ``FTDB_TEST_KILL_MANEUVER=<id>``, and ``FTDB_TEST_KILL_HOW`` ``signal`` (SIGKILL,
the default) or ``exit`` (``os._exit(3)``). Does nothing when the variable is unset."""

from __future__ import annotations

import functools
import os
import signal

from analysis.jobs import derivatives

KILL_ENV = "FTDB_TEST_KILL_MANEUVER"
HOW_ENV = "FTDB_TEST_KILL_HOW"


def killing(write):
    """``write`` (``derivatives.write_series``) that ends the process on the chosen maneuver."""

    @functools.wraps(write)
    def write_series(catalog, series, units):
        chosen = os.environ.get(KILL_ENV)
        if chosen and any(s.maneuver_id == int(chosen) for s in series):
            if os.environ.get(HOW_ENV, "signal") == "exit":
                os._exit(3)
            os.kill(os.getpid(), signal.SIGKILL)
        return write(catalog, series, units)

    write_series.kills = True  # type: ignore[attr-defined]
    return write_series


def install() -> None:
    """Wrap ``analysis.jobs.derivatives.write_series`` (once)."""
    if not getattr(derivatives.write_series, "kills", False):
        derivatives.write_series = killing(derivatives.write_series)


install()
