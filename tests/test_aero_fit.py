"""Aero database numerics: grid weights, the bound-weighted table fit with outliers, and the
inverse-variance fusion with the prediction (analysis.aero.fit, .fusion, .database)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.aero.database import AeroTables, build_tables
from analysis.aero.export_tables import load_npz, write_csv, write_npz
from analysis.aero.fit import Grid, default_breakpoints, fit_table
from analysis.aero.fusion import fuse, prior_std_error
from ftdb.sim.aircraft import AERO_TERMS

GRID = Grid(("alpha", "mach"), ((0.0, 0.05, 0.10), (0.2, 0.4, 0.6)))


def test_weights_interpolate_a_bilinear_function_exactly() -> None:
    a, m = np.meshgrid(GRID.breakpoints[0], GRID.breakpoints[1], indexing="ij")
    table = 1.0 + 3.0 * a - 2.0 * m + 5.0 * a * m
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(0, 0.1, 50), rng.uniform(0.2, 0.6, 50)])
    w = GRID.weights(x)
    assert np.allclose(w.sum(axis=1), 1.0) and (w >= 0).all()
    want = 1.0 + 3.0 * x[:, 0] - 2.0 * x[:, 1] + 5.0 * x[:, 0] * x[:, 1]
    assert np.allclose(GRID.interpolate(table, x), want)
    # outside the grid: clamped to the edge
    assert GRID.interpolate(table, np.array([[0.5, 0.9]]))[0] == pytest.approx(table[-1, -1])


def test_default_breakpoints_cover_the_data_with_an_empty_node_each_side() -> None:
    bp = default_breakpoints(np.array([0.17, 0.21]), 0.05)
    assert bp[0] < 0.15 and bp[-1] > 0.25 and np.allclose(np.diff(bp), 0.05)


def test_fit_recovers_the_truth_within_its_bounds_and_flags_an_outlier() -> None:
    rng = np.random.default_rng(7)
    n = 40
    x = np.column_stack([rng.uniform(0.0, 0.1, n), rng.uniform(0.2, 0.6, n)])
    truth = -0.6 + 0.5 * x[:, 1]  # Cma softening with Mach
    se = rng.uniform(0.01, 0.03, n)
    y = truth + se * rng.standard_normal(n)
    y[5] += 0.5  # a bad estimate
    fit = fit_table(GRID, x, y, se)
    assert fit.outlier[5] and fit.outlier.sum() == 1
    node_truth = -0.6 + 0.5 * np.asarray(GRID.breakpoints[1])[None, :] * np.ones((3, 1))
    z = (fit.value - node_truth) / fit.std_error
    assert np.all(np.abs(z) < 3.0), z
    assert np.all(fit.std_error >= fit.std_error_internal)


def test_scatter_beyond_the_bounds_widens_the_node_error() -> None:
    x = np.array([[0.05, 0.4]] * 4)
    y = np.array([1.0, 1.2, 0.8, 1.1])
    se = np.full(4, 0.01)  # bounds far smaller than the scatter
    fit = fit_table(GRID, x, y, se, outlier_limit=1e9)
    j = (1, 1)
    # four repeats: the Birge ratio scales the bounds to the scatter before the fit
    assert fit.repeats.dof == 3 and fit.repeats.ratio == pytest.approx(np.std(y, ddof=1) / 0.01)
    assert fit.std_error_internal[j] == pytest.approx(np.std(y, ddof=1) / 2.0)
    assert fit.std_error[j] == pytest.approx(np.std(y, ddof=1) / 2.0)
    assert np.isnan(fit.value[0, 0]) and fit.n_points[0, 0] == 0


def _repeat_trial(rng: np.random.Generator, scatter: float, bound: float):
    """Four repeats at each of three conditions of a constant truth 1.0: estimates scattered
    by ``scatter``, each reporting ``bound``."""
    x = np.repeat([[0.02, 0.3], [0.05, 0.4], [0.08, 0.5]], 4, axis=0)
    y = 1.0 + scatter * rng.standard_normal(len(x))
    return fit_table(GRID, x, y, np.full(len(x), bound), outlier_limit=1e9)


def test_repeats_scattering_beyond_their_bounds_scale_the_table_se_honestly() -> None:
    """Bounds 3x too small: the Birge ratio finds about 3 (9 dof) and the scaled table covers
    the truth like a 2-sigma bound should (>= 90 % of the reached nodes, 150 trials); with
    honest bounds the ratio stays near 1 and the test for scatter fires about 5 % of the time."""
    rng = np.random.default_rng(3)
    ratios, covered, nodes, fired = [], 0, 0, 0
    for _ in range(150):
        fit = _repeat_trial(rng, 0.03, 0.01)
        ratios.append(fit.repeats.ratio)
        reached = fit.n_points > 0
        covered += int(np.sum(np.abs(fit.value[reached] - 1.0) <= 2 * fit.std_error[reached]))
        nodes += int(reached.sum())
    assert np.median(ratios) == pytest.approx(3.0 * math.sqrt(0.9), rel=0.15)  # E sqrt(chi2/9)
    assert covered / nodes >= 0.90, covered / nodes
    for _ in range(150):
        fit = _repeat_trial(rng, 0.01, 0.01)
        fired += int(fit.repeats.p_value < 0.05)
        assert fit.repeats.scale == max(1.0, fit.repeats.ratio)
    assert fired <= 20  # 5 % expected: 7.5 of 150
    single = fit_table(GRID, np.array([[0.02, 0.3], [0.08, 0.5]]), np.array([1.0, 2.0]),
                       np.array([0.01, 0.01]))  # fmt: skip
    assert single.repeats.dof == 0 and math.isnan(single.repeats.ratio)
    assert single.repeats.scale == 1.0


def test_the_database_says_when_it_scaled_the_bounds() -> None:
    rows = pd.DataFrame({
        "parameter": ["Cma"] * 4, "estimate": [-0.60, -0.70, -0.61, -0.69],
        "std_error": [0.01] * 4, "alpha": [0.05] * 4, "mach": [0.4] * 4,
        "run_id": [1, 2, 3, 4], "estimate_id": [1, 2, 3, 4],
    })  # fmt: skip
    t = build_tables(rows, _predicted(), GRID, Grid(("mach",), (GRID.breakpoints[1],)))
    rep = t.settings["diagnostics"]["Cma"]["repeats"]
    assert rep["dof"] == 3 and rep["scale"] == pytest.approx(rep["ratio"]) and rep["ratio"] > 4
    assert any(w.startswith("Cma: repeated estimates scatter") for w in t.warnings)


def test_fusion_is_inverse_variance_and_keeps_the_prior_without_data() -> None:
    flight = np.array([1.0, np.nan])
    out = fuse(flight, np.array([0.1, np.nan]), np.array([2.0, 2.0]), np.array([0.2, 0.2]))
    wf, wp = 1 / 0.1**2, 1 / 0.2**2
    assert out.value[0] == pytest.approx((wf * 1.0 + wp * 2.0) / (wf + wp))
    assert out.std_error[0] == pytest.approx(1 / math.sqrt(wf + wp))
    assert out.value[1] == 2.0 and out.std_error[1] == 0.2 and out.flight_weight[1] == 0.0
    assert prior_std_error("Cma", -0.6) == (pytest.approx(0.12), "default fraction")
    assert prior_std_error("Cl0", 0.0) == (0.005, "default fraction")
    assert prior_std_error("Cma", -0.6, {"Cma": 0.05}) == (0.05, "aircraft file")


def _predicted() -> dict[str, float]:
    return {n: -0.5 if n.startswith("Cm") else 0.3 for n in AERO_TERMS}


def test_tables_store_export_and_load_back(tmp_path) -> None:
    rows = pd.DataFrame({
        "parameter": ["Cma"] * 3 + ["CD0"], "estimate": [-0.62, -0.60, -0.61, 0.025],
        "std_error": [0.01, 0.01, 0.01, 0.001], "alpha": [0.03, 0.05, 0.04, np.nan],
        "mach": [0.3, 0.4, 0.35, 0.4], "run_id": [1, 2, 3, 4], "estimate_id": [1, 2, 3, 4],
    })  # fmt: skip
    polar = Grid(("mach",), (GRID.breakpoints[1],))
    t = build_tables(rows, _predicted(), GRID, polar)
    assert set(t.coefficients) == set(AERO_TERMS)
    assert np.all(t.coefficients["CLa"].value == 0.3)  # no flight data: the prediction
    cma = t.coefficients["Cma"]
    assert cma.at(alpha=0.04, mach=0.35) == pytest.approx(-0.61, abs=0.01)
    assert cma.value[2, 0] == -0.5  # a node no estimate reaches
    back = AeroTables.from_stored(t.tables_dict(), t.points, t.settings)
    assert back.at(alpha=0.04, mach=0.35) == pytest.approx(t.at(alpha=0.04, mach=0.35))
    funcs = load_npz(write_npz(t, tmp_path / "aero.npz"))
    assert funcs["Cma"](alpha=0.04, mach=0.35) == pytest.approx(cma.at(alpha=0.04, mach=0.35))
    assert funcs["CD0"](mach=0.4) == pytest.approx(t.coefficients["CD0"].at(mach=0.4))
    frame = pd.read_csv(write_csv(t, tmp_path / "aero.csv"))
    n_nodes = sum(int(np.prod(c.grid.shape)) for c in t.coefficients.values())
    assert len(frame) == n_nodes
    sel = frame[(frame.coefficient == "Cma") & np.isclose(frame.alpha, 0.05)
                & np.isclose(frame.mach, 0.4)]  # fmt: skip
    assert float(sel["value"].iloc[0]) == pytest.approx(cma.value[1, 1])


def test_truth_check_counts_nodes_within_2_se_and_prior_nodes() -> None:
    from analysis.aero.accuracy import truth_check

    rows = pd.DataFrame({
        "parameter": ["Cma"] * 2, "estimate": [-0.60, -0.61], "std_error": [0.01, 0.01],
        "alpha": [0.05, 0.05], "mach": [0.4, 0.4], "run_id": [1, 2], "estimate_id": [1, 2],
    })  # fmt: skip
    t = build_tables(rows, _predicted(), GRID, Grid(("mach",), (GRID.breakpoints[1],)))
    cma = t.coefficients["Cma"]
    j = (1, 1)  # the one node the estimates reach
    for truth, within in ((cma.value[j], 1), (cma.value[j] + 3 * cma.std_error[j], 0)):
        check = truth_check(t, lambda truth=truth, **_: {n: truth for n in AERO_TERMS})
        c = check["coefficients"]["Cma"]
        assert c["n"] == 1 and c["within"] == within
        assert c["nodes"][0]["condition"] == {"alpha": 0.05, "mach": 0.4}
        assert check["n_flight_nodes"] == 1 and check["n_within"] == within
        # every other node of every derivative is the prediction
        assert check["n_prior_equal"] == check["n_prior_nodes"] == (len(AERO_TERMS) - 2) * 9 - 1
    assert abs(check["coefficients"]["Cma"]["nodes"][0]["z"]) == pytest.approx(3.0)
