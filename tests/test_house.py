"""The house rules every change keeps (docs/development.md, Layout): no source file of 600 lines or more
anywhere in the project, and no import circle between the native crate's modules, file by file or folder by
folder (scripts/module_cycles.py; the add-on's own are tests/blender/test_layout.py). They run here, with
no Blender, so a change that breaks one fails in the first minute of the tests."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from module_cycles import cycles, folders, graph  # noqa: E402

SOURCES = ("native", "addon", "scripts", "tests")
SUFFIXES = {".rs", ".py", ".sh"}
LIMIT = 600


def _tracked():
    try:
        out = subprocess.run(["git", "ls-files", *SOURCES], cwd=ROOT, capture_output=True, text=True)
        if out.returncode == 0 and out.stdout.strip():
            return [ROOT / f for f in out.stdout.split()]
    except OSError:   # no git on this machine (the Windows Python under Wine)
        pass
    return [p for d in SOURCES for p in (ROOT / d).rglob("*")]   # or an export without .git


def test_no_source_file_reaches_600_lines():
    files = [p for p in _tracked() if p.suffix in SUFFIXES and p.is_file()]
    assert len(files) > 100, f"found only {len(files)} source files under {SOURCES}"
    long = {str(p.relative_to(ROOT)): n for p in files if (n := len(p.read_text(encoding="utf-8").splitlines())) >= LIMIT}
    assert not long, f"split these by concept (each under {LIMIT} lines): {long}"


def test_the_native_crate_has_no_import_circle():
    g = graph(ROOT / "native" / "src")
    assert len(g) > 40 and sum(map(len, g.values())) > 100, "the module graph came out nearly empty"
    top = folders(g)
    assert cycles(g) == [], f"modules that import each other: {cycles(g)}"
    assert cycles(top) == [], f"folders that import each other: {cycles(top)}"


def test_the_circle_check_finds_a_circle():
    # The check itself can fail: two modules naming each other form one circle.
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
