"""A user model registered from outside the package (imported by the job tests and, by
name, by the batch workers): dimensional short period with trim offsets,

    alpha' = Za alpha + q + Zde de + Z0,    q' = Ma alpha + Mq q + Mde de + M0,

states and outputs alpha [rad], q [rad/s]; input de [rad]."""

from __future__ import annotations

import numpy as np

from analysis.estimation import Parameter, available_models, register_model

NAME = "test_user_short_period"


def state_fn(x, u, p, c):
    """x' for states (alpha, q)."""
    a, q = x[..., 0], x[..., 1]
    de = u["de"]
    ad = p["Za"] * a + q + p["Zde"] * de + p["Z0"]
    qd = p["Ma"] * a + p["Mq"] * q + p["Mde"] * de + p["M0"]
    return np.stack(np.broadcast_arrays(ad, qd), axis=-1)


def output_fn(x, xdot, u, p, c):
    """Outputs alpha, q (the states)."""
    return x


if NAME not in available_models():
    register_model(
        NAME, state_fn, output_fn, states=("alpha", "q"), outputs=("alpha", "q"),
        inputs=("de",),
        parameters=[Parameter("Za", "1/s", -1.0), Parameter("Zde", "1/s", 0.0),
                    Parameter("Z0", "1/s", 0.0), Parameter("Ma", "1/s^2", -5.0),
                    Parameter("Mq", "1/s", -2.0), Parameter("Mde", "1/s^2", -10.0),
                    Parameter("M0", "1/s^2", 0.0)],
    )  # fmt: skip
