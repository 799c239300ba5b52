#!/usr/bin/env bash
# Sets up and runs every test: Rust (unit, integration, doc) and Python (pytest on the installed wheel, with
# headless Blender 5.0 and 4.2 LTS), then names every test that did not run and why.
# Checks of the shipped models' own figures need ../shared/data: the Rust ones are #[ignore]d and run here
# with --include-ignored when it is there, the pytest ones skip with their reason when it is not.
# STOKES_REQUIRE_DATA=1 and STOKES_REQUIRE_BPY=1 make a missing ../shared/data or bpy a failure (CI sets both).
set -euo pipefail
cd "$(dirname "$0")/.."
say() { echo "test: $*" >&2; }
bash scripts/setup.sh
# matplotlib draws the comparison's pictures (scripts/compare.py, run reduced by tests/test_compare.py).
.venv/bin/python -c "import matplotlib" 2>/dev/null || .venv/bin/python -m pip install -q "matplotlib>=3.7"
logs=target/test-logs
rm -rf "$logs" && mkdir -p "$logs"
with_data=()
if [ -f ../shared/data/MANIFEST.json ]; then
  with_data=(--include-ignored)
elif [ "${STOKES_REQUIRE_DATA:-0}" = 1 ]; then
  echo "../shared/data is required (STOKES_REQUIRE_DATA=1) but missing" >&2
  exit 1
fi
source scripts/heartbeat.sh
say "compiling the Rust tests (release, with their own dependencies: about 7 minutes the first time)"
with_heartbeat "compiling the Rust tests" cargo test --release --manifest-path native/Cargo.toml --no-run
say "Rust tests"
cargo test --release --manifest-path native/Cargo.toml -- "${with_data[@]}" 2>&1 | tee "$logs/cargo.log"
say "pytest on Blender 5.0.1"
.venv/bin/python -m pytest -q -rs tests 2>&1 | tee "$logs/pytest-5.0.log"
# Blender 4.2 LTS: the same extension tests in a second venv (its Python API differs from 5.0 in places).
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv42/bin/python ] || "$PY" -m venv .venv42
if ! .venv42/bin/python -c "import bpy" 2>/dev/null; then
  say "installing bpy 4.2 LTS, numpy and pytest into .venv42 (about 350 MB to download)"
  .venv42/bin/python -m pip install -q "bpy==4.2.*" "numpy>=1.24" "pytest>=7"
fi
.venv42/bin/python -m pip install -q --force-reinstall --no-deps target/wheels/stokes_cage-*.whl
say "pytest on Blender 4.2 LTS"
.venv42/bin/python -m pytest -q -rs tests/blender 2>&1 | tee "$logs/pytest-4.2.log"
.venv/bin/python scripts/test_summary.py cargo="$logs/cargo.log" pytest-5.0="$logs/pytest-5.0.log" pytest-4.2="$logs/pytest-4.2.log"
