# Deployment sketch for the rubble service. The api and worker commands (`rubble serve`,
# `rubble worker`) arrive with issue 'Service and worker'; until then only redis and db start cleanly.
version: "3.8"

x-rubble-env: &rubble-env
  REDIS_URL: redis://redis:6379/0
  DATABASE_URL: postgresql://rubble:rubble@db:5432/rubble
  RUBBLE_DATA_DIR: /data
  OMPI_ALLOW_RUN_AS_ROOT: "1"
  OMPI_ALLOW_RUN_AS_ROOT_CONFIRM: "1"
  OMPI_MCA_rmaps_base_oversubscribe: "1"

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
    environment: *rubble-env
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
