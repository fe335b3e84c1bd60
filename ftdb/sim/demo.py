"""The demo data set: aircraft definitions, whole-sortie CSV records, sidecars and truth.

Layout (docs/architecture.md, "Demo data"):

    <out>/aircraft/<name>.toml          aircraft definitions
    <out>/flights/<flight>.csv          header row of source names, row of units, 50 Hz rows;
                                        slower channels blank between their samples
    <out>/flights/<flight>.flight.json  sidecar: aircraft, sortie, date, crew, notes, configuration
    <out>/truth/<flight>.truth.json     truth (derivatives, polar, sensor errors, maneuvers)

CSV columns use instrumentation-style names and non-SI units; the table is COLUMNS (and
docs/simulation.md). Control columns follow each aircraft's own sign convention.
Deterministic for a seed: no wall-clock time is written.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ftdb.sim.definition import aircraft_toml
from ftdb.sim.fleet import AIRCRAFT, get_aircraft
from ftdb.sim.sensors import SENSOR_POSITIONS, demo_sensors
from ftdb.sim.sortie import Leg, SortiePlan, SortieResult, fly_sortie

FT = 0.3048
KT = 1852.0 / 3600.0
LB = 0.45359237
G0 = 9.80665
RAD2DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Column:
    """A CSV column: source name, unit, canonical channel, rate group, SI -> unit, decimals."""

    source: str
    unit: str
    canonical: str
    group: str
    factor: float
    offset: float = 0.0
    decimals: int = 4


COLUMNS: tuple[Column, ...] = (
    Column("AOA_VANE", "deg", "alpha_vane", "fast", RAD2DEG),
    Column("AOS_VANE", "deg", "beta_vane", "fast", RAD2DEG),
    Column("ROLL_RATE", "deg/s", "p", "fast", RAD2DEG),
    Column("PITCH_RATE", "deg/s", "q", "fast", RAD2DEG),
    Column("YAW_RATE", "deg/s", "r", "fast", RAD2DEG),
    Column("ACC_X", "g", "ax", "fast", 1.0 / G0, decimals=5),
    Column("ACC_Y", "g", "ay", "fast", 1.0 / G0, decimals=5),
    Column("ACC_Z", "g", "az", "fast", 1.0 / G0, decimals=5),
    Column("ROLL_ANGLE", "deg", "phi", "fast", RAD2DEG),
    Column("PITCH_ANGLE", "deg", "theta", "fast", RAD2DEG),
    Column("HEADING", "deg", "psi", "fast", RAD2DEG),
    Column("TAS", "kt", "vtas", "fast", 1.0 / KT, decimals=3),
    Column("CAS", "kt", "vcas", "fast", 1.0 / KT, decimals=3),
    Column("MACH", "-", "mach", "fast", 1.0, decimals=5),
    Column("ALT_PRESS", "ft", "h", "fast", 1.0 / FT, decimals=2),
    Column("P_STATIC", "hPa", "ps", "fast", 0.01, decimals=3),
    Column("P_IMPACT", "hPa", "qc", "fast", 0.01, decimals=3),
    Column("ELEV_POS", "deg", "de", "fast", RAD2DEG),
    Column("AIL_POS", "deg", "da", "fast", RAD2DEG),
    Column("RUD_POS", "deg", "dr", "fast", RAD2DEG),
    Column("FLAP_POS", "deg", "df", "fast", RAD2DEG, decimals=3),
    Column("THROTTLE", "percent", "throttle", "fast", 100.0, decimals=3),
    Column("GEAR_DOWN", "-", "gear", "fast", 1.0, decimals=3),
    Column("SPEED_BRAKE", "-", "speed_brake", "fast", 1.0, decimals=3),
    Column("GPS_VN", "m/s", "vn", "gps", 1.0, decimals=3),
    Column("GPS_VE", "m/s", "ve", "gps", 1.0, decimals=3),
    Column("GPS_VD", "m/s", "vd", "gps", 1.0, decimals=3),
    Column("GPS_ALT", "ft", "h_gps", "gps", 1.0 / FT, decimals=1),
    Column("TOTAL_TEMP", "degC", "tt", "temperature", 1.0, offset=-273.15, decimals=3),
    Column("FUEL_QTY", "lb", "fuel_mass", "fuel", 1.0 / LB, decimals=2),
)
TIME_COLUMN = Column("TIME", "s", "time", "fast", 1.0, decimals=3)

# sign of the CSV control column relative to the canonical convention, per convention string
SIGN = {
    "te_down_positive": 1.0, "te_up_positive": -1.0,
    "right_te_down_positive": 1.0, "right_te_up_positive": -1.0,
    "te_left_positive": 1.0, "te_right_positive": -1.0,
}  # fmt: skip
CONTROL_SURFACE = {"de": "elevator", "da": "aileron", "dr": "rudder"}


@dataclass(frozen=True)
class DemoFlight:
    """One written flight: name, aircraft, files (relative to the demo folder), summary,
    and the time [s] spent flying it and writing its files."""

    name: str
    aircraft: str
    sortie: str
    csv: str
    sidecar: str
    truth: str
    duration: float
    n_maneuvers: int
    turbulence: bool
    simulate_s: float = 0.0
    write_s: float = 0.0


@dataclass(frozen=True)
class DemoManifest:
    """What generate() wrote (paths relative to ``out_dir``) and how long it took [s]."""

    out_dir: Path
    aircraft: tuple[str, ...]
    flights: tuple[DemoFlight, ...]
    seed: int
    quick: bool
    elapsed: float


LIGHT_ALL = ("short_period_3211", "short_period_doublet", "phugoid", "aileron_doublet",
             "bank_to_bank", "dutch_roll", "multisine")  # fmt: skip
#: The last leg of FTL-001 and FTJ-001: a third clean condition for the aero database
#: (issue 19; short period, aileron and rudder doublets), then a windup turn, roller coaster
#: and phugoid for the joint compatibility check (heading, load factor and speed changes);
#: flown after the others so that the earlier legs stay as they were.
THIRD_CLEAN = ("short_period_3211", "aileron_doublet", "dutch_roll", "windup_turn",
               "roller_coaster", "phugoid")  # fmt: skip


def plans(quick: bool = False) -> list[tuple[str, SortiePlan, float | None]]:
    """(aircraft, plan, turbulence sigma [m/s] or None) of the demo sorties."""
    if quick:
        return [
            ("ftdb-light", SortiePlan(
                "FTL-Q01", (Leg(1500.0, 60.0, "clean", ("short_period_3211", "dutch_roll",
                                                         "roller_coaster")),),
                wind=(3.0, -2.0, 0.0), crew=("A. Pilot", "B. Engineer"),
                notes="quick demo: short period, Dutch roll, roller coaster"), None),
            ("ftdb-jet", SortiePlan(
                "FTJ-Q01", (Leg(6000.0, 190.0, "clean", ("short_period_3211",
                                                          "aileron_doublet", "dutch_roll")),),
                wind=(-5.0, 4.0, 0.0), crew=("C. Pilot", "D. Engineer"),
                notes="quick demo: short period, aileron and rudder doublets, light turbulence"),
             0.7),
        ]  # fmt: skip
    return [
        ("ftdb-light", SortiePlan(
            "FTL-001",
            (Leg(1500.0, 60.0, "clean", LIGHT_ALL),
             Leg(2000.0, 52.0, "clean", ("short_period_3211", "dutch_roll", "roller_coaster",
                                         "windup_turn")),
             Leg(1500.0, 38.0, "landing", ("short_period_3211", "aileron_doublet",
                                           "dutch_roll")),
             Leg(1500.0, 68.0, "clean", THIRD_CLEAN)),
            wind=(3.0, -2.0, 0.0), date="2026-03-02", crew=("A. Pilot", "B. Engineer"),
            notes="stability and control: clean at three conditions, landing configuration"),
         None),
        ("ftdb-light", SortiePlan(
            "FTL-002",
            (Leg(1800.0, 58.0, "clean-aft", ("short_period_3211", "aileron_doublet",
                                             "dutch_roll", "multisine", "slowdown",
                                             "level_accel_decel", "roller_coaster")),
             Leg(2300.0, 50.0, "clean-aft", ("short_period_doublet", "bank_to_bank",
                                             "windup_turn"))),
            wind=(-4.0, 1.5, 0.0), date="2026-03-04", crew=("A. Pilot", "E. Engineer"),
            notes="aft CG, light loading; performance (drag polar) maneuvers; turbulence"),
         0.8),
        ("ftdb-jet", SortiePlan(
            "FTJ-001",
            (Leg(6000.0, 190.0, "clean", LIGHT_ALL),
             Leg(7500.0, 200.0, "clean", ("short_period_3211", "dutch_roll",
                                          "roller_coaster", "windup_turn")),
             Leg(5000.0, 110.0, "approach", ("short_period_3211", "aileron_doublet",
                                             "dutch_roll")),
             Leg(4500.0, 170.0, "clean", THIRD_CLEAN)),
            wind=(-6.0, 5.0, 0.0), date="2026-03-03", crew=("C. Pilot", "D. Engineer"),
            notes="stability and control at M 0.53, 0.6 and 0.65; approach configuration"), None),
        ("ftdb-jet", SortiePlan(
            "FTJ-002",
            (Leg(7000.0, 180.0, "clean-light", ("short_period_3211", "aileron_doublet",
                                                "dutch_roll", "slowdown", "level_accel_decel",
                                                "multisine", "roller_coaster")),
             Leg(5000.0, 160.0, "clean-light", ("short_period_doublet", "bank_to_bank",
                                                "windup_turn"))),
            wind=(8.0, 2.0, 0.0), date="2026-03-05", crew=("C. Pilot", "F. Engineer"),
            notes="light loading, aft CG; drag polar maneuvers; moderate turbulence"), 1.0),
    ]  # fmt: skip


def sensor_positions(aircraft: str) -> dict[str, tuple[float, float, float]]:
    """The demo instrumentation's sensor positions [m, body axes from the CG] under the names
    of a channel profile's ``[positions]`` (alpha_vane, beta_vane, accelerometer)."""
    pos = SENSOR_POSITIONS[aircraft]
    return {
        "alpha_vane": pos["alpha_vane_position"],
        "beta_vane": pos["beta_vane_position"],
        "accelerometer": pos["accel_position"],
    }


def _csv_table(res: SortieResult, aircraft: str):
    import pyarrow as pa

    ac = get_aircraft(aircraft)
    t_fast, fast = res.measured["fast"]
    n = len(t_fast)
    step = {}
    for name, (t_g, _) in res.measured.items():
        step[name] = int(round((t_g[1] - t_g[0]) / (t_fast[1] - t_fast[0]))) if len(t_g) > 1 \
            else 1  # fmt: skip
    arrays = [pa.array(np.round(t_fast, TIME_COLUMN.decimals))]
    for col in COLUMNS:
        _, chans = res.measured[col.group]
        x = np.asarray(chans[col.canonical], float)
        if col.canonical in CONTROL_SURFACE:
            x = x * SIGN[ac.sign_convention[CONTROL_SURFACE[col.canonical]]]
        x = np.round(x * col.factor + col.offset, col.decimals)
        if col.group == "fast":
            arrays.append(pa.array(x))
        else:
            full = np.zeros(n)
            mask = np.ones(n, bool)
            idx = np.arange(len(x)) * step[col.group]
            full[idx] = x
            mask[idx] = False
            arrays.append(pa.array(full, mask=mask))
    names = [TIME_COLUMN.source] + [c.source for c in COLUMNS]
    return pa.table(arrays, names=names)


def write_csv(path: Path, res: SortieResult, aircraft: str) -> None:
    """Write a sortie's measured record as the demo CSV (two header rows)."""
    import pyarrow.csv as pcsv

    table = _csv_table(res, aircraft)
    head = ",".join(table.column_names) + "\n"
    units = ",".join([TIME_COLUMN.unit] + [c.unit for c in COLUMNS]) + "\n"
    with open(path, "wb") as f:
        f.write((head + units).encode("ascii"))
        pcsv.write_csv(table, f, write_options=pcsv.WriteOptions(include_header=False,
                                                                 quoting_style="none"))  # fmt: skip


def _dump(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=1, sort_keys=False, allow_nan=False) + "\n")


@dataclass(frozen=True)
class FlightJob:
    """One demo sortie to fly and write: where, which plan, turbulence sigma [m/s], seed."""

    out_dir: Path
    index: int
    aircraft: str
    plan: SortiePlan
    turbulence: float | None
    seed: int

    @property
    def cost(self) -> tuple[int, bool]:
        """Sort key, largest first: maneuvers flown, then the jet (its climbs take longer)."""
        return (sum(len(leg.maneuvers) for leg in self.plan.legs), self.aircraft == "ftdb-jet")


def flight_jobs(out_dir: str | Path, *, quick: bool = False, seed: int = 0) -> list[FlightJob]:
    """The demo sorties of ``plans(quick)`` as jobs for ``write_flight``, in plan order."""
    return [FlightJob(Path(out_dir), i, name, plan, turb, seed)
            for i, (name, plan, turb) in enumerate(plans(quick))]  # fmt: skip


def write_aircraft(out_dir: str | Path) -> tuple[str, ...]:
    """Write the aircraft definitions; their paths relative to ``out_dir``."""
    out = Path(out_dir)
    (out / "aircraft").mkdir(parents=True, exist_ok=True)
    files = []
    for name, ac in AIRCRAFT.items():
        (out / "aircraft" / f"{name}.toml").write_text(aircraft_toml(ac, sensor_positions(name)))
        files.append(f"aircraft/{name}.toml")
    return tuple(files)


def write_flight(job: FlightJob) -> DemoFlight:
    """Fly one sortie and write its CSV, sidecar and truth file (deterministic for a seed)."""
    out, i, name, plan, turb, seed = (job.out_dir, job.index, job.aircraft, job.plan,
                                      job.turbulence, job.seed)  # fmt: skip
    for sub in ("flights", "truth"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    ac = get_aircraft(name)
    t0 = time.perf_counter()
    res = fly_sortie(ac, plan, seed=seed * 1000 + i, turbulence=turb,
                     sensors=demo_sensors(name))  # fmt: skip
    t1 = time.perf_counter()
    flight = plan.name
    write_csv(out / "flights" / f"{flight}.csv", res, name)
    configs = list(dict.fromkeys(leg.config for leg in plan.legs))
    sidecar = {
        "flight": flight,
        "aircraft": name,
        "registration": ac.registration,
        "sortie": plan.name,
        "date": plan.date,
        "start_time": f"{plan.date}T09:00:00Z",
        "crew": list(plan.crew),
        "notes": plan.notes,
        "configuration": configs,
        "file": f"{flight}.csv",
        "rate_hz": 50.0,
        "duration_s": float(res.t[-1]),
    }
    _dump(out / "flights" / f"{flight}.flight.json", sidecar)
    truth = dict(res.truth)
    truth["flight"] = flight
    rates = {g.name: g.rate for g in demo_sensors(name).groups}
    truth["columns"] = [
        {"source": c.source, "unit": c.unit, "canonical": c.canonical, "group": c.group,
         "rate_hz": rates[c.group]}
        for c in (TIME_COLUMN, *COLUMNS)
    ]  # fmt: skip
    _dump(out / "truth" / f"{flight}.truth.json", truth)
    return DemoFlight(
        name=flight, aircraft=name, sortie=plan.name, csv=f"flights/{flight}.csv",
        sidecar=f"flights/{flight}.flight.json", truth=f"truth/{flight}.truth.json",
        duration=float(res.t[-1]), n_maneuvers=len(res.maneuvers), turbulence=turb is not None,
        simulate_s=t1 - t0, write_s=time.perf_counter() - t1,
    )  # fmt: skip


def generate(
    out_dir: str | Path, *, quick: bool = False, seed: int = 0, workers: int | None = None
) -> DemoManifest:
    """Write the demo data folder (see the module docstring); returns what was written.

    quick=True writes a smaller set (one short sortie per aircraft). The same seed gives
    byte-identical files. workers: processes flying sorties in parallel (default: 1 for
    quick, else up to 2).
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    ac_files = write_aircraft(out)
    jobs = flight_jobs(out, quick=quick, seed=seed)
    n_workers = (1 if quick else min(2, os.cpu_count() or 1)) if workers is None else workers
    if n_workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        # largest sorties first, results back in plan order
        order = sorted(range(len(jobs)), key=lambda i: jobs[i].cost, reverse=True)
        with ProcessPoolExecutor(max_workers=n_workers) as pool:
            futures = {i: pool.submit(write_flight, jobs[i]) for i in order}
            flights = [futures[i].result() for i in range(len(jobs))]
    else:
        flights = [write_flight(job) for job in jobs]
    return DemoManifest(out_dir=out, aircraft=ac_files, flights=tuple(flights),
                        seed=seed, quick=quick, elapsed=time.perf_counter() - t0)  # fmt: skip
