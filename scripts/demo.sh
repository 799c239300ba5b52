#!/usr/bin/env bash
# The main job: set up (native wheel + headless Blender: scripts/setup.sh), then build and install the extension into a
# sandboxed Blender user folder, bind the embedded default (Suzanne in a generated cage), animate the cage
# and render the posed frames with Cycles to out/ (PNGs, contact sheet, demo.blend).
# Arguments go to scripts/render_demo.py, e.g. --data ../shared/data/armadillo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python scripts/render_demo.py "$@"
