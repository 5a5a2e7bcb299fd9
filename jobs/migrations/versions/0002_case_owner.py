"""The owner of a case: the SHA-256 of the API token that submitted it (never the token).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-12
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("cases") as batch:
        batch.add_column(sa.Column("owner", sa.String(64), nullable=True))
    op.create_index("ix_cases_owner", "cases", ["owner"])


def downgrade() -> None:
    op.drop_index("ix_cases_owner", table_name="cases")
    with op.batch_alter_table("cases") as batch:
        batch.drop_column("owner")
