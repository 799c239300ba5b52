"""The Stokes weights at loose tolerances against a tight solve; the code is scripts/bench/tolerance_scan.py,
`--help` says how to run it."""
from bench.tolerance_scan import main

if __name__ == "__main__":
    raise SystemExit(main())
