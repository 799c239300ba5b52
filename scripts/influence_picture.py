"""docs/influence.png, headless; the code is scripts/demos/influence.py, `--help` says how to run it."""
from demos.influence import main

if __name__ == "__main__":
    raise SystemExit(main())
