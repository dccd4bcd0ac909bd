"""Numpy reference of the GPU BVH (passes/bvh.py, wgsl/bvh_build.wgsl, common/bvh_trace.wgsl):
the same LBVH build (Karras 2012) step by step, written plainly for tests and readers.

1. Morton codes: each triangle's bounding-box centre, quantised to 1024 steps per axis of the
   blocker box, bits interleaved x, y, z (x highest): 30 bits.
2. Stable sort of the codes (ties keep the blocker order).
3. Karras' internal nodes: node i of the n − 1 covers a range of sorted leaves whose split is
   where the longest common prefix of the codes drops (ties broken on the leaf index).
4. Bounding boxes: leaf = triangle box; internal = union of its children.
5. Traversal of a segment: depth first, both child boxes tested, first hit ends it.

Node ids as on the GPU: internal nodes 0 … n − 2 (0 is the root), leaf k is n − 1 + k.
"""

from __future__ import annotations

import numpy as np

MORTON_BITS = 10  # per axis: 30-bit codes
END = 0xFFFFFFFF


def quantise_scale(lo, hi) -> np.ndarray:
    """float32 steps per metre of the Morton grid over the blocker box [lo, hi] (the host
    computes it once; the GPU multiplies by it, so both quantise the same float32 values)."""
    extent = np.maximum(np.asarray(hi, np.float64) - np.asarray(lo, np.float64), 1e-20)
    return (float(1 << MORTON_BITS) / extent).astype(np.float32)


def expand_bits(v: np.ndarray) -> np.ndarray:
    """10-bit integers → every third bit (bit k moves to bit 3k)."""
    v = v.astype(np.uint32) & np.uint32(0x3FF)
    v = (v * np.uint32(0x00010001)) & np.uint32(0xFF0000FF)
    v = (v * np.uint32(0x00000101)) & np.uint32(0x0F00F00F)
    v = (v * np.uint32(0x00000011)) & np.uint32(0xC30C30C3)
    v = (v * np.uint32(0x00000005)) & np.uint32(0x49249249)
    return v


def morton_codes(tris: np.ndarray, lo, scale) -> np.ndarray:
    """30-bit codes of triangles (T, 3, 3) float32, in float32 exactly as the GPU computes
    them: centre = (min + max)·½, q = floor((centre − lo)·scale) clamped to 0 … 1023."""
    tris = np.asarray(tris, np.float32)
    centre = (tris.min(axis=1) + tris.max(axis=1)) * np.float32(0.5)
    q = (centre - np.asarray(lo, np.float32)) * np.asarray(scale, np.float32)
    q = np.clip(np.floor(q), 0, (1 << MORTON_BITS) - 1).astype(np.uint32)
    return (expand_bits(q[:, 0]) << np.uint32(2)) | (expand_bits(q[:, 1]) << np.uint32(1)) \
        | expand_bits(q[:, 2])


def sort_codes(codes: np.ndarray):
    """(sorted codes, order): the stable sort (equal codes keep their blocker order)."""
    order = np.argsort(codes, kind="stable")
    return codes[order], order


def _clz32(x: int) -> int:
    return 32 - int(x).bit_length()


def _delta(codes, i: int, j: int) -> int:
    """Longest common prefix of sorted leaves i and j (the index breaks ties); −1 off the end."""
    if j < 0 or j >= len(codes):
        return -1
    a, b = int(codes[i]), int(codes[j])
    if a != b:
        return _clz32(a ^ b)
    return 32 + _clz32(i ^ j)


def karras_hierarchy(codes: np.ndarray):
    """(children (n − 1, 2), parents (2n − 1,)) of the LBVH over sorted codes, node ids as in
    the module docstring (Karras 2012, "Maximizing parallelism in the construction of BVHs,
    octrees, and k-d trees", Figure 4)."""
    n = len(codes)
    children = np.zeros((max(n - 1, 0), 2), np.uint32)
    parents = np.full(max(2 * n - 1, 1), END, np.uint32)
    for i in range(n - 1):
        d = 1 if _delta(codes, i, i + 1) - _delta(codes, i, i - 1) > 0 else -1
        d_min = _delta(codes, i, i - d)
        l_max = 2
        while _delta(codes, i, i + l_max * d) > d_min:
            l_max *= 2
        length, t = 0, l_max // 2
        while t >= 1:
            if _delta(codes, i, i + (length + t) * d) > d_min:
                length += t
            t //= 2
        j = i + length * d
        d_node = _delta(codes, i, j)
        s, t = 0, length
        while True:
            t = (t + 1) // 2
            if _delta(codes, i, i + (s + t) * d) > d_node:
                s += t
            if t <= 1:
                break
        gamma = i + s * d + min(d, 0)
        left = gamma + (n - 1 if min(i, j) == gamma else 0)
        right = gamma + 1 + (n - 1 if max(i, j) == gamma + 1 else 0)
        children[i] = left, right
        parents[left] = parents[right] = i
    return children, parents


def node_bounds(tris_sorted: np.ndarray, children: np.ndarray) -> np.ndarray:
    """(2n − 1, 2, 3) float32 boxes: leaves from their triangles, internal nodes the union of
    their children (exact: min and max round nothing)."""
    n = len(tris_sorted)
    boxes = np.zeros((2 * n - 1, 2, 3), np.float32)
    boxes[n - 1:, 0] = tris_sorted.min(axis=1)
    boxes[n - 1:, 1] = tris_sorted.max(axis=1)
    done = np.zeros(2 * n - 1, bool)
    done[n - 1:] = True
    # children before parents: repeat until every internal node is set (depth passes)
    for _ in range(2 * n):
        if done.all():
            break
        ready = ~done[:n - 1] & done[children[:, 0]] & done[children[:, 1]]
        idx = np.nonzero(ready)[0]
        a, b = boxes[children[idx, 0]], boxes[children[idx, 1]]
        boxes[idx, 0] = np.minimum(a[:, 0], b[:, 0])
        boxes[idx, 1] = np.maximum(a[:, 1], b[:, 1])
        done[idx] = True
    return boxes


def build(tris: np.ndarray, lo, hi) -> dict:
    """The whole build of triangles (T, 3, 3) in the blocker box [lo, hi]."""
    tris = np.asarray(tris, np.float32)
    scale = quantise_scale(lo, hi)
    codes = morton_codes(tris, lo, scale)
    sorted_codes, order = sort_codes(codes)
    children, parents = karras_hierarchy(sorted_codes)
    return {"codes": codes, "sorted_codes": sorted_codes, "order": order, "children": children,
            "parents": parents, "bounds": node_bounds(tris[order], children), "scale": scale}


def tree_area(bounds: np.ndarray, n: int) -> float:
    """The internal nodes' box surface areas summed, over the root's: the expected number of
    internal nodes a random line through the root box enters (the surface-area heuristic's
    traversal term), which a refit of moved geometry inflates (bvh_build.wgsl `pack` sums it
    per workgroup; 0 for a flat root box or a single leaf)."""
    if n < 2:
        return 0.0
    b = np.asarray(bounds, np.float64)[:n - 1]
    e = np.maximum(b[:, 1] - b[:, 0], 0.0)
    area = 2.0 * (e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0])
    return float(np.clip(area / area[0], 0.0, 1.0).sum()) if area[0] > 0 else 0.0


def check_hierarchy(children: np.ndarray, parents: np.ndarray, n: int) -> dict:
    """Structural checks of a hierarchy, whichever built it: every node but the root is the
    child of exactly one node, its parent pointer agrees, and a walk from the root reaches each
    leaf once. Returns {"depth": deepest leaf, "leaves": leaves reached}; raises AssertionError."""
    if n == 1:
        return {"depth": 0, "leaves": 1}
    kids = children.reshape(-1).astype(np.int64)
    assert np.array_equal(np.sort(kids), np.arange(1, 2 * n - 1)), "a node is not a child once"
    assert parents[0] == END, "the root has a parent"
    owners = np.repeat(np.arange(n - 1), 2)
    assert np.array_equal(parents[kids].astype(np.int64), owners), "parent pointers disagree"
    depth, leaves, frontier = 0, 0, [0]
    for level in range(2 * n):
        nxt = []
        for node in frontier:
            if node >= n - 1:
                leaves += 1
                depth = level
            else:
                nxt.extend(int(c) for c in children[node])
        if not nxt:
            break
        frontier = nxt
    assert leaves == n, f"{leaves} leaves reached of {n}"
    return {"depth": depth, "leaves": leaves}


def padded_bounds(bounds: np.ndarray, pad: float) -> np.ndarray:
    """The boxes the trace tests (bvh_build.wgsl node_box): grown by `pad` plus 1e-6 of the
    coordinates' magnitude, so the box test never rejects what the triangle test accepts."""
    b = np.asarray(bounds, np.float32)
    grow = np.float32(pad) + np.float32(1e-6) * np.maximum(np.abs(b[:, 0]), np.abs(b[:, 1]))
    return np.stack([b[:, 0] - grow, b[:, 1] + grow], axis=1)


def _box_entry(lo, hi, o, inv) -> float:
    """Entry t ∈ [0, 1] of the segment into [lo, hi], 2 when it misses (float32, as the GPU)."""
    ta, tb = (lo - o) * inv, (hi - o) * inv
    t_in = max(float(np.minimum(ta, tb).max()), 0.0)
    t_out = min(float(np.maximum(ta, tb).min()), 1.0)
    return t_in if t_in <= t_out else 2.0


def _hits(tri, p0, d, eps_t) -> bool:
    """Möller–Trumbore, both faces, edges inclusive, t ∈ (eps_t, 1 − eps_t) (float64)."""
    e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
    p = np.cross(d, e2)
    det = e1 @ p
    if det == 0:
        return False
    s = p0 - tri[0]
    u = (s @ p) / det
    if u < 0 or u > 1:
        return False
    q = np.cross(s, e1)
    v = (d @ q) / det
    if v < 0 or u + v > 1:
        return False
    t = (e2 @ q) / det
    return eps_t < t < 1 - eps_t


def trace(ref: dict, tris: np.ndarray, p0, p1, eps_t: float = 1e-4, pad: float = 0.0):
    """(blocked, nodes visited, triangles tested) of segment p0 → p1 through a `build` result
    in common/bvh_trace.wgsl's order: at each node both child boxes, leaves tested at once,
    the nearer inner child next, the other on the stack. Box tests in float32 as on the GPU,
    triangle tests in float64 (slow: for small cases)."""
    tris = np.asarray(tris, np.float64)[ref["order"]]
    p0 = np.asarray(p0, np.float32)
    d = np.asarray(p1, np.float32) - p0
    n = len(tris)
    d64 = d.astype(np.float64)
    if n == 1:
        return _hits(tris[0], p0.astype(np.float64), d64, eps_t), 0, 1
    with np.errstate(divide="ignore"):
        inv = np.float32(1) / np.where(d == 0, np.float32(1e-30), d)
    boxes = padded_bounds(ref["bounds"], pad)
    children = ref["children"].astype(np.int64)
    stack, node, steps, visits = [], 0, 0, 0
    while True:
        steps += 1
        go, entry = [], []
        for child in children[node]:
            t = _box_entry(boxes[child, 0], boxes[child, 1], p0, inv)
            if t <= 1.0 and child >= n - 1:
                visits += 1
                if _hits(tris[child - (n - 1)], p0.astype(np.float64), d64, eps_t):
                    return True, steps, visits
            elif t <= 1.0:
                go.append(child)
                entry.append(t)
        if len(go) == 2:
            near = 0 if entry[0] <= entry[1] else 1
            stack.append(go[1 - near])
            node = go[near]
        elif go:
            node = go[0]
        elif stack:
            node = stack.pop()
        else:
            return False, steps, visits
