#!/usr/bin/env bash
# Install everything rubble needs, skipping whatever is already present.
#   1. Debian packages (LIGGGHTS, OpenMPI, build tools, redis, EGL for headless rendering)
#   2. a virtualenv at .venv with the project installed editable with its dev extras
#   3. the native LIGGGHTS bond model built with CMake into build/native
# Safe to run repeatedly; prints nothing but a one-line summary when all is in place.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

PYTHON="${PYTHON:-python3}"
VENV=".venv"
STAMP="$VENV/.installed-stamp"
NATIVE_SRC="engine/native"
NATIVE_BUILD="build/native"
JOBS="${JOBS:-2}"

APT_PACKAGES=(
    liggghts libliggghts-dev
    libopenmpi-dev openmpi-bin
    cmake g++ make
    redis-server
    libegl1 libegl-mesa0
    chromium
)

log() { printf 'setup: %s\n' "$*"; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

# ------------------------------------------------------------------ 1. apt packages
apt_installed() {
    [[ "$(dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null || true)" == "installed" ]]
}

missing=()
for pkg in "${APT_PACKAGES[@]}"; do
    apt_installed "$pkg" || missing+=("$pkg")
done

if ((${#missing[@]})); then
    log "installing apt packages: ${missing[*]}"
    SUDO=()
    if [[ $EUID -ne 0 ]]; then
        command -v sudo >/dev/null 2>&1 || die "need root (or sudo) to install: ${missing[*]}"
        SUDO=(sudo -n)
    fi
    # env(1) so the settings survive sudo; NEEDRESTART_SUSPEND silences needrestart's prompt/noise.
    APT=("${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive NEEDRESTART_SUSPEND=1 apt-get)
    "${APT[@]}" update -qq
    "${APT[@]}" install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    for pkg in "${missing[@]}"; do
        apt_installed "$pkg" || die "apt package $pkg is still not installed"
    done
fi

# Optional: a Slurm of the tests' own (tests -k slurm) and docker-compose's config check. Installed where
# the machine allows; where not, those tests skip and say why.
OPTIONAL_PACKAGES=(slurm-wlm munge docker-compose)
optional=()
for pkg in "${OPTIONAL_PACKAGES[@]}"; do
    apt_installed "$pkg" || optional+=("$pkg")
done
if ((${#optional[@]})) && { [[ $EUID -eq 0 ]] || command -v sudo >/dev/null 2>&1; }; then
    SUDO=()
    [[ $EUID -ne 0 ]] && SUDO=(sudo -n)
    log "installing optional apt packages: ${optional[*]}"
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null 2>&1 || true
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive NEEDRESTART_SUSPEND=1 \
        apt-get install -y -qq --no-install-recommends "${optional[@]}" >/dev/null 2>&1 \
        || log "warning: could not install ${optional[*]}; the Slurm and docker-compose tests will skip"
fi

# ------------------------------------------------------------------ 2. virtualenv
if [[ ! -x "$VENV/bin/python" ]]; then
    "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
        || die "$PYTHON is $("$PYTHON" -V 2>&1); rubble needs Python >= 3.11 (set PYTHON=...)"
    log "creating virtualenv $VENV"
    "$PYTHON" -m venv "$VENV"
    rm -f "$STAMP"
fi

if [[ ! -f "$STAMP" || pyproject.toml -nt "$STAMP" ]]; then
    log "installing rubble and dev tools into $VENV (pip install -e '.[dev]')"
    "$VENV/bin/python" -m pip install -q -e '.[dev]'
    touch "$STAMP"
fi

# ------------------------------------------------------------------ 2b. web viewer libraries (npm)
if [[ -f web/package.json ]]; then
    if [[ ! -d web/node_modules || web/package.json -nt web/node_modules/.installed-stamp ]]; then
        command -v npm >/dev/null 2>&1 || die "npm is needed for the web viewer's libraries (web/package.json)"
        log "installing the web viewer's libraries (npm ci in web/)"
        (cd web && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
        touch web/node_modules/.installed-stamp
    fi
fi

# ------------------------------------------------------------------ 3. native bond model
if [[ ! -f "$NATIVE_SRC/CMakeLists.txt" ]]; then
    log "skipping native build: $NATIVE_SRC/CMakeLists.txt does not exist yet"
else
    mkdir -p "$NATIVE_BUILD"
    build_log="$NATIVE_BUILD/setup-build.log"
    if [[ ! -f "$NATIVE_BUILD/CMakeCache.txt" ]]; then
        log "configuring native build in $NATIVE_BUILD"
        if ! cmake -S "$NATIVE_SRC" -B "$NATIVE_BUILD" -DCMAKE_BUILD_TYPE=Release >"$build_log" 2>&1; then
            cat "$build_log" >&2
            rm -f "$NATIVE_BUILD/CMakeCache.txt"
            die "cmake configure failed (log above, also in $build_log)"
        fi
    fi
    # cmake --build re-runs the configure step by itself when CMakeLists.txt changes.
    if ! cmake --build "$NATIVE_BUILD" -j"$JOBS" >"$build_log" 2>&1; then
        cat "$build_log" >&2
        die "native build failed (log above, also in $build_log)"
    fi
fi

log "ok"
