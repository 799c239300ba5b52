"""A model folder as the shipped data lays it out: mesh.obj, cage.obj and its poses cage_deformed_NN.obj."""
from pathlib import Path


def load_model(folder: Path):
    """(mesh vertices, mesh faces, cage vertices, cage faces, poses), the poses as (name, cage vertices) in
    name order."""
    import stokes_cage as sc
    mv, mf = sc.load_obj(folder / "mesh.obj")
    cv, cf = sc.load_obj(folder / "cage.obj")
    poses = [(p.stem, sc.load_obj(p)[0]) for p in sorted(folder.glob("cage_deformed_*.obj"))]
    return mv, mf, cv, cf, poses
