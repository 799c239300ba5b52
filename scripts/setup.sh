#!/usr/bin/env bash
# Sets up everything the project needs on a fresh machine: a Python 3.11 venv in .venv with maturin,
# numpy, pytest, the Zig toolchain (ziglang, a PyPI wheel), auditwheel and headless Blender (bpy 5.0.1, for
# building the extension with Blender's own CLI, the demo and the tests), then builds the native wheel
# (abi3, Python >= 3.11) for glibc 2.17 (manylinux2014, so Blender on RHEL/Rocky 8, Debian 11 and
# Ubuntu 20.04 takes it too) and installs it there. STOKES_NATIVE_WHEEL=1 builds for this machine's glibc
# instead (faster to set up, but the wheel only installs on systems at least as new).
set -euo pipefail
cd "$(dirname "$0")/.."
say() { echo "setup: $*" >&2; }
source scripts/heartbeat.sh
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
command -v cargo >/dev/null || { echo "cargo not found: install Rust (https://rustup.rs) and run again" >&2; exit 1; }
if [ ! -x .venv/bin/python ]; then
  say "creating .venv with $("$PY" --version 2>&1)"
  "$PY" -m venv .venv
fi
say "installing maturin, numpy, pytest, ziglang and auditwheel into .venv"
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "maturin>=1.7,<2" "numpy>=1.24" "pytest>=7" "ziglang>=0.13" "auditwheel>=6"
if ! .venv/bin/python -c "import bpy" 2>/dev/null; then
  say "installing bpy 5.0.1 (headless Blender: about 370 MB to download, 820 MB installed)"
  .venv/bin/python -m pip install -q "bpy==5.0.1"
fi
rm -f target/wheels/stokes_cage-*.whl
if [ "${STOKES_NATIVE_WHEEL:-0}" = 1 ]; then
  say "building the native wheel for this machine's glibc (Rust, release: 4 to 6 minutes the first time)"
  (cd native && with_heartbeat "building the wheel" ../.venv/bin/maturin build --release -i ../.venv/bin/python)
else
  say "building the native wheel for manylinux2014 / glibc 2.17 with Zig (Rust, release: 4 to 6 minutes the first time)"
  # maturin finds Zig as `python -m ziglang` through the venv's python on PATH.
  (cd native && export PATH="$PWD/../.venv/bin:$PATH" && with_heartbeat "building the wheel" \
     ../.venv/bin/maturin build --release --zig --compatibility manylinux2014 -i ../.venv/bin/python)
fi
say "installing $(basename target/wheels/stokes_cage-*.whl) into .venv"
.venv/bin/python -m pip install -q --force-reinstall --no-deps target/wheels/stokes_cage-*.whl
.venv/bin/python -c "import stokes_cage; print('stokes_cage ready:', stokes_cage.__file__)"
