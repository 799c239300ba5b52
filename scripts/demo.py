"""Bind and write the posed frames as OBJ files, without Blender; the code is scripts/demos/obj_frames.py, `--help`
says how to run it."""
from demos.obj_frames import main

if __name__ == "__main__":
    raise SystemExit(main())
