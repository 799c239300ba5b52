"""How exact Green coordinates are through the grid; the code is scripts/bench/green_grid.py, `--help` says how to
run it."""
from bench.green_grid import main

if __name__ == "__main__":
    raise SystemExit(main())
