"""Generate Cage and Fit Cage to Sequence, timed; the code is scripts/bench/capture.py, `--help` says how to run
it."""
from bench.capture import main

if __name__ == "__main__":
    raise SystemExit(main())
