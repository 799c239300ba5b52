#!/usr/bin/env bash
# Sets up and runs every test: Rust (unit, integration, doc) and Python (pytest on the installed wheel).
# Tests that need ../shared/data skip with a reason when it is absent; STOKES_REQUIRE_DATA=1 makes that a
# failure (CI sets it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --release --manifest-path native/Cargo.toml
.venv/bin/python -m pytest -q tests
