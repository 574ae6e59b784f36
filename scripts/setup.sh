#!/usr/bin/env bash
# Set up wildsim on a Debian machine with Python 3.11: the Debian packages for headless (EGL) rendering,
# a virtual environment in .venv/ with the locked dependencies (requirements.lock), and wildsim itself
# (editable: the package wildsim, with train/ and eval/ as wildsim.train and wildsim.eval, and the wildsim command).
# Re-running is cheap: each step is skipped when already done for the same lock file and pyproject.toml.
set -euo pipefail
cd "$(dirname "$0")/.."

# 1. Headless rendering through Mesa's EGL (apt, as root; skipped when the packages are present).
pkgs="libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0"
missing=""
for p in $pkgs; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
  echo "setup: installing Debian packages:$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

# 2. The virtual environment. pip installs, following pip's own configuration (pip.conf, PIP_FIND_LINKS,
#    PIP_EXTRA_INDEX_URL): the package index is the machine's choice, not this script's. For the CPU build of
#    torch 2.13.0 (no CUDA, ~200 MB instead of ~3 GB), configure pip with a find-links folder or an index that
#    carries the "+cpu" wheel before running this.
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  if command -v python3.11 >/dev/null 2>&1; then PY=python3.11; else PY=python3; fi
fi
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $("$PY" --version)"
  "$PY" -m venv .venv
fi
stamp=.venv/.wildsim-setup
want="$(cat requirements.lock pyproject.toml | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing requirements.lock into .venv"
  .venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.lock
  .venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
  echo "$want" > "$stamp"
fi
if .venv/bin/python -c "import importlib.util as u, sys; sys.exit(u.find_spec('triton') is None)"; then
  echo "setup: warning: triton is installed; it is unused on CPU and crashes with Mesa's GL: pip uninstall triton" >&2
fi
echo "setup: ready (.venv; .venv/bin/wildsim --help lists the tools)"
