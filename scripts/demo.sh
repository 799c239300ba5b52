#!/usr/bin/env bash
# The main job: set up, then bind and pose the embedded default (or the inputs given as arguments).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python scripts/demo.py "$@"
