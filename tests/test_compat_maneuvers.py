"""Per-maneuver compatibility verdicts on the demo's light-aircraft sortie (issue 3, item 6).

Truth: the quick demo's 6-DOF simulation (``ftdb demo --quick``, calm air, constant wind
(3, -2, 0) m/s, no heading change) and the sensor errors of its truth file. Each maneuver is
9-22 s long, so the default free set is cut to what the maneuver identifies (docs/
compatibility.md, "Identifiability rule"); the verdict judges only those parameters.

Criteria: every good maneuver passes; every identified sensor error lies within 3 standard
errors of what the data can show (the injected error plus what the fixed parameters move into
it, below), the larger ones (at least half their limit) within 10 %; a maneuver with a 3-deg
alpha-vane bias, or an alpha-vane scale factor 1.3 times the demo's, fails on that parameter.

Effective truth. Attitude biases are not estimated per maneuver: a pitch bias b_theta acts as
an ax bias -g cos(theta) b_theta and a bank bias as an ay bias g cos(theta) b_phi; with the
vertical wind fixed at 0 the inertial velocities put the pitch bias into alpha too (alpha =
theta - gamma), b_alpha - K_alpha b_theta. A bias whose scale factor is fixed at 1 takes
(K - 1) mean(true signal).

The 10-Hz GNSS velocities are read onto the 50-Hz time base by linear interpolation, as the
ingest pipeline does; ``reconstruct`` fits them at their own samples. (Counted at 50 Hz they
made the accelerometer-bias standard errors 1.4-1.5 times too small: the short period's az
bias came out 0.0564 +- 0.0018 m/s^2 for 0.05, 3.6 standard errors; now 0.0554 +- 0.0018,
2.95.)
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog
from ftdb.models import Maneuver, Record
from ftdb.settings import load_settings
from ingest.compatibility import reconstruct
from ingest.compatibility.config import default_max_bias, default_max_scale_error
from ingest.compatibility.step import COMPAT_CHANNELS, config_from_profile
from ingest.profiles import builtin_profiles, load_profile
from tests.ingest_fixtures import COMPAT_PARAM_SOURCE

G = 9.80665
# the sensor parameters (attitude biases are not free by default)
SENSOR = {k: v for k, v in COMPAT_PARAM_SOURCE.items() if k not in ("phi_bias", "theta_bias",
                                                                       "psi_bias")}  # fmt: skip


@pytest.fixture(scope="module")
def sortie(demo_catalog):
    """(config, truth errors, {maneuver type: (t, channels)}) of the light-aircraft sortie."""
    cat = Catalog(load_settings(url=demo_catalog.url, data=demo_catalog.data))
    out = {}
    with cat.session() as s:
        rec = s.scalars(select(Record).where(Record.source_name == "FTL-Q01.csv")).one()
        config = config_from_profile(load_profile(builtin_profiles()[rec.profile_name]))
        for m in s.scalars(select(Maneuver).where(Maneuver.record_id == rec.id)):
            groups = cat.read_channels(rec.id, None, m.t_start, m.t_end)
            main = next(df for df in groups.values() if "ax" in df)
            t = main.index.to_numpy()
            chans: dict[str, np.ndarray] = {}
            for df in groups.values():
                for c in COMPAT_CHANNELS:
                    if c in df and c not in chans:
                        x = df.index.to_numpy()
                        chans[c] = np.interp(t, x, df[c].to_numpy(), left=np.nan, right=np.nan)
            out[m.type] = (t, chans)
    cat.close()
    truth = json.loads((demo_catalog.demo_dir / "truth" / "FTL-Q01.truth.json").read_text())
    return config, truth["sensors"]["errors"], out


def _effective_truth(result, errors, chans) -> dict[str, float]:
    """What each free sensor parameter should show given what was left fixed (docstring)."""
    e = {k: float(errors[c][a]) for k, (c, a) in SENSOR.items()}
    b_theta, b_phi = float(errors["theta"]["bias"]), float(errors["phi"]["bias"])
    cos_t = float(np.cos(np.nanmean(chans["theta"])))
    e["ax_bias"] -= G * cos_t * b_theta
    e["ay_bias"] += G * cos_t * b_phi
    free = {p.name for p in result.parameters if p.free}
    if "wind_d" not in free and "vn" in chans:
        e["alpha_bias"] -= e["alpha_scale"] * b_theta
    for ch, src in (("alpha", "alpha_vane"), ("beta", "beta_vane"), ("vtas", "vtas")):
        if f"{ch}_scale" not in free:
            k, b = e[f"{ch}_scale"], e[f"{ch}_bias"]
            e[f"{ch}_bias"] += (k - 1.0) * (float(np.nanmean(chans[src])) - b) / k
    return e


def _is_large(name: str, value: float) -> bool:
    ch = name.rsplit("_", 1)[0]
    if name.endswith("_scale"):
        return abs(value - 1.0) >= 0.5 * default_max_scale_error()[ch]
    return abs(value) >= 0.5 * default_max_bias()[ch]


@pytest.mark.parametrize("kind", ["short_period", "dutch_roll", "roller_coaster"])
def test_good_maneuvers_pass_and_identified_errors_match_the_truth(sortie, kind) -> None:
    config, errors, maneuvers = sortie
    t, chans = maneuvers[kind]
    res = reconstruct(t, chans, config=config)
    assert res.converged
    assert res.verdict == "pass", [c.message for c in res.checks if c.verdict != "pass"]
    truth = _effective_truth(res, errors, chans)
    judged = {c.name for c in res.checks if c.kind in ("bias", "scale")}
    free = [p for p in res.parameters if p.free and p.name in SENSOR]
    # the verdict judges exactly the identified ones (and the pitot calibration, which
    # tests/test_compat_qc.py checks against its truth)
    assert {p.name for p in free} == judged - {"qc_bias", "qc_scale"}
    assert len(free) >= 8  # six inertial biases and at least two air-data parameters
    for p in free:
        z = abs(p.value - truth[p.name]) / p.std_error
        assert z < 3.0, (p.name, p.value, truth[p.name], p.std_error)
        if _is_large(p.name, truth[p.name]):
            nominal = 1.0 if p.name.endswith("_scale") else 0.0
            assert abs(p.value - truth[p.name]) < 0.1 * abs(truth[p.name] - nominal), p.name
    # what was left out is said, with a reason, and holds its prior (nominal) value
    for name, why in res.unidentified.items():
        p = res.parameter(name)
        assert not p.free and "not identifiable from this maneuver" in why
        assert p.value == (1.0 if name.endswith("_scale") else 0.0)
        assert any(w.startswith(name) for w in res.warnings)


@pytest.mark.parametrize(
    ("kind", "change", "failing"),
    [
        ("roller_coaster", "alpha_bias", "alpha_bias"),
        ("short_period", "alpha_bias", "alpha_bias"),
        ("short_period", "alpha_scale", "alpha_scale"),
        ("dutch_roll", "beta_scale", "beta_scale"),
    ],
)
def test_a_maneuver_with_a_large_sensor_error_fails(sortie, kind, change, failing) -> None:
    config, _, maneuvers = sortie
    t, chans = maneuvers[kind]
    src = "alpha_vane" if change.startswith("alpha") else "beta_vane"
    bad = dict(chans)
    if change.endswith("_bias"):
        bad[src] = chans[src] + np.radians(3.0)  # 3 deg in this maneuver only
    else:
        bad[src] = chans[src] * 1.3
    good = reconstruct(t, chans, config=config)
    res = reconstruct(t, bad, config=config)
    assert good.verdict == "pass"
    assert res.verdict == "fail"
    failed = {c.name for c in res.checks if c.verdict == "fail"}
    assert failing in failed, [c.message for c in res.checks if c.verdict != "pass"]
    assert res.parameter(failing).free
