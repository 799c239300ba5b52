"""Saved files of a release, for tests/blender/test_legacy_files.py: small scenes bound by the add-on of one
checkout with each storage, saved as compressed .blend files, and what each must evaluate to.

    .venv/bin/python scripts/make_legacy_fixtures.py --out tests/fixtures/legacy/blender50 [--checkout DIR]

--checkout names the checkout whose add-on binds (its addon/ and target/wheels, built and installed into a
throwaway Blender user folder by its own scripts/harness/sandbox.py; default: the checkout holding this
script). Run it with that checkout's venv, so the stokes_cage module that computes the references is the
same release. No ../shared data: a bumpy squashed sphere (244 vertices) in a 26-vertex box cage, with an
object transform, bound at resolution 16.

One file per case (CASES): dense, grid, top K, Green dense and through the grid, and two cages layered on
one mesh. In each the cage is left in a bend (not affine, so the weights matter). legacy.json records, per
file: the mesh and cage names, each binding's storage and metadata as the add-on wrote them, the mesh as
it was before the bind (vertex positions, attribute and object names: what Unbind must restore), each
cage's rest and saved pose, the evaluated positions at that pose in the writing Blender, and an independent
reference computed with the module's own stokes_cage.bind and stokes_cage.deform (top K: the K largest
weights renormalised, in NumPy), the panel's labels, and one cage vertex's weights for Show Influence.
The script refuses to write a file whose evaluation is off the reference by more than 1e-5 of the diagonal.
"""
import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

RESOLUTION = 16
TOP_K = 8
# name: the bindings, in order, as (cage, Bind operator options); "Top" is a box around the mesh's upper part.
CASES = {
    "dense": [("Box", dict(storage="DENSE"))],
    "grid": [("Box", dict(storage="GRID"))],
    "topk": [("Box", dict(storage="TOPK", top_k=TOP_K))],
    "green_dense": [("Box", dict(method="GREEN", storage="DENSE", outside="FIXED"))],
    "green_grid": [("Box", dict(method="GREEN", storage="GRID", outside="FIXED"))],
    "layered": [("Box", dict(storage="GRID")), ("Top", dict(method="STOKES", storage="DENSE", outside="FIXED"))],
}


def blob(segments=22, rings=12):
    """A bumpy sphere squashed per axis: vertices (N, 3) and faces (fans at the poles, quads between)."""
    th = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    ph = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    r = 1.0 + 0.08 * np.sin(3 * t) * np.cos(2 * p)
    ring = np.stack([r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t)], -1).reshape(-1, 3)
    verts = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]]) * [1.0, 0.7, 1.3]
    at = lambda i, j: 1 + i * segments + j % segments  # noqa: E731
    faces = [[0, at(0, j), at(0, j + 1)] for j in range(segments)]
    faces += [[at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)] for i in range(rings - 2) for j in range(segments)]
    faces += [[len(verts) - 1, at(rings - 2, j + 1), at(rings - 2, j)] for j in range(segments)]
    return verts, faces


def top_k_reference(weights, k):
    """The K largest weights of each row renormalised to sum to 1, as a dense (N, C) matrix (sorted, not
    partitioned: written apart from the add-on's own utils/topk.py)."""
    order = np.argsort(-weights, axis=1, kind="stable")[:, :k]
    kept = np.zeros_like(weights)
    np.put_along_axis(kept, order, np.take_along_axis(weights, order, axis=1), axis=1)
    return kept / kept.sum(1, keepdims=True)


def reference(cage_rest, cage_faces, rest, pose, options):
    """(deformed positions (N, 3), the dense vertex weights (N, C)) by the module alone."""
    import stokes_cage as sc
    method = options.get("method", "PROJECTED_HARMONIC")
    grid = options.get("storage") == "GRID" and method != "MVC"
    b = sc.bind(cage_rest, cage_faces, rest, method=method.lower(), resolution=RESOLUTION,
                outside=options.get("outside", "DEFORM").lower(), form="grid" if grid else "dense")
    if options.get("storage") == "TOPK":
        w = top_k_reference(b.weights, options["top_k"])
        return rest + w @ pose - w @ cage_rest, w
    return sc.deform(b, pose, rest_points=rest, rest_cage=cage_rest), b.weights


def panel_labels(bpy, mesh) -> list:
    """The label texts the add-on's sidebar panel draws for the mesh (a stand-in layout records them)."""
    ui = sys.modules["bl_ext.user_default.stokes_cage.ui"]
    texts = []

    class Recorder:   # every layout call returns it (rows, boxes, operator buttons); labels are kept
        def __getattr__(self, name):
            def call(*args, **kwargs):
                if name == "label":
                    texts.append(kwargs.get("text"))
                return self
            return call

    panel_cls = ui.VIEW3D_PT_stokes_cage
    drawers = {k: staticmethod(getattr(panel_cls, k)) for k in ("draw_binding", "draw_influence", "draw_capture")}
    panel = type("Stand", (), {"layout": Recorder(), **drawers})()
    context = type("Context", (), {"active_object": mesh, "window_manager": bpy.context.window_manager})()
    panel_cls.draw(panel, context)
    return [t for t in texts if t]


def floats(a) -> list:
    """An array as nested lists of floats: a float32 one to 9 significant digits (read back as float32, the
    same bits), a float64 one to 12 (a reference, compared to within 1e-5)."""
    a = np.asarray(a)
    digits = 9 if a.dtype == np.float32 else 12
    return np.vectorize(lambda x: float(f"{x:.{digits}g}"), otypes=[object])(a).tolist()


def write_case(bpy, name, bindings, out: Path) -> dict:
    from harness.scene_data import evaluated_positions, mesh_object, select_for_bind, set_positions
    from harness.shapes import box_cage, procedural_poses
    bpy.ops.wm.read_homefile(use_empty=True)
    verts, faces = blob()
    mesh = mesh_object("Blob", verts, faces)
    mesh.location, mesh.rotation_euler, mesh.scale = (1.0, -2.0, 0.5), (0.3, 0.0, 0.6), (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    lo, hi = verts.min(0), verts.max(0)
    boxes = {"Box": (lo * 1.25, hi * 1.25), "Top": ([lo[0] * 1.2, lo[1] * 1.2, 0.35 * hi[2]], hi * 1.2)}
    rest = np.empty(len(verts) * 3, dtype=np.float32)
    mesh.data.vertices.foreach_get("co", rest)
    rest = rest.reshape(-1, 3)
    record = dict(file=f"{name}.blend", mesh=mesh.name, rest=floats(rest),
                  attributes_before=sorted(a.name for a in mesh.data.attributes))
    cages = {}
    for cage_name, _ in bindings:
        if cage_name not in cages:
            cv, cf = box_cage(*boxes[cage_name], segs=(2, 2, 2))
            cages[cage_name] = mesh_object(cage_name, cv, cf)
            cages[cage_name].matrix_world = mesh.matrix_world.copy()
    record["objects_before"] = sorted(bpy.data.objects.keys())
    for cage_name, options in bindings:
        select_for_bind(mesh, cages[cage_name])
        result = bpy.ops.object.stokes_cage_bind(resolution=RESOLUTION, **options)
        if result != {"FINISHED"}:
            raise SystemExit(f"{name}: binding to {cage_name} returned {result}")
    storage = sys.modules["bl_ext.user_default.stokes_cage.storage"]
    metas = {m["cage"]: m for m in storage.bindings(mesh)}
    expected = rest.astype(np.float64)
    record["bindings"] = []
    for cage_name, options in bindings:
        cage, meta = cages[cage_name], metas[cage_name]
        cage_rest = np.array(list(meta["rest_cage"])).reshape(-1, 3)
        cage_faces = [list(p.vertices) for p in cage.data.polygons]
        pose = dict(procedural_poses(cage_rest))["bend" if cage_name == "Box" else "twist"]
        set_positions(cage, pose)
        moved, weights = reference(cage_rest, cage_faces, rest.astype(np.float64), pose, options)
        expected += moved - rest
        vertex = int(np.abs(weights).sum(0).argmax())
        meta_plain = json.loads(json.dumps(mesh[meta["key"]].to_dict(), default=lambda v: v.to_list()))
        record["bindings"].append(dict(
            cage=cage_name, storage=meta["storage"], options=options, method=meta["method"],
            modifier=meta["modifier"], prefix=meta["prefix"], helper=meta.get("nodes_object"),
            metadata={k: v for k, v in meta_plain.items() if k != "rest_cage"},
            cage_rest=floats(cage_rest), cage_pose=floats(np.asarray(pose, dtype=np.float32)),
            influence_vertex=vertex, influence=floats(weights[:, vertex])))
    evaluated = evaluated_positions(mesh)
    diag = float(np.linalg.norm(rest.max(0) - rest.min(0)))
    off = float(np.abs(evaluated - expected).max())
    if off > 1e-5 * diag or np.abs(expected - rest).max() < 1e-2 * diag:
        raise SystemExit(f"{name}: the add-on's evaluation is {off / diag:.1e} of the diagonal off the reference "
                         "(or the pose does not move the mesh): not written")
    record.update(diagonal=diag, evaluated=floats(evaluated.astype(np.float32)), expected=floats(expected),
                  max_off_reference=off, panel=panel_labels(bpy, mesh))
    path = out / record["file"]
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True)
    record.update(bytes=path.stat().st_size, sha256=hashlib.sha256(path.read_bytes()).hexdigest())
    print(f"{path.name}: {record['bytes'] / 1024:.0f} KB, {len(rest)} vertices, "
          f"{', '.join(b['cage'] + ' ' + b['storage'] for b in record['bindings'])}, "
          f"{off / diag:.1e} of the diagonal off the reference")
    return record


def git(checkout: Path, *args) -> str:
    return subprocess.run(["git", "-C", str(checkout), *args], capture_output=True, text=True).stdout.strip()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="the folder for the .blend files and legacy.json")
    ap.add_argument("--checkout", type=Path, default=Path(__file__).resolve().parents[1],
                    help="the checkout whose add-on binds (default: this one)")
    ap.add_argument("--only", nargs="*", choices=sorted(CASES), help="these cases only (default: all)")
    a = ap.parse_args()
    checkout = a.checkout.resolve()
    # Its harness, so the sandbox builds and installs its add-on (harness.paths.ROOT is that checkout).
    sys.path.insert(0, str(checkout / "scripts"))
    from harness import sandbox
    from harness.blender import bpy
    import stokes_cage
    if Path(sandbox.__file__).resolve().parents[2] != checkout:
        raise SystemExit(f"imported the harness of {sandbox.__file__}, not {checkout}'s")
    sandbox.install_extension()
    a.out.mkdir(parents=True, exist_ok=True)
    dirty = bool(git(checkout, "status", "--porcelain", "--", "addon", "native"))
    files = [write_case(bpy, name, CASES[name], a.out) for name in (a.only or CASES)]
    provenance = dict(commit=git(checkout, "rev-parse", "HEAD"), subject=git(checkout, "log", "-1", "--format=%s"),
                      addon_or_core_modified=dirty, blender=bpy.app.version_string,
                      stokes_cage=str(Path(stokes_cage.__file__).parent), resolution=RESOLUTION,
                      command=f"{Path(sys.executable).name} scripts/make_legacy_fixtures.py --out {a.out}"
                              + (f" --checkout {a.checkout}" if a.checkout != Path(__file__).resolve().parents[1] else ""))
    # One line per file's record (its arrays inline): small, and a remake's diff shows which files changed.
    text = "\n,".join(json.dumps(r) for r in files)
    (a.out / "legacy.json").write_text(f'{{"written_by": {json.dumps(provenance, indent=1)},\n"files": [\n{text}\n]}}\n')
    print(f"wrote {len(files)} files and legacy.json into {a.out} (add-on of {provenance['commit'][:7]}"
          f"{', modified' if dirty else ''}, Blender {provenance['blender']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
