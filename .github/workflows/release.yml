# Release build for a CI with Windows and macOS runners (GitHub Actions). NOT RUN HERE: these machines
# have no Rust standard library for Windows or macOS, so only linux-x64 is built and tested locally
# (bash scripts/setup.sh). maturin builds natively on each runner; the last job bundles every wheel into
# one extension zip per platform with Blender's own CLI.
name: release
on:
  push:
    tags: ["v*"]
  workflow_dispatch:

jobs:
  wheels:
    strategy:
      matrix:
        include:
          - os: ubuntu-latest     # manylinux2014 via Zig, as scripts/setup.sh does
            args: --zig --compatibility manylinux2014
          - os: windows-latest
            args: ""
          - os: macos-latest      # arm64 and x86_64 in one universal2 wheel
            args: --target universal2-apple-darwin
    runs-on: ${{ matrix.os }}
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - uses: dtolnay/rust-toolchain@stable
        with:
          targets: ${{ matrix.os == 'macos-latest' && 'aarch64-apple-darwin,x86_64-apple-darwin' || '' }}
      - run: python -m pip install "maturin>=1.7,<2" ziglang
      - run: maturin build --release ${{ matrix.args }} --out target/wheels
        working-directory: native
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-${{ matrix.os }}
          path: native/target/wheels/*.whl

  extension:
    needs: wheels
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - uses: actions/download-artifact@v4
        with:
          path: target/wheels
          merge-multiple: true
      - run: python -m pip install "bpy==5.0.1"
      - run: python scripts/build_extension.py --blender-python python --split-platforms
      - uses: actions/upload-artifact@v4
        with:
          name: extension
          path: dist/*.zip
