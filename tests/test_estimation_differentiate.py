"""The numpy Savitzky-Golay filter of analysis.estimation.differentiate against scipy's and
against exact polynomial derivatives."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import savgol_filter as scipy_savgol

from analysis.estimation.differentiate import savgol_filter, smooth, smooth_derivative


@pytest.mark.parametrize("n", [11, 12, 601])
@pytest.mark.parametrize(("window", "polyorder"), [(5, 2), (5, 3), (7, 3), (11, 4)])
@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_matches_scipy_interp_mode(n: int, window: int, polyorder: int, deriv: int):
    y = np.random.default_rng(n + window).standard_normal(n).cumsum()  # random walk
    ours = savgol_filter(y, window, polyorder, deriv=deriv, delta=0.02)
    ref = scipy_savgol(y, window, polyorder, deriv=deriv, delta=0.02, mode="interp")
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))


def test_cubic_is_reproduced_with_its_derivative():
    dt = 0.02
    t = np.arange(0.0, 3.0, dt)
    y = 0.5 - 2.0 * t + 1.5 * t**2 - 0.4 * t**3
    np.testing.assert_allclose(smooth(y, dt), y, atol=1e-10)
    dy = -2.0 + 3.0 * t - 1.2 * t**2
    np.testing.assert_allclose(smooth_derivative(y, dt), dy, atol=1e-8)


def test_the_derivatives_job_does_not_import_scipy_signal():
    """scipy.signal costs about 1.5 s CPU at import (scipy 1.17), more than a short fit."""
    code = "import sys, analysis.jobs.derivatives; print('scipy.signal' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
