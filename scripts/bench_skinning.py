"""Skin weights for game engines against the number of influences; the code is scripts/bench/skinning.py, `--help`
says how to run it."""
from bench.skinning import main

if __name__ == "__main__":
    raise SystemExit(main())
