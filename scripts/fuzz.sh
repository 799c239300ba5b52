#!/usr/bin/env bash
# Runs the mutation fuzzer (OBJ reader + whole bind) for a bounded time: bash scripts/fuzz.sh [SECONDS] [SEED]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --quiet --manifest-path native/Cargo.toml --example fuzz -- "${1:-60}" "${2:-11400714819323198485}"
