# The rubble service: redis (broker), db (PostgreSQL job store), api, and workers that scale out with
# `docker-compose up --scale worker=N`; every job may use several MPI ranks (numerics.ranks).
# Checked here with `docker-compose config` only: no Docker engine runs on the development machines.
version: "3.8"

x-rubble-env: &rubble-env
  REDIS_URL: redis://redis:6379/0
  DATABASE_URL: postgresql://rubble:rubble@db:5432/rubble
  RUBBLE_DATA_DIR: /data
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
      - data:/data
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
      - data:/data
    depends_on:
      - redis
      - db

volumes:
  data:
  pgdata:
