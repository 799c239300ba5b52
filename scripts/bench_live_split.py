"""Where the grid deformer's live update goes (node pass against gather); the code is scripts/bench/live_split.py,
`--help` says how to run it."""
from bench.live_split import main

if __name__ == "__main__":
    raise SystemExit(main())
