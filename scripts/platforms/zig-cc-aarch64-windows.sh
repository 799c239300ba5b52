#!/bin/sh
# The linker of the windows-arm64 build (aarch64-pc-windows-gnullvm): zig's clang with its own mingw-w64 and
# libunwind for ARM64 Windows, through maturin's `zig cc`. Not `maturin build --zig`, whose Windows export
# file names the entry point after the dotted module path (PyInit_stokes_cage._native) and breaks the link.
# rustc's own export list (a .def naming PyInit__native) comes as `-Wl,FILE.def`, which zig drops (and then
# exports every symbol); given as a plain input file, zig reads it. It also compiles mimalloc's C, whose
# build stamp (__DATE__) zig's clang refuses by default. Runs from scripts/platforms/wheel.sh.
for a in "$@"; do
  shift
  case "$a" in
    -Wl,*.def) set -- "$@" "${a#-Wl,}" ;;
    *) set -- "$@" "$a" ;;
  esac
done
exec "$STOKES_VENV/bin/maturin" zig cc -- -target aarch64-windows-gnu -Wno-error=date-time "$@"
