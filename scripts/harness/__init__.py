"""What the scripts share, one module a job (importing the package imports none of them).

    paths        ROOT (the repository), SCRIPTS, DATA (../shared/data), ARMADILLO, OUT, BENCH_OUT, DOCS
    sandbox      a throwaway Blender user folder, the extension built and installed there, an empty scene
    blender      bpy, imported after the sandbox: `from harness.blender import bpy`
    scene_data   meshes into and out of a Blender scene as NumPy arrays, the selection the bind operator reads
    render       the demos' stage (floor, sun, camera framed on a model or on its poses), Suzanne, a cage
                 wireframe, labelled contact sheets
    shapes       generated shapes: a box cage and its procedural poses (NumPy only)
    models       a model folder of the shipped data (mesh.obj, cage.obj, cage_deformed_NN.obj)
    timing       wall time, peak resident memory, a modifier's execution time over cage edits
    obj_text     a standard-library OBJ reader, for Pythons without stokes_cage
    doc_section  rewrite one marked section of a Markdown page

A command run as `python scripts/NAME.py` has scripts/ on sys.path by itself, and the tests have it through
tests/conftest.py, so `from harness import ...` needs no path set-up.

Python shows a DeprecationWarning only where the script's own code (__main__) raised it. The commands' code
lives in harness/, bench/ and demos/, all of which import this package, so it shows them there too: Blender's
notices of API it will remove stay in sight, as when each script held its own code.
"""
import warnings

warnings.filterwarnings("default", category=DeprecationWarning, module=r"(harness|bench|demos)\.")
