# Sourced by scripts/release.sh and scripts/test_windows.sh (after toolchain.sh and heartbeat.sh):
# `cross_wheel TARGET OUT` builds the native module's abi3 wheel for one Rust target into OUT.
#   x86_64-pc-windows-gnu  windows-x64, linked by mingw-w64 (PyO3 links python3.dll by raw-dylib, so no
#                          Windows Python or import library is needed to build)
#   aarch64-apple-darwin   macos-arm64, linked by zig, minimum macOS 11.0 (Blender 4.2 and 5.0 need 11.2)
#   x86_64-apple-darwin    macos-x64, linked by zig, minimum macOS 10.12 (Blender needs 11.2)
#   aarch64-pc-windows-gnullvm  windows-arm64 (Blender 5.0+), linked by zig's clang with its ARM64 mingw-w64
#                          (zig-cc-aarch64-windows.sh), which also compiles mimalloc's C; llvm-ar archives it
cross_wheel() {
  local target=$1 out zig=() flags=() linker=
  out=$(realpath -m "$2")        # maturin runs in native/
  case "$target" in
    # Zig's Mach-O linker ignores rustc's list of exported symbols, so every Rust symbol would be exported;
    # hidden by default, only the C-level ones (#[no_mangle] extern "C": PyInit__native, a few of std's)
    # stay visible. rustc keeps C-export items at default visibility whatever this flag says.
    *-apple-darwin) zig=(--zig) flags=(-Zdefault-visibility=hidden) ;;
    x86_64-pc-windows-gnu) ;;
    aarch64-pc-windows-gnullvm) linker=$PWD/scripts/platforms/zig-cc-aarch64-windows.sh ;;
    *) echo "cross_wheel: no recipe for $target (see docs/development.md, Platforms)" >&2; return 1 ;;
  esac
  mkdir -p "$out"
  rm -f "$out"/stokes_cage-*-$(wheel_tag "$target").whl
  local var
  var=CARGO_TARGET_$(echo "$target" | tr a-z- A-Z_)_RUSTFLAGS
  (cross_env && { [ ${#flags[@]} = 0 ] || export "$var=${flags[*]}"; } \
     && { [ -z "$linker" ] || export "${var%_RUSTFLAGS}_LINKER=$linker" "CC_${target//-/_}=$linker" \
            "AR_${target//-/_}=llvm-ar" STOKES_VENV="$PWD/.venv"; } && cd native && with_heartbeat "building the $target wheel" \
     maturin build --release --target "$target" "${zig[@]}" --out "$out" 2>&1 | grep -v "^ *Compiling " >&2)
  ls "$out"/stokes_cage-*-$(wheel_tag "$target").whl >/dev/null
}

# The end of the wheel's file name for a target (its platform tag).
wheel_tag() {
  case "$1" in
    x86_64-pc-windows-gnu) echo win_amd64 ;;
    aarch64-pc-windows-gnullvm) echo win_arm64 ;;
    aarch64-apple-darwin) echo "macosx_*_arm64" ;;
    x86_64-apple-darwin) echo "macosx_*_x86_64" ;;
  esac
}
