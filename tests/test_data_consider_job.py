"""The derivatives job carries the sensor calibration's uncertainty into its bounds
(``analysis.jobs.derivatives_calibration``): on the quick demo's light sortie, corrected by
its joint compatibility check, the short-period run names every correction of a channel
it uses with the joint check's standard error, and its bounds grow by them."""

from __future__ import annotations

import pytest
from sqlalchemy import select

import analysis.jobs.derivatives_plan as plan
from analysis.jobs.derivatives import run_derivatives
from ftdb.models import CheckResult, Maneuver
from ftdb.runs import run_summary
from tests.test_compat_catalog import demo  # noqa: F401 - the copied demo catalog


def test_calibration_sigmas_enter_the_bounds(demo, monkeypatch) -> None:  # noqa: F811
    cat, record_id, _ = demo
    with cat.session() as s:
        mid = s.scalars(
            select(Maneuver.id).where(
                Maneuver.record_id == record_id, Maneuver.type == "short_period"
            )
        ).first()
        joint = {p["name"]: p for c in s.scalars(select(CheckResult).where(
            CheckResult.record_id == record_id, CheckResult.name == "compatibility_joint",
            CheckResult.verdict.in_(("pass", "warn")))) for p in c.figures["parameters"]
            if p.get("free")}  # fmt: skip
    assert mid is not None and {"alpha_bias", "alpha_scale", "q_bias"} <= set(joint)
    with_cal = run_summary(cat, run_derivatives(cat, [mid], model="short_period").run_id)
    sigma = with_cal["parameters"]["calibration_sigma"]
    assert with_cal["parameters"]["calibration_in_bounds"] is True
    for name in ("alpha_bias", "alpha_scale", "q_bias"):  # channels the model uses
        assert sigma[f"{name}@record {record_id}"] == pytest.approx(joint[name]["std_error"])
    assert not any(k.startswith(("beta_", "p_bias", "r_bias")) for k in sigma)  # unused
    shifts = with_cal["result"]["data_consider"]
    assert shifts[f"alpha_scale@record {record_id}"]["shift"]["CLa"] > 0  # alpha read smaller
    monkeypatch.setattr(plan, "_calibration", lambda *a: [])
    without = run_summary(cat, run_derivatives(cat, [mid], model="short_period").run_id)
    a = {e["parameter"]: e for e in with_cal["estimates"]}
    b = {e["parameter"]: e for e in without["estimates"]}
    for k in ("CLa", "Cma", "Cmde"):
        assert a[k]["value"] == pytest.approx(b[k]["value"], rel=1e-9), k
        added = sum(v["shift"][k] ** 2 for v in shifts.values())
        assert a[k]["std_error_plain"] ** 2 == pytest.approx(
            b[k]["std_error_plain"] ** 2 + added, rel=1e-6), k  # fmt: skip
