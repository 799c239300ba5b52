# Sourced by scripts/release.sh and scripts/test_windows.sh: the cross toolchain for the platforms other
# than Linux, from Debian's packages (shared/design/platforms.md in the project's notes has the trial build).
#
# rustup cannot fetch other targets' standard libraries here, so the Windows and macOS wheels are built by
# Debian's Rust (rustc-web, 1.96) with its standard library's source (rust-web-src) and `-Z build-std`,
# which RUSTC_BOOTSTRAP lets the stable compiler take. mingw-w64 links Windows, zig (the ziglang wheel in
# .venv) links macOS, llvm-objdump inspects the Mach-O files, wine64 runs the Windows tests.
CROSS_PACKAGES=(rustc-web cargo-web rust-web-src gcc-mingw-w64-x86-64 llvm wine wine64 unzip)
# Debian's rustc, not rustup's: rustup's cargo first on PATH makes maturin ask rustup about targets.
DEBIAN_RUST=/usr/bin

ensure_cross_toolchain() {
  local missing=()
  for p in "${CROSS_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
      echo "the cross toolchain needs Debian's packages: sudo apt-get install ${missing[*]}" >&2
      return 1
    fi
    say "installing Debian's ${missing[*]} (Rust 1.96 with its standard library's source, mingw-w64, llvm, wine: about 2 minutes)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  fi
  local rust_src
  rust_src=$("$DEBIAN_RUST/rustc" --print sysroot)/lib/rustlib/src/rust/library
  [ -d "$rust_src" ] || { echo "Debian's rustc has no standard library source at $rust_src (rust-web-src)" >&2; return 1; }
}

# The environment of a cross build: Debian's cargo first, std built from source, a target folder of its own
# (so the Linux build's artefacts, from rustup's compiler, are never rebuilt or clobbered).
cross_env() {
  # The venv first (maturin finds zig as `python3 -m ziglang`), then Debian's Rust before rustup's.
  export PATH="$PWD/.venv/bin:$DEBIAN_RUST:$PATH"
  export RUSTC_BOOTSTRAP=1 CARGO_UNSTABLE_BUILD_STD=std,panic_unwind
  export CARGO_TARGET_DIR="$PWD/target/cross"
  export CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc
}
