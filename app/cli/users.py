"""`ftdb users`: who may do what (roles), dashboard passwords; admins only, audited."""

from __future__ import annotations

import typer

from app.cli.common import JSON_OPTION, UsageError, emit, emit_mapping, open_catalog

app = typer.Typer(help="Add, list and change users and their roles (admins only).")

ROLE_HELP = "viewer (reads), engineer (ingests, labels, analyses), reviewer (accepts), admin."


def _password(name: str) -> str:
    """A new password typed twice (never an argument: it would stay in the shell history)."""
    first = typer.prompt(f"dashboard password for {name}", hide_input=True)
    second = typer.prompt("again", hide_input=True)
    if first != second:
        raise UsageError("the two passwords differ; nothing changed")
    return first


@app.command("add")
def add(
    name: str = typer.Argument(..., help="User name (on PostgreSQL: the database login)."),
    role: str = typer.Option("engineer", "--role", "-r", help=ROLE_HELP),
    login: str = typer.Option(
        None, "--login", help="SQLite: the OS login that may act under this name (FTDB_USER)."
    ),
    password: bool = typer.Option(
        False, "--password", help="Ask for a dashboard password (stored as an argon2 hash)."
    ),
) -> None:
    """Add a user; on PostgreSQL also their database role (LOGIN) and GRANTs (viewer:
    SELECT only)."""
    from ftdb.users import add_user

    cat = open_catalog()
    from ftdb.permissions import check

    check(cat, "users")  # refuse before asking for a password
    row = add_user(cat, name, role, login=login, password=_password(name) if password else None)
    typer.echo(f"user {row['name']} added as {row['role']}")


@app.command("list")
def list_(as_json: bool = JSON_OPTION) -> None:
    """List users: role, login, disabled, dashboard password set."""
    from ftdb.users import list_users

    cols = ["id", "name", "role", "login", "disabled", "password", "created_at"]
    emit(list_users(open_catalog()), as_json, cols, "users")


@app.command("set-role")
def set_role(
    name: str = typer.Argument(..., help="User name."),
    role: str = typer.Argument(..., help=ROLE_HELP),
) -> None:
    """Change a user's role (and their GRANTs on PostgreSQL)."""
    from ftdb.users import set_role as core_set_role

    row = core_set_role(open_catalog(), name, role)
    typer.echo(f"user {row['name']} is now {row['role']}")


@app.command("disable")
def disable(name: str = typer.Argument(..., help="User name.")) -> None:
    """Disable a user: their history stays, they change nothing (PostgreSQL: no LOGIN,
    read-only GRANTs)."""
    from ftdb.users import set_disabled

    set_disabled(open_catalog(), name, True)
    typer.echo(f"user {name} disabled")


@app.command("enable")
def enable(name: str = typer.Argument(..., help="User name.")) -> None:
    """Enable a disabled user again with their role."""
    from ftdb.users import set_disabled

    row = set_disabled(open_catalog(), name, False)
    typer.echo(f"user {name} enabled as {row['role']}")


@app.command("set-password")
def set_password(name: str = typer.Argument(..., help="User name.")) -> None:
    """Set a user's dashboard password (asked twice; stored as an argon2 hash)."""
    from ftdb.permissions import check
    from ftdb.users import set_password as core_set_password

    cat = open_catalog()
    check(cat, "users")
    core_set_password(cat, name, _password(name))
    typer.echo(f"dashboard password of {name} set")


@app.command("whoami")
def whoami(as_json: bool = JSON_OPTION) -> None:
    """Who this command acts as: name, real login, role, and what the role allows."""
    from ftdb.permissions import ACTIONS, acting_user, allows, login

    cat = open_catalog()
    with cat.session() as s:
        u = acting_user(cat, s)
        info = {
            "name": u.name,
            "login": login(cat),
            "role": u.role,
            "backend": cat.engine.dialect.name,
            "may": ", ".join(a for a in ACTIONS if allows(u.role, a)),
        }
    emit_mapping(info, as_json, title="you")
