#!/usr/bin/env bash
# Sets up and runs every test: Rust (unit, integration, doc) and Python (pytest on the installed wheel).
# Tests that need ../shared/data (or bpy) skip with a reason when it is absent; STOKES_REQUIRE_DATA=1 and
# STOKES_REQUIRE_BPY=1 make that a failure (CI sets both).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# Headless Blender for the extension tests (tests/blender); STOKES_REQUIRE_BPY=1 makes its absence fail.
.venv/bin/python -c "import bpy" 2>/dev/null || .venv/bin/python -m pip install -q "bpy==5.0.1"
# matplotlib draws the comparison's pictures (scripts/compare.py, run reduced by tests/test_compare.py).
.venv/bin/python -c "import matplotlib" 2>/dev/null || .venv/bin/python -m pip install -q "matplotlib>=3.7"
cargo test --release --manifest-path native/Cargo.toml
.venv/bin/python -m pytest -q tests
# Blender 4.2 LTS: the same extension tests in a second venv (its Python API differs from 5.0 in places).
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv42/bin/python ] || "$PY" -m venv .venv42
.venv42/bin/python -c "import bpy" 2>/dev/null || .venv42/bin/python -m pip install -q "bpy==4.2.*" "numpy>=1.24" "pytest>=7"
.venv42/bin/python -m pip install -q --force-reinstall --no-deps target/wheels/stokes_cage-*.whl
.venv42/bin/python -m pytest -q tests/blender
