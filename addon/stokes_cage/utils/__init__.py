"""Helpers that need no bpy: plain functions on NumPy arrays and numbers, tested by plain pytest
(tests/test_addon_utils.py) without Blender. Nothing here may import bpy or the add-on's bpy modules."""
