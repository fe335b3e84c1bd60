"""A database against known truth (a simulator's): per coefficient and table node, the error
in units of the table's standard error, and whether nodes without flight data are the
prediction exactly.

Used by benchmarks/aero.py and the tests on simulated flights; the truth is a function of the
node's condition (axis name -> SI value) returning every term's true value there.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from analysis.aero.database import POLAR_TERMS, AeroTables

Truth = Callable[..., Mapping[str, float]]


def node_conditions(tables: AeroTables, name: str) -> list[dict[str, float]]:
    """The condition (axis -> SI value) of each node of a coefficient's table, C order."""
    c = tables.coefficients[name]
    return [
        {a: float(c.grid.breakpoints[d][i[d]]) for d, a in enumerate(c.grid.axes)}
        for i in np.ndindex(*c.grid.shape)
    ]


def truth_check(
    tables: AeroTables,
    truth: Truth,
    *,
    limit: float = 2.0,
    terms: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Compare every node of ``terms`` (default: the derivatives, not CD0 and k) with
    ``truth(**condition)``.

    Returns ``coefficients`` (name -> nodes with flight data: ``n``, ``within`` (|z| <= limit),
    ``max_abs_z``, per node ``condition``, ``value``, ``std_error``, ``truth``, ``z``; nodes
    without: ``n_prior``, ``prior_equal``) and the totals ``n_flight_nodes``, ``n_within``,
    ``fraction_within``, ``n_prior_nodes``, ``n_prior_equal``, ``rms_z`` (about 1 for honest
    SEs without bias), ``all_met``.
    """
    names = list(terms) if terms is not None else [
        n for n in tables.coefficients if n not in POLAR_TERMS
    ]  # fmt: skip
    out: dict[str, Any] = {}
    n_flight = n_within = n_prior = n_equal = 0
    zs: list[float] = []
    for name in names:
        c = tables.coefficients[name]
        conds = node_conditions(tables, name)
        value, se = c.value.ravel(), c.std_error.ravel()
        reached = c.n_points.ravel() > 0
        nodes = []
        for j in np.flatnonzero(reached):
            t = float(truth(**conds[j])[name])
            z = (float(value[j]) - t) / float(se[j]) if se[j] > 0 else float("inf")
            nodes.append({"condition": conds[j], "value": float(value[j]),
                          "std_error": float(se[j]), "truth": t, "z": z})  # fmt: skip
        empty = ~reached
        equal = int(np.sum(value[empty] == c.prior)) if c.prior_source != "none" else 0
        within = sum(abs(n["z"]) <= limit for n in nodes)
        zs += [n["z"] for n in nodes]
        out[name] = {
            "n": len(nodes), "within": within,
            "max_abs_z": max((abs(n["z"]) for n in nodes), default=0.0), "nodes": nodes,
            "n_prior": int(empty.sum()), "prior_equal": equal,
        }  # fmt: skip
        n_flight += len(nodes)
        n_within += within
        n_prior += int(empty.sum())
        n_equal += equal
    return {
        "coefficients": out, "limit": limit, "n_flight_nodes": n_flight, "n_within": n_within,
        "fraction_within": n_within / n_flight if n_flight else float("nan"),
        "n_prior_nodes": n_prior, "n_prior_equal": n_equal,
        "rms_z": float(np.sqrt(np.mean(np.square(zs)))) if zs else float("nan"),
        "all_met": n_flight > 0 and n_within == n_flight and n_equal == n_prior,
    }  # fmt: skip


def estimate_check(points: Sequence[Mapping[str, Any]], truth: Truth,
                   axes: Sequence[str]) -> dict[str, dict[str, Any]]:  # fmt: skip
    """Per parameter, the accepted estimates against truth at their condition: count, how many
    within 2 of their own SE, the largest |z| and the mean relative error."""
    out: dict[str, dict[str, Any]] = {}
    for p in points:
        t = float(truth(**{a: float(p[a]) for a in axes if a in p})[p["parameter"]])
        z = (float(p["estimate"]) - t) / float(p["std_error"])
        rel = (float(p["estimate"]) - t) / abs(t) if t else float("nan")
        d = out.setdefault(p["parameter"], {"n": 0, "within": 0, "max_abs_z": 0.0, "rel": []})
        d["n"] += 1
        d["within"] += int(abs(z) <= 2.0)
        d["max_abs_z"] = max(d["max_abs_z"], abs(z))
        d["rel"].append(rel)
    for d in out.values():
        d["mean_rel_error"] = float(np.mean(d.pop("rel")))
    return out
