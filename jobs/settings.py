"""Settings of the service and the worker, from the environment (pydantic-settings).

Every setting is read from ``RUBBLE_<NAME>`` (e.g. ``RUBBLE_DATA_DIR``); the database and broker URLs
also from the plain ``DATABASE_URL`` and ``REDIS_URL`` that docker-compose sets. :func:`load_settings`
validates them and raises :class:`SettingsError` with one line per problem.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from typing import Literal
from urllib.parse import urlsplit

from pydantic import AliasChoices, Field, SecretStr, ValidationError
from pydantic_settings import BaseSettings, SettingsConfigDict

from engine.cost import BONDED_RATE, UNBONDED_RATE  # the documented throughput of the estimate


def parse_tokens(raw: str) -> list[str]:
    """The tokens of ``RUBBLE_API_TOKENS``: comma- or whitespace-separated, empty entries dropped."""
    return [t for t in re.split(r"[\s,]+", raw) if t]


class SettingsError(ValueError):
    """Settings that cannot work; the message has one line per problem."""


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="RUBBLE_", extra="ignore")

    data_dir: Path = Field(Path("data"), description="Case folders (data_dir/cases/ID) and the SQLite file.")
    database_url: str | None = Field(
        None,
        validation_alias=AliasChoices("RUBBLE_DATABASE_URL", "DATABASE_URL"),
        description="sqlite:///PATH or postgresql://USER@HOST/DB; default sqlite under data_dir.",
    )
    redis_url: str = Field(
        "redis://127.0.0.1:6379/0",
        validation_alias=AliasChoices("RUBBLE_REDIS_URL", "REDIS_URL"),
        description="Celery broker.",
    )
    queue: str = Field("rubble", description="Celery queue the cases go to.")
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)

    # limits
    max_particles: int = Field(2_000_000, gt=0, description="Largest sheet accepted, particles.")
    max_ranks: int = Field(64, gt=0, description="Most MPI ranks a case may ask for.")
    max_run_wall_s: float = Field(
        48 * 3600.0, gt=0, description="Longest run allowed (estimated and enforced), s."
    )
    min_run_wall_s: float = Field(
        600.0, gt=0, description="Smallest time limit given to a run, whatever its estimate, s."
    )
    budget_factor: float = Field(4.0, ge=1, description="A run's time limit is this times its estimate.")
    max_bonds: int = Field(20_000_000, gt=0, description="Most bonds a sheet may have.")
    max_steps: int = Field(200_000_000, gt=0, description="Most time steps a run may take.")
    max_duration_s: float = Field(1000.0, gt=0, description="Longest simulated time, s.")
    max_frames: int = Field(5000, gt=0, description="Most particle frames a run may write.")
    max_sweep_points: int = Field(500, gt=0, description="Most points (cases) of one sweep.")
    max_body_bytes: int = Field(
        1_000_000, gt=0, description="Largest request body, bytes; larger ones get 413 before they are read."
    )
    page_limit: int = Field(200, gt=0, description="Largest page of GET /cases.")

    # access (service/security.py, docs/service.md "Access")
    api_tokens: SecretStr = Field(
        SecretStr(""),
        description="API tokens, comma-separated; empty: no tokens (anyone may write). Never logged.",
    )
    read_requires_token: bool = Field(False, description="Reads need a token too (when tokens are set).")

    # rates for the estimate
    # set, they are used as given; left unset, the estimate learns them from the deployment's finished
    # cases once there are enough (service/rates.py) and uses these defaults until then
    bonded_rate: float = Field(BONDED_RATE, gt=0, description="Bonded particle-steps/s per rank.")
    unbonded_rate: float = Field(UNBONDED_RATE, gt=0, description="Unbonded particle-steps/s per rank.")

    # liveness
    heartbeat_s: float = Field(
        2.0, gt=0, description="A running case writes progress and a heartbeat this often."
    )
    stale_after_s: float = Field(60.0, gt=0, description="A running case whose heartbeat is older is lost.")
    reap_interval_s: float = Field(5.0, gt=0, description="The API looks for lost cases this often.")
    max_attempts: int = Field(3, ge=1, description="Runs of a case (the first and its resumes) at most.")

    # where a case's solver runs (docs/deploy.md)
    executor: Literal["local", "slurm"] = Field(
        "local",
        description="local: mpirun on the worker's machine; slurm: a Slurm batch job (jobs/slurm.py).",
    )
    slurm_partition: str = Field("", description="Slurm partition of the jobs (empty: the default).")
    slurm_account: str = Field("", description="Slurm account charged (empty: the user's default).")
    slurm_nodes: int | None = Field(None, ge=1, description="Nodes per job (empty: as Slurm places them).")
    slurm_sbatch_args: str = Field("", description="More sbatch options for every job, e.g. '--qos=normal'.")
    slurm_poll_s: float = Field(1.0, gt=0, description="How often a job's state and output are read, s.")

    @property
    def db_url(self) -> str:
        """The SQLAlchemy URL (psycopg 3 for PostgreSQL)."""
        url = self.database_url or f"sqlite:///{(self.data_dir / 'rubble.db').resolve()}"
        for prefix in ("postgresql://", "postgres://"):
            if url.startswith(prefix):
                return "postgresql+psycopg://" + url[len(prefix) :]
        return url

    @property
    def tokens(self) -> list[str]:
        """The API tokens (empty: access control is off)."""
        return parse_tokens(self.api_tokens.get_secret_value())

    @property
    def cases_dir(self) -> Path:
        return self.data_dir / "cases"

    def check(self) -> list[str]:
        """Problems that stop the service from starting (empty when all is well)."""
        problems: list[str] = []
        try:
            self.data_dir.mkdir(parents=True, exist_ok=True)
            if not os.access(self.data_dir, os.W_OK):
                problems.append(f"data_dir {self.data_dir}: not writable (RUBBLE_DATA_DIR)")
        except OSError as exc:
            problems.append(f"data_dir {self.data_dir}: cannot create it: {exc.strerror} (RUBBLE_DATA_DIR)")
        scheme = urlsplit(self.db_url).scheme
        if scheme not in ("sqlite", "postgresql+psycopg"):
            problems.append(
                f"database URL {self.db_url!r}: use sqlite:///PATH or postgresql://USER@HOST/DB "
                "(RUBBLE_DATABASE_URL or DATABASE_URL)"
            )
        if urlsplit(self.redis_url).scheme not in ("redis", "rediss"):
            problems.append(
                f"redis URL {self.redis_url!r}: use redis://HOST:PORT/DB (RUBBLE_REDIS_URL or REDIS_URL)"
            )
        if self.stale_after_s <= 2 * self.heartbeat_s:
            problems.append(
                f"stale_after_s {self.stale_after_s:g} must exceed twice heartbeat_s {self.heartbeat_s:g}"
            )
        if self.min_run_wall_s > self.max_run_wall_s:
            problems.append("min_run_wall_s exceeds max_run_wall_s")
        if self.read_requires_token and not self.tokens:
            problems.append("RUBBLE_READ_REQUIRES_TOKEN is set but RUBBLE_API_TOKENS is empty")
        if self.executor == "slurm":
            missing = [c for c in ("sbatch", "scontrol", "scancel") if shutil.which(c) is None]
            if missing:
                problems.append(
                    f"RUBBLE_EXECUTOR=slurm but {', '.join(missing)} not found on PATH (install slurm-client)"
                )
            if "\n" in self.slurm_sbatch_args:
                problems.append("RUBBLE_SLURM_SBATCH_ARGS: one line of sbatch options")
        short = [t for t in self.tokens if len(t) < 16]
        if short:
            problems.append(f"RUBBLE_API_TOKENS: {len(short)} token(s) shorter than 16 characters")
        return problems


def load_settings(**overrides: object) -> Settings:
    """Settings from the environment (and ``overrides``), validated; raises :class:`SettingsError`."""
    try:
        settings = Settings(**overrides)  # type: ignore[arg-type]
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            name = ".".join(str(x) for x in err["loc"])
            got = "" if "token" in name else f" (got {err.get('input')!r})"
            lines.append(f"RUBBLE_{name.upper()}: {err['msg']}{got}")
        raise SettingsError("\n".join(lines)) from None
    problems = settings.check()
    if problems:
        raise SettingsError("\n".join(problems))
    return settings
