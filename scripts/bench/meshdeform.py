"""Times Blender's Mesh Deform bind (harmonic coordinates, Joshi et al. 2007) on an OBJ mesh and cage.
Run with a Python that has bpy (e.g. a venv with bpy==5.0.1):

    python scripts/bench_meshdeform.py MESH.obj CAGE.obj 4 5 6     # prints one JSON line per precision
"""
import json
import sys
import time

import numpy as np

from harness.blender import bpy
from harness.obj_text import read_obj as load_obj
from harness.timing import rss_mb


def make(name, v, f):
    me = bpy.data.meshes.new(name)
    me.from_pydata(v, [], f)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def main():
    mesh_path, cage_path, *precisions = sys.argv[1:]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    mv, mf = load_obj(mesh_path)
    cv, cf = load_obj(cage_path)
    mesh = make("mesh", mv, mf)
    cage = make("cage", cv, cf)
    for p in precisions:
        mod = mesh.modifiers.new("md", "MESH_DEFORM")
        mod.object = cage
        mod.precision = int(p)
        bpy.context.view_layer.objects.active = mesh
        mesh.select_set(True)
        before = rss_mb()
        t0 = time.perf_counter()
        with bpy.context.temp_override(object=mesh, active_object=mesh):
            bpy.ops.object.meshdeform_bind(modifier=mod.name)
        bpy.context.view_layer.update()
        dt = time.perf_counter() - t0
        after = rss_mb()
        # Affine test: rotate the cage 90 degrees about z and scale 1.3; compare with the same map of the mesh.
        dg = bpy.context.evaluated_depsgraph_get()
        rest = np.array(mv)
        R = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]) * 1.3
        for i, v in enumerate(cage.data.vertices):
            v.co = (R @ np.array(cv[i])).tolist()
        cage.data.update()
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        ev = mesh.evaluated_get(dg).data
        got = np.array([v.co[:] for v in ev.vertices])
        diag = np.linalg.norm(rest.max(0) - rest.min(0))
        err = np.linalg.norm(got - rest @ R.T, axis=1)
        for i, v in enumerate(cage.data.vertices):
            v.co = cv[i]
        cage.data.update()
        print(json.dumps({"precision": int(p), "grid": 2 ** int(p) + 2, "bind_s": dt, "rss_before_mb": before,
                          "rss_after_mb": after, "affine_max": float(err.max() / diag),
                          "affine_rms": float(np.sqrt((err ** 2).mean()) / diag)}), flush=True)
        mesh.modifiers.remove(mod)
