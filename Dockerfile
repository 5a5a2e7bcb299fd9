# rubble image: LIGGGHTS + OpenMPI + the rubble package and its native bond model.
# Used by docker-compose.yml for the api and worker services (slurm-client and munge: for worker-slurm).
FROM debian:12

ENV DEBIAN_FRONTEND=noninteractive \
    OMPI_ALLOW_RUN_AS_ROOT=1 \
    OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_rmaps_base_oversubscribe=1 \
    VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow \
    RUBBLE_NATIVE=/app/build/native/rubble-liggghts \
    PATH=/opt/venv/bin:$PATH

RUN apt-get update \
 && apt-get install -y --no-install-recommends \
        liggghts libliggghts-dev libopenmpi-dev openmpi-bin \
        cmake g++ make redis-server libegl1 libegl-mesa0 \
        python3 python3-venv python3-dev ca-certificates nodejs npm \
        slurm-client munge \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY . /app

RUN python3 -m venv /opt/venv \
 && pip install --no-cache-dir --upgrade pip setuptools wheel \
 && pip install --no-cache-dir . \
 && if [ -f engine/native/CMakeLists.txt ]; then \
        cmake -S engine/native -B build/native -DCMAKE_BUILD_TYPE=Release \
     && cmake --build build/native -j"$(nproc)"; \
    fi \
 && (cd web && npm ci --no-audit --no-fund)

VOLUME /data
EXPOSE 8000
CMD ["rubble", "serve"]
