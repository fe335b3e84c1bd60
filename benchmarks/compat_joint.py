"""Monte Carlo and speed benchmark of the joint compatibility fit (ingest.compatibility.joint).

Truth: flights of eight kinematically exact 20-s maneuvers (ingest.compatibility.synthetic:
pitch, roll and yaw pulses of three amplitudes, a speed change, headings 0.4 rad apart,
constant wind (3, -2, 0) m/s), demo-grade sensor noise (vanes 0.002 rad, airspeed 0.3 m/s,
GNSS velocity 0.1 m/s, accelerometers 0.02 m/s^2, gyros 0.05 deg/s: standard errors with the
input-noise share) and two sets of injected errors: ``demo`` (the demo sensors': alpha vane
0.5 deg / 1.06, beta vane -0.3 deg / 0.97, accelerometer and gyro biases, airspeed 0.4 m/s /
1.01) and ``large`` (alpha vane 1.10, beta vane -1.2 deg / 0.90, az 0.25 m/s^2, p -0.006
and q 0.008 rad/s, airspeed 2 m/s / 1.04). Seeds 0..N-1 draw the noise.

Figures per set and shared parameter: scatter / mean reported SE over the seeds (target
0.7-1.5), |mean - truth| / SE of the mean (bias, < 3), the fraction of seeds whose estimate
lies within 2 SE of the truth (coverage, >= 0.9; 0.95 for a calibrated Gaussian bound),
and the median ratio of the joint SE to the best single maneuver's (the default single
check, identifiability rule on; like with like: ``JointResult.single_fit_std_error``; target
<= 0.5). 6-DOF part: the demo's calm sorties FTL-001 and FTJ-001 (ftdb.sim.demo.plans(),
every maneuver) flown with the ``large`` errors of tests/test_compat_large_errors.py on the
demo sensors, fitted with the default free set (attitude biases estimated by the joint fit,
vertical wind fixed at its true 0), with the profile's sharing rules (horizontal wind per
flight) and with the library default (per maneuver): the largest |estimate - truth| / SE
against the injected errors and the constant wind (target <= 2), the largest ratio of a
joint SE to the best single maneuver's (target <= 0.5; it is sqrt of the best maneuver's
information share, so the shares are listed), and the maneuvers the consistency test
names. Compatibility sortie (issue 15's "new simulated set with larger injected errors"):
per aircraft one calm sortie designed for the check (``compat_plan``: three clean legs at
nearby conditions, five each of phugoid, windup turn, roller coaster, bank-to-bank and
Dutch roll; COMPAT_ERRORS: alpha vane 1 deg / 1.10, beta vane -1.2 deg / 0.90, ax 0.1,
ay -0.08, az 0.25 m/s^2, p -0.006, q 0.008, r 0.004 rad/s, airspeed 2 m/s / 1.04), written
as the demo writes a sortie, ingested as ``ftdb ingest`` does and fitted by ``run_joint``
over the flight (largest |estimate - truth| / SE, information shares); on the same record
cut at the true maneuver times SE joint / best converged single maneuver, compared two
ways: unconditional (the joint SE with the attitude biases estimated; the single check holds
them at zero, so its SE is conditional on them) and under the single's assumptions (the
joint SE conditional on the attitude biases and on every shared parameter that maneuver's
single check held, e.g. ``beta_scale`` on a roller coaster: like for like, the target's
figure), and a Monte Carlo over the sensor noise (scatter / SE, coverage of 2 SE, bias;
``benchmarks/compat_sortie_filter.py`` compares filter error on the same sortie). Speed: a 1-hour
record's twenty 30-s maneuvers (50 Hz), CPU time of the joint fit (target <= 20 s) against
the sum of the twenty single fits (ratio <= 1.2), medians of three.

Run: ``python benchmarks/compat_joint.py [--quick]`` (--quick: 3 seeds, no demo sorties,
the speed figure once, the light aircraft's short compatibility sortie ``CMP-L01-Q`` (its
first two legs, each maneuver once per leg: ten maneuvers, 3 noise seeds; a smoke test of the
product path, its SE ratios are not the full sortie's), about 32 s CPU;
results/compat_joint_quick.json; full: 50 seeds, both compatibility sorties in two
processes, results/compat_joint.json).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import figure, run_group  # noqa: E402
from ftdb.sim.sensors import ChannelError  # noqa: E402
from ingest.compatibility import (  # noqa: E402
    CompatibilityConfig,
    CompatibilityError,
    reconstruct,
)
from ingest.compatibility.joint import JointManeuver, fit_joint  # noqa: E402
from ingest.compatibility.sharing import ManeuverKey  # noqa: E402
from ingest.compatibility.synthetic import kinematic_flight  # noqa: E402

DEG = math.pi / 180.0
NOISE = {"ax": 0.02, "ay": 0.02, "az": 0.02, "p": 0.05 * DEG, "q": 0.05 * DEG, "r": 0.05 * DEG}
SETS: dict[str, dict[str, float]] = {
    "demo": {
        "alpha_bias": 0.5 * DEG, "alpha_scale": 1.06, "beta_bias": -0.3 * DEG,
        "beta_scale": 0.97, "ax_bias": 0.03, "ay_bias": -0.02, "az_bias": 0.05,
        "p_bias": 0.1 * DEG, "q_bias": -0.08 * DEG, "r_bias": 0.05 * DEG,
        "vtas_bias": 0.4, "vtas_scale": 1.01,
    },
    "large": {
        "alpha_bias": 0.5 * DEG, "alpha_scale": 1.10, "beta_bias": -1.2 * DEG,
        "beta_scale": 0.90, "az_bias": 0.25, "p_bias": -0.006, "q_bias": 0.008,
        "vtas_bias": 2.0, "vtas_scale": 1.04,
    },
}  # fmt: skip


def _truth(name: str, errors: dict[str, float]) -> float:
    return errors.get(name, 1.0 if name.endswith("_scale") else 0.0)


def flight(seed: int, errors: dict[str, float], n: int = 8, duration: float = 20.0):
    """``n`` maneuvers of one flight with noise seed ``seed``."""
    out = []
    for i in range(n):
        f = kinematic_flight(
            duration=duration, errors=errors, noise=NOISE, seed=1000 * seed + i,
            amplitude=0.6 + 0.2 * (i % 3), wind=(3.0, -2.0, 0.0), heading=0.4 * i,
        )  # fmt: skip
        out.append(JointManeuver(f.t, f.measured, ManeuverKey(i + 1, 1, 1)))
    return out


def _partner(name: str) -> str:
    """The scale factor of a bias and the bias of a scale factor (air-data channels)."""
    channel, kind = name.rsplit("_", 1)
    return f"{channel}_{'scale' if kind == 'bias' else 'bias'}"


def _best_single(maneuvers, config) -> dict[str, tuple]:
    """Per sensor parameter the smallest single-check standard error, that maneuver's mean
    pitch attitude [rad] (for ``JointResult.single_fit_std_error``), its label and the
    parameters its check held fixed. Checks that refuse the maneuver or do not converge do
    not count (two of the jet compatibility sortie's five phugoids: verdict fail, their
    standard errors describe no estimate), nor one that held the parameter's partner (an air-data
    bias's scale factor, or the reverse): its estimate means something else (the bias then
    carries (K - 1) V)."""
    best: dict[str, tuple] = {}
    for m in maneuvers:
        try:
            res = reconstruct(m.t, m.channels, config=config)
        except CompatibilityError:  # the single check refuses this maneuver
            continue
        if not res.converged:  # its standard errors describe no estimate
            continue
        theta = float(np.nanmean(m.channels["theta"]))
        for p in res.parameters:
            ok = p.free and p.channel is not None and np.isfinite(p.std_error)
            ok = ok and _partner(p.name) not in res.unidentified
            if ok and p.std_error < best.get(p.name, (np.inf, 0.0))[0]:
                best[p.name] = (p.std_error, theta, m.key.label, tuple(res.unidentified))
    return best


def _ratios(res, best) -> dict[str, float]:
    """Joint SE / best single SE, like with like (the single checks' ax, ay and alpha biases
    hold the attitude biases the joint fit estimates apart)."""
    return {p.name: res.single_fit_std_error(p.name, best[p.name][1], p.key) / best[p.name][0]
            for p in res.shared if p.free and p.name in best}  # fmt: skip


def monte_carlo(seeds: int) -> list[dict]:
    config = CompatibilityConfig()
    figs = []
    for set_name, errors in SETS.items():
        est: dict[str, list[tuple[float, float]]] = {}
        ratios: dict[str, list[float]] = {}
        for seed in range(seeds):
            ms = flight(seed, errors)
            res = fit_joint(ms, config=config)
            rs = _ratios(res, _best_single(ms, config))
            for p in res.shared:
                est.setdefault(p.name, []).append((p.value, p.std_error))
                if p.name in rs:
                    ratios.setdefault(p.name, []).append(rs[p.name])
        for name, rows in est.items():
            v, se = np.array(rows).T
            truth = _truth(name, errors)
            mse = float(np.mean(se))
            scatter = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
            sem = mse / math.sqrt(len(v))
            cover = float(np.mean(np.abs(v - truth) < 2.0 * se))
            ratio = float(np.median(ratios.get(name, [np.nan])))
            pre = f"{set_name} {name}"
            figs += [
                figure(f"{pre} scatter / SE", scatter / mse, "1", 1.0, "0.7-1.5",
                       0.7 <= scatter / mse <= 1.5, seeds=seeds),
                figure(f"{pre} |mean - truth| / SEM", abs(float(np.mean(v)) - truth) / sem, "1",
                       None, "< 3", abs(float(np.mean(v)) - truth) < 3 * sem),
                figure(f"{pre} within 2 SE", cover, "fraction", 0.95, ">= 0.9", cover >= 0.9),
            ]  # fmt: skip
            if name in ratios:  # attitude biases: no single check estimates them
                figs.append(figure(f"{pre} SE joint / best single", ratio, "1", 1.0, "<= 0.5",
                                   ratio <= 0.5))  # fmt: skip
    return figs


SORTIES = {0: "FTL-001", 2: "FTJ-001"}  # calm-air sorties of ftdb.sim.demo.plans()


def _sortie_truth(errors: dict, name: str) -> float:
    """The injected error of parameter ``name`` (attitude biases estimated, wind_d fixed at
    its true 0: no effective shifts)."""
    channel, kind = name.rsplit("_", 1)
    src = {"alpha": "alpha_vane", "beta": "beta_vane"}.get(channel, channel)
    return float(errors.get(src, {}).get(kind, 1.0 if kind == "scale" else 0.0))


def _assess(res, best, truth) -> tuple[dict, dict, dict]:
    """|estimate - truth| / SE, SE joint / best single (like with like) and the largest
    information share, per free shared parameter of a joint result."""
    zs = {p.name: abs(p.value - truth[p.name]) / p.std_error for p in res.shared if p.free}
    shares = {p.name: max(p.information.values()) for p in res.shared
              if p.free and p.information}  # fmt: skip
    return zs, _ratios(res, best), shares


def _given_attitude(res, best, names=("alpha_scale", "beta_scale"), held: bool = False):
    """SE joint / best single of ``names`` with the attitude biases held at their estimates
    (the single checks hold them at zero): the conditional joint standard error; ``held``:
    also every other shared parameter the best single check held (its ``unidentified``,
    e.g. ``beta_scale`` on a roller coaster), the joint SE under the single's assumptions."""
    labels = [n.split("@")[0] for n in res.covariance_names]
    c, out = res.covariance, {}
    for name in names:
        if name not in labels or name not in best:
            continue
        fix = {"phi_bias", "theta_bias", "psi_bias"} | (set(best[name][3]) if held else set())
        att = [i for i, n in enumerate(labels) if n in fix and n != name]
        if att:
            a = labels.index(name)
            cab = c[a, att]
            var = c[a, a] - cab @ np.linalg.solve(c[np.ix_(att, att)], cab)
            out[name] = math.sqrt(max(float(var), 0.0)) / best[name][0]
    return out


def _round(d: dict, n: int = 2) -> dict:
    return {k: round(v, n) for k, v in d.items()}


def sortie_figures() -> list[dict]:
    """The calm 6-DOF demo sorties flown with large errors on the demo sensors: every
    maneuver, the profile's sharing rules (horizontal wind per flight) and the library
    default (per maneuver); |estimate - truth| / SE, SE against the best single maneuver
    (like with like), each parameter's largest information share and the maneuvers the
    consistency test names."""
    from ftdb.sim.demo import plans
    from ingest.compatibility.sharing import Sharing, parse_sharing
    from ingest.compatibility.step import config_from_profile
    from ingest.profiles import builtin_profiles, load_profile
    from tests.test_compat_large_errors import LARGE, fly_maneuvers

    figs = []
    for index, sortie in SORTIES.items():
        errors, maneuvers, name = fly_maneuvers(LARGE, quick=False, sortie=index)
        prof = load_profile(builtin_profiles()[name])
        config = config_from_profile(prof)
        wind = plans()[index][1].wind
        items = [JointManeuver(t, ch, ManeuverKey(i + 1, 1, 1, label=f"{kind} {i + 1}"))
                 for i, (kind, t, ch) in enumerate(maneuvers)]  # fmt: skip
        best = _best_single(items, config)
        rules = {"profile rules": parse_sharing(dict(prof.compatibility).get("sharing")),
                 "wind per maneuver": Sharing()}  # fmt: skip
        for what, sharing in rules.items():
            t0 = time.process_time()
            res = fit_joint(items, config=config, sharing=sharing)
            cpu = time.process_time() - t0
            truth = {p.name: _sortie_truth(errors, p.name) for p in res.shared}
            truth.update({w: v for w, v in zip(("wind_n", "wind_e"), wind, strict=False)})
            zs, rs, shares = _assess(res, best, truth)
            worst = max(zs, key=zs.get)
            odd = sorted({f"{g.group}: {lab}" for g in res.groups
                          for lab, _, _, p in g.consistency if p < 1e-3})  # fmt: skip
            pre = f"6-DOF {sortie} large errors, {what}"
            figs += [
                figure(f"{pre}: max |estimate - truth| / SE", zs[worst], "1", None, "<= 2",
                       zs[worst] <= 2.0, parameter=worst, converged=res.converged,
                       iterations=res.iterations, cpu_s=round(cpu, 2), inconsistent=odd,
                       z=_round(zs)),
                figure(f"{pre}: max SE joint / best single", max(rs.values()), "1", 1.0,
                       "<= 0.5", max(rs.values()) <= 0.5, maneuvers=len(items),
                       median=round(statistics.median(rs.values()), 3),
                       ratio_by_parameter=_round(rs), max_share=_round(shares)),
            ]  # fmt: skip
    return figs


COMPAT_ERRORS = {  # larger than ftdb.sim.sensors.demo_errors(); noise as the demo's
    "alpha_vane": ChannelError(bias=1.0 * DEG, scale=1.10, noise=0.05 * DEG),
    "beta_vane": ChannelError(bias=-1.2 * DEG, scale=0.90, noise=0.05 * DEG),
    "ax": ChannelError(bias=0.10, noise=0.02), "ay": ChannelError(bias=-0.08, noise=0.02),
    "az": ChannelError(bias=0.25, noise=0.03),
    "p": ChannelError(bias=-0.006, noise=0.05 * DEG),
    "q": ChannelError(bias=0.008, noise=0.05 * DEG),
    "r": ChannelError(bias=0.004, noise=0.05 * DEG),
    "vtas": ChannelError(bias=2.0, scale=1.04, noise=0.15),
}  # fmt: skip
COMPAT_KINDS = ("phugoid", "windup_turn", "roller_coaster", "bank_to_bank", "dutch_roll")
# (name, aircraft, legs (altitude [m], TAS [m/s], times each maneuver is flown), wind [m/s])
COMPAT_SORTIES = {
    "ftdb-light": ("CMP-L01", ((1500.0, 60.0, 2), (2000.0, 58.0, 2), (2500.0, 62.0, 1)),
                   (3.0, -2.0, 0.0)),
    "ftdb-jet": ("CMP-J01", ((6000.0, 190.0, 2), (7000.0, 185.0, 2), (5000.0, 195.0, 1)),
                 (-6.0, 5.0, 0.0)),
}  # fmt: skip


def compat_plan(aircraft: str, quick: bool = False):
    """The compatibility sortie of ``aircraft``: three clean legs at nearby conditions (so
    that the maneuvers are comparable), five of each COMPAT_KINDS maneuver, calm air
    (``quick``: its first two legs, each maneuver once per leg, two of each)."""
    from ftdb.sim.sortie import Leg, SortiePlan

    name, legs, wind = COMPAT_SORTIES[aircraft]
    if quick:
        name, legs = f"{name}-Q", tuple((h, v, 1) for h, v, _ in legs[:2])
    each = sum(n for *_, n in legs)
    return SortiePlan(
        name, tuple(Leg(h, v, "clean", COMPAT_KINDS * n) for h, v, n in legs), wind=wind,
        crew=("A. Pilot", "B. Engineer"), max_duration=4000.0,
        notes="air-data / compatibility sortie: phugoids, windup turns, roller coasters, "
        f"bank-to-banks and Dutch rolls, {each} each",
    )  # fmt: skip


def _cut(res, measured) -> list[JointManeuver]:
    """The maneuvers of a sortie's measured record at their true times, read as ingest
    reads them (the 10-Hz GNSS velocities interpolated onto the 50-Hz base)."""
    from ingest.compatibility.step import COMPAT_CHANNELS

    tf, fast = measured["fast"]
    tg, gps = measured["gps"]
    out = []
    for i, m in enumerate(res.maneuvers):
        sel = (tf >= m.t_start - 1e-9) & (tf <= m.t_end + 1e-9)
        ch = {c: fast[c][sel] for c in COMPAT_CHANNELS if c in fast}
        for c in ("vn", "ve", "vd"):
            ch[c] = np.interp(tf[sel], tg, gps[c], left=np.nan, right=np.nan)
        key = ManeuverKey(i + 1, 1, 1, label=f"{m.maneuver_type} {i + 1}")
        out.append(JointManeuver(tf[sel], ch, key))
    return out


def _catalog_run(
    root: Path, plan, aircraft: str, res, settings: dict | None = None
) -> tuple[dict, dict, int, float]:
    """The product path: the sortie written as the demo writes it (CSV, sidecar, aircraft
    file), ingested as ``ftdb ingest`` does (segmentation finds the maneuvers) and fitted by
    ``run_joint(flight=..., settings=...)`` (``ftdb records compat --joint --flight``): per
    parameter (value, SE) and largest information share, the maneuvers fitted, the CPU time
    [s]."""
    import json

    from ftdb.catalog import Catalog
    from ftdb.settings import load_settings
    from ftdb.sim.demo import write_aircraft, write_csv
    from ingest.compatibility import run_joint
    from ingest.pipeline import ingest_paths

    write_aircraft(root)
    (root / "flights").mkdir(exist_ok=True)
    csv = root / "flights" / f"{plan.name}.csv"
    write_csv(csv, res, aircraft)
    sidecar = {
        "flight": plan.name,
        "aircraft": aircraft,
        "sortie": plan.name,
        "date": plan.date,
        "start_time": f"{plan.date}T09:00:00Z",
        "crew": list(plan.crew),
        "notes": plan.notes,
        "configuration": ["clean"],
    }
    csv.with_name(f"{plan.name}.flight.json").write_text(json.dumps(sidecar))  # fmt: skip
    cat = Catalog(load_settings(url=f"sqlite:///{(root / 'catalog.db').as_posix()}",
                                data=(root / "store").as_posix()))  # fmt: skip
    try:
        cat.init()
        cat.add_aircraft_file(root / "aircraft" / f"{aircraft}.toml", replace=True)
        (got,) = ingest_paths(cat, [csv], config={"compat": "off"})
        if got.status != "ingested":
            raise RuntimeError(f"compat sortie ingest failed: {got.error}")
        t0 = time.process_time()
        run = run_joint(cat, flight=plan.name, settings=settings)
        cpu = time.process_time() - t0
    finally:
        cat.close()
    est, shares = {}, {}
    for c in run.checks:
        for p in c["figures"]["parameters"]:
            if p["free"]:
                est[p["name"]] = (p["value"], p["std_error"])
                shares[p["name"]] = max(p["information"].values())
    return est, shares, len(run.maneuvers), cpu


def fly_compat_sortie(name: str, quick: bool = False):
    """The compatibility sortie of ``name`` flown once (seed 0, COMPAT_ERRORS on the demo
    sensors): (plan, result, the sensor model, injected errors, wind truth, the builtin
    profile's compatibility config and sharing rules)."""
    import dataclasses

    from ftdb.sim import fly_sortie, get_aircraft
    from ftdb.sim.sensors import demo_sensors
    from ingest.compatibility.sharing import parse_sharing
    from ingest.compatibility.step import config_from_profile
    from ingest.profiles import builtin_profiles, load_profile

    plan = compat_plan(name, quick)
    base = demo_sensors(name)
    sensors = dataclasses.replace(base, errors={**base.errors, **COMPAT_ERRORS})
    res = fly_sortie(get_aircraft(name), plan, seed=0, sensors=sensors)
    truth: dict[str, float] = {"wind_n": plan.wind[0], "wind_e": plan.wind[1]}
    prof = load_profile(builtin_profiles()[name])
    sharing = parse_sharing(dict(prof.compatibility).get("sharing"))
    errors = res.truth["sensors"]["errors"]
    return plan, res, sensors, errors, truth, config_from_profile(prof), sharing


def compat_sortie_figures(aircraft: tuple[str, ...], seeds: int, quick: bool = False) -> list[dict]:
    """The compatibility sortie per aircraft, flown once (calm air: the trajectory does not
    depend on the seed) with COMPAT_ERRORS on the demo sensors. Product path (seed 0):
    largest |estimate - truth| / SE and information share per parameter. The same record
    cut at the true maneuver times: SE joint / best single, like with like. Monte Carlo:
    the sensors' noise redrawn ``seeds`` times (as ``fly_sortie(seed=s)`` draws it), the
    joint fit per seed; scatter / mean SE per parameter (target 0.7-1.5)."""
    import tempfile

    from ftdb.sim.simulate import rng_streams

    figs = []
    for name in aircraft:
        plan, res, sensors, errors, truth, config, sharing = fly_compat_sortie(name, quick)
        pre = f"compat sortie {plan.name} ({name})"
        with tempfile.TemporaryDirectory(prefix="ftdb-compat-sortie-") as tmp:
            est, cat_shares, n_cat, cpu = _catalog_run(Path(tmp), plan, name, res)
        zc = {k: abs(v - truth.get(k, _sortie_truth(errors, k))) / se
              for k, (v, se) in est.items()}  # fmt: skip
        worst = max(zc, key=zc.get)
        figs.append(figure(f"{pre}, catalog: max |estimate - truth| / SE", zc[worst], "1",
                           None, "<= 2", zc[worst] <= 2.0, parameter=worst,
                           maneuvers=n_cat, cpu_s=round(cpu, 2), z=_round(zc),
                           max_share=_round(cat_shares)))  # fmt: skip
        items = _cut(res, res.measured)
        wall = time.perf_counter()
        best = _best_single(items, config)
        rows: dict[str, list[tuple[float, float]]] = {}
        for seed in range(seeds):
            measured = res.measured if seed == 0 else \
                sensors.measure(res.t, res.true, 50.0, rng_streams(seed)[1])  # fmt: skip
            fit = fit_joint(items if seed == 0 else _cut(res, measured), config=config,
                            sharing=sharing)  # fmt: skip
            if seed == 0:
                truth.update({p.name: _sortie_truth(errors, p.name) for p in fit.shared
                              if p.name not in truth})  # fmt: skip
                zs, rs, shares = _assess(fit, best, truth)
                given = _given_attitude(fit, best)
                given_held = _given_attitude(fit, best, tuple(rs), held=True)
            for p in fit.shared:
                if p.free:
                    rows.setdefault(p.name, []).append((p.value, p.std_error))
        wall = time.perf_counter() - wall
        worst = max(zs, key=zs.get)
        by = {k: [b[2], *b[3]] for k, b in best.items()}  # best maneuver, what it held fixed
        figs += [
            figure(f"{pre}: max |estimate - truth| / SE", zs[worst], "1", None, "<= 2",
                   zs[worst] <= 2.0, parameter=worst, maneuvers=len(items), z=_round(zs)),
            figure(f"{pre}: max SE joint / best single", max(rs.values()), "1", 1.0, "<= 0.5",
                   max(rs.values()) <= 0.5, median=round(statistics.median(rs.values()), 3),
                   ratio_by_parameter=_round(rs), max_share=_round(shares),
                   met_for=sorted(k for k, v in rs.items() if v <= 0.5),
                   given_attitude=_round(given), best_single=by),
            figure(f"{pre}: max SE joint / best single, the single's assumptions",
                   max(given_held.values()), "1", 1.0, "<= 0.5",
                   max(given_held.values()) <= 0.5, parameter=max(given_held, key=given_held.get),
                   ratio_by_parameter=_round(given_held),
                   met_for=sorted(k for k, v in given_held.items() if v <= 0.5)),
        ]  # fmt: skip
        if seeds > 1:
            spread, bias, cover = {}, {}, {}
            for k, r in rows.items():
                v, se = np.array(r).T
                spread[k] = float(np.std(v, ddof=1) / np.mean(se))
                bias[k] = abs(float(np.mean(v)) - truth[k]) / (float(np.mean(se)) / len(v) ** 0.5)
                cover[k] = float(np.mean(np.abs(v - truth[k]) < 2.0 * se))
            hi = max(spread, key=spread.get)
            lo = min(spread, key=spread.get)
            ok = all(0.7 <= x <= 1.5 for x in spread.values())
            figs += [
                figure(f"{pre}: Monte Carlo scatter / SE, worst", spread[hi], "1", 1.0,
                       "0.7-1.5", ok, parameter=hi, seeds=seeds, wall_s=round(wall, 1),
                       lowest={lo: round(spread[lo], 2)}, scatter_over_se=_round(spread)),
                figure(f"{pre}: Monte Carlo within 2 SE, lowest", min(cover.values()),
                       "fraction", 0.95, ">= 0.9", min(cover.values()) >= 0.9,
                       within_2se=_round(cover), bias_over_sem=_round(bias)),
            ]  # fmt: skip
    return figs


def speed_figures(repeat: int = 3) -> list[dict]:
    """A 1-h record's 20 maneuvers: joint CPU time against the sum of single fits."""
    errors = SETS["demo"]
    ms = []
    for i in range(20):
        f = kinematic_flight(duration=30.0, errors=errors, noise=NOISE, seed=500 + i,
                             amplitude=0.6 + 0.2 * (i % 3), wind=(3.0, -2.0, 0.0),
                             heading=0.3 * i)  # fmt: skip
        ms.append(JointManeuver(f.t, f.measured, ManeuverKey(i + 1, 1, 1)))
    config = CompatibilityConfig()
    joint_t, single_t = [], []
    for _ in range(repeat):
        t0 = time.process_time()
        for m in ms:
            reconstruct(m.t, m.channels, config=config)
        single_t.append(time.process_time() - t0)
        t0 = time.process_time()
        fit_joint(ms, config=config)
        joint_t.append(time.process_time() - t0)
    j, s = statistics.median(joint_t), statistics.median(single_t)
    return [
        figure("joint fit, 20 maneuvers (1-h record), CPU", j, "s", s, "<= 20 s", j <= 20.0),
        figure("joint / sum of single fits, CPU", j / s, "1", 1.0, "<= 1.2", j / s <= 1.2),
    ]


def _compat_sorties(aircraft: tuple[str, ...], seeds: int) -> list[dict]:
    """compat_sortie_figures per aircraft, in parallel processes (at most 2)."""
    if len(aircraft) == 1:
        return compat_sortie_figures(aircraft, seeds)
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as pool:
        jobs = [pool.submit(compat_sortie_figures, (name,), seeds) for name in aircraft]
        return [f for job in jobs for f in job.result()]


def figures(quick: bool) -> tuple[list[dict], dict]:
    """The figures and this process's CPU time [s] (the wall time includes the machine's
    load; the full run's compatibility sorties run in child processes, not counted)."""
    t0 = time.process_time()
    if quick:  # the demo's 6-DOF sorties alone take over a minute to fly
        figs = [*speed_figures(1), *monte_carlo(3),
                *compat_sortie_figures(("ftdb-light",), 3, quick=True)]  # fmt: skip
    else:
        figs = [*speed_figures(), *sortie_figures(), *monte_carlo(50),
                *_compat_sorties(("ftdb-light", "ftdb-jet"), 50)]  # fmt: skip
    return figs, {"cpu_time_s": round(time.process_time() - t0, 1)}


if __name__ == "__main__":
    run_group("compat_joint", figures, __doc__)
