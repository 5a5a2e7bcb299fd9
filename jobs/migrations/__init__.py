"""Alembic migrations of the job database (a package so that they install with rubble)."""
