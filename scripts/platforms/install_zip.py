"""Installs a built extension zip in this interpreter's Blender (a throwaway user folder) as an artist would,
with Blender's own `extensions.package_install_files`, and checks it works: the add-on enables, the wheel
Blender picked for this platform loads, a bind through the operator deforms the mesh as `stokes_cage.deform`
says when the cage moves. scripts/release.sh runs it on the all-platform zip in Blender 5.0 and 4.2.

    .venv/bin/python scripts/platforms/install_zip.py dist/stokes_cage-0.1.0.zip
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from harness import sandbox  # noqa: E402,F401  (before bpy: Blender reads the user folder as it starts)
from harness.blender import bpy  # noqa: E402
from harness.scene_data import evaluated_positions, mesh_object, select_for_bind, set_positions  # noqa: E402
from harness.shapes import box_cage  # noqa: E402

import addon_utils  # noqa: E402
import numpy as np  # noqa: E402


def main(zip_path: Path) -> int:
    bpy.ops.extensions.package_install_files(filepath=str(zip_path.resolve()), repo="user_default",
                                             enable_on_install=True)
    name = "bl_ext.user_default.stokes_cage"
    if addon_utils.check(name) != (True, True):
        raise SystemExit(f"{zip_path.name}: the extension did not enable in Blender {bpy.app.version_string}")
    import stokes_cage as sc
    bpy.ops.wm.read_homefile(use_empty=True)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.8, 0.8, (200, 3))
    mesh = mesh_object("Points", pts, [])
    cv, cf = box_cage((-1, -1, -1), (1, 1, 1), segs=(2, 2, 2))
    cage = mesh_object("Cage", cv, cf)
    select_for_bind(mesh, cage)
    if bpy.ops.object.stokes_cage_bind(resolution=16) != {"FINISHED"}:
        raise SystemExit("bind failed")
    posed = cv * np.array([1.3, 0.8, 1.0]) + np.array([0.0, 0.0, 0.2]) * cv[:, :1]
    set_positions(cage, posed)
    b = sc.bind(cv, cf, pts, resolution=16)
    err = float(np.abs(evaluated_positions(mesh) - sc.deform(b, posed)).max())
    if err > 1e-4:
        raise SystemExit(f"the live deformer is {err:.2e} from stokes_cage.deform")
    print(f"{zip_path.name} in Blender {bpy.app.version_string}: enabled, loaded {Path(sc._native.__file__).name}, "
          f"live deformer within {err:.1e} of stokes_cage.deform")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
