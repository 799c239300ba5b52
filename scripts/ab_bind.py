"""Two builds' Stokes bind timed side by side, alternating; the code is scripts/bench/ab_bind.py, `--help` says how
to run it."""
from bench.ab_bind import main

if __name__ == "__main__":
    raise SystemExit(main())
