"""The add-on's storages, as a registry: one class per storage (a module of this package each), keyed by
the tag a binding's metadata stores as ``obj["stokes_cage"]["storage"]``. Bind, Unbind, Bake, Show
Influence, the capture tools and the panel ask this registry; none of them tests a storage's name.

A storage says what it writes on the mesh and on a hidden helper object, how it reads the dense weights,
face terms and rest term back, which tree evaluates it (nodes/), what Show Influence sums and how the
panel describes it (``base.Storage``). Face terms (Green coordinates') are a property of the binding
(``has_face_terms``), held by whichever storage can hold them.

Adding a storage: one module here with one ``base.Storage`` subclass (its tag, menu entry, writer and
readers), and its tree in nodes/. It is found by being in this package."""
import importlib
import pkgutil

from . import base
from .base import has_face_terms, helper, remove_helper  # noqa: F401  (the registry's answers about a binding)

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

# Ordered as the Bind operator's menu.
ALL = sorted(base.REGISTRY.values(), key=lambda s: s.order)
FALLBACK = next(s for s in ALL if s.fallback)
DEFAULT = next(s for s in ALL if s.default)
# What a bind the chosen storage does not accept falls back to: the per-vertex storage through the grid.
PER_VERTEX = next(s for s in ALL if s.per_vertex_default)

# Tags saved by earlier releases, mapped onto today's storages: Green coordinates were a storage of their
# own ("GREEN", format 1), through the grid when the metadata has "grid_nodes"; they are the grid or the
# dense storage with face terms now.
_LEGACY = {"GREEN": lambda meta: "GRID" if meta.get("grid_nodes") else "DENSE"}


def get(tag):
    """The storage of this tag (the Bind operator's Storage value); the fallback for an unknown one."""
    return base.REGISTRY.get(tag, FALLBACK)


def of(meta):
    """The storage holding a binding (its metadata); a tag from a newer add-on raises ValueError."""
    tag = meta.get("storage", FALLBACK.tag)
    tag = _LEGACY[tag](meta) if tag in _LEGACY else tag
    if tag not in base.REGISTRY:
        raise ValueError(f"the binding's storage '{tag}' is unknown to this version of Stokes Cage: update it")
    return base.REGISTRY[tag]


def for_result(tag, result):
    """The storage a bind result is written with: the chosen one where it can hold the result (grid storage
    needs the grid form, which mean value coordinates lack; Top K holds no face terms), else the fallback."""
    chosen = get(tag)
    return chosen if chosen.holds(result) else FALLBACK


def for_bind(tag, method: dict, outside: str):
    """The storage a bind with this method and outside rule uses: the chosen one where it accepts them (a
    field holds the grid methods with the Deform rule), else the per-vertex default (PER_VERTEX)."""
    chosen = get(tag)
    return chosen if chosen.accepts(method, outside) else PER_VERTEX


def remove(obj, meta) -> None:
    """Removes what a binding stored beyond its modifier and metadata (a newer add-on's: as a per-vertex
    storage would)."""
    try:
        kind = of(meta)
    except ValueError:
        kind = base.Storage()
    kind.remove(obj, meta)


def object_types() -> set:
    """Every object type some storage binds."""
    return {t for s in ALL for t in s.object_types}


def menu() -> list:
    """The Bind operator's Storage items."""
    return [(s.tag, s.label, s.description) for s in ALL]


def attribute_kinds() -> str:
    """A regular expression of what follows a namespace in the name of any storage's mesh attribute."""
    return base.attribute_kinds()
