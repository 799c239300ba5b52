"""Builds the installable extension zip into dist/ with Blender's own extension CLI.

    .venv/bin/python scripts/build_extension.py --blender-python /path/to/python-with-bpy

Copies addon/stokes_cage to a staging folder, bundles the native wheel (target/wheels, built by
scripts/setup.sh), writes blender_manifest.toml listing it, validates and builds with
bpy/<version>/scripts/addons_core/bl_pkg/cli/blender_ext.py.
"""
import argparse
import glob
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def find_cli(python: str) -> str:
    # Located without importing bpy (bpy.__file__ is not the package folder in every build).
    code = ("import importlib.util, glob, os; d = os.path.dirname(importlib.util.find_spec('bpy').origin); "
            "print(glob.glob(os.path.join(d, '*', 'scripts', 'addons_core', 'bl_pkg', 'cli', 'blender_ext.py'))[0])")
    return subprocess.run([python, "-c", code], check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--blender-python", required=True, help="a Python interpreter with bpy installed")
    ap.add_argument("--out", type=Path, default=ROOT / "dist")
    a = ap.parse_args()
    wheels = sorted(glob.glob(str(ROOT / "target" / "wheels" / "stokes_cage-*-abi3-*.whl")))
    if not wheels:
        print("no native wheel in target/wheels: run bash scripts/setup.sh first", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / "stokes_cage"
        shutil.copytree(ROOT / "addon" / "stokes_cage", stage, ignore=shutil.ignore_patterns("__pycache__", "wheels"))
        (stage / "wheels").mkdir()
        shutil.copy(wheels[-1], stage / "wheels")
        tmpl = (stage / "blender_manifest.toml.in").read_text()
        (stage / "blender_manifest.toml.in").unlink()
        (stage / "blender_manifest.toml").write_text(tmpl.replace("@WHEELS@", f'"./wheels/{Path(wheels[-1]).name}"'))
        a.out.mkdir(parents=True, exist_ok=True)
        cli = find_cli(a.blender_python)
        subprocess.run([a.blender_python, cli, "validate", str(stage)], check=True)
        subprocess.run([a.blender_python, cli, "build", "--source-dir", str(stage), "--output-dir", str(a.out)], check=True)
    zips = sorted(a.out.glob("stokes_cage-*.zip"))
    print(f"built {zips[-1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
