"""The armadillo's bind on the Linux and the Windows module side by side; the code is
scripts/bench/platform_bind.py, `--help` says how to run it."""
from bench.platform_bind import main

if __name__ == "__main__":
    raise SystemExit(main())
