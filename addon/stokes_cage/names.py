"""Every name the add-on writes into a .blend, in one place: attribute namespaces, metadata keys, modifier,
node-tree, shape-key and material names. Saved files depend on them, so they change only with ``FORMAT``
(storage) or a tree version (nodes). No bpy here."""

# Weights and the rest term (storages/): binding k owns the attribute namespace NAMESPACE (k = 0) or
# ".sc<k>_"; inside it "w_<l>" per cage vertex, "rest", and with Top K storage "i_<j>" and "t_<j>".
NAMESPACE = ".sc_"
WEIGHT = "w_"
REST = "rest"
TOPK_INDEX = "i_"
TOPK_WEIGHT = "t_"
# Grid storage: per mesh vertex the 8 grid nodes of its cell "g_<k>" and their coefficients "s_<k>"; the
# nodes' weights and rest term ("rest": Σ_l u_l c_l) on a hidden vertices-only object, named by
# grid_nodes_name, that the modifier reads. The node weights are packed three cage vertices to a vector,
# "x_<m>" = (u_3m, u_3m+1, u_3m+2), unprefixed (the tree multiplies three at a time); files from before
# the packing hold one float "w_<l>" per cage vertex there, and still read and evaluate.
GRID_INDEX = "g_"
GRID_COEFF = "s_"
GRID_LANES = "x_"
GRID_CORNERS = 8
# Face terms (Green coordinates), in dense storage: on the mesh, in the binding's namespace, the vertex
# coordinates packed as "x_<m>" (three cage vertices to a vector) and the face coordinates as "y_<m>" (three
# cage triangles), and "rest"; in grid storage the same at the nodes. On a hidden mesh of the cage's
# triangles (green_faces_name) each triangle's rest edge data, FACE_REST = (|u|², |v|², u·v) and
# FACE_SCALE = 1 / (sqrt(8) area), for its stretch.
GREEN_FACE_LANES = "y_"
FACE_REST = ".sc_ruv"
FACE_SCALE = ".sc_ria"
# Field storage (a cage's deformation field, shared by every object bound to it): one hidden helper mesh
# per cage (field_name), whose vertices are the field's box of grid nodes (positions: box coordinates, the
# object's transform maps them onto the grid) with FIELD_TABLE (the node's edge, or -1) and FIELD_COVERED
# (the cell starting there has its 8 corners in the field), and whose edges are the field's nodes, each
# with the node weights packed as GRID_LANES and REST (in the helper's space). The helper's own modifier
# stores D per box node as FIELD_DISPLACEMENT; each bound object's modifier samples it at its points.
# FIELD_REST_POSITION carries the lookup position from one field deformer to the next (layered cages add).
FIELD_TABLE = ".sc_f"
FIELD_COVERED = ".sc_ok"
FIELD_DISPLACEMENT = ".sc_fd"
FIELD_REST_POSITION = ".sc_p0"
FIELD_META = "stokes_cage_field"
FIELD_MODIFIER = "StokesCage Field"
# Edit Rest Cage: a point attribute each bound object shows (1 where a point is outside the cage or field).
OUTSIDE_ATTRIBUTE = "Stokes Outside"

# Binding metadata on the object: META (slot 0) or "<META>.<k>"; FORMAT versions its layout (2: face terms
# are the binding's "cage_triangles" in dense or grid storage; format 1 stored them as the storage "GREEN").
META = "stokes_cage"
FORMAT = 2

# The live deformers (nodes/) and their modifier, one per binding.
TREE_NAME = "Stokes Cage Deformer"
TOPK_TREE_NAME = "Stokes Cage Deformer (Top K)"
GRID_TREE_NAME = "Stokes Cage Deformer (Grid)"
GREEN_TREE_NAME = "Stokes Cage Deformer (Green)"
LANES_TREE_NAME = "Stokes Cage Lanes"
FIELD_TREE_NAME = "Stokes Cage Field"
FIELD_DEFORMER_NAME = "Stokes Cage Deformer (Field)"
MODIFIER_PREFIX = "StokesCage "

# Bakes: shape keys "<prefix> <frame>", a Mesh Cache modifier, the armature (rig.py).
BAKE_KEYS = "StokesCage"
CACHE_MODIFIER = "StokesCage Cache"
RIG_SUFFIX = " Rig"
RIG_MODIFIER = "StokesCage Rig"

# Performance capture: cage keys "Fit <frame>", mesh keys "Capture <frame>", the edit modifier on the cage
# and the attribute holding the average fitted pose.
CAGE_KEYS = "Fit"
MESH_KEYS = "Capture"
CAPTURE_META = "stokes_cage_capture"
EDIT_TREE_NAME = "Stokes Cage Edit"
EDIT_MODIFIER = "StokesCage Edit"
MEAN_ATTRIBUTE = ".sc_mean"

# The influence display (influence.py).
INFLUENCE_ATTRIBUTE = "Stokes Influence"
INFLUENCE_COLOR_ATTRIBUTE = "Stokes Influence Color"
INFLUENCE_MATERIAL = "Stokes Influence Preview"


def modifier_name(cage_name: str) -> str:
    """The deformer modifier of the binding to this cage."""
    return f"{MODIFIER_PREFIX}{cage_name}"


def grid_nodes_name(mesh_name: str, cage_name: str) -> str:
    """The hidden object holding the grid nodes' weights of the binding of this mesh to this cage."""
    return f"{mesh_name} Stokes Nodes {cage_name}"


def field_name(cage_name: str) -> str:
    """The hidden object holding a cage's deformation field (one per cage, for all its bound objects)."""
    return f"{cage_name} Stokes Field"


def field_faces_name(cage_name: str) -> str:
    """The hidden mesh of the cage's triangles a field with Green coordinates' face terms reads."""
    return f"{cage_name} Stokes Field Faces"


def green_faces_name(mesh_name: str, cage_name: str) -> str:
    """The hidden mesh of the cage's triangles (as the bind oriented them) of a Green coordinates binding."""
    return f"{mesh_name} Stokes Faces {cage_name}"
