"""Blender's Mesh Deform bind, timed (with a Python that has bpy); the code is scripts/bench/meshdeform.py, its
docstring says how to run it."""
from bench.meshdeform import main

if __name__ == "__main__":
    raise SystemExit(main())
