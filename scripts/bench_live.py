"""Live evaluation and baking in Blender against Mesh Deform; the code is scripts/bench/live.py, `--help` says how
to run it."""
from bench.live import main

if __name__ == "__main__":
    raise SystemExit(main())
