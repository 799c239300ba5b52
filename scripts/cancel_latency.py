"""How fast a bind stops when cancelled; the code is scripts/bench/cancel_latency.py, `--help` says how to run
it."""
from bench.cancel_latency import main

if __name__ == "__main__":
    raise SystemExit(main())
