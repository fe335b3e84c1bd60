"""The dashboard's estimates page shows which bound is which (reported, plain Cramer-Rao,
coloured-corrected) and a warn run's fit diagnostics and warnings."""

from __future__ import annotations

import pytest

pytest.importorskip("streamlit")

from ftdb.catalog import Catalog  # noqa: E402
from tests.test_dashboard_pages import page, problems  # noqa: E402


def test_estimates_page_shows_both_bounds_and_diagnostics(catalog: Catalog) -> None:
    from ftdb.models import AnalysisRun, Estimate

    warning = "whiteness: fraction of residual autocorrelation lags outside the white band"
    result = {  # the layout of analysis.jobs.derivatives_checks
        "correlation": [[1.0, -0.6], [-0.6, 1.0]],
        "std_errors_plain": {"Cma": 0.02, "Cmq": 0.5},
        "std_errors_corrected": {"Cma": 0.07, "Cmq": 1.1},
        "std_error_reported": "plain",
        "diagnostics": {"status": "warn", "checks": {
            "whiteness": {"status": "warn", "reason": "q 0.9 above 0.5", "value": {"q": 0.9}},
            "tic": {"status": "pass", "reason": "at most 0.08", "value": {"q": 0.08}}}},
        "warnings": [warning],
    }  # fmt: skip
    with catalog.session() as s:
        run = AnalysisRun(kind="derivatives", method="oe", model="short_period", result=result,
                          status="warn")  # fmt: skip
        run.estimates = [
            Estimate(parameter="Cma", value=-0.9, std_error=0.02),
            Estimate(parameter="Cmq", value=-11.0, std_error=0.5),
        ]
        s.add(run)
    at = page("estimates").run()
    assert not problems(at), problems(at)
    tables = [d.value for d in at.dataframe]
    est = next(t for t in tables if "parameter" in t.columns)
    assert list(est["coloured-corrected bound (1σ)"]) == [0.07, 1.1]
    assert list(est["plain CR bound (1σ)"]) == [0.02, 0.5]
    assert "reported bound (1σ, plain)" in est.columns
    diag = next(t for t in tables if "check" in t.columns)
    assert dict(zip(diag["check"], diag["status"], strict=True)) == {"whiteness": "warn",
                                                                    "tic": "pass"}  # fmt: skip
    assert [w.value for w in at.warning] == [warning]
