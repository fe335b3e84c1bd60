"""Joint flight-path reconstruction: one set of sensor errors over several maneuvers.

``fit_joint`` fits maneuvers (of one record, a flight or a campaign) together by output
error: sensor parameters shared as the sharing rules say (``sharing.Sharing``: per sensor
group, one value per campaign, flight, record or maneuver), initial states per maneuver, the
wind per maneuver (or per record or flight), each maneuver with its own noise covariance.
The solver (``joint_solver``) eliminates the per-maneuver parameters, so the cost grows
linearly with the number of maneuvers. The result holds the shared estimates with each
maneuver's share of their information, the per-maneuver fits, and a verdict per sensor group
and scope key (``GroupVerdict``). Pure: arrays in, dataclasses out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .config import CompatibilityConfig
from .errors import CompatibilityError
from .estimator import Problem
from .joint_solver import Block, BlockSolution, solve_blocks
from .kinematics import wrap_angle
from .parameters import PARAMETERS, local_names
from .reconstruct import FIX_ORDER, sensor_start, setup_maneuver, start_locals, window_segment
from .result import ChannelFit, LimitCheck, ParameterEstimate
from .sharing import SENSOR_GROUPS, WIND, ManeuverKey, Sharing, group_of, joint_config
from .verdict import judge, worst

__all__ = [
    "GROUP_CHANNELS",
    "GroupVerdict",
    "JointManeuver",
    "JointManeuverFit",
    "JointResult",
    "SharedEstimate",
    "fit_joint",
    "joint_config",
]

# Output channels whose residuals a sensor group's verdict includes.
GROUP_CHANNELS: dict[str, tuple[str, ...]] = {
    "vanes": ("alpha", "beta"),
    "airspeed": ("vtas",),
    "pitot": ("qc",),
    "attitude": ("phi", "theta", "psi"),
    "altitude": ("h",),
    "accelerometers": (),
    "gyros": (),
}


@dataclass(frozen=True)
class JointManeuver:
    """One maneuver's samples (as for ``reconstruct``), where it sits, and whether
    segmentation flagged turbulence on it (``method="auto"``: filter error for it)."""

    t: np.ndarray
    channels: Mapping[str, np.ndarray]
    key: ManeuverKey = field(default_factory=lambda: ManeuverKey(None))
    turbulent: bool = False


@dataclass(frozen=True)
class SharedEstimate:
    """A sensor parameter (or shared wind) of the joint fit, for one scope key.

    ``information``: maneuver label -> its share of the parameter's information (the
    diagonal of the reduced information; shares sum to 1); ``reason``: why a parameter of
    the default set was held at its nominal value (then ``free`` is False)."""

    name: str
    key: str
    scope: str
    value: float
    std_error: float
    unit: str
    free: bool
    group: str | None
    channel: str | None
    maneuvers: tuple[str, ...]
    information: Mapping[str, float] = field(default_factory=dict)
    reason: str | None = None

    def estimate(self) -> ParameterEstimate:
        """As a single-fit ``ParameterEstimate`` (for the verdict rules)."""
        return ParameterEstimate(
            name=self.name, value=self.value, std_error=self.std_error, unit=self.unit,
            free=self.free, channel=self.channel, reason=self.reason,
            std_error_plain=self.std_error,
        )  # fmt: skip


@dataclass(frozen=True)
class JointManeuverFit:
    """One maneuver in the joint fit: its own parameters, channel fits, time range."""

    label: str
    key: ManeuverKey
    t_start: float
    t_end: float
    parameters: tuple[ParameterEstimate, ...]
    fits: tuple[ChannelFit, ...]
    noise_std: Mapping[str, float]
    method: str = "output_error"


@dataclass(frozen=True)
class GroupVerdict:
    """Verdict of one sensor group for one scope key: its parameters, limit checks, the
    maneuvers and records the values cover, and each maneuver's consistency with the joint
    values (label, chi2, degrees of freedom, p; ``_consistency``)."""

    group: str
    scope: str
    key: str
    verdict: str
    parameters: tuple[SharedEstimate, ...]
    checks: tuple[LimitCheck, ...]
    maneuvers: tuple[str, ...]
    maneuver_ids: tuple[int, ...]
    record_ids: tuple[int, ...]
    consistency: tuple[tuple[str, float, int, float], ...] = ()


@dataclass(frozen=True)
class JointResult:
    """Outcome of ``fit_joint``."""

    shared: tuple[SharedEstimate, ...]
    maneuvers: tuple[JointManeuverFit, ...]
    groups: tuple[GroupVerdict, ...]
    sharing: Sharing
    converged: bool
    iterations: int
    warnings: tuple[str, ...]
    covariance: np.ndarray
    covariance_names: tuple[str, ...]
    method: str = "output_error"
    gravity: float = 9.80665

    @property
    def verdict(self) -> str:
        """The worst group verdict."""
        return worst(g.verdict for g in self.groups)

    def estimate(self, name: str, key: str | None = None) -> SharedEstimate:
        """The shared estimate ``name`` (of scope key ``key``; the only one if None)."""
        hits = [p for p in self.shared if p.name == name and (key is None or p.key == key)]
        if len(hits) != 1:
            raise KeyError(f"{name} [{key}]: {len(hits)} estimates")
        return hits[0]

    def combined_std_error(self, weights: Mapping[str, float], key: str | None = None) -> float:
        """Standard error of sum(w * estimate) over shared ``weights`` (name -> w; names of
        scope key ``key``, the only one if None), from the joint covariance."""
        index = {lab: i for i, lab in enumerate(self.covariance_names)}
        pos, w = [], []
        for name, wi in weights.items():
            pos.append(index[f"{name}@{self.estimate(name, key).key}"])
            w.append(float(wi))
        c = self.covariance[np.ix_(pos, pos)]
        return float(np.sqrt(max(float(np.asarray(w) @ c @ np.asarray(w)), 0.0)))

    def single_fit_std_error(self, name: str, theta: float = 0.0, key: str | None = None) -> float:
        """Standard error of what a single-maneuver check (attitude biases not estimated)
        calls ``name``: with the attitude biases free here, ``ax_bias`` there is
        ``ax_bias - g cos(theta) theta_bias``, ``ay_bias`` is ``ay_bias + g cos(theta)
        phi_bias`` and ``alpha_bias`` is ``alpha_bias - alpha_scale theta_bias`` (vertical
        wind fixed; ``theta`` [rad] the maneuver's mean pitch attitude), else ``name`` alone."""
        free = {p.name for p in self.shared if p.free and (key is None or p.key == key)}
        g = self.gravity * math.cos(theta)
        scale = self.estimate("alpha_scale", key).value if "alpha_scale" in free else 1.0
        terms = {"ax_bias": ("theta_bias", -g), "ay_bias": ("phi_bias", g),
                 "alpha_bias": ("theta_bias", -scale)}  # fmt: skip
        weights = {name: 1.0}
        if name in terms and terms[name][0] in free:
            weights[terms[name][0]] = terms[name][1]
        return self.combined_std_error(weights, key)

    def sensor_values(self, index: int) -> dict[str, float]:
        """Sensor biases and scale factors that apply to maneuver ``index`` (shared values of
        its keys, its own per-maneuver ones)."""
        m = self.maneuvers[index]
        out = {p.name: p.value for p in self.shared if m.label in p.maneuvers and p.group}
        out.update({p.name: p.value for p in m.parameters if p.channel is not None})
        return out


def _label(key: ManeuverKey, index: int) -> str:
    if key.label:
        return key.label
    return f"maneuver {key.maneuver_id}" if key.maneuver_id is not None else f"maneuver #{index}"


@dataclass
class _Layout:
    """Shared parameters (name, key) and, per maneuver, its shared and own free names."""

    shared: list[tuple[str, str]] = field(default_factory=list)
    scopes: dict[tuple[str, str], str] = field(default_factory=dict)
    per: list[tuple[list[tuple[str, str]], list[str]]] = field(default_factory=list)

    def labels(self) -> list[str]:
        return [f"{n}@{k}" for n, k in self.shared]


def _layout(
    setups: Sequence[Any], keys: Sequence[ManeuverKey], sharing: Sharing, held: set[tuple[str, str]]
) -> _Layout:
    lay = _Layout()
    for i, (p, key) in enumerate(zip(setups, keys, strict=True)):
        own: list[str] = []
        shared: list[tuple[str, str]] = []
        for name in (*p.global_free, *p.local_free):
            scope = sharing.scope(name)
            if scope == "maneuver":
                own.append(name)
                continue
            sk = (name, key.scope_key(scope, i))
            if sk in held:
                continue
            if sk not in lay.scopes:
                lay.shared.append(sk)
                lay.scopes[sk] = scope
            shared.append(sk)
        lay.per.append((shared, own))
    return lay


def fit_joint(
    maneuvers: Sequence[JointManeuver],
    *,
    config: CompatibilityConfig | None = None,
    sharing: Sharing | None = None,
) -> JointResult:
    """Joint output-error fit of ``maneuvers`` (see the module docstring).

    ``config`` as for ``reconstruct`` (its free set, fixed values, wind and initial-state
    options apply to every maneuver; ``method``: ``output_error``, ``filter_error`` (output
    error first, then filter error for every maneuver) or ``auto`` (then filter error for
    the maneuvers marked ``turbulent``, output error for the others); the single-maneuver
    identifiability rule does not apply: a shared parameter is identified by the maneuvers
    together). With the default free set, a
    shared parameter the maneuvers together cannot tell from others is held at its nominal
    value and named in the warnings; with an explicit ``free`` it raises. A maneuver whose
    channels do not allow the check raises ``CompatibilityError`` naming it.
    """
    sharing = sharing or Sharing()
    config = joint_config(config or CompatibilityConfig(), sharing)
    if not maneuvers:
        raise CompatibilityError("a joint fit needs at least one maneuver")
    keys = [m.key for m in maneuvers]
    labels = [_label(k, i) for i, k in enumerate(keys)]
    setups, segments, heads = [], [], []
    for m, label in zip(maneuvers, labels, strict=True):
        try:
            p = setup_maneuver(m.t, m.channels, config)
            setups.append(p)
            segments.append(window_segment(p, slice(None), config))
            n_head = int(np.searchsorted(p.t, p.t[0] + HEAD_S))
            long = p.t[-1] - p.t[0] > LONG_S
            heads.append(window_segment(p, slice(0, n_head), config) if long else segments[-1])
        except CompatibilityError as exc:
            err = CompatibilityError(f"{label}: {exc.problem}", channel=exc.channel)
            err.parameters = exc.parameters
            raise err from None
    sensor = sensor_start(config)
    starts = [
        {**sensor, **start_locals(seg.outputs, sensor, config.values, p.local_free)}
        for p, seg in zip(setups, segments, strict=True)
    ]
    held: set[tuple[str, str]] = set()
    notes: list[str] = []
    rough = [config.method == "filter_error" or (config.method == "auto" and m.turbulent)
             for m in maneuvers]  # fmt: skip
    while True:
        lay = _layout(setups, keys, sharing, held)
        try:
            long = any(h is not g for h, g in zip(heads, segments, strict=True))
            head = _head_start(lay, heads, starts, config) if long else starts
            sol = _solve(lay, segments, head, config, rough)
            break
        except CompatibilityError as exc:
            drop = _to_hold(exc.parameters) if config.free is None else None
            if drop is None:
                raise
            held.add(drop)
            others = ", ".join(x for x in exc.parameters if x != f"{drop[0]}@{drop[1]}")
            notes.append(
                f"{drop[0]} [{drop[1]}] held at {sensor.get(drop[0], 0.0):g}: not identifiable "
                f"from these maneuvers (with {others})"
            )
    res = _result(lay, sol, setups, segments, starts, keys, labels, sharing, config, held,
                  notes, rough)  # fmt: skip
    return _warn_turbulent(res, {lab for lab, m in zip(labels, maneuvers, strict=True)
                                 if m.turbulent})  # fmt: skip


# Flow-angle and airspeed errors that draw more than TURBULENT_SHARE of their information from
# maneuvers flagged turbulent are doubtful: the aircraft's response to the gusts correlates
# with the gusts the air data see, which a kinematic reconstruction does not model
# (benchmarks/compat_turbulent.py: alpha_scale mean z -2.4 at 1 m/s, +0.2 when the gusts
# reach the sensors only). Their groups get a warn naming the parameters and the shares.
TURBULENT_SHARE = 0.5
GUST_BIASED_GROUPS = ("vanes", "airspeed")


def _warn_turbulent(res: JointResult, turbulent: set[str]) -> JointResult:
    if not turbulent:
        return res
    groups = []
    for g in res.groups:
        shares = [(p.name, sum(v for k, v in p.information.items() if k in turbulent))
                  for p in g.parameters if p.free and g.group in GUST_BIASED_GROUPS]  # fmt: skip
        heavy = [(n, x) for n, x in shares if x > TURBULENT_SHARE]
        if heavy:
            names = ", ".join(f"{n} ({x:.0%})" for n, x in heavy)
            g = replace(g, verdict=worst((g.verdict, "warn")), checks=(*g.checks, LimitCheck(
                name="turbulence", kind="turbulence", channel=None,
                value=max(x for _, x in heavy), std_error=float("nan"), limit=TURBULENT_SHARE,
                verdict="warn",
                message=f"{g.group}: the information of {names} comes from maneuvers flagged "
                "turbulent, where the aircraft's response to the gusts biases them: check them "
                "on calm-air maneuvers (or fit them together with a calm flight)",
            )))  # fmt: skip
        groups.append(g)
    return replace(res, groups=tuple(groups))


# Maneuvers longer than LONG_S [s] are first fitted over their first HEAD_S seconds: over a
# long maneuver (a 2-minute phugoid) the uncorrected gyro biases turn the attitude by tens of
# degrees, so Gauss-Newton from the nominal values takes 30-70 iterations or stalls; the
# short heads give start values from which it converges in a few (the light demo sortie's
# 44-s phugoid: 3 iterations, 29 without).
HEAD_S = 30.0
LONG_S = 40.0


def _head_start(
    lay: _Layout,
    heads: Sequence[Any],
    starts: Sequence[Mapping[str, float]],
    config: CompatibilityConfig,
) -> list[dict[str, float]]:
    """Start values from an output-error fit over the maneuvers' first ``HEAD_S`` seconds
    (``starts`` unchanged if the heads alone cannot identify the parameters or that fit does
    not converge)."""
    try:
        pre = _solve(lay, heads, starts, replace(config, input_noise_draws=0,
                                                 colored_residuals=False))  # fmt: skip
    except CompatibilityError:
        return [dict(s) for s in starts]
    if not pre.converged:
        return [dict(s) for s in starts]
    index = {sk: i for i, sk in enumerate(lay.shared)}
    out = []
    for k, (start, (shared, own)) in enumerate(zip(starts, lay.per, strict=True)):
        s = dict(start)
        s.update({sk[0]: float(pre.xs[index[sk]]) for sk in shared})
        s.update({n: float(pre.xl[k][j]) for j, n in enumerate(own)})
        out.append(s)
    return out


def _to_hold(involved: Sequence[str]) -> tuple[str, str] | None:
    """The shared (name, key) to hold first among those an identifiability error names."""
    for name in FIX_ORDER:
        for label in involved:
            base, _, key = label.partition("@")
            if base == name:
                return base, key
    return None


def _solve(
    lay: _Layout,
    segments: Sequence[Any],
    starts: Sequence[Mapping[str, float]],
    config: CompatibilityConfig,
    rough: Sequence[bool] = (),
) -> BlockSolution:
    """Output error over all maneuvers, then filter error for the ``rough`` ones."""
    index = {sk: i for i, sk in enumerate(lay.shared)}
    xs0 = np.zeros(len(lay.shared))
    seen = set()
    blocks, xl0 = [], []
    for seg, start, (shared, own) in zip(segments, starts, lay.per, strict=True):
        for sk in shared:
            if sk not in seen:  # the first maneuver of a key gives the start value
                xs0[index[sk]] = start[sk[0]]
                seen.add(sk)
        names = [sk[0] for sk in shared]
        prob = Problem([seg], [start], names, own, config.geometry, config.gravity)
        pos = [index[sk] for sk in shared]
        blocks.append(Block(prob, np.array(pos, dtype=int)))
        xl0.append(np.array([start[n] for n in own], dtype=float))
    with np.errstate(invalid="ignore", divide="ignore"):
        sol = solve_blocks(
            blocks, xs0, xl0, labels=lay.labels(), max_iterations=config.max_iterations,
            tolerance=config.tolerance, max_correlation=config.max_correlation,
            input_noise=config.input_noise_draws > 0,
            colored_lag=config.max_lag_fraction if config.colored_residuals else None,
        )  # fmt: skip
        if any(rough):
            from .joint_filter import refine_filter_error

            sol = refine_filter_error(blocks, sol, rough, labels=lay.labels(), config=config)
    return sol


def _channel_fits(
    seg: Any, residuals: Mapping[str, np.ndarray], masks: Mapping[str, np.ndarray], sources: Any
) -> tuple[ChannelFit, ...]:
    fits = []
    for name, z in seg.outputs.items():
        if name not in residuals:  # an output the filter stage does not model (qc)
            continue
        mask = masks[name]
        d = residuals[name][mask]
        zz = np.asarray(z, float)[mask]
        y = zz - d if name != "psi" else wrap_angle(zz - d)
        rms = float(np.sqrt(np.mean(d**2)))
        denom = float(np.sqrt(np.mean(zz**2)) + np.sqrt(np.mean(y**2)))
        fits.append(ChannelFit(name, sources[name], rms, int(mask.sum()),
                               rms / denom if denom > 0 else float("nan")))  # fmt: skip
    return tuple(fits)


def _result(
    lay: _Layout,
    sol: BlockSolution,
    setups: Sequence[Any],
    segments: Sequence[Any],
    starts: Sequence[Mapping[str, float]],
    keys: Sequence[ManeuverKey],
    labels: Sequence[str],
    sharing: Sharing,
    config: CompatibilityConfig,
    held: set[tuple[str, str]],
    notes: list[str],
    rough: Sequence[bool] = (),
) -> JointResult:
    se = np.sqrt(np.clip(np.diag(sol.cov_shared), 0.0, None))
    total = sol.contribution.sum(axis=0)
    covered: dict[tuple[str, str], list[int]] = {}
    for k, key in enumerate(keys):
        for name in (*setups[k].global_free, *setups[k].local_free):
            scope = sharing.scope(name)
            if scope != "maneuver":
                covered.setdefault((name, key.scope_key(scope, k)), []).append(k)
    shared: list[SharedEstimate] = []
    for i, (name, key) in enumerate(lay.shared):
        who = covered[(name, key)]
        share = {labels[k]: float(sol.contribution[k, i] / total[i]) if total[i] > 0 else 0.0
                 for k in who}  # fmt: skip
        spec = PARAMETERS[name]
        shared.append(SharedEstimate(
            name, key, lay.scopes[(name, key)], float(sol.xs[i]), float(se[i]), spec.unit,
            True, group_of(name), spec.channel, tuple(labels[k] for k in who), share,
        ))  # fmt: skip
    for name, key in sorted(held):
        spec = PARAMETERS[name]
        who = covered.get((name, key), [])
        shared.append(SharedEstimate(
            name, key, sharing.scope(name), float(config.values.get(name, spec.nominal)),
            float("nan"), spec.unit, False, group_of(name), spec.channel,
            tuple(labels[k] for k in who), {}, "not identifiable from these maneuvers",
        ))  # fmt: skip
    fits_out = []
    for k, (p, seg, start, (_, own)) in enumerate(zip(setups, segments, starts, lay.per,
                                                        strict=True)):  # fmt: skip
        lse = np.sqrt(np.clip(np.diag(sol.cov_local[k]), 0.0, None))
        params = [ParameterEstimate(n, float(sol.xl[k][j]), float(lse[j]), PARAMETERS[n].unit,
                                    True, PARAMETERS[n].channel, std_error_plain=float(lse[j]))
                  for j, n in enumerate(own)]  # fmt: skip
        held_here = [n for n in local_names() if n not in p.local_free and n in start and (
            n not in WIND and config.initial_states == "first_sample"
            or n in WIND and "vn" in p.outputs)]  # fmt: skip
        for n in held_here:
            params.append(ParameterEstimate(n, float(start[n]), float("nan"),
                                            PARAMETERS[n].unit, False))  # fmt: skip
        prob_masks = {n: np.isfinite(np.asarray(v, float)) for n, v in seg.outputs.items()}
        fits_out.append(JointManeuverFit(
            labels[k], keys[k], float(p.t[0]), float(p.t[-1]), tuple(params),
            _channel_fits(seg, sol.residuals[k], prob_masks, p.sources),
            {n: float(np.sqrt(v)) for n, v in sol.rvar[k].items()},
            "filter_error" if rough and rough[k] else "output_error",
        ))  # fmt: skip
    groups = _group_verdicts(shared, fits_out, config, sol.converged,
                             _consistency(lay, sol, labels))  # fmt: skip
    names = tuple(lay.labels())
    return JointResult(
        shared=tuple(shared), maneuvers=tuple(fits_out), groups=groups, sharing=sharing,
        converged=sol.converged, iterations=sol.iterations,
        warnings=(*notes, *sol.warnings), covariance=sol.cov_shared, covariance_names=names,
        method="output_error, then filter_error" if any(rough) else "output_error",
        gravity=config.gravity,
    )  # fmt: skip


# A maneuver whose own values of a group differ from the joint ones with a chi-square
# probability below this is named in a warn (1 in 1000 for a consistent maneuver).
CONSISTENCY_P = 1e-3


def _consistency(
    lay: _Layout, sol: BlockSolution, labels: Sequence[str]
) -> dict[tuple[str, str], list[tuple[str, float, int, float]]]:
    """Per (group, key): each maneuver's consistency with the joint values, (label, chi2,
    degrees of freedom, p). The maneuver's own estimate differs from the joint one by
    d = I_k^+ r_k (its reduced information and gradient at the joint estimate), with
    covariance I_k^+ (I_k + W_k) I_k^+ - C (W_k: the input-noise covariance of its
    gradient, C: the joint covariance with its input-noise share); chi2 = d' V^+ d over the
    group's parameters the maneuver sees."""
    from scipy.stats import chi2 as chi2_dist

    c_all = sol.cov_shared
    noise = sol.noise_parts or tuple(np.zeros_like(p) for p in sol.parts)
    index = {sk: i for i, sk in enumerate(lay.shared)}
    out: dict[tuple[str, str], list[tuple[str, float, int, float]]] = {}
    for k, ((shared, _), part, score, wk) in enumerate(zip(lay.per, sol.parts, sol.scores,
                                                            noise, strict=True)):  # fmt: skip
        if not shared:
            continue
        d_n = np.sqrt(np.clip(np.diag(part), 1e-300, None))
        pinv = np.linalg.pinv(part / np.outer(d_n, d_n), rcond=1e-8) / np.outer(d_n, d_n)
        step = pinv @ score
        own = pinv @ (part + wk) @ pinv
        groups: dict[tuple[str, str], list[int]] = {}
        for j, (name, key) in enumerate(shared):
            group = group_of(name)
            if group is not None:
                groups.setdefault((group, key), []).append(j)
        for gk, js in groups.items():
            pos = [index[shared[j]] for j in js]
            v = own[np.ix_(js, js)] - c_all[np.ix_(pos, pos)]
            w, u = np.linalg.eigh(v)
            keep = w > 1e-9 * max(float(np.max(np.abs(w))), 1e-300)
            if not keep.any():
                continue
            proj = u[:, keep].T @ step[js]
            value = float(np.sum(proj**2 / w[keep]))
            dof = int(keep.sum())
            out.setdefault(gk, []).append((labels[k], value, dof, float(chi2_dist.sf(value, dof))))
    return out


def _pooled_fits(fits: Sequence[JointManeuverFit], channels: Sequence[str]) -> list[ChannelFit]:
    """Residual RMS of ``channels`` pooled over ``fits`` (sample-weighted)."""
    out = []
    for ch in channels:
        rows = [f for m in fits for f in m.fits if f.name == ch]
        if not rows:
            continue
        n = sum(f.n_samples for f in rows)
        rms = float(np.sqrt(sum(f.rms**2 * f.n_samples for f in rows) / max(n, 1)))
        tic = float(np.mean([f.tic for f in rows]))
        out.append(ChannelFit(ch, rows[0].source, rms, n, tic))
    return out


def _group_verdicts(
    shared: Sequence[SharedEstimate],
    fits: Sequence[JointManeuverFit],
    config: CompatibilityConfig,
    converged: bool,
    consistency: Mapping[tuple[str, str], list[tuple[str, float, int, float]]],
) -> tuple[GroupVerdict, ...]:
    """One verdict per sensor group and key: shared keys, and per maneuver for groups whose
    parameters are per maneuver."""
    out = []
    for group in SENSOR_GROUPS:
        keys = dict.fromkeys(p.key for p in shared if p.group == group)
        for key in keys:
            params = [p for p in shared if p.group == group and p.key == key]
            labels = tuple(dict.fromkeys(m for p in params for m in p.maneuvers))
            covered = [m for m in fits if m.label in labels]
            tests = tuple(consistency.get((group, key), ()))
            out.append(_verdict(group, params[0].scope, key, params, covered, config, converged,
                                tests))  # fmt: skip
        for m in fits:
            own = [p for p in m.parameters if p.channel and group_of(p.name) == group]
            if own:
                params = [SharedEstimate(p.name, m.label, "maneuver", p.value, p.std_error,
                                         p.unit, p.free, group, p.channel, (m.label,),
                                         {m.label: 1.0}) for p in own]  # fmt: skip
                out.append(_verdict(group, "maneuver", m.label, params, [m], config, converged))
    return tuple(out)


def _verdict(
    group: str,
    scope: str,
    key: str,
    params: Sequence[SharedEstimate],
    fits: Sequence[JointManeuverFit],
    config: CompatibilityConfig,
    converged: bool,
    tests: tuple[tuple[str, float, int, float], ...] = (),
) -> GroupVerdict:
    checks, verdict = judge(
        [p.estimate() for p in params], _pooled_fits(fits, GROUP_CHANNELS[group]), config.limits,
        converged=converged,
    )  # fmt: skip
    odd = [t for t in tests if t[3] < CONSISTENCY_P]
    if odd:
        names = ", ".join(f"{lab} (chi2 {x:.1f} on {n}, p {p:.1g})" for lab, x, n, p in odd)
        checks = (*checks, LimitCheck(
            name="consistency", kind="consistency", channel=None, value=float(len(odd)),
            std_error=float("nan"), limit=CONSISTENCY_P, verdict="warn",
            message=f"{group}: own values of {names} differ from the joint ones: check those "
            "maneuvers (turbulence, model, a sensor change) or leave them out",
        ))  # fmt: skip
        verdict = worst((verdict, "warn"))
    return GroupVerdict(
        group, scope, key, verdict, tuple(params), checks, tuple(m.label for m in fits),
        tuple(int(m.key.maneuver_id) for m in fits if m.key.maneuver_id is not None),
        tuple(dict.fromkeys(int(m.key.record_id) for m in fits if m.key.record_id is not None)),
        tests,
    )  # fmt: skip
