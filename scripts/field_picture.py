"""docs/field.png, headless; the code is scripts/demos/field.py, `--help` says how to run it."""
from demos.field import main

if __name__ == "__main__":
    raise SystemExit(main())
