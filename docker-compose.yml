# The rubble service: redis (broker), db (PostgreSQL job store), api, and workers that scale out with
# `docker-compose up --scale worker=N` (N cases at once, each on its own MPI ranks: numerics.ranks).
# With `--profile slurm`, worker-slurm hands every case to a Slurm cluster instead (docs/deploy.md).
# Checked with `docker-compose config` (tests/test_deploy.py): no Docker engine runs on the development
# machines.
version: "3.8"

x-rubble-env: &rubble-env
  REDIS_URL: redis://redis:6379/0
  DATABASE_URL: postgresql://rubble:rubble@db:5432/rubble
  # The case folders. With the Slurm profile they must be on a filesystem the compute nodes share, at
  # the same path inside the containers and on the nodes: RUBBLE_DATA_SOURCE=RUBBLE_DATA_PATH=/shared/x.
  RUBBLE_DATA_DIR: ${RUBBLE_DATA_PATH:-/data}
  OMPI_ALLOW_RUN_AS_ROOT: "1"
  OMPI_ALLOW_RUN_AS_ROOT_CONFIRM: "1"
  OMPI_MCA_rmaps_base_oversubscribe: "1"
  OMPI_MCA_hwloc_base_binding_policy: none

services:
  redis:
    image: redis:7
    restart: unless-stopped

  db:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: rubble
      POSTGRES_PASSWORD: rubble
      POSTGRES_DB: rubble
    volumes:
      - pgdata:/var/lib/postgresql/data

  api:
    # Image built from ./Dockerfile (Debian 12 + LIGGGHTS + OpenMPI + rubble).
    build:
      context: .
      dockerfile: Dockerfile
    command: rubble serve
    environment:
      <<: *rubble-env
      RUBBLE_HOST: "0.0.0.0"
      # Access (docs/service.md "Access"): writes need one of these tokens (comma-separated, 16+
      # characters each); set them in the environment or an .env file, never in this file.
      RUBBLE_API_TOKENS: ${RUBBLE_API_TOKENS:?set RUBBLE_API_TOKENS to one or more API tokens}
      RUBBLE_READ_REQUIRES_TOKEN: ${RUBBLE_READ_REQUIRES_TOKEN:-false}
    ports:
      - "8000:8000"
    volumes:
      - ${RUBBLE_DATA_SOURCE:-data}:${RUBBLE_DATA_PATH:-/data}
    depends_on:
      - redis
      - db

  worker:
    # Same image as api; runs the simulations.
    build:
      context: .
      dockerfile: Dockerfile
    command: rubble worker
    environment: *rubble-env
    volumes:
      - ${RUBBLE_DATA_SOURCE:-data}:${RUBBLE_DATA_PATH:-/data}
    depends_on:
      - redis
      - db

  worker-slurm:
    # Same image; submits each case as a Slurm batch job (RUBBLE_EXECUTOR=slurm, jobs/slurm.py) from a
    # host that is a Slurm client: the cluster's slurm.conf and munge socket are mounted from it, and the
    # case folders live on a filesystem the compute nodes share (RUBBLE_DATA_SOURCE and RUBBLE_DATA_PATH,
    # above). One such worker follows one case at a time; scale it to keep more jobs in Slurm's queue.
    profiles: ["slurm"]
    build:
      context: .
      dockerfile: Dockerfile
    command: rubble worker
    environment:
      <<: *rubble-env
      RUBBLE_EXECUTOR: slurm
      RUBBLE_SLURM_PARTITION: ${RUBBLE_SLURM_PARTITION:-}
      RUBBLE_SLURM_ACCOUNT: ${RUBBLE_SLURM_ACCOUNT:-}
      RUBBLE_SLURM_SBATCH_ARGS: ${RUBBLE_SLURM_SBATCH_ARGS:-}
      SLURM_CONF: /etc/slurm/slurm.conf
    volumes:
      - ${RUBBLE_DATA_SOURCE:-data}:${RUBBLE_DATA_PATH:-/data}
      - /etc/slurm:/etc/slurm:ro
      - /run/munge:/run/munge
    depends_on:
      - redis
      - db

volumes:
  data:
  pgdata:
