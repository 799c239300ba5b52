"""libigl's biharmonic coordinates, the comparison's peer row (in .venv-peers); the code is
scripts/bench/peer_libigl.py, `--help` says how to run it."""
from bench.peer_libigl import main

if __name__ == "__main__":
    raise SystemExit(main())
