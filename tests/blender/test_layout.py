"""The add-on's layout rules (issue 40), read from its source without running it:
- no import circle: no two modules import each other, directly or around a loop (imports inside functions
  count too);
- no module outside the storage registry (storages/) names a storage: no storage tag as a string, no test
  of a binding's "storage" entry; the rest ask the registry;
- every source file is under 600 lines;
- every storage module of storages/ defines one registered class, and the registry finds them all."""
import ast
from pathlib import Path

import pytest
from module_cycles import cycles

ADDON = Path(__file__).resolve().parents[2] / "addon" / "stokes_cage"
PACKAGE = "stokes_cage"
SOURCES = sorted(ADDON.rglob("*.py"))
# Every tag a binding's metadata may carry: today's storages' and the legacy Green storage's.
TAGS = {"DENSE", "GRID", "TOPK", "GREEN"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ADDON).with_suffix("").parts
    return ".".join((PACKAGE,) + (parts[:-1] if parts[-1] == "__init__" else parts))


MODULES = {module_name(p): p for p in SOURCES}


def imports(path: Path) -> set:
    """The add-on modules ``path`` imports (a name imported from a package counts as the submodule when
    there is one, else the package)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            base = f"{base}.{node.module}" if node.module else base
            for alias in node.names:
                out.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base)
    return {m for m in out if m in MODULES and m != name}


def test_no_import_circle():
    graph = {m: imports(p) for m, p in MODULES.items()}
    circles = cycles(graph)   # the same check as the native crate's (scripts/module_cycles.py)
    assert not circles, f"modules importing each other around a loop: {circles}"
    assert graph[f"{PACKAGE}.storage"] and graph[f"{PACKAGE}.binding"]   # the reader sees the imports


def test_no_storage_name_outside_the_registry():
    found = []
    for path in SOURCES:
        if "storages" in path.relative_to(ADDON).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and node.value in TAGS:
                found.append(f"{path.relative_to(ADDON)}:{node.lineno}: {node.value!r}")
            if isinstance(node, (ast.Compare, ast.Match)) and "Constant(value='storage')" in ast.dump(node):
                found.append(f"{path.relative_to(ADDON)}:{node.lineno}: tests the storage tag")   # meta["storage"] ==
    assert not found, "storage names tested outside storages/:\n" + "\n".join(found)


def test_every_source_file_is_under_600_lines():
    long = {str(p.relative_to(ADDON)): n for p in SOURCES if (n := len(p.read_text(encoding="utf-8").splitlines())) >= 600}
    assert not long, long


def test_the_registry_finds_every_storage_module(extension):
    import importlib
    storages = importlib.import_module(f"{extension}.storages")
    modules = {p.stem for p in (ADDON / "storages").glob("*.py")} - {"__init__", "base"}
    assert {type(s).__module__.rsplit(".", 1)[1] for s in storages.ALL} == modules
    assert [s.tag for s in storages.ALL] == ["FIELD", "DENSE", "GRID", "TOPK"]
    assert storages.FALLBACK.tag == "DENSE" and storages.DEFAULT.tag == "FIELD" and storages.PER_VERTEX.tag == "GRID"
    # Green coordinates saved as the storage "GREEN" (format 1) read as grid or dense storage with face terms.
    legacy = dict(storage="GREEN", cage_triangles=48)
    assert storages.of(dict(legacy, grid_nodes=9)).tag == "GRID" and storages.of(legacy).tag == "DENSE"
    assert storages.has_face_terms(legacy) and not storages.has_face_terms(dict(storage="GRID"))
    with pytest.raises(ValueError, match="unknown"):
        storages.of(dict(storage="FUTURE"))


def test_a_newer_storage_is_named_not_raised_where_the_panel_and_the_fit_ask(extension):
    # The panel describes a binding on every redraw and Fit Cage to Sequence asks first: a file bound by a
    # newer add-on, with a storage this one does not know, must read as such, not fail each redraw.
    import importlib
    storage = importlib.import_module(f"{extension}.storage")
    future = dict(storage="FUTURE", cage_vertices=8)
    assert storage.describe(future) == "storage 'FUTURE' of a newer Stokes Cage"
    assert "unknown to this version of Stokes Cage: update it" in storage.sequence_problem(future)
    assert storage.describe(dict(storage="TOPK", cage_vertices=8, top_k=4)).startswith("top 4")
