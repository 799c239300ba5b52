"""Top K storage: each vertex's K largest weights, renormalised (approximate): the j-th index ``P i_<j>``
and weight ``P t_<j>`` in the binding's namespace ``P``, and ``P rest``; the repeat-zone deformer run K
times (nodes/zone.py, its K input)."""
import numpy as np

from .. import attributes
from ..names import REST, TOPK_INDEX, TOPK_WEIGHT
from ..nodes import zone
from ..utils.topk import top_k
from .base import Storage, Written


class TopK(Storage):
    tag, label = "TOPK", "Top K"
    description = "The K largest weights per vertex, renormalised (approximate)"
    order, options = 2, ("top_k",)
    kinds = (TOPK_INDEX, TOPK_WEIGHT, REST)

    def holds(self, result):
        return result.faces is None   # face terms are not weights to keep the largest of

    def write(self, obj, cage, result, cage_local, prefix, options):
        k = options.get("top_k", 16)
        idx, w = top_k(result.weights, k)
        attributes.write_columns(obj.data, idx, prefix + TOPK_INDEX, "INT")
        attributes.write_columns(obj.data, w, prefix + TOPK_WEIGHT)
        attributes.write_vector(obj.data, prefix + REST, np.einsum("nk,nkd->nd", w, cage_local[idx]))
        return Written(zone.ensure_tree(topk=True), {zone.K_INPUT[0]: int(min(k, result.weights.shape[1]))})

    def dense_weights(self, obj, meta):
        mesh = obj.data
        n, prefix = len(mesh.vertices), meta["prefix"]
        w = np.zeros((n, int(meta["cage_vertices"])))
        idx, val = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.float32)
        rows, j = np.arange(n), 0
        while f"{prefix}{TOPK_INDEX}{j}" in mesh.attributes:
            mesh.attributes[f"{prefix}{TOPK_INDEX}{j}"].data.foreach_get("value", idx)
            mesh.attributes[f"{prefix}{TOPK_WEIGHT}{j}"].data.foreach_get("value", val)
            np.add.at(w, (rows, idx), val)
            j += 1
        return w

    def describe(self, meta):
        return f"top {meta.get('top_k')}, resolution {meta.get('resolution')}"

    def sequence_problem(self, meta):
        return "is bound with Top K storage: rebind with Dense storage to fit a sequence"
