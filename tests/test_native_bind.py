"""The Python module on the shared models: shapes, dtypes, errors, cancellation, GIL release, deform."""
import json
import os
import threading
import time

import numpy as np
import pytest

import stokes_cage as sc


def cube():
    v = np.array([[(i & 1), (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return v, f


@pytest.fixture(scope="module")
def armadillo(data):
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    mv, mf = sc.load_obj(data / "armadillo" / "mesh.obj")
    return cv, cf, mv, sc.bind(cv, cf, mv, method="stokes", resolution=32)


def test_load_obj_shapes(data):
    path = data / "armadillo" / "cage.obj"
    v, f = sc.load_obj(path)
    # Against a plain parse of the same file.
    lines = [ln.split() for ln in path.read_text().splitlines()]
    verts = np.array([[float(x) for x in ln[1:4]] for ln in lines if ln and ln[0] == "v"])
    faces = [[int(x.split("/")[0]) - 1 for x in ln[1:]] for ln in lines if ln and ln[0] == "f"]
    assert v.shape == (len(verts), 3) and v.dtype == np.float64 and np.array_equal(v, verts)
    assert [list(t) for t in f] == faces and all(len(t) == 3 for t in f)
    assert min(min(t) for t in f) == 0 and max(max(t) for t in f) == len(v) - 1


def test_bind_shapes_dtypes_and_report(armadillo):
    cv, cf, mv, b = armadillo
    assert b.weights.shape == (len(mv), len(cv)) and b.weights.dtype == np.float64
    assert b.weights.flags["C_CONTIGUOUS"]
    np.testing.assert_allclose(b.weights.sum(axis=1), 1.0, atol=1e-8)
    r = b.report
    json.dumps(r)  # JSON-serializable
    assert r["method"] == "stokes" and r["boundary"] == "mvc" and r["solver"] == "multigrid"
    assert r["unknowns"] == 4 * r["interior_nodes"] > 0
    assert r["tol"] == sc.DEFAULT_TOL == 1e-8 and r["rel_residual_max"] <= r["tol"]
    assert [s["name"] for s in r["stages"]] == ["validate", "voxelize", "boundary", "solve", "sample"]
    assert all(s["seconds"] >= 0 and s["peak_bytes"] > 0 for s in r["stages"])
    assert len(r["blocks"]) == -(-len(cv) // 8) and all(blk["iterations"] > 0 for blk in r["blocks"])   # blocks of 8 handles
    # Linear precision: the rest cage reproduces the mesh.
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    assert np.abs(sc.deform(b.weights, cv) - mv).max() / diag < 1e-8
    assert r["polished"] and r["linear_precision_defect"] < 1e-8  # the solve itself, before the polish


def test_faces_as_array_or_lists_give_the_same_weights(data):
    cv, cf = sc.load_obj(data / "sphere" / "cage.obj")
    mv, _ = sc.load_obj(data / "sphere" / "mesh.obj")
    a = sc.bind(cv, cf, mv, resolution=16).weights
    b = sc.bind(cv, np.array(cf, dtype=np.int32), mv.astype(np.float32), resolution=16).weights
    np.testing.assert_allclose(a, b, atol=1e-6)  # float32 points differ by their rounding only


def test_methods_and_solvers(data):
    cv, cf = sc.load_obj(data / "sphere" / "cage.obj")
    mv, _ = sc.load_obj(data / "sphere" / "mesh.obj")
    direct = sc.bind(cv, cf, mv, resolution=16, solver="direct").weights
    fast = sc.bind(cv, cf, mv, resolution=16, tol=1e-12).weights
    np.testing.assert_allclose(fast, direct, atol=1e-9)
    h = sc.bind(cv, cf, mv, method="harmonic", resolution=16)
    m = sc.bind(cv, cf, mv, method="mvc")
    assert h.report["method"] == "harmonic" and m.report["method"] == "mvc"
    assert (h.weights >= -1e-12).all()
    np.testing.assert_allclose(m.weights.sum(1), 1.0, atol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    (dict(method="bbw"), "unknown method"),
    (dict(boundary="neumann"), "unknown boundary"),
    (dict(solver="magic"), "unknown solver"),
    (dict(resolution=8), "16 to 256"),
    (dict(tol=0.0), "tol"),
])
def test_bad_options(kwargs, message):
    v, f = cube()
    with pytest.raises(sc.StokesCageError, match=message):
        sc.bind(v, f, [[0.5, 0.5, 0.5]], **kwargs)


def test_bad_inputs_name_the_problem():
    v, f = cube()
    with pytest.raises(sc.StokesCageError, match=r"not closed: edge .*loop has 4 edges.* 4 open edges in all"):
        sc.bind(v, f[1:], [[0.5, 0.5, 0.5]])
    with pytest.raises(sc.StokesCageError, match="shape \\(N, 3\\)"):
        sc.bind(v, f, [[0.5, 0.5]])
    with pytest.raises(sc.StokesCageError, match="empty"):
        sc.bind(v, f, np.zeros((0, 3)))
    with pytest.raises(sc.StokesCageError, match="mesh vertex 1 has a NaN"):
        sc.bind(v, f, [[0.5, 0.5, 0.5], [np.nan, 0, 0]])
    with pytest.raises(sc.StokesCageError, match="refers to vertex 9"):
        sc.bind(v, [[0, 2, 3, 9]] + f[1:], [[0.5, 0.5, 0.5]])
    with pytest.raises(sc.StokesCageError, match="No such file|cannot read"):
        sc.load_obj("/nonexistent/cage.obj")


def test_cancel_returns_promptly(data):
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    mv, _ = sc.load_obj(data / "armadillo" / "mesh.obj")
    seen = []

    def progress(f):
        seen.append(f)
        if f > 0.2:
            progress.stopped = time.perf_counter()
            return False
        return True

    with pytest.raises(sc.Cancelled):
        sc.bind(cv, cf, mv, resolution=64, progress=progress)
    latency = time.perf_counter() - progress.stopped
    assert latency < 0.5, f"cancel took {latency:.2f} s"
    assert seen == sorted(seen) or max(seen) <= 1.0
    assert len(seen) >= 2


def test_callback_exception_propagates():
    v, f = cube()

    def boom(_):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        sc.bind(v, f, [[0.5, 0.5, 0.5]], resolution=32, progress=boom)


def test_gil_is_released_during_bind(data):
    cv, cf = sc.load_obj(data / "sphere" / "cage.obj")
    mv, _ = sc.load_obj(data / "sphere" / "mesh.obj")
    ticks = [0]
    done = threading.Event()

    def spin():
        while not done.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    t = threading.Thread(target=spin)
    t.start()
    t0 = time.perf_counter()
    sc.bind(cv, cf, mv, resolution=48)
    elapsed = time.perf_counter() - t0
    done.set()
    t.join()
    # With the GIL held the thread could not have run at all during the bind.
    assert ticks[0] > 0.2 * elapsed / 0.001 * 0.1


def cpus_for_rayon() -> int:
    """The CPUs this process may use, as rayon sizes its pool: RAYON_NUM_THREADS if set, else the CPUs
    the process is allowed (its affinity on Linux, capped by a cgroup v2 CPU quota; the count on Windows)."""
    if os.environ.get("RAYON_NUM_THREADS", "0") != "0":
        return int(os.environ["RAYON_NUM_THREADS"])
    if not hasattr(os, "sched_getaffinity"):
        return os.cpu_count()
    cpus = len(os.sched_getaffinity(0))
    try:
        quota, period = open("/sys/fs/cgroup/cpu.max").read().split()
        if quota != "max":
            cpus = min(cpus, max(1, int(quota) // int(period)))
    except (OSError, ValueError):
        pass
    return cpus


def test_a_bind_on_a_python_thread_reports_progress_there_and_cancels(data):
    """As the add-on runs it (worker.py): the bind on a Python thread, progress called on that thread,
    a cancel from the main thread honoured; the pool is as wide as the CPUs the OS gives this process."""
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    mv, _ = sc.load_obj(data / "armadillo" / "mesh.obj")
    seen, stop, out = [], threading.Event(), {}

    def progress(f):
        seen.append((threading.get_ident(), f))
        return not stop.is_set()

    def work(**kw):
        try:
            out["binding"] = sc.bind(cv, cf, mv, resolution=24, progress=progress, **kw)
        except sc.Cancelled as e:
            out["cancelled"] = e

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert {who for who, _ in seen} == {t.ident} and seen[-1][1] == 1.0
    assert out["binding"].report["threads"] == cpus_for_rayon()
    seen.clear()
    t = threading.Thread(target=work, kwargs=dict(method="stokes"))
    t.start()
    while not seen and t.is_alive():
        time.sleep(0.001)
    stop.set()
    t.join(5.0)
    assert not t.is_alive() and "cancelled" in out


def test_shipped_poses_deform_where_the_cage_moved(armadillo, data):
    cv, cf, mv, b = armadillo
    poses = np.stack([sc.load_obj(p)[0] for p in sorted((data / "armadillo").glob("cage_deformed_*.obj"))])
    assert poses.shape == (10, len(cv), 3)
    stack = sc.deform(b.weights, poses)
    assert stack.shape == (10, len(mv), 3) and np.isfinite(stack).all()
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    for k, pose in enumerate(poses):
        np.testing.assert_allclose(stack[k], sc.deform(b.weights, pose), atol=1e-9)
        move = pose - cv
        l = int(np.argmax(np.linalg.norm(move, axis=1)))
        if np.linalg.norm(move[l]) < 1e-6 * diag:
            continue
        # The mesh vertices that depend most on the most-moved handle move with it.
        top = np.argsort(-b.weights[:, l])[:20]
        d = stack[k][top] - mv[top]
        assert (d @ move[l] > 0).all(), f"pose {k + 1}: vertices do not follow handle {l}"
        # Mesh vertices whose handles all stayed put stay put.
        still = np.linalg.norm(move, axis=1) < 1e-9
        if still.any():
            quiet = np.abs(b.weights[:, ~still]).sum(1) < 1e-6
            if quiet.any():
                assert np.abs(stack[k][quiet] - mv[quiet]).max() < 1e-6 * diag


def test_offset_form_makes_rest_pose_exact(armadillo):
    cv, cf, mv, b = armadillo
    rest = sc.deform(b.weights, cv, rest_points=mv, rest_cage=cv)
    np.testing.assert_array_equal(rest, mv)
    moved = sc.deform(b.weights, cv + [1.0, 2.0, 3.0], rest_points=mv, rest_cage=cv)
    np.testing.assert_allclose(moved - mv, np.broadcast_to([1.0, 2.0, 3.0], mv.shape), atol=1e-9)
    with pytest.raises(sc.StokesCageError, match="shape"):
        sc.deform(b.weights, cv[:5])


def test_outside_rules_and_memory_budget(data):
    v, f = cube()
    pts = [[0.5, 0.5, 0.5], [0.5, 0.5, 1.4]]
    b = sc.bind(v, f, pts, resolution=16, outside="fixed")
    assert b.outside.tolist() == [False, True] and b.outside.dtype == bool
    assert (b.weights[1] == 0).all() and abs(b.weights[0].sum() - 1) < 1e-9
    with pytest.raises(sc.StokesCageError, match="1 of 2 mesh vertices lie outside the cage"):
        sc.bind(v, f, pts, resolution=16, outside="refuse")
    with pytest.raises(sc.StokesCageError, match="all 1 mesh vertices lie outside"):
        sc.bind(v, f, [[3.0, 3.0, 3.0]], resolution=16)
    with pytest.raises(sc.StokesCageError, match="unknown outside rule"):
        sc.bind(v, f, pts, outside="ignore")
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    mv, _ = sc.load_obj(data / "armadillo" / "mesh.obj")
    with pytest.raises(sc.StokesCageError, match=r"over the memory budget of 0\.10 GB; use resolution \d+ or lower"):
        sc.bind(cv, cf, mv, resolution=128, memory_budget=100_000_000)


def test_a_panic_in_the_core_is_an_exception():
    with pytest.raises(sc.StokesCageError, match="internal error in stokes_cage: panic: deliberate test panic"):
        sc._native._panic_for_test()
    # and the module keeps working afterwards
    v, f = cube()
    assert abs(sc.bind(v, f, [[0.5, 0.5, 0.5]], method="mvc").weights.sum() - 1) < 1e-12


@pytest.mark.parametrize("model", ["cactus", "botijo", "arm"])
def test_open_multi_piece_and_high_genus_meshes_bind(data, model):
    cv, cf = sc.load_obj(data / model / "cage.obj")
    mv, _ = sc.load_obj(data / model / "mesh.obj")
    b = sc.bind(cv, cf, mv, resolution=32)
    assert np.isfinite(b.weights).all()
    np.testing.assert_allclose(b.weights.sum(1), 1.0, atol=1e-8)
    pose = sc.load_obj(data / model / "cage_deformed_01.obj")[0]
    assert np.isfinite(sc.deform(b.weights, pose)).all()


def test_the_default_is_projected_harmonic_and_exact():
    cv, cf = cube()
    pts = np.array([[0.2, 0.3, 0.7], [0.6, 0.1, 0.4], [0.5, 0.5, 0.5]])
    b = sc.bind(cv, cf, pts, resolution=16)
    assert b.report["method"] == "projected_harmonic" and b.report["polished"]
    # The report keeps the harmonic weights' own defect; the weights themselves are exact.
    assert b.report["linear_precision_defect"] > 1e-5
    assert np.abs(b.weights @ cv - pts).max() < 1e-12
    h = sc.bind(cv, cf, pts, method="harmonic", resolution=16)
    assert np.abs(b.weights - h.weights).max() == pytest.approx(b.report["polish_max_change"], rel=1e-9)
