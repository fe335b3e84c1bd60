"""Configuration and flight condition of a maneuver from its trim window (docs/domain.md §2-3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ingest.segmentation.condition import flight_condition
from ingest.segmentation.configuration import (
    ConfigurationInfo,
    match_configuration,
    measured_configuration,
)

CFGS = [
    ConfigurationInfo(1, "clean", 0.0, "up", mass=6000.0, cg_mac=0.25),
    ConfigurationInfo(2, "clean-aft", 0.0, "up", mass=5000.0, cg_mac=0.29),
    ConfigurationInfo(3, "approach", 20.0, "down", mass=6000.0, cg_mac=0.25),
]


def _channels(df_deg: float, gear: float, n: int = 200) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    return {"df": math.radians(df_deg) + rng.normal(0, math.radians(0.05), n),
            "gear": np.full(n, gear)}  # fmt: skip


def test_flaps_and_gear_pick_the_configuration() -> None:
    m = measured_configuration(_channels(19.2, 1.0), 0, 200)
    assert m["gear"] == "down" and m["flaps_deg"] == pytest.approx(19.2, abs=0.05)
    cfg, note = match_configuration(CFGS, m)
    assert cfg is not None and cfg.name == "approach" and note == ""


def test_preferred_names_break_ties() -> None:
    m = measured_configuration(_channels(0.0, 0.0), 0, 200)
    assert match_configuration(CFGS, m)[0].name == "clean"
    assert match_configuration(CFGS, m, preferred=["clean-aft"])[0].name == "clean-aft"


def test_no_match_leaves_the_configuration_empty_with_a_note() -> None:
    m = measured_configuration(_channels(10.0, 1.0), 0, 200)
    cfg, note = match_configuration(CFGS, m)
    assert cfg is None and "flaps_deg 10.0" in note and "gear down" in note
    cfg, note = match_configuration(CFGS, {}, preferred=["approach"])
    assert cfg is not None and cfg.name == "approach"  # no discrete channels: the record's


def test_mass_follows_the_fuel_burnt() -> None:
    n = 500
    fuel = np.linspace(1800.0, 1700.0, n)  # kg on board, falling
    ch = {"fuel_mass": fuel, "h": np.full(n, 6000.0), "az": np.full(n, -9.80665)}
    fc = flight_condition(ch, 400, 450, mass=6000.0, cg_mac=0.25)
    assert fc["mass"] == pytest.approx(6000.0 - (1800.0 - fuel[400:450].mean()))
    assert fc["load_factor"] == pytest.approx(1.0) and fc["altitude"] == 6000.0
    fc = flight_condition(ch, 400, 450, mass=6000.0, fuel=1800.0)
    assert fc["mass"] == pytest.approx(6000.0 - 1800.0 + fuel[400:450].mean())
