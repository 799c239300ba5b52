"""Main job: bind a mesh to a cage with Stokes coordinates and write the posed frames.

With no arguments it uses an embedded default the project makes itself (a bumpy capsule in a 2x2x4 box
cage, posed by procedural squash and stretch, bend and twist), so it runs on a fresh clone:

    .venv/bin/python scripts/demo.py                      # -> out/frame_00.obj ... and out/report.json
    .venv/bin/python scripts/demo.py --data ../shared/data/armadillo   # mesh.obj, cage.obj, cage_deformed_*.obj
    .venv/bin/python scripts/demo.py --mesh m.obj --cage c.obj --poses p1.obj p2.obj

Until the Blender extension renders frames, the frames are deformed OBJ files.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import stokes_cage as sc

from harness.shapes import box_cage, procedural_poses


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
         [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11],
         [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        f = [g for a, b, c in f for g in ([a, mid(a, b), mid(c, a)], [b, mid(b, c), mid(a, b)],
                                          [c, mid(c, a), mid(b, c)], [mid(a, b), mid(b, c), mid(c, a)])]
    return np.array(verts), np.array(f, dtype=np.int64)


def default_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A bumpy capsule, about 1 x 1 x 2."""
    u, f = icosphere(4)
    bumps = 1 + 0.08 * np.sin(5 * u[:, 0]) * np.cos(4 * u[:, 1]) + 0.05 * np.sin(7 * u[:, 2])
    p = u * bumps[:, None] * [0.45, 0.45, 0.5]
    p[:, 2] += np.sign(u[:, 2]) * 0.45 * np.abs(u[:, 2]) ** 0.5
    return p, f


def write_obj(path: Path, v: np.ndarray, faces) -> None:
    with open(path, "w") as fh:
        fh.writelines(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v)
        fh.writelines("f " + " ".join(str(int(i) + 1) for i in face) + "\n" for face in faces)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="folder with mesh.obj, cage.obj and cage_deformed_*.obj")
    ap.add_argument("--mesh", type=Path)
    ap.add_argument("--cage", type=Path)
    ap.add_argument("--poses", type=Path, nargs="*", default=[])
    ap.add_argument("--method", default="stokes", choices=["stokes", "harmonic", "mvc"])
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--out", type=Path, default=Path("out"))
    a = ap.parse_args(argv)

    if a.data:
        a.mesh, a.cage = a.data / "mesh.obj", a.data / "cage.obj"
        a.poses = sorted(a.data.glob("cage_deformed_*.obj"))
    if a.mesh and a.cage:
        mesh_v, mesh_f = sc.load_obj(a.mesh)
        cage_v, cage_f = sc.load_obj(a.cage)
        poses = [("rest", cage_v)] + [(p.stem, sc.load_obj(p)[0]) for p in a.poses]
        source = f"{a.mesh} in {a.cage}"
    else:
        mesh_v, mesh_f = default_mesh()
        lo, hi = mesh_v.min(0), mesh_v.max(0)
        pad = 0.08 * (hi - lo).max()
        cage_v, cage_f = box_cage(lo - pad, hi + pad)
        poses = procedural_poses(cage_v)
        source = "embedded default (bumpy capsule in a 2x2x4 box cage)"

    print(f"binding {len(mesh_v)} vertices to a {len(cage_v)}-vertex cage: {source}")
    last = [0.0]

    def progress(f):
        if f - last[0] >= 0.1 or f >= 1.0:
            last[0] = f
            print(f"  {100 * f:5.1f}%", flush=True)
        return True

    t0 = time.perf_counter()
    try:
        b = sc.bind(cage_v, cage_f, mesh_v, method=a.method, resolution=a.resolution, progress=progress)
    except sc.StokesCageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"bound in {time.perf_counter() - t0:.2f} s "
          f"({b.report.get('interior_nodes', 0)} interior nodes, {b.report.get('iterations_max', 0)} CG iterations)")
    for w in b.report["warnings"]:
        print("  warning:", w)

    a.out.mkdir(parents=True, exist_ok=True)
    stack = sc.deform(b.weights, np.stack([p for _, p in poses]), rest_points=mesh_v, rest_cage=cage_v)
    frames = []
    for k, ((name, pose), verts) in enumerate(zip(poses, stack)):
        path = a.out / f"frame_{k:02d}_{name}.obj"
        write_obj(path, verts, mesh_f)
        write_obj(a.out / f"cage_{k:02d}_{name}.obj", pose, cage_f)
        frames.append({"frame": k, "pose": name, "file": path.name, "finite": bool(np.isfinite(verts).all())})
        print(f"  wrote {path}")
    (a.out / "report.json").write_text(json.dumps({"source": source, "frames": frames, "bind": b.report}, indent=1))
    print(f"wrote {len(frames)} frames and {a.out / 'report.json'}")
    return 0
