"""The bind benchmark on the armadillo; the code is scripts/bench/bind.py, `--help` says how to run it."""
from bench.bind import main

if __name__ == "__main__":
    raise SystemExit(main())
