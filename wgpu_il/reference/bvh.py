"""Numpy reference of the GPU BVH (passes/structures/bvh.py, wgsl/bvh_build.wgsl,
wgsl/structures/bvh.wgsl):
the same LBVH build (Karras 2012) step by step, written plainly for tests and readers.

1. Morton codes: each triangle's bounding-box centre, quantised to 1024 steps per axis of the
   blocker box, bits interleaved x, y, z (x highest): 30 bits.
2. Stable sort of the codes (ties keep the blocker order).
3. Karras' internal nodes: node i of the n − 1 covers a range of sorted leaves whose split is
   where the longest common prefix of the codes drops (ties broken on the leaf index).
4. Bounding boxes: leaf = triangle box; internal = union of its children.
5. Trace nodes (`pack_wide`): per internal node the boxes of up to 4 nodes below it
   (`wide_slots`), quantised to 8 bits per bound in 64 bytes (CWBVH-style, Ylitie et al. 2017).
6. Traversal of a segment (`trace`): depth first over the 4-wide nodes, the 4 boxes tested per
   node, first hit ends it (`trace_binary`: the binary walk it replaced, for comparison).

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


def _walk_start(ref: dict, tris, p0, p1):
    """A walk's inputs: the triangles in the build's sorted order (float64), the segment's start
    and 1/d in float32 as on the GPU (d's zero components as 1e-30), start and d in float64."""
    p0 = np.asarray(p0, np.float32)
    d = np.asarray(p1, np.float32) - p0
    with np.errstate(divide="ignore"):
        inv = np.float32(1) / np.where(d == 0, np.float32(1e-30), d)
    return (np.asarray(tris, np.float64)[ref["order"]], p0, inv, p0.astype(np.float64),
            d.astype(np.float64))


def trace_binary(ref: dict, tris: np.ndarray, p0, p1, eps_t: float = 1e-4, pad: float = 0.0):
    """(blocked, nodes visited, triangles tested) of segment p0 → p1 through the binary nodes
    of a `build` result, as the trace walked them before the 4-wide nodes (revision fc34806;
    tests/test_bvh.py compares the steps): at each node both child boxes, leaves tested at
    once, the nearer inner child next, the other on the stack.
    Box tests in float32 as on the GPU, triangle tests in float64 (slow: for small cases)."""
    tris, p0, inv, o64, d64 = _walk_start(ref, tris, p0, p1)
    n = len(tris)
    if n == 1:
        return _hits(tris[0], o64, d64, eps_t), 0, 1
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
                if _hits(tris[child - (n - 1)], o64, d64, eps_t):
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


# -- the 4-wide trace nodes (bvh_build.wgsl pack, wgsl/structures/bvh.wgsl) ----------------------
#
# Node i (one per binary internal node, 16 u32 = 64 bytes, one cache line) holds up to 4 nodes
# below i (`wide_slots` with bounds: i's children, the largest inner one opened twice). The
# trace starts at node 0 and only ever fetches the nodes its slots name; the others' entries
# are written and never read (no collapse pass: every node has its entry).
#
# Words: 0–2 origin xyz (float32 bits); 3 the per-axis scale exponents (biased as float32's,
# x | y << 8 | z << 16: scale = 2^(e − 127)); 4–7 the slots' references; 8–13 the slots'
# quantised bounds, one word per bound (lo x, lo y, lo z, hi x, hi y, hi z), slot c in byte c;
# 14–15 zero. A slot's box is origin + q · scale, exact in float32 (see `wide_exponents`).
# References: an internal node's id, LEAF | k for sorted leaf k, WIDE_EMPTY for no slot. An
# empty slot's box is the whole node (q 0 … 255), so a trace that did not check the reference
# would enter it on every walk through the node (tests/test_bvh.py would see it).

LEAF = 0x40000000
WIDE_EMPTY = 0xFFFFFFFF
QUANT_MAX = 255
#: float32 1/255, as the WGSL constant `1.0 / 255.0` rounds
INV_QUANT = np.float32(1.0 / 255.0)
WIDE_WORDS = 16


def wide_slots(children: np.ndarray, n: int, bounds: np.ndarray | None = None) -> np.ndarray:
    """(n − 1, 4) int64: per internal node the nodes of its 4-wide entry, −1 for an empty slot.
    With `bounds` (the exact boxes, float32), as bvh_build.wgsl's pack: from its two children,
    twice open the inner slot of the largest box (x + y + z extent; the first on ties) into its
    two children, the left in its place and the right at the end. Without: its grandchildren
    (a leaf child itself), the simpler form it replaced (22.7 against 21.5 steps per segment on
    atrium@100k, 6.4 against 5.5 on cornell)."""
    slots = np.full((max(n - 1, 0), 4), -1, np.int64)
    ch = np.asarray(children, np.int64)
    if bounds is not None:
        b = np.asarray(bounds, np.float32)
        e = b[:, 1] - b[:, 0]
        size = (e[:, 0] + e[:, 1]) + e[:, 2]
    for i in range(n - 1):
        if bounds is None:
            k = 0
            for c in ch[i]:
                if c >= n - 1:
                    slots[i, k] = c
                    k += 1
                else:
                    slots[i, k:k + 2] = ch[c]
                    k += 2
            continue
        row = [int(ch[i, 0]), int(ch[i, 1])]
        for _ in range(2):
            inner = [k for k, c in enumerate(row) if c < n - 1]
            if not inner:
                break
            best = inner[0]
            for k in inner[1:]:
                if size[row[k]] > size[row[best]]:
                    best = k
            left, right = (int(x) for x in ch[row[best]])
            row[best] = left
            row.append(right)
        slots[i, :len(row)] = row
    return slots


def _exponent_bits(x: np.ndarray) -> np.ndarray:
    return ((np.asarray(x, np.float32).view(np.uint32) >> np.uint32(23)) & np.uint32(0xFF)).astype(np.int64)


def _pow2(biased: np.ndarray) -> np.ndarray:
    """2^(biased − 127) as float32 (biased in 1 … 254)."""
    return (np.asarray(biased, np.uint32) << np.uint32(23)).view(np.float32)


def wide_exponents(node_lo: np.ndarray, node_hi: np.ndarray) -> np.ndarray:
    """Biased per-axis scale exponents k (float32 arithmetic, as bvh_build.wgsl's pack): the
    smallest power of two s = 2^(k − 127) whose 255 steps, from the node's lower bound rounded
    down to a multiple of s, reach its upper bound, and at least twice the float32 spacing
    (ulp) of the node's largest coordinate. The latter makes every origin + q · s a multiple of
    s below 2^24 · s in magnitude: exact in float32, so dequantising rounds nothing and the
    box test sees exactly the conservative bounds the pack chose (no fix-up of the rounding)."""
    lo, hi = np.asarray(node_lo, np.float32), np.asarray(node_hi, np.float32)
    x = (hi - lo) * INV_QUANT
    xb = x.view(np.uint32)
    k = _exponent_bits(x) + ((xb & np.uint32(0x7FFFFF)) != 0)
    k = np.maximum(np.maximum(k, _exponent_bits(np.maximum(np.abs(lo), np.abs(hi))) - 22), 1)
    for _ in range(3):  # floor/ceil may add a step at each end: 2 doublings at most
        inv = _pow2(254 - k)
        span = np.ceil(hi * inv) - np.floor(lo * inv)
        k = np.minimum(np.where(span > QUANT_MAX, k + 1, k), 253)
    return k


def pack_wide(bounds: np.ndarray, children: np.ndarray, pad: float) -> np.ndarray:
    """(n − 1, 16) uint32: the 4-wide nodes of a hierarchy with boxes `bounds` (2n − 1, 2, 3),
    padded as the trace tests them (`padded_bounds`), quantised conservatively: lower bounds
    rounded down, upper bounds up, to the node's grid (bvh_build.wgsl pack, word for word)."""
    n = (len(bounds) + 1) // 2
    nodes = np.zeros((max(n - 1, 0), WIDE_WORDS), np.uint32)
    if n < 2:
        return nodes
    boxes = padded_bounds(bounds, pad)
    slots = wide_slots(children, n, bounds)
    valid = slots >= 0
    sb = boxes[np.where(valid, slots, 0)]                       # (n − 1, 4, 2, 3)
    big = np.float32(np.finfo(np.float32).max)
    node_lo = np.where(valid[..., None], sb[:, :, 0], big).min(axis=1)
    node_hi = np.where(valid[..., None], sb[:, :, 1], -big).max(axis=1)
    k = wide_exponents(node_lo, node_hi)                        # (n − 1, 3)
    inv = _pow2(254 - k)[:, None, :]
    base = np.floor(node_lo * inv[:, 0])
    qlo = np.clip(np.floor(sb[:, :, 0] * inv) - base[:, None], 0, QUANT_MAX)
    qhi = np.clip(np.ceil(sb[:, :, 1] * inv) - base[:, None], 0, QUANT_MAX)
    qlo = np.where(valid[..., None], qlo, 0).astype(np.uint32)  # empty: the whole node
    qhi = np.where(valid[..., None], qhi, QUANT_MAX).astype(np.uint32)
    nodes[:, 0:3] = (base * _pow2(k)).astype(np.float32).view(np.uint32)
    nodes[:, 3] = (k[:, 0] | (k[:, 1] << 8) | (k[:, 2] << 16)).astype(np.uint32)
    leaf = slots >= n - 1
    nodes[:, 4:8] = np.where(valid, np.where(leaf, LEAF | (slots - (n - 1)), slots),
                             WIDE_EMPTY).astype(np.uint32)
    shift = (8 * np.arange(4, dtype=np.uint32))[None, :]
    for axis in range(3):
        nodes[:, 8 + axis] = (qlo[:, :, axis] << shift).sum(axis=1, dtype=np.uint32)
        nodes[:, 11 + axis] = (qhi[:, :, axis] << shift).sum(axis=1, dtype=np.uint32)
    return nodes


def unpack_wide(nodes: np.ndarray) -> dict:
    """The 4-wide nodes read back: refs (m, 4) uint32, origin (m, 3), scale (m, 3) and the
    dequantised boxes (m, 4, 2, 3), float32, computed as the trace computes them."""
    nodes = np.asarray(nodes, np.uint32).reshape(-1, WIDE_WORDS)
    origin = nodes[:, 0:3].copy().view(np.float32)
    k = (nodes[:, 3:4] >> (8 * np.arange(3, dtype=np.uint32))) & np.uint32(0xFF)
    scale = _pow2(k)
    shift = 8 * np.arange(4, dtype=np.uint32)
    q = ((nodes[:, 8:14, None] >> shift[None, None, :]) & np.uint32(0xFF)).astype(np.float32)
    q = q.transpose(0, 2, 1).reshape(-1, 4, 2, 3)               # (m, slot, lo/hi, axis)
    boxes = origin[:, None, None, :] + q * scale[:, None, None, :]
    return {"refs": nodes[:, 4:8], "origin": origin, "exponents": k, "scale": scale,
            "q": q, "boxes": boxes.astype(np.float32)}


def trace(ref: dict, tris: np.ndarray, p0, p1, eps_t: float = 1e-4, pad: float = 0.0,
          nodes: np.ndarray | None = None, counts: dict | None = None):
    """(blocked, nodes fetched, triangles tested) of segment p0 → p1 through the 4-wide nodes
    (`pack_wide` of a `build` result, or `nodes` as given: the GPU's) in wgsl/structures/bvh.wgsl's
    order: per node the 4 slot boxes (the segment in the node's frame: one multiply-add per
    bound, float32 as on the GPU); every hit leaf's triangle tested (the 4 slots are
    written out on the GPU: all run), a hit ends it; the hit internal slots sorted by entry t
    (the same 5 compare-swaps as the GPU), the nearest next, the others on the stack. Triangle
    tests in float64 (slow: for small cases). `counts` (a dict) gets "empty_boxes_entered":
    how often an empty slot's box was hit and its reference turned it away."""
    tris, p0, inv, o64, d64 = _walk_start(ref, tris, p0, p1)
    n = len(tris)
    if n == 1:
        return _hits(tris[0], o64, d64, eps_t), 0, 1
    if nodes is None:
        nodes = pack_wide(ref["bounds"], ref["children"], pad)
    wide = ref.get("_unpacked")
    if wide is None or wide[0] is not nodes:
        wide = (nodes, unpack_wide(nodes))
        ref["_unpacked"] = wide
    unpacked = wide[1]
    refs, q, origin, scale = unpacked["refs"], unpacked["q"], unpacked["origin"], unpacked["scale"]
    zero, one = np.float32(0), np.float32(1)
    stack, node, steps, visits = [], 0, 0, 0
    while True:
        steps += 1
        # the GPU's box test: t = q · (scale · inv) + (origin − p0) · inv, float32, not fused
        step = scale[node] * inv
        base = (origin[node] - p0) * inv
        a = q[node, :, 0] * step + base                          # (slot, axis)
        b = q[node, :, 1] * step + base
        t_in = np.maximum(np.minimum(a, b).max(axis=1), zero)
        t_out = np.minimum(np.maximum(a, b).min(axis=1), one)
        t = [2.0] * 4
        r = [int(x) for x in refs[node]]
        blocked = False
        for c in range(4):
            if not t_in[c] <= t_out[c]:
                continue
            if r[c] == WIDE_EMPTY:
                if counts is not None:
                    counts["empty_boxes_entered"] = counts.get("empty_boxes_entered", 0) + 1
            elif r[c] >= LEAF:
                visits += 1
                blocked = _hits(tris[r[c] - LEAF], o64, d64, eps_t) or blocked
            else:
                t[c] = float(t_in[c])
        if blocked:
            return True, steps, visits
        for a, b in ((0, 1), (2, 3), (0, 2), (1, 3), (1, 2)):
            if t[b] < t[a]:
                t[a], t[b], r[a], r[b] = t[b], t[a], r[b], r[a]
        hits = sum(x <= 1.0 for x in t)
        if hits:
            stack.extend(r[k] for k in range(hits - 1, 0, -1))  # the farthest deepest
            node = r[0]
        elif stack:
            node = stack.pop()
        else:
            return False, steps, visits
