"""Where the live deformer's time goes; the code is scripts/bench/live_variants.py, `--help` says how to run it."""
from bench.live_variants import main

if __name__ == "__main__":
    raise SystemExit(main())
