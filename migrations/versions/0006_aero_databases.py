"""aerodynamic databases built from flight estimates

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-22 08:30:00
"""

from collections.abc import Sequence

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    pass


def downgrade() -> None:
    pass
