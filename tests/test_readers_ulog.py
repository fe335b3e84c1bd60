"""ULog reader helpers: quaternion to Euler 3-2-1 angles against scipy's rotations."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("pyulog")

from ingest.readers.ulog import quaternion_to_euler  # noqa: E402


def test_quaternion_to_euler_matches_scipy() -> None:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    rot = Rotation.random(500, random_state=rng)
    xyzw = rot.as_quat()
    wxyz = np.column_stack([xyzw[:, 3], xyzw[:, :3]]) * rng.uniform(0.5, 2.0, (500, 1))
    roll, pitch, yaw = quaternion_to_euler(wxyz)  # unnormalised on purpose
    want_yaw, want_pitch, want_roll = rot.as_euler("ZYX").T
    np.testing.assert_allclose(roll, want_roll, atol=1e-9)
    np.testing.assert_allclose(pitch, want_pitch, atol=1e-9)
    np.testing.assert_allclose(yaw, want_yaw, atol=1e-9)


def test_unset_quaternion_gives_nan_without_warnings() -> None:
    q = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        roll, pitch, yaw = quaternion_to_euler(q)
    assert np.isnan([roll[0], pitch[0], yaw[0]]).all()
    assert (roll[1], pitch[1], yaw[1]) == (0.0, 0.0, 0.0)
