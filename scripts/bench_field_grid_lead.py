"""The field's lookup as a volume grid (Blender 5.0) against the shipped gather tree; the code is
scripts/bench/field_grid_lead.py, `--help` says how to run it."""
from bench.field_grid_lead import main

if __name__ == "__main__":
    raise SystemExit(main())
