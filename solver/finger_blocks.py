"""The diagonal blocks of a hand Jacobian: J (n, m) of a hand of separate fingers is block-diagonal up to an ordering
of its rows (contact components) and columns (joints), one block per finger that touches the object, and its
factorizations and products can be taken block by block.

    layout = jacobian_blocks(J)        # a function of J's non-zero pattern, cached per pattern
    G = gram(J, layout)                # J J^T (n, n), block by block

The blocks are the connected components of J's non-zero pattern (rows and columns the two sides of a bipartite
graph). Rows in no block (contacts on the palm) are all-zero rows of J.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .components import component_labels


#: Block layouts kept, keyed by J's non-zero pattern (a hand's topology: requests of one hand share it).
BLOCK_CACHE_SIZE = 256


@dataclass(frozen=True)
class BlockLayout:
    """The diagonal blocks of J (a function of its non-zero pattern, which the scaled J~ shares; read-only, shared by
    the grasps of a hand).

    groups: blocks of one shape (identical fingers), as (shape, block numbers, rows (b, r), cols (b, c)) so that one
    gather and one batched SVD serve them all; free_rows: rows in no block (palm contacts: all-zero rows of J).
    """

    groups: tuple[tuple[tuple[int, int], tuple[int, ...], np.ndarray, np.ndarray], ...]
    free_rows: np.ndarray

    @property
    def blocks(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(rows, cols) index arrays of each block, in block order (read-only rows of the groups' arrays)."""
        out: list = [None] * sum(len(indices) for _, indices, _, _ in self.groups)
        for _, indices, group_rows, group_cols in self.groups:
            for k, i in enumerate(indices):
                out[i] = (group_rows[k], group_cols[k])
        return out


def jacobian_blocks(J: np.ndarray) -> BlockLayout:
    """The diagonal blocks of J: connected components of its non-zero pattern (rows and columns as the two sides
    of a bipartite graph). All-zero rows (palm contacts) belong to no block.

    A function of the pattern alone, so it is computed once per pattern; the index arrays are shared and
    read-only."""
    return _blocks_of_pattern(J.shape, np.packbits(J != 0, axis=None).tobytes())


@lru_cache(maxsize=BLOCK_CACHE_SIZE)
def _blocks_of_pattern(shape: tuple[int, int], packed: bytes) -> BlockLayout:
    n, m = shape
    bits = np.unpackbits(np.frombuffer(packed, dtype=np.uint8), count=n * m).reshape(n, m)
    rows, cols = np.nonzero(bits)
    labels = component_labels(n + m, rows, n + cols)
    row_labels, col_labels = labels[:n], labels[n:]
    used = np.zeros(n, dtype=bool)
    used[rows] = True
    col_order = np.argsort(col_labels, kind="stable")
    col_bounds = np.flatnonzero(np.diff(col_labels[col_order])) + 1
    block_cols = np.split(col_order, col_bounds)
    labels_of_blocks = col_labels[col_order[np.concatenate(([0], col_bounds))]] if m else np.zeros(0, dtype=int)
    used_rows = np.flatnonzero(used)
    row_order = used_rows[np.argsort(row_labels[used_rows], kind="stable")]
    sorted_row_labels = row_labels[row_order]
    starts = np.searchsorted(sorted_row_labels, labels_of_blocks, side="left")
    stops = np.searchsorted(sorted_row_labels, labels_of_blocks, side="right")
    found = [(row_order[a:b], c) for a, b, c in zip(starts, stops, block_cols)]
    by_shape: dict[tuple[int, int], list[int]] = {}
    for index, (block_rows, block_columns) in enumerate(found):
        by_shape.setdefault((block_rows.size, block_columns.size), []).append(index)
    groups = []
    for (r, c), indices in by_shape.items():
        group_rows = np.array([found[i][0] for i in indices], dtype=np.intp).reshape(len(indices), r)
        group_cols = np.array([found[i][1] for i in indices], dtype=np.intp).reshape(len(indices), c)
        group_rows.flags.writeable = group_cols.flags.writeable = False
        groups.append(((r, c), tuple(indices), group_rows, group_cols))
    free_rows = np.flatnonzero(~used)
    free_rows.flags.writeable = False
    return BlockLayout(groups=tuple(groups), free_rows=free_rows)


def gram(J: np.ndarray, layout: BlockLayout) -> np.ndarray:
    """G = J J^T (n, n) of J (n, m) whose non-zero pattern ``layout`` describes: G[R_b, R_b] = J_b J_b^T on each block's
    rows R_b, zero elsewhere (rows of two blocks share no column). Each block's entries are gram_blocks', so a
    stack of matrices of one pattern, its blocks taken together, gives each the same bits."""
    G = np.zeros((J.shape[0], J.shape[0]))
    for (r, _), _, rows, cols in layout.groups:
        if r:
            G[rows[:, :, None], rows[:, None, :]] = gram_blocks(J[rows[:, :, None], cols[:, None, :]])
    return G


def gram_blocks(blocks: np.ndarray) -> np.ndarray:
    """M M^T of each block of a stack (..., r, c), c > 0: sum over k of M[:, k] M[:, k]^T, the terms added in k order
    by elementwise operations (the same sums whatever the stack's shape, unlike a BLAS product)."""
    out = blocks[..., :, None, 0] * blocks[..., None, :, 0]
    for k in range(1, blocks.shape[-1]):
        out += blocks[..., :, None, k] * blocks[..., None, :, k]
    return out
