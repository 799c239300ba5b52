#!/usr/bin/env bash
# Sets up everything the project needs on a fresh machine: a Python 3.11 venv in .venv with maturin,
# numpy and pytest, then builds the native wheel (abi3, Python >= 3.11) and installs it there.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
command -v cargo >/dev/null || { echo "cargo not found: install Rust (https://rustup.rs) and run again" >&2; exit 1; }
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "maturin>=1.7,<2" "numpy>=1.24" "pytest>=7"
rm -f target/wheels/stokes_cage-*.whl
(cd native && ../.venv/bin/maturin build --release -i ../.venv/bin/python --quiet)
.venv/bin/python -m pip install -q --force-reinstall --no-deps target/wheels/stokes_cage-*.whl
.venv/bin/python -c "import stokes_cage; print('stokes_cage ready:', stokes_cage.__file__)"
