"""Generic linear state-space model (dimensional derivatives), in Python or from a model file.

x' = A x + B u + F0,  y = C x + D u + Y0. Each matrix entry is a number or an expression of
parameter names (``"Zq"``, ``"1 + Zq"``, ``"-Zw"``; see ``expressions.py``); F0 and Y0 hold
constant terms (e.g. Z0, M0). Example: Jategaonkar (2015) section 4.x short-period test case,
A = [[Z_alpha, 1], [M_alpha, M_q]], B = [[Z_de], [M_de]] with states (alpha, q).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from analysis.estimation.errors import EstimationError
from analysis.estimation.models._common import stack_last
from analysis.estimation.models.base import Model, Parameter, Regression, SignalView
from analysis.estimation.models.expressions import Expression, parse_expression

Entry = float | int | str
_Entry = tuple[int, int, "Expression | float"]


def _entries(mat, rows: int, cols: int, label: str, where: str) -> list[_Entry]:
    if mat is None:
        return []
    if len(mat) != rows or any(not isinstance(r, list | tuple) or len(r) != cols for r in mat):
        raise EstimationError(f"{where}: {label}: must be a {rows} x {cols} matrix")
    out: list[_Entry] = []
    for i, row in enumerate(mat):
        for j, e in enumerate(row):
            if isinstance(e, str):
                out.append((i, j, parse_expression(e, f"{where}: {label}[{i}][{j}]")))
            elif isinstance(e, bool) or not isinstance(e, int | float):
                raise EstimationError(f"{where}: {label}[{i}][{j}] must be a number or a string")
            elif e != 0:
                out.append((i, j, float(e)))
    return out


def _vector(vec, n: int, label: str, where: str) -> list[_Entry]:
    if vec is None:
        return []
    if not isinstance(vec, list | tuple) or len(vec) != n:
        raise EstimationError(f"{where}: {label}: must list {n} entries")
    return _entries([[e] for e in vec], n, 1, label, where)


def _value(e, p):
    return e.fn(p) if isinstance(e, Expression) else e


def linear_model(
    name: str,
    *,
    states: Sequence[str],
    inputs: Sequence[str],
    A: Sequence[Sequence[Entry]],
    B: Sequence[Sequence[Entry]] | None = None,
    outputs: Sequence[str] | None = None,
    C: Sequence[Sequence[Entry]] | None = None,
    D: Sequence[Sequence[Entry]] | None = None,
    F0: Sequence[Entry] | None = None,
    Y0: Sequence[Entry] | None = None,
    values: Mapping[str, float] | None = None,
    units: Mapping[str, str] | None = None,
    parameters: Mapping[str, Parameter] | None = None,
    where: str = "linear model",
    key_prefix: str = "",
) -> Model:
    """A linear model; ``states`` are also the channels giving initial values; ``outputs``
    default to the states (C = identity). Parameters are the names in the entries, free with
    start value from ``values`` (default 0) and unit from ``units`` (default '1') unless
    ``parameters`` gives them (status, value, bounds). ``where`` names the source in
    messages, ``key_prefix`` is put before the matrix names there."""
    states, inputs = tuple(states), tuple(inputs)
    outputs = tuple(outputs) if outputs is not None else states
    nx, nu, ny = len(states), len(inputs), len(outputs)
    if C is None:
        if outputs != states:
            raise EstimationError(f"{where}: give C when the outputs are not the states")
        C = np.eye(nx).tolist()
    k = key_prefix
    ea = _entries(A, nx, nx, k + "A", where)
    eb = _entries(B, nx, nu, k + "B", where)
    ec = _entries(C, ny, nx, k + "C", where)
    ed = _entries(D, ny, nu, k + "D", where)
    ef = _vector(F0, nx, k + "F0", where)
    ey = _vector(Y0, ny, k + "Y0", where)
    names: list[str] = []
    for _, _, e in ea + eb + ef + ec + ed + ey:
        if isinstance(e, Expression):
            names += [n for n in e.names if n not in names]
    given = dict(parameters or {})
    for n in given:
        if n not in names:
            raise EstimationError(f"{where}: parameters.{n}: not used in any matrix entry")
    values, units = dict(values or {}), dict(units or {})
    params = tuple(
        given.get(n) or Parameter(n, units.get(n, "1"), float(values.get(n, 0.0))) for n in names
    )

    def rows(n, ex, eu, e0, x, u, p):
        out = [0.0] * n
        for i, j, e in ex:
            out[i] = out[i] + _value(e, p) * x[..., j]
        for i, j, e in eu:
            out[i] = out[i] + _value(e, p) * u[inputs[j]]
        for i, _, e in e0:
            out[i] = out[i] + _value(e, p)
        return stack_last(x[..., 0] * 0.0, *out)[..., 1:]

    def f(x, u, p, c):
        return rows(nx, ea, eb, ef, x, u, p)

    def h(x, xdot, u, p, c):
        return rows(ny, ec, ed, ey, x, u, p)

    regs = []
    for i in range(nx):
        reg = _row_regression(i, states, inputs, ea, eb, ef)
        if reg is not None:
            regs.append(reg)
    return Model(
        name=name,
        states=states,
        state_channels=states,
        outputs=outputs,
        inputs=inputs,
        parameters=params,
        state_fn=f,
        output_fn=h,
        regressions=tuple(regs),
        description="linear state-space model with free matrix entries",
    )


def _row_regression(i: int, states, inputs, ea, eb, ef) -> Regression | None:
    """Equation-error form of state equation ``i`` (None when an entry is not affine in its
    parameters or the row has none): target x_i' - known terms, one regressor per parameter."""
    fixed: list[tuple[float, str | None]] = []
    terms: dict[str, list[tuple[float, str | None]]] = {}
    row = [(e, states[j]) for ii, j, e in ea if ii == i]
    row += [(e, inputs[j]) for ii, j, e in eb if ii == i]
    row += [(e, None) for ii, _, e in ef if ii == i]
    for e, ch in row:
        if not isinstance(e, Expression):
            fixed.append((e, ch))
            continue
        form = e.linear_form()
        if form is None:
            return None
        c0, coef = form
        if c0 != 0.0:
            fixed.append((c0, ch))
        for n, k in coef.items():
            if k != 0.0:
                terms.setdefault(n, []).append((k, ch))
    if not terms:
        return None
    return Regression(
        states[i] + "dot",
        _target(states[i], fixed),
        {n: _combination(t) for n, t in terms.items()},
    )


def _signal(sig: SignalView, ch: str | None) -> np.ndarray | float:
    return 1.0 if ch is None else sig[ch]


def _combination(terms: list[tuple[float, str | None]]):
    def f(sig: SignalView, c) -> np.ndarray:
        acc = np.zeros(len(sig[next(iter(sig))]))
        for k, ch in terms:
            acc = acc + k * _signal(sig, ch)
        return acc

    return f


def _target(state: str, fixed: list[tuple[float, str | None]]):
    def f(sig: SignalView, c) -> np.ndarray:
        z = np.array(sig.dot(state), dtype=float)
        for k, ch in fixed:
            z = z - k * _signal(sig, ch)
        return z

    return f
