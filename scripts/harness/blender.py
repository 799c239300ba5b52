"""Headless Blender in a throwaway user folder: `from harness.blender import bpy` in place of `import bpy`,
so that the sandbox (harness/sandbox.py) is made before Blender starts, whatever a script imports first."""
from harness import sandbox
import bpy

__all__ = ["bpy", "sandbox"]
