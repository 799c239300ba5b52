"""The native core, through one door. The bundled wheel is also called ``stokes_cage`` (this add-on is
``bl_ext.<repository>.stokes_cage`` in Blender), so this is the only module that imports it; every other one
writes ``from . import core`` and calls ``core.bind(...)``, and a reader never has to ask which
``stokes_cage`` a name means.

Also here: the core's method and option tables (``METHODS``, ``OPTIONS``), from which the Bind operator
builds its menus, defaults, ranges and panel (operators/bind.py), and the Blender enum items they give.
"""
import stokes_cage as _wheel   # absolute import: the wheel, never this package

Cancelled = _wheel.Cancelled
StokesCageError = _wheel.StokesCageError
METHODS = _wheel.METHODS
OPTIONS = {o["name"]: o for o in _wheel.OPTIONS}

bind = _wheel.bind
grid_frame = _wheel.grid_frame
GridWeights = _wheel.GridWeights
FaceTerms = _wheel.FaceTerms
fit_skinning = _wheel.fit_skinning
generate_cage = _wheel.generate_cage
fit_cage_sequence = _wheel.fit_cage_sequence
smooth_trajectory = _wheel.smooth_trajectory
mesh_volume = _wheel.mesh_volume
load_obj = _wheel.load_obj


def enum_items(choices) -> list:
    """Blender EnumProperty items for the core's choices (methods or an option's): identifiers are the
    core's names upper-cased, as stored bindings record them."""
    return [(c["name"].upper(), c["label"], c["description"]) for c in choices]


def method_info(identifier: str) -> dict:
    """The core's description of the method with this Blender identifier ("PROJECTED_HARMONIC")."""
    return next(m for m in METHODS if m["name"].upper() == identifier)


def value_range(option: str) -> dict:
    """default, min and max of a numeric option, as IntProperty or FloatProperty keywords."""
    o = OPTIONS[option]
    return dict(default=o["default"], min=o["min"], max=o["max"])
