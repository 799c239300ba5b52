"""Field storage against grid storage and Mesh Deform in Blender; the code is scripts/bench/field.py, `--help`
says how to run it."""
from bench.field import main

if __name__ == "__main__":
    raise SystemExit(main())
