"""Polar sample criteria: set from the CLI, and the rejections counted per reason.

Truth: the simulated roller coaster of tests/test_polar_job.py (its recorded qbar decides which
samples a --min-qbar threshold rejects; counts are exact).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analysis.polar import FilterCriteria
from analysis.polar.filtering import REASONS, rejection_summary
from tests.cli_run import run_cli
from tests.test_polar_job import filled, flown  # noqa: F401 - fixtures

POLAR = ("analyze", "polar", "-m", "type=roller_coaster", "--json")


def test_criteria_replace_and_refuse_bad_values() -> None:
    c = FilterCriteria().replace(min_qbar=2500.0, max_q=None)
    assert c.min_qbar == 2500.0 and c.max_q == FilterCriteria().max_q
    for bad in ({"min_qbar": -1.0}, {"outlier_sigma": 0.0}, {"min_samples": 0},
                {"max_beta": math.nan}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            FilterCriteria().replace(**bad)
    with pytest.raises(ValueError, match="unknown polar criteria colour"):
        FilterCriteria().replace(colour=1.0)


def test_rejection_summary_counts_each_reason() -> None:
    flags = np.array([0, REASONS["qbar"], REASONS["qbar"] | REASONS["beta"], 0, REASONS["rates"]])
    got = rejection_summary(flags)
    assert got["samples"] == 5 and got["rejected"] == 3
    assert got["by_reason"]["qbar"] == 2 and got["by_reason"]["beta"] == 1
    assert got["by_reason"]["rates"] == 1 and got["by_reason"]["outlier"] == 0


def test_min_qbar_from_the_cli_rejects_and_counts(filled, flown, capsys) -> None:  # noqa: F811
    qbar = flown["roller_coaster"][1]["qbar"]
    threshold = float(np.quantile(qbar, 0.2))  # rejects about a fifth of the samples
    code, out, err = run_cli(capsys, *POLAR)
    assert code == 0, err
    base = json.loads(out)
    assert base["rejections"]["samples"] == qbar.size
    assert base["rejections"]["by_reason"]["qbar"] == int(np.count_nonzero(qbar < 1000.0))
    code, out, err = run_cli(capsys, *POLAR, "--min-qbar", f"{threshold!r}")
    assert code == 0, err
    data = json.loads(out)
    want = int(np.count_nonzero(qbar < threshold))
    assert want > 0.1 * qbar.size
    assert data["rejections"]["by_reason"]["qbar"] == want
    band = data["bands"][0]
    assert band["rejections"]["samples"] == qbar.size
    assert band["n_samples"] == qbar.size - band["rejections"]["rejected"]
    code, out, _ = run_cli(capsys, "analyze", "polar", "-m", "type=roller_coaster")
    assert code == 0 and f"samples: {qbar.size}, rejected" in out


def test_bad_criterion_is_refused_in_one_line(capsys) -> None:
    code, out, err = run_cli(capsys, "analyze", "polar", "-m", "1", "--min-qbar", "-5")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "min_qbar must be >= 0" in err and "--min-qbar" in err
