"""The native crate's module graph from its `crate::` paths, and every import circle in it.

    python scripts/module_cycles.py [native/src]

A module is a file (`a/b.rs` or `a/b/mod.rs` is `a::b`); an edge a -> b is any `crate::b...` path (a `use`
or an inline path) in a's file that names a module other than a itself, its own submodules, or its parent
folders (a folder's mod.rs declaring its children is not an import). Tests inside a file count too.
The same is checked between top-level modules (a folder and everything in it as one). Exits 1 and prints each strongly connected component of more than one module.
"""
import re
import sys
from pathlib import Path


def modules(src: Path) -> dict:
    """Module path -> its file's text, with `super::` paths rewritten as `crate::` paths (`super::*`, a
    test module's glob of its own file, is dropped)."""
    out = {}
    for f in sorted(src.rglob("*.rs")):
        parts = list(f.relative_to(src).with_suffix("").parts)
        if parts[-1] == "mod" or parts == ["lib"]:
            parts = parts[:-1]
        parent = "::".join(["crate"] + parts[:-1])
        text = f.read_text(encoding="utf-8").replace("super::*", "")
        out["::".join(parts)] = re.sub(r"\bsuper::", parent + "::", text)
    return out


def resolve(path: str, known) -> str:
    """The longest known module that `path` (a::b::Item) starts with."""
    parts = path.split("::")
    for k in range(len(parts), 0, -1):
        if "::".join(parts[:k]) in known:
            return "::".join(parts[:k])
    return ""


def uses(text: str):
    """Every crate path in a file, with `use crate::{a::x, b}` groups expanded one level."""
    text = re.sub(r"//[^\n]*", "", text)
    for m in re.finditer(r"crate::((?:\w+::)*)\{([^}]*)\}", text):
        for item in m.group(2).split(","):
            item = item.strip().split(" as ")[0]
            if item and item != "self":
                yield m.group(1) + item
            elif item == "self":
                yield m.group(1).rstrip(":")
    for m in re.finditer(r"crate::((?:\w+::)*\w+)", text):
        yield m.group(1)


def graph(src: Path) -> dict:
    mods = modules(src)
    g = {m: set() for m in mods}
    for m, text in mods.items():
        for p in uses(text):
            t = resolve(p, mods)
            if not t or t == m or t.startswith(m + "::") or (m.startswith(t + "::")) or (t == "" ):
                continue
            g[m].add(t)
    return g


def cycles(g: dict) -> list:
    """Tarjan's strongly connected components of more than one node."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in g:
        if v not in index:
            visit(v)
    return out


def folders(g: dict) -> dict:
    """The same graph between top-level modules (a folder and everything in it as one): mesh <-> voxel is a
    circle there even where no two files import each other."""
    top = {}
    for a, bs in g.items():
        top.setdefault(a.split("::")[0], set()).update(b.split("::")[0] for b in bs if b.split("::")[0] != a.split("::")[0])
    return top


if __name__ == "__main__":
    src = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "native" / "src")
    g = graph(src)
    top = folders(g)
    found = cycles(g) + [c for c in cycles(top) if c not in cycles(g)]
    g = {**g, **{k: v for k, v in top.items() if k not in g}} | {k: g.get(k, set()) | v for k, v in top.items()}
    for c in found:
        print("circle:", " <-> ".join(c))
        for a in c:
            print("   ", a, "->", ", ".join(sorted(b for b in g[a] if b in c)))
    print(f"{len(g)} modules, {sum(len(v) for v in g.values())} edges, {len(found)} circles")
    sys.exit(1 if found else 0)
