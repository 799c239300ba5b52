"""Everything side by side with Mesh Deform on every shipped model; the code is scripts/bench/compare.py, `--help`
says how to run it."""
from bench.compare import main

if __name__ == "__main__":
    raise SystemExit(main())
