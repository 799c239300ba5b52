"""The armadillo's bind on the Linux and the Windows module, timed side by side on this machine: the
Windows one in its own CPython under Wine (scripts/test_windows.sh sets it up in target/wine).

    .venv/bin/python scripts/bench_platform_bind.py --windows target/wine/python/python.exe [--rounds 5]

The two interpreters bind in turn, one round each at a time, so a slower spell of the machine falls on both;
each child times its own binds (the first, which maps the pages and starts the thread pool, is not counted).
Prints a Markdown table with the best and median seconds of each and the Windows/Linux ratio of the medians
(the target: at most 1.5), and writes bench_out/platform_bind.json.
"""
import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from harness.paths import ARMADILLO, BENCH_OUT, ROOT

TARGET = 1.5


def child(resolution: int, repeats: int) -> None:
    """Runs in either interpreter: times `repeats` binds after one warm-up, prints JSON."""
    import stokes_cage as sc
    d = ARMADILLO
    if not (d / "cage.obj").exists():
        sys.path.insert(0, str(ROOT / "tests"))
        from standin import write_standins
        d = write_standins(ROOT / "target" / "standin") / "armadillo"
    cv, cf = sc.load_obj(d / "cage.obj")
    mv, _ = sc.load_obj(d / "mesh.obj")
    sc.bind(cv, cf, mv, resolution=resolution)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        sc.bind(cv, cf, mv, resolution=resolution)
        times.append(time.perf_counter() - t)
    print(json.dumps({"times": times, "model": str(d.name), "points": len(mv), "platform": sys.platform}))


def run(cmd, env=None) -> dict:
    out = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env)
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if out.returncode != 0 or not lines:
        raise SystemExit(f"{cmd[0]} failed ({out.returncode}):\n{out.stdout}{out.stderr}")
    return json.loads(lines[-1])


@contextlib.contextmanager
def booted_wine(env):
    """A Wine server that stays up for every round, with the prefix's services booted and settled first.
    Without it each `wine` start boots wineserver, services.exe, winedevice.exe, explorer.exe and the rest
    again, and on 2 cores they ran beside the timed binds: perf found about a quarter of the Windows child's
    samples in those processes, none of which a Windows machine runs per process."""
    subprocess.run(["wineserver", "-p"], env=env)   # exits 2 where one is up already: that one serves
    try:
        # Its services outlive it: they must not hold a pipe of ours open (a run's output would never end).
        subprocess.run(["wineboot"], env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        settle()
        yield
    finally:
        subprocess.run(["wineserver", "-k"], env=env)


def settle(quiet_for: float = 2.0, at_most: float = 60.0, idle_share: float = 0.02) -> None:
    """Waits until Wine's own processes use at most `idle_share` of one core over `quiet_for` seconds (at
    most `at_most`). Not zero: a booted winedevice.exe keeps ticking at about 1% for good."""
    def busy() -> int:   # their CPU time so far, in clock ticks (100 a second)
        ticks = 0
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                parts = stat.read_text().rsplit(")", 1)
                name = parts[0].split("(", 1)[1]
            except (OSError, IndexError):
                continue
            if name.startswith(("wine", "services", "explorer", "plugplay", "svchost", "rpcss")) or ".exe" in name:
                fields = parts[1].split()
                ticks += int(fields[11]) + int(fields[12])   # utime + stime
        return ticks
    start = time.monotonic()
    while time.monotonic() - start < at_most:
        before = busy()
        time.sleep(quiet_for)
        if busy() - before <= idle_share * 100 * quiet_for:
            return


def winpath(p: Path) -> str:
    return "Z:" + str(p.resolve()).replace("/", "\\")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--windows", type=Path, help="the Windows python.exe (Wine)")
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=5, help="turns each interpreter takes")
    ap.add_argument("--repeats", type=int, default=2, help="timed binds per turn")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return child(a.resolution, a.repeats)
    if a.windows is None:
        raise SystemExit("--windows names the Windows python.exe: bash scripts/test_windows.sh sets it up")
    me = Path(__file__).resolve().parents[1] / "bench_platform_bind.py"
    args = ["--child", "--resolution", str(a.resolution), "--repeats", str(a.repeats)]
    wine_root = a.windows.resolve().parents[1]
    env = dict(os.environ, WINEPREFIX=str(wine_root / "prefix"), WINEDEBUG="-all", WINEARCH="win64",
               PYTHONPATH=winpath(wine_root / "site"))
    got = {"linux": [], "windows": []}
    with booted_wine(env):
        for _ in range(a.rounds):
            lin = run([sys.executable, str(me), *args])
            win = run(["wine", str(a.windows), winpath(me), *args], env)
            assert win["platform"] == "win32" and lin["platform"] == "linux", (win["platform"], lin["platform"])
            got["linux"] += lin["times"]
            got["windows"] += win["times"]
    med = {k: statistics.median(v) for k, v in got.items()}
    ratio = med["windows"] / med["linux"]
    print(f"The {lin['model']}'s bind ({lin['points']:,} points) at resolution {a.resolution}, "
          f"{a.rounds} rounds of {a.repeats} binds each, in turn:\n")
    print("| module | best s | median s |")
    print("|---|---|---|")
    for k in ("linux", "windows"):
        print(f"| {k} | {min(got[k]):.2f} | {med[k]:.2f} |")
    print(f"\nWindows / Linux (medians): {ratio:.2f} (target: at most {TARGET})")
    BENCH_OUT.mkdir(exist_ok=True)
    (BENCH_OUT / "platform_bind.json").write_text(json.dumps(
        {"resolution": a.resolution, "model": lin["model"], "times": got, "median": med, "ratio": ratio,
         "target": TARGET}, indent=1))
    if ratio > TARGET:
        # A benchmark, not a test (CI's machine is shared): it says so, and the exit status stays 0.
        print(f"the Windows module's bind is {ratio:.2f}x the Linux one's: above the {TARGET}x target", file=sys.stderr)
    return 0
