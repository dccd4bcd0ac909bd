"""Numpy reference of the BVH's level box pass (wgsl/bvh_build.wgsl heights_up … refit_level,
passes/structures/bvh.py): each internal node's height (a node with two leaf children is 1, a
parent 1 + the larger of its children's), the internal nodes grouped by height, and the boxes
computed one height at a time, bottom-up. Node ids as in reference/bvh.py: internal 0 … n − 2,
leaf k is n − 1 + k."""

from __future__ import annotations

import numpy as np


def node_heights(children: np.ndarray, n: int) -> np.ndarray:
    """(2n − 1,) heights: 0 for the leaves, 1 + max(children's) for the internal nodes."""
    heights = np.zeros(max(2 * n - 1, 1), np.int64)
    if n < 2:
        return heights
    kids = np.asarray(children, np.int64)
    done = np.zeros(2 * n - 1, bool)
    done[n - 1:] = True
    for _ in range(2 * n):  # children before parents, as reference.node_bounds
        if done.all():
            break
        ready = np.nonzero(~done[:n - 1] & done[kids[:, 0]] & done[kids[:, 1]])[0]
        heights[ready] = 1 + np.maximum(heights[kids[ready, 0]], heights[kids[ready, 1]])
        done[ready] = True
    return heights


def level_lists(children: np.ndarray, n: int) -> list[np.ndarray]:
    """The internal nodes of height 1, 2, … up to the root's (each sorted by id)."""
    h = node_heights(children, n)[:max(n - 1, 0)]
    return [np.nonzero(h == level)[0] for level in range(1, int(h.max(initial=0)) + 1)]


def level_bounds(tris_sorted: np.ndarray, children: np.ndarray) -> np.ndarray:
    """(2n − 1, 2, 3) float32 boxes, the internal ones one height at a time (refit_level):
    equal to reference.node_bounds (min and max are exact whatever the order)."""
    n = len(tris_sorted)
    boxes = np.zeros((2 * n - 1, 2, 3), np.float32)
    boxes[n - 1:, 0] = tris_sorted.min(axis=1)
    boxes[n - 1:, 1] = tris_sorted.max(axis=1)
    kids = np.asarray(children, np.int64)
    for nodes in level_lists(children, n):
        a, b = boxes[kids[nodes, 0]], boxes[kids[nodes, 1]]
        boxes[nodes, 0] = np.minimum(a[:, 0], b[:, 0])
        boxes[nodes, 1] = np.maximum(a[:, 1], b[:, 1])
    return boxes
