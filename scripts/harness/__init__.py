"""What the scripts share, one module a job; importing the package imports nothing.

    paths        ROOT (the repository), SCRIPTS, DATA (../shared/data), OUT, BENCH_OUT, DOCS
    sandbox      a throwaway Blender user folder and the extension built and installed there (import it before bpy)
    scene_data   meshes into and out of a Blender scene as NumPy arrays
    obj_text     a standard-library OBJ reader, for Pythons without stokes_cage
    doc_section  rewrite one marked section of a Markdown page

The commands in scripts/ (`python scripts/NAME.py`) have scripts/ on sys.path by themselves, and the tests
through tests/conftest.py, so `from harness import ...` needs no path set-up.
"""
