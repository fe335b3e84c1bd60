"""Sample files written by other software ingest through the CLI with no profile and no
--format; the shared PX4 logs with the built-in ``px4`` profile carry canonical channels in SI.

Skipped when ../shared/fixtures/formats is absent (see its PROVENANCE.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.cli_run import run_cli
from tests.ingest_fixtures import AIRCRAFT
from tests.readers_samples import SHARED_FORMATS

pytestmark = pytest.mark.skipif(
    not SHARED_FORMATS.is_dir(), reason="shared sample files not present"
)

G0 = 9.80665

# every shared file that holds time series, with channels its names must include
TIME_SERIES = {
    "ulog/sample_log_small.ulg": (
        "vehicle_attitude.q[0]",
        "actuator_controls_0.timestamp_sample",
        "vehicle_angular_velocity.timestamp_sample",
        "vehicle_attitude.roll",
    ),
    "ulog/sample_appended_multiple.ulg": (
        "actuator_outputs.noutputs",
        "actuator_outputs[1].noutputs",
    ),
    "ch10/sample.c10": ("1553/ch2/RT2-R-SA1/w01",),
    "ch10/discrete.c10": ("discrete/ch54/word", "discrete/ch55/word"),
    "mdf4/test_batch.mf4": (),
    "mdf4/test_metadata.mf4": ("ASAM.M.SCALAR.UBYTE.HYPERBOLIC",),
    "dataflash/test.BIN": ("ATT.Roll", "IMU.GyrX"),
}


def _sample(rel: str):
    p = SHARED_FORMATS / rel
    if not p.is_file():
        pytest.skip(f"{rel} not present")
    return p


@pytest.fixture
def aircraft_catalog(catalog):
    catalog.add_aircraft(AIRCRAFT)
    return catalog


def _channels(catalog, record_id: int) -> dict[str, dict]:
    return {c["name"]: c for c in catalog.record_detail(record_id)["channel_list"]}


@pytest.mark.parametrize("rel", sorted(TIME_SERIES))
def test_shared_file_ingests_with_no_profile(aircraft_catalog, capsys, rel) -> None:
    path = _sample(rel)
    code, out, err = run_cli(capsys, "ingest", str(path), "--aircraft", AIRCRAFT["name"], "--json")
    assert (code, err) == (0, ""), err
    import json

    (res,) = json.loads(out)["results"]
    assert res["status"] == "ingested" and res["channels"] > 0
    names = _channels(aircraft_catalog, res["record_id"])
    for name in TIME_SERIES[rel]:
        assert name in names, name


def _frames(catalog, record_id: int, names: list[str]) -> dict[str, np.ndarray]:
    data = catalog.read_channels(record_id, names)
    return {k: v.to_numpy() for df in data.values() for k, v in df.items() if k in names}


# the log's own air data and GNSS (sample_log_small: on the ground at 63.4 deg N)
AIR_GNSS = {"ps": (1.0e5, 1.01e5), "h": (85.0, 87.0), "h_gps": (62.0, 68.0)}


@pytest.mark.parametrize(
    ("rel", "air"),
    [("ulog/sample_log_small.ulg", True), ("ulog/sample_appended_multiple.ulg", False)],
)
def test_px4_profile_gives_canonical_si_channels(aircraft_catalog, capsys, rel, air) -> None:
    from pyulog import ULog
    from scipy.spatial.transform import Rotation

    path = _sample(rel)
    code, out, err = run_cli(
        capsys,
        "ingest",
        str(path),
        "-a",
        AIRCRAFT["name"],
        "--profile",
        "px4",
        "--json",
        "-c",
        "checks=off",
        "-c",
        "segment=off",
    )
    assert (code, err) == (0, ""), err
    import json

    rid = json.loads(out)["results"][0]["record_id"]
    chans = _channels(aircraft_catalog, rid)
    expect = {
        "phi": ("rad", "vehicle_attitude.roll"),
        "theta": ("rad", "vehicle_attitude.pitch"),
        "psi": ("rad", "vehicle_attitude.yaw"),
        "p": ("rad/s", "sensor_combined.gyro_rad[0]"),
        "q": ("rad/s", "sensor_combined.gyro_rad[1]"),
        "r": ("rad/s", "sensor_combined.gyro_rad[2]"),
        "ax": ("m/s^2", "sensor_combined.accelerometer_m_s2[0]"),
        "ay": ("m/s^2", "sensor_combined.accelerometer_m_s2[1]"),
        "az": ("m/s^2", "sensor_combined.accelerometer_m_s2[2]"),
        "throttle": ("1", "actuator_controls_0.control[3]"),
    }
    for name, (unit, source) in expect.items():
        assert (chans[name]["unit"], chans[name]["source_name"]) == (unit, source), name
    v = _frames(aircraft_catalog, rid, list(expect))
    # attitude: the Euler angles of the logged quaternion, computed independently
    ulog = ULog(str(path), ["vehicle_attitude"])
    d = ulog.data_list[0].data
    quat = np.column_stack([d[f"q[{i}]"] for i in (1, 2, 3, 0)])  # scipy: scalar last
    yaw, pitch, roll = Rotation.from_quat(quat).as_euler("ZYX").T
    np.testing.assert_allclose(v["phi"], roll, atol=1e-6)
    np.testing.assert_allclose(v["theta"], pitch, atol=1e-6)
    np.testing.assert_allclose(np.angle(np.exp(1j * (v["psi"] - yaw))), 0.0, atol=1e-6)
    assert np.all(np.abs(v["phi"]) < np.pi) and np.all(np.abs(v["theta"]) <= np.pi / 2)
    # both logs start on the ground: specific force about -g along z, g in magnitude
    n = 200
    acc = np.column_stack([v["ax"][:n], v["ay"][:n], v["az"][:n]])
    assert np.median(np.linalg.norm(acc, axis=1)) == pytest.approx(G0, abs=0.3)
    assert np.median(acc[:, 2]) < -0.95 * G0 + 0.3
    assert np.max(np.abs(np.column_stack([v["p"][:n], v["q"][:n], v["r"][:n]]))) < 0.5
    assert np.all((v["throttle"] >= 0.0) & (v["throttle"] <= 1.0))
    if not air:  # an older log without airspeed, barometer or GNSS topics
        assert not {"ps", "h", "h_gps", "vtas"} & set(chans)
        return
    for name, unit in {"ps": "Pa", "h": "m", "h_gps": "m", "vtas": "m/s", "vd": "m/s"}.items():
        assert chans[name]["unit"] == unit, name
    # kept under their names, converted to SI: not outside air temperature
    assert chans["vehicle_air_data.baro_temp_celcius"]["unit"] == "K"
    assert chans["vehicle_gps_position.lat"]["unit"] == "rad"
    a = _frames(aircraft_catalog, rid, [*AIR_GNSS, "vehicle_gps_position.lat"])
    for name, (lo, hi) in AIR_GNSS.items():
        assert np.all((a[name] > lo) & (a[name] < hi)), name
    np.testing.assert_allclose(a["vehicle_gps_position.lat"], np.radians(63.417), atol=1e-4)
