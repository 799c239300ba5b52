"""Time and memory, measured the same way by every benchmark.

    with Cost() as c:                   # wall time and peak resident memory above the start
        sc.bind(...)
    c.seconds, c.peak_mb
    rss_mb(), rss_mb("VmHWM")           # this process's resident set, its high-water mark (MB)
    modifier_times(ob, cage_stretch(cage, co), 20)   # execution_time of ob's first modifier per cage edit
"""
import time


def rss_mb(field: str = "VmRSS") -> float:
    """This process's resident set (VmRSS) or its high-water mark (VmHWM), in MB, from /proc/self/status."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field):
                return int(line.split()[1]) / 1024
    return float("nan")


class Cost:
    """The wall time of a `with` block (`seconds`) and the process's peak resident memory above its resident set
    at the start (`peak_mb`). The peak is the process's high-water mark: it is the block's own only in a
    process that has not been larger before (scripts/compare.py runs each bind in a fresh one)."""

    def __enter__(self):
        self.before = rss_mb()
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.t0
        self.peak_mb = rss_mb("VmHWM") - self.before
        return False


def modifier_times(ob, edit, n):
    """The `execution_time` (s) of ob's first modifier after each of n edits: edit(k), then a depsgraph update."""
    from harness.blender import bpy
    times = []
    for k in range(n):
        edit(k)
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        times.append(ob.evaluated_get(dg).modifiers[0].execution_time)
    return times


def cage_stretch(cage, co):
    """The edit the live timings make: edit(k) sets the cage to its positions `co` stretched by
    1 + 0.01 (k mod 5) along z."""
    from harness.scene_data import set_positions

    def edit(k):
        c = co.copy()
        c[:, 2] *= 1.0 + 0.01 * (k % 5)
        set_positions(cage, c)
    return edit
