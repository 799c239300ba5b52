"""Projected harmonic against Green coordinates, figures and docs/green_choice.png; the code is
scripts/demos/green_choice.py, `--help` says how to run it."""
from demos.green_choice import main

if __name__ == "__main__":
    raise SystemExit(main())
