"""Builds the installable extension zip into dist/ with Blender's own extension CLI.

    .venv/bin/python scripts/build_extension.py [--blender-python PYTHON_WITH_BPY] [--out DIR] [--split-platforms]
                                                [--wheels DIR]

Copies addon/stokes_cage to a staging folder, bundles the native wheels (every stokes_cage abi3 wheel in
target/wheels, built by scripts/setup.sh, or in --wheels DIR: scripts/release.sh gathers all five platforms'
wheels in target/platform-wheels), writes
blender_manifest.toml listing them and the platforms they cover, validates and builds with
bpy/<version>/scripts/addons_core/bl_pkg/cli/blender_ext.py. With --split-platforms Blender's CLI writes one
zip per platform (each with only its own wheel) instead of one for all.
"""
import argparse
import glob
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from harness.paths import ROOT


def find_cli(python: str) -> str:
    """Blender's extension CLI inside `python`'s bpy; SystemExit saying what to run if bpy is not there."""
    # Located without importing bpy (bpy.__file__ is not the package folder in every build).
    code = ("import importlib.util, glob, os, sys; s = importlib.util.find_spec('bpy'); "
            "s or sys.exit(3); d = os.path.dirname(s.origin); "
            "print(glob.glob(os.path.join(d, '*', 'scripts', 'addons_core', 'bl_pkg', 'cli', 'blender_ext.py'))[0])")
    run = subprocess.run([python, "-c", code], capture_output=True, text=True)
    if run.returncode == 3:
        raise SystemExit(f"{python} has no bpy (headless Blender), whose extension CLI builds the zip: run "
                         "`bash scripts/setup.sh` (it installs bpy==5.0.1 into .venv), or pass --blender-python a "
                         "Python that has bpy")
    if run.returncode != 0:
        raise SystemExit(f"could not find Blender's extension CLI in {python}'s bpy:\n{run.stderr}")
    return run.stdout.strip().splitlines()[-1]


def platforms(wheel: str) -> list:
    """Blender's platform names for a wheel's platform tag (a wheel may carry several, e.g. universal2)."""
    tag = Path(wheel).stem.split("-")[-1]
    out = set()
    for t in tag.split("."):
        if t.startswith(("manylinux", "musllinux", "linux")):
            out.add("linux-x64" if t.endswith("x86_64") else "linux-arm64" if t.endswith("aarch64") else None)
        elif t.startswith("win"):
            out.add("windows-x64" if t.endswith("amd64") else "windows-arm64" if t.endswith("arm64") else None)
        elif t.startswith("macosx"):
            if t.endswith(("arm64", "universal2")):
                out.add("macos-arm64")
            if t.endswith(("x86_64", "universal2")):
                out.add("macos-x64")
    out.discard(None)
    if not out:
        raise SystemExit(f"{Path(wheel).name}: platform tag {tag} is not one Blender supports")
    return sorted(out)


def glibc(wheel: str) -> tuple:
    """The oldest glibc a Linux wheel needs, from its tag (manylinux2014 is 2.17); 0 for other platforms."""
    tag = Path(wheel).stem.split("-")[-1]
    versions = [(2, 17) if t.startswith("manylinux2014") else tuple(map(int, m.groups()))
                for t in tag.split(".") for m in [re.match(r"manylinux_(\d+)_(\d+)_", t)] if m or t.startswith("manylinux2014")]
    return min(versions) if versions else (0, 0)


def choose(wheels: list) -> list:
    """One wheel per platform: for Linux the one that needs the oldest glibc (it installs on the most systems)."""
    best = {}
    for w in wheels:
        for p in platforms(w):
            if p not in best or glibc(w) < glibc(best[p]):
                best[p] = w
    return sorted(set(best.values()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--blender-python", default=sys.executable,
                    help="a Python interpreter with bpy installed (default: this one)")
    ap.add_argument("--out", type=Path, default=ROOT / "dist")
    ap.add_argument("--split-platforms", action="store_true", help="one zip per platform")
    ap.add_argument("--wheels", type=Path, default=ROOT / "target" / "wheels",
                    help="the folder of native wheels to bundle (default: target/wheels)")
    a = ap.parse_args()
    wheels = choose(glob.glob(str(a.wheels / "stokes_cage-*-abi3-*.whl")))
    if not wheels:
        print(f"no native wheel in {a.wheels}: run bash scripts/setup.sh (or scripts/release.sh) first", file=sys.stderr)
        return 1
    covered = sorted({p for w in wheels for p in platforms(w)})
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / "stokes_cage"
        shutil.copytree(ROOT / "addon" / "stokes_cage", stage, ignore=shutil.ignore_patterns("__pycache__", "wheels"))
        (stage / "wheels").mkdir()
        for w in wheels:
            shutil.copy(w, stage / "wheels")
        tmpl = (stage / "blender_manifest.toml.in").read_text()
        (stage / "blender_manifest.toml.in").unlink()
        manifest = (tmpl.replace("@WHEELS@", ", ".join(f'"./wheels/{Path(w).name}"' for w in wheels))
                        .replace("@PLATFORMS@", ", ".join(f'"{p}"' for p in covered)))
        (stage / "blender_manifest.toml").write_text(manifest)
        a.out.mkdir(parents=True, exist_ok=True)
        cli = find_cli(a.blender_python)
        subprocess.run([a.blender_python, cli, "validate", str(stage)], check=True)
        build = [a.blender_python, cli, "build", "--source-dir", str(stage), "--output-dir", str(a.out)]
        subprocess.run(build + (["--split-platforms"] if a.split_platforms else []), check=True)
    zips = sorted(a.out.glob("stokes_cage-*.zip"))
    print(f"built {', '.join(z.name for z in zips)} for {', '.join(covered)} ({', '.join(Path(w).name for w in wheels)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
