"""Where things are: the repository and the folders the scripts read and write."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]      # the repository
SCRIPTS = ROOT / "scripts"                      # the commands (python scripts/NAME.py)
DATA = ROOT.parent / "shared" / "data"          # the shipped models: mesh.obj, cage.obj, cage_deformed_NN.obj each
ARMADILLO = DATA / "armadillo"
OUT = ROOT / "out"                              # the demos' pictures and scenes
BENCH_OUT = ROOT / "bench_out"                  # the benchmarks' JSON and Markdown
DOCS = ROOT / "docs"
