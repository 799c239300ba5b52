#!/usr/bin/env bash
# The release: the native wheel for every platform Blender runs on that can be built here, and the
# extension zips, each validated by Blender's own extension CLI.
#
#   bash scripts/release.sh
#
# Builds linux-x64 (scripts/setup.sh, as the README's commands do), windows-x64 (x86_64-pc-windows-gnu,
# linked by mingw-w64), windows-arm64 (aarch64-pc-windows-gnullvm), macos-arm64 and macos-x64 (linked by
# zig), gathers the five wheels in target/platform-wheels and writes into dist/ one zip for all five
# platforms and one per platform
# (Blender's --split-platforms). Then it inspects the cross-built modules (tests/platforms/test_wheels.py)
# and the zips (tests/platforms/test_release.py), and installs the all-platform zip in Blender 5.0 and 4.2.
# On a fresh machine it installs Debian's cross toolchain first (root, apt): docs/development.md, Platforms.
# About 20 minutes on 2 cores the first time (four cross builds of 4 to 6 minutes), seconds when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
say() { echo "release: $*" >&2; }
source scripts/heartbeat.sh
source scripts/platforms/toolchain.sh
source scripts/platforms/wheel.sh
steps=()
step() {            # step NAME CMD...: runs CMD and keeps how long it took for the summary
  local name=$1 t0=$SECONDS
  shift
  say "$name"
  "$@"
  steps+=("$(printf '%-44s %4d s' "$name" $((SECONDS - t0)))")
}

step "setting up .venv and the linux-x64 wheel" bash scripts/setup.sh
step "the cross toolchain (Debian's Rust, mingw-w64, llvm)" ensure_cross_toolchain
WHEELS=target/platform-wheels
mkdir -p "$WHEELS"
rm -f "$WHEELS"/stokes_cage-*-manylinux*.whl "$WHEELS"/stokes_cage-*-linux_*.whl
cp target/wheels/stokes_cage-*.whl "$WHEELS"/
for target in x86_64-pc-windows-gnu aarch64-pc-windows-gnullvm aarch64-apple-darwin x86_64-apple-darwin; do
  step "the $target wheel (4 to 7 min the first time)" cross_wheel "$target" "$WHEELS"
done
ls -l "$WHEELS" >&2

build_zips() {
  rm -f dist/stokes_cage-*.zip
  .venv/bin/python scripts/build_extension.py --wheels "$WHEELS" --out dist
  .venv/bin/python scripts/build_extension.py --wheels "$WHEELS" --out dist --split-platforms
}
step "the extension zips (Blender's CLI validates each)" build_zips
ls -l dist/stokes_cage-*.zip >&2

inspect() {
  STOKES_PLATFORM_TESTS=1 STOKES_PLATFORM_WHEELS="$PWD/$WHEELS" STOKES_DIST="$PWD/dist" \
    .venv/bin/python -m pytest -q -rs -p no:cacheprovider tests/platforms/test_wheels.py tests/platforms/test_release.py
}
step "inspecting the wheels and zips" inspect

# Blender 4.2 LTS, as scripts/test.sh sets it up (a second venv).
ensure_venv42() {
  local py=${PYTHON:-python3.11}
  command -v "$py" >/dev/null || py=python3
  [ -x .venv42/bin/python ] || "$py" -m venv .venv42
  .venv42/bin/python -c "import bpy" 2>/dev/null || .venv42/bin/python -m pip install -q "bpy==4.2.*" "numpy>=1.24" "pytest>=7"
}
install_in_blender() {
  local all
  all=$(ls dist/stokes_cage-*.zip | grep -v -E -- '-(linux|windows|macos)_' | head -1)
  .venv/bin/python scripts/platforms/install_zip.py "$all"
  .venv42/bin/python scripts/platforms/install_zip.py "$all"
}
step "Blender 4.2 LTS in .venv42" ensure_venv42
step "installing the all-platform zip in Blender 5.0 and 4.2" install_in_blender

say "done: dist/ holds"
ls -1 dist/stokes_cage-*.zip | sed 's/^/  /' >&2
say "time per step:"
printf '  %s\n' "${steps[@]}" >&2
