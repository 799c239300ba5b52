"""The main job: the extension in a sandboxed Blender, the posed frames rendered; the code is
scripts/demos/main_job.py, `--help` says how to run it."""
from demos.main_job import main

if __name__ == "__main__":
    raise SystemExit(main())
