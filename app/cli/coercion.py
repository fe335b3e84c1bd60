"""Command-line values of type ``str``, ``bool``, ``int``, ``float`` and ``Path`` converted
without pydantic.

Typer (0.2x) converts every parameter value through a pydantic ``TypeAdapter``; importing
pydantic and building the adapters cost ~0.07 s CPU of every `ftdb` process, and
`ftdb ingest` takes only strings, flags and paths. ``install()`` puts a fast path in front
of Typer's ``build_runtime_param``: a ``str`` value of a ``str`` parameter and a ``bool``
value of a ``bool`` flag are returned as they are (what the adapter returns for them); a
``str`` value of a plain ``Path`` parameter (no ``parser``, no ``path_type``/``allow_dash``/
``resolve_path``) becomes ``Path(value)`` and then goes through Typer's own path checks
(``exists``, ``file_okay``, ...); a plain decimal string of an ``int`` (``-12``) or ``float``
(``1.5e-3``) parameter becomes that number, a default of that type stays; lists of those
item by item. A value the path checks reject, any other value (bytes, ``1_000``, ``inf``, a
default of another type) and every other type (choices, files, dates) go to Typer's
adapter, built on the first value that needs it (an option left at None never builds it),
so results and error messages are Typer's own. tests/test_cli_core.py compares the two.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_args, get_origin

import typer.core
from typer import BadParameter, _coercion, _param_types

_ORIGINAL: Callable[[Any], Any] | None = None

# parameter kind -> the (exact) value type the fast path takes
_VALUE_TYPE: dict[str, type] = {"str": str, "bool": bool, "path": str}
_INT = re.compile(r"[+-]?[0-9]+")
_FLOAT = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_MISS = object()


def _number(kind: str, value: Any) -> Any:
    """An ``int``/``float`` parameter's value: the number for a plain decimal string or a value
    of the type already (not bool); ``_MISS`` for anything else (Typer's adapter decides)."""
    want = int if kind == "int" else float
    if type(value) is want:
        return value
    if type(value) is str and (_INT if kind == "int" else _FLOAT).fullmatch(value):
        return want(value)
    return _MISS


def _item_kind(annotation: Any, info: Any) -> str | None:
    """'str' or 'path' when values of ``annotation`` can take the fast path, else None."""
    if info.parser is not None:
        return None
    if annotation is str:
        return "str"
    if annotation is bool:
        return "bool"
    if annotation is int or annotation is float:
        return annotation.__name__
    if (
        annotation is Path
        and info.path_type is None
        and not info.allow_dash
        and not info.resolve_path
    ):
        return "path"
    return None


@dataclass(frozen=True)
class FastRuntimeParam(_coercion.RuntimeParam):
    """``str``/``bool``/``int``/``float``/``Path`` values (or lists of them) without pydantic;
    others (kind ``other``: every other type) via Typer's adapter, built on first need."""

    kind: str = "str"
    is_list: bool = False
    descriptor: Any = None
    _fallback: list[Any] = field(default_factory=list, compare=False, repr=False)

    def _item(self, value: Any, param: Any, ctx: Any) -> Any:
        if self.kind != "path":
            return value
        return _param_types.coerce_cli_path(
            Path(value), self.parameter_info, path_type=Path, param=param, ctx=ctx
        )

    def _coerce_value(self, value: Any, param: Any, ctx: Any) -> Any:
        if self.kind in ("int", "float"):
            many = self.is_list and isinstance(value, list | tuple)
            out = [_number(self.kind, v) for v in value] if many else [_number(self.kind, value)]
            if many == self.is_list and not any(o is _MISS for o in out):
                return out if many else out[0]
        if self.kind in ("int", "float", "other"):
            return self.adapter_param()._coerce_value(value, param=param, ctx=ctx)
        try:
            want = _VALUE_TYPE[self.kind]
            if self.is_list and isinstance(value, list | tuple):
                if all(type(v) is want for v in value):
                    return [self._item(v, param, ctx) for v in value]
            elif not self.is_list and type(value) is want:
                return self._item(value, param, ctx)
        except BadParameter:
            pass  # Typer's adapter raises it again, with the message for the value as given
        return self.adapter_param()._coerce_value(value, param=param, ctx=ctx)

    def adapter_param(self) -> Any:
        """Typer's own (pydantic) runtime parameter for this descriptor."""
        if not self._fallback:
            assert _ORIGINAL is not None
            self._fallback.append(_ORIGINAL(self.descriptor))
        return self._fallback[0]


def fast_param(descriptor: Any) -> FastRuntimeParam | None:
    """The fast runtime parameter for ``descriptor``, or None when it does not apply."""
    if descriptor.file_annotation is not None:
        return None
    annotation, info = descriptor.annotation, descriptor.parameter_info
    is_list = get_origin(annotation) is list
    item = get_args(annotation)[0] if is_list and len(get_args(annotation)) == 1 else annotation
    if is_list and item is annotation:
        return None
    kind = _item_kind(item, info)
    if kind is None:
        return None
    return FastRuntimeParam(
        parameter_info=info,
        annotation=annotation,
        kind=kind,
        is_list=is_list,
        descriptor=descriptor,
    )


def _build_runtime_param(descriptor: Any) -> Any:
    fast = fast_param(descriptor)
    if fast is not None:
        return fast
    if descriptor.file_annotation is not None:
        assert _ORIGINAL is not None
        return _ORIGINAL(descriptor)
    # any other type: Typer's own conversion, built when a value first needs it
    return FastRuntimeParam(
        parameter_info=descriptor.parameter_info,
        annotation=descriptor.annotation,
        kind="other",
        descriptor=descriptor,
    )


def install() -> None:
    """Route Typer's parameter conversion through the fast path (idempotent). Does nothing
    when this Typer has no ``typer.core.build_runtime_param`` (a different internal layout)."""
    global _ORIGINAL
    current = getattr(typer.core, "build_runtime_param", None)
    if current is None or current is _build_runtime_param:
        return
    _ORIGINAL = current
    typer.core.build_runtime_param = _build_runtime_param
