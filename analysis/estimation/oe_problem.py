"""The output-error problem: where each unknown sits, the batched simulation with output
sensitivities by central differences, the normal equations, the bounded Gauss-Newton step,
the weighted cost and the measurement-noise estimate (``analysis.estimation.output_error``
runs the iteration). See that module for the method."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from analysis.estimation.errors import EstimationError
from analysis.estimation.models.base import Model
from analysis.estimation.simulation import (
    Prepared,
    Stacked,
    integrate,
    outputs,
    stack_prepared,
)


@dataclass
class _Layout:
    """Where each unknown sits in the full parameter vector."""

    names: list[str]  # labels of every unknown
    n_global: int
    x0_idx: list[list[int]]  # per maneuver: state indices that are free
    bias_idx: list[list[int]]  # per maneuver: output indices that are free
    offsets: list[int]  # per maneuver: index of its first nuisance unknown


def _choose(spec: bool | Sequence[str], names: Sequence[str], what: str) -> list[int]:
    if spec is True:
        return list(range(len(names)))
    if spec is False or spec is None:
        return []
    bad = [s for s in spec if s not in names]
    if bad:
        raise EstimationError(f"{what}: unknown name(s) {bad} (choose from {list(names)})")
    return [names.index(s) for s in spec]


def singular_check(m: np.ndarray, labels: Sequence[str], *, rcond: float = 1e-10) -> None:
    """Raise EstimationError naming unidentifiable unknowns when the information matrix M is
    singular (zero sensitivity, or a near-null direction of the scaled matrix)."""
    d = np.sqrt(np.clip(np.diag(m), 0.0, None))
    dead = [labels[i] for i in range(len(labels)) if not d[i] > 0]
    if dead:
        raise EstimationError(
            f"information matrix is singular: parameter(s) {dead} do not influence the outputs "
            "(fix them or mark them absent)"
        )
    mn = m / np.outer(d, d)
    w, vec = np.linalg.eigh(mn)
    if w[0] < rcond * w[-1]:
        v = vec[:, 0]
        culprits = [labels[i] for i in np.argsort(-np.abs(v)) if abs(v[i]) > 0.2]
        raise EstimationError(
            f"information matrix is singular (condition {w[-1] / max(w[0], 1e-300):.3g}): "
            f"parameters {culprits} cannot be separated by these data "
            "(fix some of them, add maneuvers or excite the inputs differently)"
        )


class _Problem:
    """The output-error problem for one model and a list of prepared maneuvers."""

    def __init__(
        self,
        model: Model,
        preps: list[Prepared],
        c: Mapping[str, float],
        base_values: dict[str, float],
        x0_spec: bool | Sequence[str],
        bias_spec: bool | Sequence[str],
        interpolation: str,
        gain: np.ndarray | None,
        x_meas: list[np.ndarray] | None,
        step: float,
    ) -> None:
        self.model, self.preps, self.c = model, preps, c
        self.base = dict(base_values)
        self.free = list(model.free)
        self.interp, self.gain, self.x_meas, self.step = interpolation, gain, x_meas, step
        xi = _choose(x0_spec, model.states, "x0_free")
        bi = _choose(bias_spec, model.outputs, "bias_free")
        labels = list(self.free)
        x0_idx, bias_idx, offsets = [], [], []
        for p in preps:
            offsets.append(len(labels))
            x0_idx.append(xi)
            bias_idx.append(bi)
            tag = p.maneuver.name or f"#{len(offsets) - 1}"
            labels += [f"x0[{model.states[i]}]@{tag}" for i in xi]
            labels += [f"bias[{model.outputs[i]}]@{tag}" for i in bi]
        self.layout = _Layout(labels, len(self.free), x0_idx, bias_idx, offsets)
        lo = [model.parameter(n).lower for n in self.free] + [-np.inf] * (
            len(labels) - len(self.free)
        )
        hi = [model.parameter(n).upper for n in self.free] + [np.inf] * (
            len(labels) - len(self.free)
        )
        self.lower, self.upper = np.array(lo), np.array(hi)
        self.scale = np.array(
            [max(abs(base_values[n]), 1e-2) for n in self.free]
            + [1e-2] * (len(labels) - len(self.free))
        )
        # maneuvers with the same sample interval are integrated together in one batch
        groups: dict[float, list[int]] = {}
        for i, p in enumerate(preps):
            groups.setdefault(round(p.dt, 9), []).append(i)
        self.groups = list(groups.values())
        self._stacks: dict[tuple[int, bool], tuple[Stacked, np.ndarray | None]] = {}

    @property
    def n(self) -> int:
        return len(self.layout.names)

    def initial(self) -> np.ndarray:
        th = np.zeros(self.n)
        th[: self.layout.n_global] = [self.base[n] for n in self.free]
        for i, p in enumerate(self.preps):
            o = self.layout.offsets[i]
            for j, s in enumerate(self.layout.x0_idx[i]):
                th[o + j] = p.x0[s]
        return th

    def _unpack(self, th: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        lay = self.layout
        x0 = self.preps[i].x0.copy()
        o = lay.offsets[i]
        nx = len(lay.x0_idx[i])
        for j, s in enumerate(lay.x0_idx[i]):
            x0[s] = th[o + j]
        bias = np.zeros(len(self.model.outputs))
        for j, s in enumerate(lay.bias_idx[i]):
            bias[s] = th[o + nx + j]
        return x0, bias

    def _params(self, th: np.ndarray, nb: int) -> dict[str, np.ndarray | float]:
        p: dict[str, np.ndarray | float] = {k: float(v) for k, v in self.base.items()}
        for j, n in enumerate(self.free):
            p[n] = np.full(nb, th[j])
        return p

    def _rows(self, i: int, sens: bool) -> int:
        return 1 + 2 * (self.layout.n_global + len(self.layout.x0_idx[i])) if sens else 1

    def _stack(self, gi: int, sens: bool) -> tuple[Stacked, np.ndarray | None]:
        key = (gi, sens)
        if key not in self._stacks:
            group = self.groups[gi]
            rows = [self._rows(i, sens) for i in group]
            st = stack_prepared([self.preps[i] for i in group], rows, self.interp)
            xm = None
            if self.x_meas is not None:
                parts = []
                for i, r in zip(group, rows, strict=True):
                    a = self.x_meas[i]
                    if a.shape[0] < st.n:
                        a = np.concatenate([a, np.repeat(a[-1:], st.n - a.shape[0], axis=0)])
                    parts.append(np.repeat(a[:, None, :], r, axis=1))
                xm = np.concatenate(parts, axis=1)
            self._stacks[key] = (st, xm)
        return self._stacks[key]

    def _simulate(self, th: np.ndarray, sens: bool) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per maneuver: (outputs (rows, N, ny) without biases, perturbation sizes)."""
        lay = self.layout
        ng = lay.n_global
        out: list[tuple[np.ndarray, np.ndarray]] = [None] * len(self.preps)  # type: ignore[list-item]
        for gi, group in enumerate(self.groups):
            st, xm = self._stack(gi, sens)
            nb = st.rows[-1].stop
            p = self._params(th, nb)
            x0 = np.empty((nb, len(self.model.states)))
            deltas_all = []
            for i, sl in zip(group, st.rows, strict=True):
                x0i, _ = self._unpack(th, i)
                x0[sl] = x0i
                deltas = np.empty(0)
                if sens:
                    o = lay.offsets[i]
                    nxf = len(lay.x0_idx[i])
                    deltas = np.empty(ng + nxf)
                    for j in range(ng + nxf):
                        col = j if j < ng else o + (j - ng)
                        d = self.step * max(abs(th[col]), self.scale[col])
                        deltas[j] = d
                        rp, rm = sl.start + 1 + 2 * j, sl.start + 2 + 2 * j
                        if j < ng:
                            name = self.free[j]
                            p[name][rp] += d
                            p[name][rm] -= d
                        else:
                            s = lay.x0_idx[i][j - ng]
                            x0[rp, s] += d
                            x0[rm, s] -= d
                deltas_all.append(deltas)
            with np.errstate(all="ignore"):
                xs = integrate(
                    self.model,
                    p,
                    x0,
                    st,
                    self.c,
                    interpolation=self.interp,
                    gain=self.gain,
                    x_meas=xm,
                )
                for i, sl, deltas in zip(group, st.rows, deltas_all, strict=True):
                    prep = self.preps[i]
                    pi = {k: (v[sl] if isinstance(v, np.ndarray) else v) for k, v in p.items()}
                    y = outputs(self.model, pi, xs[sl, : prep.n], prep, self.c)
                    out[i] = (y, deltas)
        return out

    def residuals(self, th: np.ndarray) -> list[np.ndarray]:
        """v = z - y for every maneuver at ``th``."""
        res = []
        for i, (y, _) in enumerate(self._simulate(th, False)):
            _, bias = self._unpack(th, i)
            res.append(self.preps[i].z - (y[0] + bias))
        return res

    def sensitivities(
        self, th: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray], list[list[int]]]:
        """Residuals, local sensitivities dy/dtheta (N, ny, n_local) and their columns."""
        lay = self.layout
        ng = lay.n_global
        res, sens, cols = [], [], []
        for i, (y, deltas) in enumerate(self._simulate(th, True)):
            prep = self.preps[i]
            _, bias = self._unpack(th, i)
            o = lay.offsets[i]
            nxf = len(lay.x0_idx[i])
            npert = ng + nxf
            ny = y.shape[2]
            nbf = len(lay.bias_idx[i])
            s_loc = np.zeros((prep.n, ny, npert + nbf))
            with np.errstate(all="ignore"):
                central = (y[1::2] - y[2::2]) / (2.0 * deltas[:, None, None])
            s_loc[:, :, :npert] = np.moveaxis(central, 0, -1)
            for j, s in enumerate(lay.bias_idx[i]):
                s_loc[:, s, npert + j] = 1.0
            res.append(prep.z - (y[0] + bias))
            sens.append(s_loc)
            cols.append(list(range(ng)) + list(range(o, o + nxf + nbf)))
        return res, sens, cols

    def normal_equations(self, sens, res, cols, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = np.zeros((self.n, self.n))
        g = np.zeros(self.n)
        for s, v, c in zip(sens, res, cols, strict=True):
            sw = np.einsum("kyp,yz->kzp", s, w)
            m[np.ix_(c, c)] += np.einsum("kzp,kzq->pq", sw, s)
            g[c] += np.einsum("kzp,kz->p", sw, v)
        return m, g


def _bounded_step(
    a: np.ndarray, g: np.ndarray, th: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Solve a delta = g with unknowns at a bound held there when the step points outward
    (a simple active-set projection)."""
    n = g.size
    held = np.zeros(n, dtype=bool)
    for _ in range(n + 1):
        free = ~held
        delta = np.zeros(n)
        try:
            delta[free] = np.linalg.solve(a[np.ix_(free, free)], g[free])
        except np.linalg.LinAlgError:
            return np.full(n, np.nan)
        out = free & (((th <= lower) & (delta < 0)) | ((th >= upper) & (delta > 0)))
        if not out.any():
            return delta
        held |= out
    return delta


def _cost(res: list[np.ndarray], w: np.ndarray) -> float:
    total = 0.0
    for v in res:
        if not np.all(np.isfinite(v)):
            return np.inf
        total += 0.5 * float(np.einsum("ky,yz,kz->", v, w, v))
    return total


def _estimate_r(res: list[np.ndarray], full: bool, floor: np.ndarray) -> np.ndarray:
    v = np.concatenate(res, axis=0)
    r = (v.T @ v) / v.shape[0]
    if not full:
        r = np.diag(np.diag(r))
    r[np.diag_indices_from(r)] = np.maximum(np.diag(r), floor)
    return r
