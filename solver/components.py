"""Connected components of a sparsity pattern's graph, found without scipy.sparse: J's finger blocks
(solver.finger_blocks) and the blocks of a wide Newton system (conic.polish.block_plan).

    labels = component_labels(count, heads, tails)   # each node's component, numbered by its lowest node
"""

from __future__ import annotations

import numpy as np


def component_labels(count: int, heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """The connected components of the undirected graph on nodes 0..count-1 with edges (heads[k], tails[k]): each
    node's component number (count,), components numbered in the order of their lowest node (the numbering of
    scipy.sparse.csgraph.connected_components, whose import would cost a worker 0.2 s for a search it does once per
    pattern). A union-find over the edges, each root the lowest node of its set."""
    parent = list(range(count))

    def root(node: int) -> int:
        while parent[node] != node:
            parent[node] = parent[parent[node]]
            node = parent[node]
        return node

    for a, b in zip(heads.tolist(), tails.tolist()):
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    numbers: dict[int, int] = {}
    return np.array([numbers.setdefault(root(node), len(numbers)) for node in range(count)], dtype=np.intp)
