"""Safe arithmetic expressions of parameter names for model-file matrix entries.

An entry such as ``"1 + Zq"`` or ``"-Zw"`` is parsed with :mod:`ast` and accepted only when it
consists of numbers, names, parentheses, unary + and -, and binary + - * /. Nothing is ever
passed to ``eval``: the checked tree is turned into nested closures.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from analysis.estimation.errors import EstimationError

_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


@dataclass(frozen=True)
class Expression:
    """A parsed entry: its text, the parameter names it uses and an evaluator ``fn(p)``."""

    text: str
    names: tuple[str, ...]
    fn: Callable[[Mapping[str, object]], object]

    def __call__(self, p: Mapping[str, object]) -> object:
        return self.fn(p)

    def linear_form(self) -> tuple[float, dict[str, float]] | None:
        """(constant, {name: coefficient}) when the entry is affine in its parameters, else
        None (checked at two extra points)."""
        zero = {n: 0.0 for n in self.names}
        c0 = float(self.fn(zero))
        coef = {n: float(self.fn({**zero, n: 1.0})) - c0 for n in self.names}
        for k, probe in enumerate((0.37, -1.9)):
            vals = {n: probe * (i + 2 + k) for i, n in enumerate(self.names)}
            lin = c0 + sum(coef[n] * vals[n] for n in self.names)
            if not math.isclose(float(self.fn(vals)), lin, rel_tol=1e-9, abs_tol=1e-12):
                return None
        return c0, coef


def parse_expression(text: str, where: str) -> Expression:
    """Parse ``text``; raise EstimationError naming ``where`` (file and key) when it is not a
    plain arithmetic expression of names and numbers."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise EstimationError(
            f"{where}: {text!r} is not an expression (use names, numbers, + - * / and ())"
        ) from None
    names: list[str] = []

    def build(node: ast.AST) -> Callable[[Mapping[str, object]], object]:
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            v = float(node.value)
            return lambda p: v
        if isinstance(node, ast.Name):
            n = node.id
            if n not in names:
                names.append(n)
            return lambda p: p[n]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            inner = build(node.operand)
            if isinstance(node.op, ast.USub):
                return lambda p: -inner(p)
            return inner
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            op, left, right = _BINARY[type(node.op)], build(node.left), build(node.right)
            return lambda p: op(left(p), right(p))
        raise EstimationError(
            f"{where}: {text!r} contains {type(node).__name__}, not allowed (use names, "
            f"numbers, + - * / and ())"
        )

    fn = build(tree.body)
    return Expression(text, tuple(names), fn)
