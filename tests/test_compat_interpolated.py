"""Slower output channels linearly interpolated onto the fast time base (as the ingest pipeline
reads a 10-Hz GNSS group into a 50-Hz window) are fitted at their own samples only.

Truth: the synthetic maneuver (``ingest.compatibility.synthetic``, 60 s at 50 Hz, white noise)
with its inertial velocities kept at every 5th sample (10 Hz), once NaN in between (the form
``reconstruct`` documents) and once linearly interpolated. Criteria: both give the same
estimates and standard errors (1e-9 relative); the detector finds step 5 and the sample grid,
and leaves noisy fast channels, a piecewise-linear noise-free signal with a few corners,
a constant and off-grid interpolation alone.
"""

from __future__ import annotations

import numpy as np

from ingest.compatibility import CompatibilityConfig, SensorGeometry, reconstruct
from ingest.compatibility.interpolated import interpolation_step
from ingest.compatibility.synthetic import kinematic_flight

GEO = SensorGeometry(alpha_vane=(4.0, 0.5, -0.3), beta_vane=(4.0, 0.0, -0.5))


def test_detects_linear_interpolation_on_the_sample_grid() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(501) / 50.0
    slow = np.arange(3, 501, 5)  # 10-Hz samples at fast indices 3, 8, 13, ...
    x = np.sin(t) + 0.05 * rng.standard_normal(501)
    interp = np.interp(t, t[slow], x[slow], left=np.nan, right=np.nan)
    assert interpolation_step(t, interp) == (5, 0)  # offset within the finite samples
    assert interpolation_step(t, np.interp(t, t[slow], x[slow])) == (5, 3)
    assert interpolation_step(t, x) is None  # noisy 50-Hz channel
    corners = np.interp(t, [0.0, 2.0, 4.0, 6.0, 10.0], [0.0, 1.0, -1.0, 0.0, 0.0])
    assert interpolation_step(t, corners) is None  # noise-free doublet-like signal
    assert interpolation_step(t, np.full(501, 3.0)) is None
    off_grid = np.interp(t, t[slow] + 0.007, x[slow])
    assert interpolation_step(t, off_grid) is None


def test_interpolated_velocities_fit_like_their_own_samples() -> None:
    flight = kinematic_flight(geometry=GEO, wind=(5.0, -3.0, 0.0), seed=4)
    t = flight.t
    own = {k: v.copy() for k, v in flight.measured.items()}
    interp = dict(own)
    slow = np.arange(0, len(t), 5)
    for k in ("vn", "ve", "vd"):
        gaps = np.full(len(t), np.nan)
        gaps[slow] = own[k][slow]
        own[k] = gaps
        interp[k] = np.interp(t, t[slow], gaps[slow], right=np.nan)
    config = CompatibilityConfig(geometry=GEO)
    a = reconstruct(t, own, config=config)
    b = reconstruct(t, interp, config=config)
    assert any(w.startswith("vn ve vd linearly interpolated") for w in b.warnings)
    for pa in a.parameters:
        pb = b.parameter(pa.name)
        assert abs(pb.value - pa.value) <= 1e-9 * (abs(pa.value) + pa.std_error), pa.name
        if pa.free:
            assert abs(pb.std_error / pa.std_error - 1.0) < 1e-9, pa.name
    for fa, fb in zip(a.fits, b.fits, strict=True):
        assert fb.n_samples == fa.n_samples and abs(fb.rms - fa.rms) < 1e-9 * fa.rms
