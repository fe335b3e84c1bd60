"""Test helper: fill a catalog with aircraft, flights, records and random maneuvers."""

from __future__ import annotations

import numpy as np

from ftdb.catalog import Catalog
from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import Record

AIRCRAFT = {
    "name": "ac-a",
    "geometry": {"s": 16.2, "b": 10.9, "cbar": 1.49},
    "configurations": [
        {"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": 1000.0},
        {"name": "landing", "flaps_deg": 30.0, "gear": "down", "mass": 1000.0},
    ],
}
TYPES = ("short_period", "dutch_roll", "aileron_roll", "roller_coaster", "phugoid")


def fill(catalog: Catalog, *, n_maneuvers: int = 300, seed: int = 0) -> None:
    """Two aircraft, three flights each, one record per flight, random maneuvers."""
    rng = np.random.default_rng(seed)
    for name in ("ac-a", "ac-b"):
        catalog.add_aircraft({**AIRCRAFT, "name": name})
    with catalog.session() as s:
        records = []
        for name in ("ac-a", "ac-b"):
            ac = catalog.aircraft(s, name)
            for k in range(3):
                fl = catalog.get_or_create_flight(s, ac, f"S{k + 1}")
                rec = Record(
                    flight_id=fl.id,
                    source_name=f"{name}-{k}.csv",
                    format="csv",
                    size_bytes=1,
                    sha256=f"{name}{k}".ljust(64, "0"),
                    duration=3600.0,
                )
                s.add(rec)
                s.flush()
                records.append((rec, [c.id for c in ac.configurations]))
        per = n_maneuvers // len(records)
        for rec, cfg_ids in records:
            specs = []
            for _ in range(per):
                t0 = float(rng.uniform(0, 3500))
                specs.append(
                    ManeuverSpec(
                        t_start=t0,
                        t_end=t0 + float(rng.uniform(5, 60)),
                        type=str(rng.choice(TYPES)),
                        quality=float(rng.uniform(0, 1)),
                        configuration_id=int(rng.choice(cfg_ids)),
                        condition={
                            "altitude": float(rng.uniform(500, 9000)),
                            "mach": float(rng.uniform(0.1, 0.8)),
                            "vcas": float(rng.uniform(40, 200)),
                        },
                    )
                )
            add_maneuvers(s, rec, specs)


def add_record_with_data(
    catalog: Catalog,
    aircraft: str,
    sortie: str,
    t: np.ndarray,
    channels: dict[str, np.ndarray],
    units: dict[str, str] | None = None,
) -> int:
    """A record with one rate group of time histories in the store; returns the record id."""
    from ftdb.models import Channel, RecordFile
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns

    units = units or {}
    table = make_table(
        seconds_to_ns(t), channels, {n: ChannelMeta(unit=units.get(n, "")) for n in channels}
    )
    stored = catalog.store.write(table)
    with catalog.session() as s:
        ac = catalog.aircraft(s, aircraft)
        fl = catalog.get_or_create_flight(s, ac, sortie)
        rec = Record(
            flight_id=fl.id,
            source_name=f"{sortie}.csv",
            format="csv",
            size_bytes=1,
            sha256=stored.sha256,
            duration=float(t[-1] - t[0]),
        )
        f = RecordFile(
            group="fast",
            sample_rate=1 / float(t[1] - t[0]),
            n_samples=len(t),
            t_first_ns=stored.t_first_ns,
            t_last_ns=stored.t_last_ns,
            path=stored.path,
            sha256=stored.sha256,
            size_bytes=stored.size_bytes,
        )
        rec.files.append(f)
        s.add(rec)
        s.flush()
        for n, v in channels.items():
            s.add(
                Channel(
                    record_id=rec.id, file_id=f.id, name=n, unit=units.get(n, ""), n_samples=len(v)
                )
            )
        return rec.id


def add_maneuver_record(
    catalog: Catalog,
    aircraft: str,
    sortie: str,
    t: np.ndarray,
    channels: dict[str, np.ndarray],
    units: dict[str, str],
    maneuver_type: str,
) -> int:
    """A record whose whole span is one maneuver of the aircraft's first configuration;
    returns the record id."""
    rec_id = add_record_with_data(catalog, aircraft, sortie, t, channels, units)
    with catalog.session() as s:
        rec = s.get(Record, rec_id)
        ac = catalog.aircraft(s, aircraft)
        spec = ManeuverSpec(
            t_start=0.0,
            t_end=float(t[-1]),
            type=maneuver_type,
            configuration_id=ac.configurations[0].id,
        )
        add_maneuvers(s, rec, [spec])
    return rec_id


def sim_aircraft_definition(name: str, hq_class: str) -> dict:
    """Definition of a demo-simulation aircraft with its clean configuration's mass and
    inertias and its geometry (what a derivatives job needs)."""
    from ftdb import sim

    ac = sim.get_aircraft(name)
    cfg = ac.config("clean")
    c = {"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": cfg.mass, "ix": cfg.ix,
         "iy": cfg.iy, "iz": cfg.iz, "ixz": cfg.ixz}  # fmt: skip
    return {"name": name, "hq_class": hq_class, "configurations": [c],
            "geometry": {"s": ac.s, "b": ac.b, "cbar": ac.cbar}}  # fmt: skip
