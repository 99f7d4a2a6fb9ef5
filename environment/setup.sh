#!/usr/bin/env bash
# Sets up the repository for headless runs: system packages, .venv, mw_lib, Jupyter kernel.
#
#   bash environment/setup.sh          # idempotent; a no-op (under a second) when nothing changed
#   MW_SETUP_FORCE=1 bash environment/setup.sh   # redo every step
#
# Steps:
#   1. system packages from environment/apt.txt that are missing (needs root and apt-get;
#      otherwise a warning names the missing packages and the setup goes on);
#   2. the virtual environment .venv at the repository root, with python3.11 (or python3 >= 3.11;
#      set PYTHON=/path/to/python to choose);
#   3. torch==2.13.0 first (so that nothing pulls a CUDA build; set MW_TORCH_INDEX_URL to take it
#      from another index, e.g. https://download.pytorch.org/whl/cpu), then
#      environment/requirements.txt, then mw_lib editable (`pip install -e .`);
#   4. the Jupyter kernel `mw_lib`, installed into .venv (--sys-prefix), which papermill uses.
# A stamp in .venv holds a hash of requirements.txt, apt.txt, pyproject.toml and this script;
# when it matches and the environment is intact, steps 2-4 are skipped.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ENV_DIR="$ROOT/environment"
VENV="$ROOT/.venv"
VPY="$VENV/bin/python"
STAMP="$VENV/.mw_setup.sha256"
KERNEL_NAME="mw_lib"
TORCH_PIN="torch==2.13.0"

log()  { printf '[setup] %s\n' "$*"; }
warn() { printf '[setup] WARNING: %s\n' "$*" >&2; }
die()  { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

# ---------------------------------------------------------------- 1. system packages
apt_packages() { sed -e 's/#.*//' -e 's/[[:space:]]//g' "$ENV_DIR/apt.txt" | grep -v '^$' || true; }

missing_apt_packages() {
    local pkg
    for pkg in $(apt_packages); do
        if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
            printf '%s\n' "$pkg"
        fi
    done
}

install_system_packages() {
    if ! command -v dpkg-query >/dev/null 2>&1; then
        warn "not a Debian system (no dpkg-query): install these yourself if missing: $(apt_packages | tr '\n' ' ')"
        return 0
    fi
    local missing
    missing="$(missing_apt_packages | tr '\n' ' ')"
    missing="${missing% }"
    if [ -z "$missing" ]; then
        log "system packages: all present"
        return 0
    fi
    if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
        warn "missing system packages: $missing"
        warn "install them with: sudo apt-get install -y $missing (videos, rendering or audio may fail without them)"
        return 0
    fi
    log "installing system packages: $missing"
    if ! { DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
           DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null; }; then
        warn "apt-get could not install: $missing (continuing without them)"
    fi
}

install_system_packages

# ---------------------------------------------------------------- 2-4. Python environment
setup_hash() {
    cat "$ENV_DIR/requirements.txt" "$ENV_DIR/apt.txt" "$ROOT/pyproject.toml" "$ENV_DIR/setup.sh" |
        sha256sum | cut -d' ' -f1
}

kernel_ok() {
    # The kernel spec exists in .venv and starts this venv's python.
    local spec="$VENV/share/jupyter/kernels/$KERNEL_NAME/kernel.json"
    [ -f "$spec" ] && grep -qF "\"$VPY\"" "$spec"
}

environment_ok() {
    [ -x "$VPY" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$(setup_hash)" ] && kernel_ok &&
        (cd /tmp && "$VPY" -c "import mw_lib, papermill" >/dev/null 2>&1)
}

if [ "${MW_SETUP_FORCE:-0}" != "1" ] && environment_ok; then
    log "environment up to date ($VENV)"
    exit 0
fi

pick_python() {
    local cand
    for cand in ${PYTHON:-} python3.11 python3; do
        if command -v "$cand" >/dev/null 2>&1 &&
           "$cand" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
            command -v "$cand"
            return 0
        fi
    done
    return 1
}

if [ ! -x "$VPY" ] || ! "$VPY" -c 'import sys' >/dev/null 2>&1; then
    PY="$(pick_python)" || die "no Python >= 3.11 found (tried ${PYTHON:-} python3.11 python3); set PYTHON=/path/to/python3.11"
    log "creating $VENV with $PY ($("$PY" --version 2>&1))"
    rm -rf "$VENV"
    "$PY" -m venv "$VENV" || die "could not create the venv with $PY (on Debian: apt-get install python3-venv)"
fi

pip_install() { "$VPY" -m pip install --disable-pip-version-check -q "$@"; }

if ! "$VPY" -c 'import torch, sys; sys.exit(not torch.__version__.startswith("2.13.0"))' >/dev/null 2>&1; then
    log "installing $TORCH_PIN (CPU build where the index offers it)"
    if [ -n "${MW_TORCH_INDEX_URL:-}" ]; then
        pip_install "$TORCH_PIN" --index-url "$MW_TORCH_INDEX_URL"
    else
        pip_install "$TORCH_PIN"
    fi
fi

log "installing environment/requirements.txt"
pip_install -r "$ENV_DIR/requirements.txt"

log "installing mw_lib (editable)"
pip_install -e "$ROOT"

log "registering the Jupyter kernel '$KERNEL_NAME' in $VENV"
"$VPY" -m ipykernel install --sys-prefix --name "$KERNEL_NAME" --display-name "Python (mw_lib)" >/dev/null

kernel_ok || die "kernel '$KERNEL_NAME' was not registered in $VENV/share/jupyter/kernels"
setup_hash > "$STAMP"
log "done: activate with '. .venv/bin/activate'; run 'make test' or 'make reproduce'"
