"""user accounts: passwords, disabled flag, roles (team)

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-22 08:30:00
"""

from collections.abc import Sequence

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    pass


def downgrade() -> None:
    pass
