"""The sensor calibration's uncertainty in a derivatives run (``analysis.jobs.derivatives``).

A run on corrected data (``use_compatibility``) applies the compatibility checks' sensor
biases and scale factors; their standard errors (from the joint check of the record when it
has one, else the pooled single checks, as ``ftdb.runs.recorded_corrections`` chooses the
values) enter the output-error estimate as consider terms of the data
(``analysis.estimation.data_consider``): each correction moves the corrected channel by its
1-sigma (true = (measured - bias) / scale), a qbar derived at ingest from vtas moving with
the airspeed, one recomputed from the calibrated impact pressure moving with qc (to first
order, dqbar = dqc: exact at low Mach, 9 % larger than the compressible relation's at Mach
0.6), one term per record and correction.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from analysis.estimation.data import Maneuver
from analysis.estimation.data_consider import DataTerm
from ftdb.catalog import Catalog


def correction_sigmas(catalog: Catalog, corrections: Mapping[str, Any]) -> dict[str, float]:
    """1-sigma of each correction in ``corrections`` (``recorded_corrections``' values): the
    joint check's standard error where a joint check gives the value, else the
    inverse-variance pooled standard error of the single checks that identified it."""
    from ftdb.models import CheckResult

    source = corrections.get("compat_source") or {}
    names = [k for k in corrections if k != "compat_source"]
    out: dict[str, float] = {}
    pooled: dict[str, float] = {}
    with catalog.session() as s:
        for key, into in (("joint_checks", out), ("checks", pooled)):
            for cid in source.get(key) or ():
                row = s.get(CheckResult, int(cid))
                for p in (row.figures or {}).get("parameters", []) if row is not None else []:
                    name, se = str(p.get("name")), p.get("std_error")
                    if name not in names or not p.get("free") or se is None:
                        continue
                    if not (np.isfinite(se) and se > 0):
                        continue
                    if into is out:
                        out.setdefault(name, float(se))
                    else:
                        pooled[name] = pooled.get(name, 0.0) + float(se) ** -2
    for name, info in pooled.items():
        out.setdefault(name, float(info**-0.5))
    return out


def _moved(man: Maneuver, channel: str, kind: str, scale: float, sigma: float,
           qbar_with_vtas: bool) -> Maneuver:  # fmt: skip
    """``man`` with a correction of ``channel`` (scale factor ``scale``) moved by +sigma:
    true = (measured - bias) / scale."""
    sig = dict(man.signals)
    v = sig[channel]
    new = v - sigma / scale if kind == "bias" else v * scale / (scale + sigma)
    if channel == "vtas" and qbar_with_vtas and "qbar" in sig:
        with np.errstate(invalid="ignore", divide="ignore"):
            sig["qbar"] = sig["qbar"] * (new / sig["vtas"]) ** 2
    sig[channel] = new
    return dataclasses.replace(man, signals=sig)


def data_terms(
    per_record: Sequence[tuple[int, Sequence[str], Mapping[str, Any], Mapping[str, float], str]],
    channels: Sequence[str],
) -> list[DataTerm]:
    """Consider terms of the corrections: per record (its id, the names of its maneuver
    segments, its corrections, their sigmas, where its qbar comes from: ``"vtas"`` derived
    from the airspeed, ``"qc"`` recomputed from the calibrated qc, else ``""``) one term per
    correction of a channel in ``channels`` (the model's inputs, outputs and state channels)
    that has a sigma."""
    terms: list[DataTerm] = []
    for record_id, names, corr, sigmas, qbar_from in per_record:
        which = frozenset(names)
        qbar_with_vtas = qbar_from == "vtas"
        for name, sigma in sorted(sigmas.items()):
            channel, _, kind = name.rpartition("_")
            if channel == "qc" and qbar_from == "qc" and "qbar" in channels:
                channel = "qbar"  # the calibrated qc's uncertainty, carried by qbar
            elif kind not in ("bias", "scale") or channel not in channels:
                continue
            scale = float(corr.get(f"{name.rpartition('_')[0]}_scale", 1.0))

            def perturb(m: Maneuver, ch=channel, kd=kind, k=scale, s=sigma, q=qbar_with_vtas,
                        own=which) -> Maneuver:  # fmt: skip
                if m.name not in own or ch not in m.signals:
                    return m
                return _moved(m, ch, kd, k, s, q)

            terms.append(DataTerm(f"{name}@record {record_id}", float(sigma), perturb))
    return terms
