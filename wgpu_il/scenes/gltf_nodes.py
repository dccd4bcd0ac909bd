"""The node hierarchy of a glTF file: the walk from the scene's roots, and every walked node's
local and world matrix, for files of tens of thousands of nodes.

The walk did it node by node with numpy: each node's TRS as three small arrays, np.all over
each for finiteness, np.linalg.norm, np.eye and quat_matrix's 3×3 array: ~100 µs a node, so a
50,000-node chain (a 1 MB file) took 5–10 s before its one mesh was read (tests/hostile/
FUZZ.md). Here the hierarchy is walked first (the cycle check, each node's parent, in the same
depth-first document order), then the local matrices of all walked nodes are made at once:
one array of every TRS node's translations, rotations and scales, one of every matrix node's
matrices, checked and composed in whole-array operations, then one matrix product a node
down the hierarchy. Every number comes out bit-identical to the node-by-node code
(`local_matrix`, kept for the nodes the arrays cannot take and for the animation graph): the
same IEEE operations on the same values, element by element (a quaternion's norm is the same
`dot` that np.linalg.norm takes; each world matrix the same `parent @ local` of the same
memory layout), so an animation's first `evaluate` finds every mesh where the loader put it.

What the arrays cannot take as numbers (a bool, a string, a nested list, a value of the wrong
length: numpy's conversions accept or refuse those in their own ways) goes through
`local_matrix`, as do all nodes when any node is refused, so that the error is the one the
node-by-node walk raised first, in the same words.
"""

from __future__ import annotations

import numpy as np

from .gltf_not_drawn import MATRIX_AND_TRS
from .transforms import quat_matrix

#: what a TRS node leaves out (glTF 5.25 defaults)
_DEFAULTS = {"translation": [0, 0, 0], "rotation": [0, 0, 0, 1], "scale": [1, 1, 1]}


def local_matrix(reader, node: dict, index: int) -> np.ndarray:
    """One node's local matrix (4×4 float64), or the SceneError naming what is wrong with its
    transform: the node-by-node reading the arrays of `walk` reproduce."""
    try:
        if "matrix" in node:
            m = np.asarray(node["matrix"], np.float64)
            if m.shape != (16,) or not np.all(np.isfinite(m)) or np.abs(m[3::4] - (0, 0, 0, 1)).max() > 1e-6:
                raise ValueError("matrix must have 16 finite numbers, its last row 0, 0, 0, 1")
            return m.reshape(4, 4).T  # glTF stores matrices column-major
        t = np.asarray(node.get("translation", [0, 0, 0]), np.float64).reshape(3)
        q = np.asarray(node.get("rotation", [0, 0, 0, 1]), np.float64).reshape(4)
        s = np.asarray(node.get("scale", [1, 1, 1]), np.float64).reshape(3)
    except (ValueError, TypeError) as e:
        raise reader.error(f"nodes[{index}] has a malformed transform: {e}") from e
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(s))):
        raise reader.error(f"nodes[{index}] has a non-finite translation, rotation or scale")
    norm = np.linalg.norm(q)
    if not norm > 1e-12:
        raise reader.error(f"nodes[{index}].rotation is not a unit quaternion")
    m = np.eye(4)
    m[:3, :3] = quat_matrix(q / norm) * s  # columns scaled: R @ diag(s)
    m[:3, 3] = t
    return m


def root_nodes(reader) -> list[int]:
    scenes = reader.entries("scenes")
    if scenes:
        index = reader.doc.get("scene", 0)
        return list(reader.item("scenes", index, "the default 'scene'").get("nodes", []))
    # No scenes: every node that is nobody's child is a root.
    children = {c for n in reader.entries("nodes") for c in n.get("children", [])}
    return [i for i in range(len(reader.entries("nodes"))) if i not in children]


def walk(reader) -> list[tuple[int, dict, np.ndarray]]:
    """(node index, node, world matrix) of every node of the scene, depth-first in document
    order; `reader.parents` gets each walked node's parent, and `reader.node_values` its
    (translation, rotation, scale) or matrix as read (animation.read_gltf's Nodes keep them)."""
    order = []  # (index, node, parent's position in order or -1)
    try:
        _hierarchy(reader, order)
    except Exception:
        # the walk checked each node's transform before going down to its children: a node
        # before the one that failed may have the error to report
        for index, node, _ in order:
            local_matrix(reader, node, index)
        raise
    locals_ = _local_matrices(reader, order)
    worlds = []
    eye = np.eye(4)
    for k, (_, _, parent) in enumerate(order):
        # one product a node, as the node-by-node walk made it (an identity above the roots):
        # the same operands in the same memory layout give the same bits
        worlds.append((eye if parent < 0 else worlds[parent]) @ locals_[k])
    return [(index, node, world) for (index, node, _), world in zip(order, worlds)]


def _hierarchy(reader, order: list):
    """Fill `order` with the walked nodes: what the node-by-node walk checked, in its order."""
    stack = [(i, -1, None) for i in reversed(root_nodes(reader))]
    seen = set()
    parents = reader.parents
    docs = reader.entries("nodes") if stack else []  # (as item asked: only for a node to walk)
    count = len(docs)
    while stack:
        index, parent, parent_index = stack.pop()
        # reader.item's checks, inline (a call a node was a tenth of the walk); it says why
        node = docs[index] if type(index) is int and 0 <= index < count else None
        if type(node) is not dict:
            node = reader.item("nodes", index, "a scene or node")
        if index in seen:
            raise reader.error(f"nodes[{index}] is reached twice: the node hierarchy has a cycle "
                               "or a node with two parents")
        seen.add(index)
        parents[index] = parent_index
        if "matrix" in node and ("translation" in node or "rotation" in node or "scale" in node):
            # not valid glTF (5.25); read as three.js and Blender read it, said out loud
            reader.not_drawn.note(MATRIX_AND_TRS, f"nodes[{index}]")
        here = len(order)
        order.append((index, node, parent))
        stack.extend((c, here, index) for c in reversed(node.get("children", [])))


def _numbers(value, size: int) -> bool:
    """`value` is a list of `size` JSON numbers (ints or floats, not bools)."""
    if type(value) is not list or len(value) != size:
        return False
    for v in value:
        kind = type(v)
        if kind is not float and kind is not int:
            return False
    return True


def _local_matrices(reader, order: list) -> list[np.ndarray]:
    """The local matrix of every node of `order`, in its order."""
    trs, matrices, odd = [], [], []  # positions in order
    for k, (_, node, _) in enumerate(order):
        if "matrix" in node:
            (matrices if _numbers(node["matrix"], 16) else odd).append(k)
        elif (("translation" not in node or _numbers(node["translation"], 3))
              and ("rotation" not in node or _numbers(node["rotation"], 4))
              and ("scale" not in node or _numbers(node["scale"], 3))):
            trs.append(k)
        else:
            odd.append(k)
    out: list = [None] * len(order)
    values = reader.node_values
    try:
        with np.errstate(all="ignore"):  # nothing here overflows that the walk did not let by
            ok = _trs_matrices(order, trs, out, values) & _matrix_matrices(order, matrices, out,
                                                                          values)
    except (ValueError, TypeError, OverflowError):  # an int past float64 (10**400)
        ok = False
    if not ok:  # some node is refused: the first in walk order, in the node-by-node words
        return [local_matrix(reader, node, index) for index, node, _ in order]
    for k in odd:  # what numpy's conversions decide (refused ones raise here, in walk order)
        index, node, _ = order[k]
        out[k] = local_matrix(reader, node, index)
        if "matrix" in node:
            values[index] = out[k]
    return out


def _trs_matrices(order, trs: list[int], out: list, values: dict) -> bool:
    """Local matrices of the TRS nodes at positions `trs`, into `out`: T · R · S with R the
    normalised rotation's (quat_matrix's operations, a whole column of nodes at a time)."""
    if not trs:
        return True
    nodes = [order[k][1] for k in trs]
    t = np.array([n.get("translation", _DEFAULTS["translation"]) for n in nodes], np.float64)
    q = np.array([n.get("rotation", _DEFAULTS["rotation"]) for n in nodes], np.float64)
    s = np.array([n.get("scale", _DEFAULTS["scale"]) for n in nodes], np.float64)
    if not (np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(s).all()):
        return False
    # np.linalg.norm of one quaternion is sqrt(q.dot(q)): the same dot, row by row
    norm = np.sqrt(np.array([r.dot(r) for r in q]))
    if not (norm > 1e-12).all():
        return False
    x, y, z, w = (q / norm[:, None]).T
    m = np.zeros((len(trs), 4, 4))
    r = m[:, :3, :3]
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    r *= s[:, None, :]  # columns scaled: R @ diag(s)
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    for j, k in enumerate(trs):
        out[k] = m[j]
        values[order[k][0]] = (t[j], q[j], s[j])
    return True


def _matrix_matrices(order, matrices: list[int], out: list, values: dict) -> bool:
    """Local matrices of the matrix nodes at positions `matrices`, into `out`: each the
    transpose of its column-major 16 numbers, the same strided view local_matrix returns."""
    if not matrices:
        return True
    a = np.array([order[k][1]["matrix"] for k in matrices], np.float64)
    if not np.isfinite(a).all() or np.abs(a[:, 3::4] - (0, 0, 0, 1)).max() > 1e-6:
        return False
    views = a.reshape(-1, 4, 4).transpose(0, 2, 1)
    for j, k in enumerate(matrices):
        out[k] = views[j]
        values[order[k][0]] = views[j]
    return True
