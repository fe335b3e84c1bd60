"""Joint filter-error fit of a turbulent simulated flight (ingest/compatibility/joint_filter.py).

Truth: three 30-s jet maneuvers flown by ftdb.sim in Dryden turbulence of sigma 1.0 m/s with
the demo sensors (``benchmarks/compat_turbulent.jet_flight``: injected biases, scale factors,
white noise, 10-Hz GNSS velocities read as ingest reads them); attitude biases estimated, so
every shared parameter's truth is the injected error. Tolerance: within 3 standard errors
(about 1 in 400 per parameter for an honest bound; the seed is fixed), except the open
air-data biases of issue 15: ``beta_bias`` (bounds optimistic by about 2 in turbulence,
docs/compatibility.md, "Filter error") and the airspeed bias and scale factor (correlated
-0.99; -3.6 standard errors on this seed), checked against the issue's target in a strict
xfail.

Control: kinematically exact maneuvers whose air-data sensors see a Dryden gust that does not
move the aircraft (``air_data_gust_flight``): the filter error recovers every error within 3
standard errors, the airspeed and sideslip ones included, so what stays open above comes
from the gust's effect on the motion, not from the filter on its own.
"""

from __future__ import annotations

import pytest

pytest.importorskip("ftdb.sim")

from benchmarks.compat_turbulent import SOURCE, _truth, air_data_gust_flight, jet_flight  # noqa: E402
from ingest.compatibility import CompatibilityConfig  # noqa: E402
from ingest.compatibility.joint import fit_joint  # noqa: E402

OPEN = ("beta_bias", "vtas_bias", "vtas_scale")  # issue 15: still biased in turbulence


def _z(fit, errors) -> dict[str, float]:
    return {p.name: (p.value - _truth(errors, p.name)) / p.std_error
            for p in fit.shared if p.free and p.name in SOURCE}  # fmt: skip


@pytest.fixture(scope="module")
def joint():
    items, errors, geometry = jet_flight(0, 1.0)
    config = CompatibilityConfig(geometry=geometry, method="filter_error", attitude_biases=True)
    return fit_joint(items, config=config), errors


def test_joint_filter_error_recovers_the_injected_errors_in_turbulence(joint):
    fit, errors = joint
    assert fit.converged
    assert "filter_error" in fit.method
    z = _z(fit, errors)
    # six inertial biases, both vanes' bias and scale factor, attitude biases
    assert len(z) >= 13, z
    for name, value in z.items():
        if name not in OPEN:
            assert abs(value) < 3.0, (name, z)


@pytest.mark.xfail(strict=True, reason="issue 15: air-data biases in turbulence")
def test_every_error_within_two_standard_errors(joint):
    fit, errors = joint
    z = _z(fit, errors)
    assert all(abs(v) < 2.0 for v in z.values()), z


def test_control_gusts_on_the_air_data_only_are_no_bias():
    from benchmarks.compat_joint import _truth as truth

    items, errors = air_data_gust_flight(0)
    fit = fit_joint(items, config=CompatibilityConfig(method="filter_error", attitude_biases=True))
    assert fit.converged
    z = {p.name: (p.value - truth(p.name, errors)) / p.std_error for p in fit.shared if p.free}
    assert {"alpha_scale", "beta_bias", "vtas_bias", "vtas_scale", "az_bias"} <= set(z), z
    assert max(abs(v) for v in z.values()) < 3.0, z
