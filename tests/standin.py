"""Models the tests make themselves, laid out like ../shared/data (mesh.obj, cage.obj, cage_deformed_NN.obj
per folder), so every test that reads a shipped model also runs on a user's clone, which has no
../shared. Each stand-in has the property its namesake is used for:

- ``armadillo``: a y-up creature (a bumpy body with arms, legs and a head, 6,000 vertices, about 100 units
  tall like the real one) in a 60-vertex generated cage, with 10 procedural poses (bends, twists, a
  squash, a stretch, raised arms);
- ``sphere``: a sphere of 642 vertices in a 14-vertex cage (a coarse cage, as the real sphere's);
- ``cactus``: an open mesh in three pieces (a trunk and two arms pushed into it, each a capped tube with
  a small hole), whose cage is one piece of genus 0;
- ``botijo``: a genus-1 surface (a torus);
- ``arm``: a bent cylinder, closed at both ends.

Besides them, ``write_elongated`` makes a Z-up capsule three times longer than it is high, lying along y
(facing -y, as ``--up-axis Z`` reads it) in a box cage, with poses that raise one end: a camera that looks
along a model's length, or frames only its rest pose, shows it badly (tests/blender/test_main_job.py).

Cages come from ``stokes_cage.generate_cage`` (closed, outward, around every vertex, tested in
native/tests/capture.rs), poses from smooth maps of the cage. Everything is deterministic.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import stokes_cage as sc


def uv_sphere(rings: int, segments: int):
    """Unit sphere, poles on ±y: vertices (N, 3) and faces (triangle fans at the poles, quads between)."""
    th = np.linspace(0, np.pi, rings + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    v = np.vstack([[0.0, 1.0, 0.0], ring, [0.0, -1.0, 0.0]])
    idx = lambda i, j: 1 + i * segments + (j % segments)  # noqa: E731
    faces = [[0, idx(0, j + 1), idx(0, j)] for j in range(segments)]
    for i in range(rings - 2):
        faces += [[idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)] for j in range(segments)]
    south = len(v) - 1
    faces += [[south, idx(rings - 2, j), idx(rings - 2, j + 1)] for j in range(segments)]
    return v, faces


def squashed_sphere_in_cage(rings: int, segments: int):
    """(cage vertices, cage faces, points): a coarse sphere cage (5 x 8, scaled 1.3) around the vertices of
    a finer, squashed and shifted sphere (``rings`` x ``segments``): the Python tests' small binding."""
    cv, cf = uv_sphere(5, 8)
    mv, _ = uv_sphere(rings, segments)
    return cv * 1.3, cf, mv * np.array([1.0, 0.8, 0.9]) + 0.05


def tube(length: float, radius: float, rings: int, segments: int, closed: bool, bottom_only: bool = False):
    """A cylinder along y from 0 to length; open-ended, capped with fans at both ends, or (bottom_only) at
    y = 0 only, a cup."""
    ys = np.linspace(0, length, rings)
    ph = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    y, p = np.meshgrid(ys, ph, indexing="ij")
    v = np.stack([radius * np.cos(p), y, radius * np.sin(p)], -1).reshape(-1, 3)
    idx = lambda i, j: i * segments + (j % segments)  # noqa: E731
    faces = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for i in range(rings - 1) for j in range(segments)]
    if closed or bottom_only:
        v = np.vstack([v, [0.0, 0.0, 0.0], [0.0, length, 0.0]])
        b, t = len(v) - 2, len(v) - 1
        faces += [[b, idx(0, j + 1), idx(0, j)] for j in range(segments)]
        if not bottom_only:
            faces += [[t, idx(rings - 1, j), idx(rings - 1, j + 1)] for j in range(segments)]
    return v, faces


def torus(major: float, minor: float, n: int, m: int):
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n, endpoint=False), np.linspace(0, 2 * np.pi, m, endpoint=False), indexing="ij")
    v = np.stack([(major + minor * np.cos(w)) * np.cos(u), minor * np.sin(w), (major + minor * np.cos(w)) * np.sin(u)], -1).reshape(-1, 3)
    idx = lambda i, j: (i % n) * m + (j % m)  # noqa: E731
    return v, [[idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)] for i in range(n) for j in range(m)]


def creature():
    """A y-up body with arms, legs, a head and ears: a sphere's radius shaped by smooth bumps."""
    v, f = uv_sphere(60, 100)
    r = np.ones(len(v))
    base = np.array([0.55, 1.0, 0.42])
    bumps = [((1, 0.35, 0), 0.9, 0.22), ((-1, 0.35, 0), 0.9, 0.22),          # arms
             ((0.35, -1, 0), 0.55, 0.16), ((-0.35, -1, 0), 0.55, 0.16),      # legs
             ((0, 1, 0), 0.25, 0.3), ((0.3, 1, 0.1), 0.35, 0.05), ((-0.3, 1, 0.1), 0.35, 0.05)]   # head, ears
    for d, a, s in bumps:
        d = np.asarray(d, float) / np.linalg.norm(d)
        r += a * np.exp(-np.sum((v - d) ** 2, 1) / s)
    r += 0.03 * np.sin(9 * v[:, 0]) * np.sin(7 * v[:, 1]) * np.cos(5 * v[:, 2])   # surface detail
    return 50.0 * v * r[:, None] * base, f


def poses_of(cv: np.ndarray, count: int) -> list:
    """Smooth, distinct cage poses: bends and twists about the up axis, a squash, a stretch, raised arms."""
    lo, hi = cv.min(0), cv.max(0)
    c, h = (lo + hi) / 2, (hi - lo).max()
    y = (cv[:, 1] - c[1]) / (hi[1] - lo[1])          # -0.5 .. 0.5 along the height
    side = (cv[:, 0] - c[0]) / (hi[0] - lo[0])
    out = []
    for k in range(count):
        p = cv.copy()
        kind, amount = k % 5, 1 + k // 5
        if kind == 0:    # bend sideways, more at the top
            p[:, 0] += 0.12 * amount * h * (y + 0.5) ** 2
        elif kind == 1:  # twist about the up axis
            a = 0.35 * amount * y
            x, z = p[:, 0] - c[0], p[:, 2] - c[2]
            p[:, 0], p[:, 2] = c[0] + x * np.cos(a) - z * np.sin(a), c[2] + x * np.sin(a) + z * np.cos(a)
        elif kind == 2:  # squash (volume kept)
            s = 1 - 0.12 * amount
            p = c + (p - c) * [1 / np.sqrt(s), s, 1 / np.sqrt(s)]
        elif kind == 3:  # raise the sides (arms)
            p[:, 1] += 0.15 * amount * h * np.clip(np.abs(side) - 0.2, 0, None)
        else:            # lean forward, more at the top
            p[:, 2] -= 0.1 * amount * h * (y + 0.5) ** 2
        out.append(p)
    return out


def capsule(length: float, radius: float, rings: int = 40, segments: int = 24):
    """A closed capsule along y, centred, tips at ±length/2, z up: vertices and outward faces, its rings
    evenly spaced along the profile so a bend of the straight part bends the mesh smoothly."""
    straight, arc = length - 2 * radius, np.pi * radius / 2
    s = np.linspace(0, 2 * arc + straight, rings + 2)[1:-1]              # the tips are vertices of their own
    back, front = s < arc, s > arc + straight
    y = np.where(back, -straight / 2 - radius * np.cos(s / radius), -straight / 2 + (s - arc))
    y = np.where(front, straight / 2 + radius * np.sin((s - arc - straight) / radius), y)
    rho = np.where(back, radius * np.sin(s / radius), radius)
    rho = np.where(front, radius * np.cos((s - arc - straight) / radius), rho)
    ph = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    v = np.stack([np.outer(rho, np.cos(ph)), np.repeat(y[:, None], segments, 1), np.outer(rho, np.sin(ph))], -1)
    v = np.vstack([[0.0, -length / 2, 0.0], v.reshape(-1, 3), [0.0, length / 2, 0.0]])
    idx = lambda i, j: 1 + i * segments + (j % segments)  # noqa: E731
    tip = len(v) - 1
    faces = [[0, idx(0, j), idx(0, j + 1)] for j in range(segments)]
    faces += [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for i in range(rings - 1) for j in range(segments)]
    faces += [[tip, idx(rings - 1, j + 1), idx(rings - 1, j)] for j in range(segments)]
    return v, faces


def raise_end(cv: np.ndarray, degrees: float, front: bool = True) -> np.ndarray:
    """The cage bent up about the x axis over its `front` (-y) or back half, the bend growing towards that
    end: a raised neck, or a raised tail."""
    lo, hi = cv.min(0), cv.max(0)
    sign = -1.0 if front else 1.0
    pivot = (lo[1] + hi[1]) / 2
    end = lo[1] if front else hi[1]
    a = np.radians(degrees) * np.clip((cv[:, 1] - pivot) / (end - pivot), 0, 1)
    dy, dz = cv[:, 1] - pivot, cv[:, 2] - lo[2]
    # Rotate (dy, dz) so the end rises: towards +z for both ends.
    turn = sign * a
    p = cv.copy()
    p[:, 1] = pivot + dy * np.cos(turn) - dz * np.sin(turn)
    p[:, 2] = lo[2] + dy * np.sin(turn) + dz * np.cos(turn)
    return p


def write_elongated(folder: Path) -> Path:
    """A Z-up capsule 3 units long and 1 high along y, in a 6 x 2 x 2 box cage, with four poses raising its
    ends (cage_deformed_01..04: neck up 35 and 70 degrees, tail up 35, both up 35); returns the folder."""
    from harness.shapes import box_cage
    folder.mkdir(parents=True, exist_ok=True)
    v, f = capsule(3.0, 0.5)
    cv, cf = box_cage(v.min(0) - 0.08, v.max(0) + 0.08, segs=(2, 6, 2))
    write_obj(folder / "mesh.obj", v, f)
    write_obj(folder / "cage.obj", cv, cf)
    poses = [raise_end(cv, 35), raise_end(cv, 70), raise_end(cv, 35, front=False),
             raise_end(raise_end(cv, 35), 35, front=False)]
    for k, p in enumerate(poses, 1):
        write_obj(folder / f"cage_deformed_{k:02d}.obj", p, cf)
    return folder


def write_obj(path: Path, v, faces) -> None:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(v)]
    lines += ["f " + " ".join(str(int(i) + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")


def write_model(folder: Path, v, faces, cage_target: int, poses: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    cv, cf = sc.generate_cage(v, faces, target_vertices=cage_target)
    write_obj(folder / "mesh.obj", v, faces)
    write_obj(folder / "cage.obj", cv, cf)
    for k, p in enumerate(poses_of(cv, poses), 1):
        write_obj(folder / f"cage_deformed_{k:02d}.obj", p, cf)


def write_standins(root: Path) -> Path:
    """Writes every stand-in model under root (skips the work if they are there already); returns root."""
    if (root / "STANDIN.json").exists():
        return root
    write_model(root / "armadillo", *creature(), cage_target=60, poses=10)
    sv, sf = uv_sphere(20, 32)
    write_model(root / "sphere", 50.0 * sv, sf, cage_target=14, poses=1)
    def holed(piece):                              # closed tubes with one cap triangle missing: open meshes
        pv, pf = piece
        return pv, pf[:-1]

    trunk = holed(tube(60.0, 7.0, 16, 20, closed=True))
    arms = []
    for height, sign in ((22.0, 1.0), (36.0, -1.0)):
        av, af = holed(tube(24.0, 4.5, 8, 16, closed=True))      # pushed 5 units into the trunk
        arms.append((np.column_stack([sign * (av[:, 1] + 2.0), height + av[:, 0], av[:, 2]]),
                     [face[::-1] for face in af] if sign < 0 else af))
    v, f = [], []
    for pv, pf in [trunk] + arms:                  # three separate pieces that overlap: open, three pieces
        base = sum(len(x) for x in v)
        f += [[i + base for i in face] for face in pf]
        v.append(pv)
    write_model(root / "cactus", np.vstack(v), f, cage_target=40, poses=1)
    write_model(root / "botijo", *torus(40.0, 14.0, 48, 24), cage_target=40, poses=1)
    av, af = tube(100.0, 12.0, 40, 24, closed=True)
    bend = av[:, 1] / 100.0
    av[:, 0] += 25.0 * bend ** 2                         # an arm, gently bent
    write_model(root / "arm", av, af, cage_target=40, poses=1)
    (root / "STANDIN.json").write_text(json.dumps({"made_by": "tests/standin.py", "models": sorted(
        p.name for p in root.iterdir() if p.is_dir())}))
    return root
