"""ftdb.sim: the 6-DOF demo flight simulation (truth for every test of ftdb).

Public API (stable; see docs/simulation.md):

- ``get_aircraft(name) -> AircraftModel``, ``AIRCRAFT`` ('ftdb-light', 'ftdb-jet')
- ``trim(aircraft, *, altitude, vtas, config="clean", gamma=0.0, turn_rate=0.0, mass=None)
  -> TrimPoint``
- ``simulate(aircraft, trim_point, *, duration, inputs=None, dt=0.005, rate=50.0,
  turbulence=None, sensors=None, seed=0, wind=(0, 0, 0), fuel_burn=False) -> SimResult``
- ``fly_sortie(aircraft, plan, *, seed=0, turbulence=False, sensors=None, dt=0.02, rate=50.0)
  -> SortieResult`` with ``SortiePlan(name, legs=(Leg(altitude, vtas, config, maneuvers),))``
- ``inputs``: step, pulse, doublet, multistep, sweep, multisine, bank_to_bank, ramp
- ``SensorModel``, ``ChannelError``, ``RateGroup``, ``demo_sensors(name)``
- ``linearize(aircraft, trim_point)`` and ``modes(...)``; ``ftdb.sim.demo.generate`` (or, one
  sortie at a time, ``write_aircraft``, ``flight_jobs`` and ``write_flight``).

Everything is SI (m, s, kg, N, Pa, K, rad). Importing this package loads numpy and scipy only.
"""

from ftdb.sim import inputs
from ftdb.sim.aircraft import Actuator, AeroModel, AircraftModel, Configuration, ThrustModel
from ftdb.sim.fleet import AIRCRAFT, get_aircraft
from ftdb.sim.linear import Modes, linearize, modes
from ftdb.sim.sensors import ChannelError, RateGroup, SensorModel, demo_sensors
from ftdb.sim.simulate import SimResult, simulate
from ftdb.sim.sortie import Leg, ManeuverSpec, ManeuverTruth, SortiePlan, SortieResult, fly_sortie
from ftdb.sim.trim import TrimError, TrimPoint, trim
from ftdb.sim.turbulence import Turbulence

__all__ = [
    "AIRCRAFT",
    "Actuator",
    "AeroModel",
    "AircraftModel",
    "ChannelError",
    "Configuration",
    "Leg",
    "ManeuverSpec",
    "ManeuverTruth",
    "Modes",
    "RateGroup",
    "SensorModel",
    "SimResult",
    "SortiePlan",
    "SortieResult",
    "ThrustModel",
    "TrimError",
    "TrimPoint",
    "Turbulence",
    "demo_sensors",
    "fly_sortie",
    "get_aircraft",
    "inputs",
    "linearize",
    "modes",
    "simulate",
    "trim",
]
