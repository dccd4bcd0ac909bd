"""A glTF primitive's triangles as one flat index list: its `indices` accessor read and checked,
strips and fans triangulated (glTF 3.7.2.1), a partial last triangle left out (said out loud)."""

from __future__ import annotations

import numpy as np

from .gltf_not_drawn import PARTIAL_TRIANGLE

MODE_NAMES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES",
              5: "TRIANGLE_STRIP", 6: "TRIANGLE_FAN"}
TRIANGLE_MODES = (4, 5, 6)  # TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN


def triangle_list(mode: int, vertices: np.ndarray) -> np.ndarray:
    """The triangles (flat, 3 per triangle) of a primitive's vertex sequence in `mode`, by glTF
    3.7.2.1's formulas: strip p_i = {v_i, v_(i+1+i%2), v_(i+2-i%2)} (every other triangle
    swapped, so all keep the strip's winding), fan p_i = {v_(i+1), v_(i+2), v_0}."""
    if mode == 4:
        return vertices
    i = np.arange(max(len(vertices) - 2, 0))
    if mode == 5:
        corners = np.stack([i, i + 1 + i % 2, i + 2 - i % 2], axis=1)
    else:
        corners = np.stack([i + 1, i + 2, np.zeros_like(i)], axis=1)
    return vertices[corners].reshape(-1)


def triangle_indices(reader, prim: dict, mode: int, n: int, what: str) -> np.ndarray:
    """The flat triangle-list indices of primitive `prim` (`what`) of `n` vertices in `mode`."""
    if "indices" in prim:
        acc = reader.item("accessors", prim["indices"], f"{what}.indices")
        if acc.get("type") != "SCALAR":
            # glTF 3.7.2.1: indices MUST be SCALAR. A VEC3 one was flattened into a triangle
            # list, one guess among several (a reader that honours its element count draws a
            # third of it), so the file is refused rather than drawn as we happen to read it.
            raise reader.error(f"{what}.indices is accessors[{prim['indices']}] of type "
                               f"{acc.get('type')!r}, but glTF requires indices to be SCALAR "
                               "(one index per element): re-export the file")
        indices = reader.accessor(prim["indices"], f"{what}.indices", as_float=False).reshape(-1)
        if indices.dtype.kind != "u":
            raise reader.error(f"{what}.indices must be unsigned integers")
    else:  # non-indexed: the vertices in order
        indices = np.arange(n, dtype=np.uint32)
    indices = triangle_list(mode, indices)
    if len(indices) % 3:
        # TRIANGLES with 3n + 1 or 3n + 2 indices: the Khronos validator warns
        # (MESH_PRIMITIVE_INCOMPATIBLE_MODE), it does not refuse; viewers draw the n whole
        # triangles, as WebGL's drawElements does. The file was refused.
        reader.not_drawn.note(PARTIAL_TRIANGLE, f"{what} ({len(indices)} indices)")
        indices = indices[:len(indices) - len(indices) % 3]
    return indices
