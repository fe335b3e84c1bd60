"""A Typer root group whose command modules are imported when a command is looked up.

Typer builds the Click command of every group and command on each call of the app; with
the modules imported up front, `ftdb ingest` paid for fifteen modules it does not run. Here
the root group knows the command names statically and imports ``app.cli.<module>`` (and
builds its Click command, exactly as ``add_typer``/``command`` would) only when Click asks
for that name: one module for a command, all of them for `ftdb --help`.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Iterator, MutableMapping, Sequence
from typing import Any

import typer
import typer.main
from typer.core import TyperGroup

Loader = Callable[[], Any]

# Typer (0.2x) shows an option's Python annotation as its value in the help
# (`--type <list[str]>`); people read the kind of value instead (`--type TEXT`).
_METAVARS = {"str": "TEXT", "int": "INTEGER", "float": "NUMBER", "bool": "BOOLEAN",
             "Path": "PATH", "path": "PATH", "file": "FILE", "directory": "FOLDER"}  # fmt: skip


def plain_metavar(label: str) -> str:
    """A value label for the help: ``<list[str]>`` -> ``TEXT``, ``<float>`` -> ``NUMBER``,
    ``<a|b>`` -> ``[a|b]``; a label that is no Python type name is kept."""
    inner = label[1:-1] if label.startswith("<") and label.endswith(">") else label
    while inner.startswith("list[") and inner.endswith("]"):
        inner = inner[5:-1]
    if inner in _METAVARS:
        return _METAVARS[inner]
    return f"[{inner}]" if "|" in inner else inner.upper()


def plain_metavars() -> None:
    """Show value labels without Python types in every option's help (idempotent); an
    argument shows only its name. Does nothing on a Typer without ``display_type``."""
    import typer.core as core

    for cls, keep in ((getattr(core, "TyperOption", None), True),
                      (getattr(core, "TyperArgument", None), False)):  # fmt: skip
        original = getattr(cls, "display_type", None)
        if original is None or getattr(original, "_plain", False):
            continue

        def display_type(self: Any, ctx: Any, _orig: Any = original, _keep: bool = keep) -> Any:
            return plain_metavar(str(_orig(self, ctx))) if _keep else ""

        display_type._plain = True  # type: ignore[attr-defined]
        cls.display_type = display_type


class LazyCommands(MutableMapping[str, Any]):
    """Name -> Click command, in a fixed order; a pending command is built on first access.

    Iterating, ``len`` and ``in`` never build; ``[name]``, ``get``, ``items`` and ``values``
    build what they return.
    """

    def __init__(self, order: Sequence[str], loaded: dict[str, Any], pending: dict[str, Loader]):
        self._order = list(order)
        self._loaded = dict(loaded)
        self._pending = dict(pending)

    def __getitem__(self, name: str) -> Any:
        if name not in self._loaded:
            loader = self._pending.pop(name)  # KeyError for an unknown name
            self._loaded[name] = loader()
        return self._loaded[name]

    def __setitem__(self, name: str, cmd: Any) -> None:
        self._pending.pop(name, None)
        if name not in self._loaded:
            self._order.append(name)
        self._loaded[name] = cmd

    def __delitem__(self, name: str) -> None:
        if name not in self:
            raise KeyError(name)
        self._loaded.pop(name, None)
        self._pending.pop(name, None)
        self._order.remove(name)

    def __contains__(self, name: object) -> bool:
        return name in self._loaded or name in self._pending

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._order))

    def __len__(self) -> int:
        return len(self._order)

    def is_loaded(self, name: str) -> bool:
        """True when the command ``name`` has been built."""
        return name in self._loaded


def command_loader(package: str, module: str, name: str, root: typer.Typer) -> Loader:
    """Build the Click command of ``package.module`` under ``name``: its ``app`` (a Typer
    group) as ``root.add_typer(app, name=name)`` would, else its ``command`` function as
    ``root.command(name)`` would, with the root's settings that Typer passes down."""

    def load() -> Any:
        mod = importlib.import_module(f"{package}.{module}")
        holder = typer.Typer(
            pretty_exceptions_short=root.pretty_exceptions_short,
            rich_markup_mode=root.rich_markup_mode,
            suggest_commands=root.suggest_commands,
        )
        if hasattr(mod, "app"):
            holder.add_typer(mod.app, name=name)
        else:
            holder.command(name)(mod.command)
        return typer.main.get_group(holder).commands[name]

    return load


def lazy_group(
    package: str, subcommands: Sequence[tuple[str, str, bool]], root: Callable[[], typer.Typer]
) -> type[TyperGroup]:
    """A TyperGroup class (for ``typer.Typer(cls=...)``) that adds ``subcommands`` lazily.

    ``subcommands`` holds ``(module, command name, is_group)``; a module not installed is left
    out. The order is Typer's: single commands before groups, each in registration order
    (the root's own first). ``root`` returns the root Typer app (whose settings the
    subcommands get).
    """

    class LazyGroup(TyperGroup):
        def __init__(self, *, commands: Any = None, **attrs: Any) -> None:
            eager = dict(commands or {})
            present = [
                (module, name, is_group)
                for module, name, is_group in subcommands
                if importlib.util.find_spec(f"{package}.{module}") is not None
            ]
            pending = {
                name: command_loader(package, module, name, root()) for module, name, _ in present
            }
            eager_groups = [n for n, c in eager.items() if isinstance(c, TyperGroup)]
            order = [
                *(n for n in eager if n not in eager_groups),
                *(name for _, name, is_group in present if not is_group),
                *eager_groups,
                *(name for _, name, is_group in present if is_group),
            ]
            super().__init__(commands=LazyCommands(order, eager, pending), **attrs)

        def list_commands(self, ctx: Any) -> list[str]:
            return list(self.commands)

    return LazyGroup
