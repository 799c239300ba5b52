"""The load test: every model at every resolution in one process; the code is scripts/bench/batch_bind.py, `--help`
says how to run it."""
from bench.batch_bind import main

if __name__ == "__main__":
    raise SystemExit(main())
