"""A plain OBJ reader for the scripts that run where `stokes_cage` is not installed (the Mesh Deform bench
in a Blender Python, the libigl peer in .venv-peers): standard library only.

    v, f = read_obj("mesh.obj")     # vertices as [x, y, z] lists, faces as 0-based index lists
"""


def read_obj(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                v.append([float(x) for x in t[1:4]])
            elif t[0] == "f":
                f.append([int(c.split("/")[0]) - 1 for c in t[1:]])
    return v, f
