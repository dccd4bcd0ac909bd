"""A mesh's arrays as memory only the mesh holds, read-only (Mesh keeps them through
`own_array`; the upload marks what it compares by identity with `freeze`)."""

from __future__ import annotations

import numpy as np


def freeze(*arrays) -> None:
    """Mark `arrays` read-only, and the arrays they view: an edit of one fails at the caller's
    line (numpy's "assignment destination is read-only") instead of going unseen."""
    for a in arrays:
        while isinstance(a, np.ndarray):
            a.flags.writeable = False
            a = a.base


def _read_only_memory(a: np.ndarray) -> bool:
    """Nobody can write `a`'s memory: `a` and every array it views are read-only, down to a
    buffer that is (a loader's view of a file's bytes)."""
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    if a is None:
        return True
    try:
        return memoryview(a).readonly
    except TypeError:  # a foreign object behind __array_interface__: it may write
        return False


#: the arrays a Mesh owns, read-only (the upload compares them by identity)
MESH_ARRAYS = frozenset({"positions", "normals", "uvs", "indices"})


def own_array(a: np.ndarray, given=None) -> np.ndarray:
    """`a` (made from `given`, what the caller passed) as a mesh's array or a material's
    texture: memory nobody else can write, read-only. `a` itself when it is that already (a
    read-only view of read-only memory: the loaders' of a file's bytes) or was made from
    `given` by a conversion (float64 to float32: memory only `a` views), else a copy.

    Why a copy of the caller's memory: freezing an array freezes it and the array owning its
    memory, never the other views of that memory the caller may hold (`v = big[:n]` given as
    `v` went on being writable, as did a bytearray or mmap behind np.frombuffer, and any
    `flat = verts.reshape(-1)`): an edit through them changed what the mesh holds unseen, and
    the renderer drew its stale upload (numpy can neither find nor freeze them). `given` and
    what it views are frozen too when `a` was a view of them (as the upload froze them
    before), so an edit of the caller's own array fails at its line rather than being
    ignored; an array converted (float64 given for float32) stays the caller's to edit.

    The cost: a mesh of 1M triangles (500k vertices, normals and uvs given) was made in
    1.5 ms, 10 ms with its 28 MB copied (the lavapipe machine); without normals given,
    computing them takes 1.8 s."""
    if not _read_only_memory(a):
        if isinstance(given, np.ndarray) and np.may_share_memory(a, given):
            a = a.copy()
            freeze(given)
        freeze(a)  # (a conversion's temporary, which `a` may view, has no other holder)
    return a


def cross3(a, b) -> np.ndarray:
    """np.cross of two 3-vectors, the same products and differences (the same bits) without
    its axis handling: 35 → 1.3 µs a call on lavapipe's host; scene.look_at_matrix makes two a
    light view packed, and a frame of 1,000 new or moving lights packs 1,500 views
    (benchmarks/many_lights.py)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
