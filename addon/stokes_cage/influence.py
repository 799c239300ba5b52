"""See what a cage vertex moves before moving it: its weight on the bound mesh as a colour ramp.

The stored weight of cage vertex i (or the sum over the cage's Edit Mode selection) is written to the
point attribute "Stokes Influence", and a diverging ramp of it (red positive, white zero, blue negative:
Stokes weights go negative) to the colour attribute "Stokes Influence Color", made the active colour so
Solid mode's Attribute colouring shows it; a mesh without a material also gets a preview material that
shows it in Material Preview (EEVEE) and renders in Cycles exactly as no material does. While the cage is
in Edit Mode the display follows its selection (a depsgraph handler, no operator call per click). Hiding
it removes every attribute and material it added and restores the shading it changed: nothing stays in
the mesh or the .blend. It changes no geometry.

The display state lives in this module, not in the .blend, so a saved file never carries it.
"""

import bpy

import numpy as np

from . import storage

from .names import INFLUENCE_ATTRIBUTE as ATTRIBUTE, INFLUENCE_COLOR_ATTRIBUTE as COLOR_ATTRIBUTE, INFLUENCE_MATERIAL as MATERIAL
SELECTION = -1

# mesh name -> {"cage": name, "vertex": int, "signature": selection bytes, "material": added?, "active": colour}
_shown = {}
_shading = []     # (space, previous color_type) for the 3D views switched to Attribute colouring


def weights_of(obj, meta, vertices) -> np.ndarray:
    """The sum of the stored weights of these cage vertices at every mesh vertex (with face terms: the
    vertex terms), as its storage reads them."""
    return storage.read_influence(obj, meta, vertices)


def ramp(values: np.ndarray) -> np.ndarray:
    """RGBA (N, 4): white at zero, to red at the largest positive and blue at the most negative value,
    each side scaled by the largest magnitude with a square root, so small negative lobes still show."""
    scale = max(float(np.abs(values).max()), 1e-12)
    t = np.sign(values) * np.sqrt(np.abs(values) / scale)
    pos, neg = np.clip(t, 0, 1)[:, None], np.clip(-t, 0, 1)[:, None]
    white = np.ones((len(values), 3))
    rgb = white - pos * (white - [0.85, 0.05, 0.02]) - neg * (white - [0.05, 0.2, 0.9])
    return np.column_stack([rgb, np.ones(len(values))]).astype(np.float32)


def cage_selection(cage) -> np.ndarray:
    """Indices of the cage's selected vertices, live in Edit Mode."""
    if cage.mode == "EDIT":
        import bmesh
        bm = bmesh.from_edit_mesh(cage.data)
        return np.array([v.index for v in bm.verts if v.select], dtype=np.int64)
    sel = np.zeros(len(cage.data.vertices), dtype=bool)
    cage.data.vertices.foreach_get("select", sel)
    return np.flatnonzero(sel)


def is_shown(obj) -> bool:
    return obj is not None and obj.name in _shown and obj.type == "MESH" and ATTRIBUTE in obj.data.attributes


def _write(obj, values) -> None:
    attrs = obj.data.attributes
    for name, kind in ((ATTRIBUTE, "FLOAT"), (COLOR_ATTRIBUTE, "FLOAT_COLOR")):
        a = attrs.get(name)
        if a is None or a.data_type != kind or a.domain != "POINT":
            if a is not None:
                attrs.remove(a)
            attrs.new(name, kind, "POINT")
    attrs[ATTRIBUTE].data.foreach_set("value", values.astype(np.float32))
    attrs[COLOR_ATTRIBUTE].data.foreach_set("color", ramp(values).ravel())
    obj.data.update()


def show(context, obj, meta, cage_vertex: int) -> np.ndarray:
    """Shows cage vertex ``cage_vertex``'s weight (SELECTION: the cage's selection, followed live)."""
    cage = bpy.data.objects.get(meta.get("cage", ""))
    if cage is None:
        raise ValueError(f"the cage '{meta.get('cage')}' no longer exists: bind again")
    c = int(meta["cage_vertices"])
    if cage_vertex != SELECTION and not 0 <= cage_vertex < c:
        raise ValueError(f"cage vertex {cage_vertex} does not exist: the cage has {c} (0 to {c - 1}), or -1 for "
                         "its selection")
    vertices = cage_selection(cage) if cage_vertex == SELECTION else np.array([cage_vertex])
    values = weights_of(obj, meta, vertices[vertices < c])
    first = obj.name not in _shown
    state = _shown.setdefault(obj.name, {"material": False, "active": None})
    if first:
        active = obj.data.color_attributes.active_color
        state["active"] = active.name if active is not None else None
    state.update(cage=cage.name, vertex=cage_vertex, signature=vertices.tobytes())
    _write(obj, values)
    obj.data.color_attributes.active_color = obj.data.color_attributes[COLOR_ATTRIBUTE]
    if first and not any(m is not None for m in obj.data.materials):
        obj.data.materials.append(_preview_material())
        state["material"] = True
    _attribute_shading(context)
    if _follow not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_follow)
    return values


def hide(obj) -> bool:
    """Removes the display from obj: attributes, the preview material, the shading if no mesh shows one."""
    state = _shown.pop(obj.name, None)
    found = state is not None
    if obj.type == "MESH":
        for name in (ATTRIBUTE, COLOR_ATTRIBUTE):
            if name in obj.data.attributes:
                obj.data.attributes.remove(obj.data.attributes[name])
                found = True
        if state and state.get("active") and state["active"] in obj.data.color_attributes:
            obj.data.color_attributes.active_color = obj.data.color_attributes[state["active"]]
        if state and state.get("material"):
            slot = next((i for i, m in enumerate(obj.data.materials) if m is not None and m.name == MATERIAL), None)
            if slot is not None:
                obj.data.materials.pop(index=slot)
    material = bpy.data.materials.get(MATERIAL)
    if material is not None and material.users == 0:
        bpy.data.materials.remove(material)
    if not _shown:
        _restore_shading()
        if _follow in bpy.app.handlers.depsgraph_update_post:
            bpy.app.handlers.depsgraph_update_post.remove(_follow)
    return found


def refresh() -> int:
    """Rewrites every selection display whose cage selection changed; returns how many it rewrote."""
    changed = 0
    for name, state in list(_shown.items()):
        obj, cage = bpy.data.objects.get(name), bpy.data.objects.get(state["cage"])
        if obj is None or cage is None or ATTRIBUTE not in obj.data.attributes:
            _shown.pop(name)   # deleted, or undone: nothing to follow any more
            continue
        if state["vertex"] != SELECTION:
            continue
        sel = cage_selection(cage)
        if sel.tobytes() == state["signature"]:
            continue
        meta = storage.metadata(obj, state["cage"])
        if meta is None:
            continue
        state["signature"] = sel.tobytes()
        _write(obj, weights_of(obj, meta, sel[sel < int(meta["cage_vertices"])]))
        changed += 1
    return changed


@bpy.app.handlers.persistent
def _follow(scene, depsgraph=None):
    # Only Edit Mode selection is followed; the signature check keeps our own write from looping.
    refresh()


def clear_all() -> None:
    """Forgets every display (a file is being loaded, or the add-on unregistered)."""
    _shown.clear()
    _shading.clear()
    if _follow in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_follow)


def _preview_material():
    """Material Preview (EEVEE) shows the ramp; Cycles gets a 0.8 grey diffuse, its own default surface,
    so a render is the same with or without the display."""
    mat = bpy.data.materials.get(MATERIAL)
    if mat is not None:
        return mat
    mat = bpy.data.materials.new(MATERIAL)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True   # always on from 5.0, where setting it is deprecated
    nt = mat.node_tree
    nt.nodes.clear()
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = COLOR_ATTRIBUTE
    shade = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(attr.outputs["Color"], shade.inputs["Color"])
    eevee = nt.nodes.new("ShaderNodeOutputMaterial")
    eevee.target = "EEVEE"
    nt.links.new(shade.outputs["BSDF"], eevee.inputs["Surface"])
    grey = nt.nodes.new("ShaderNodeBsdfDiffuse")
    grey.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    cycles = nt.nodes.new("ShaderNodeOutputMaterial")
    cycles.target = "CYCLES"
    nt.links.new(grey.outputs["BSDF"], cycles.inputs["Surface"])
    return mat


def _attribute_shading(context) -> None:
    """Solid-mode 3D views show the active colour attribute (Viewport Shading > Color > Attribute)."""
    screens = [w.screen for w in context.window_manager.windows if w.screen is not None]
    for screen in screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D" and all(s is not space for s, _ in _shading):
                    _shading.append((space, space.shading.color_type))
                    space.shading.color_type = "VERTEX"


def _restore_shading() -> None:
    for space, previous in _shading:
        try:
            space.shading.color_type = previous
        except ReferenceError:   # the view was closed
            pass
    _shading.clear()
