"""check_mesh's checks for many meshes at once (core.numeric.check_scene): which meshes are
certainly sound, found with whole-array passes over all of their distinct arrays.

A glTF file of 20,000 meshes was checked one mesh at a time: a dozen numpy calls a mesh on
arrays of 8 vertices, ~50 µs a mesh of call overhead (1 s for the benchmark's flat city, 0.8 s
for 8,000 primitives of their own; benchmarks/results/gltf-load-cpu-2026-12-18b.md). Here the
distinct arrays are concatenated once and checked in one pass each, the transforms stacked
and checked in one pass.

This only ever answers "certainly passes, and check_mesh would change nothing": a mesh of
any other form (a list assigned, another dtype, an empty mesh, a transform not a float64
4×4 array), any mesh some check fails, and one whose world bounds come within rounding of
the limit, is left to check_mesh, which checks it as before and raises the same one-line
error naming the mesh and the fix (or repairs its normals, with the same warning). So what
check_scene refuses, repairs and says is unchanged; only the sound meshes cost less.

Only small arrays are batched (a big one's checks cost check_mesh their work, not its calls),
and at most _BATCH_ROWS distinct rows at a time: the batch's copies stay bounded however many
meshes a scene has, and a big mesh is checked in the memory it took before.
"""

from __future__ import annotations

import numpy as np

from ..scene import Mesh

#: check_placement's slack for the batch's world bounds: a mesh whose bounds computed here
#: come within this fraction of the sums they are made of (of the limit) goes to check_mesh.
#: The batched products may round differently from check_placement's 3×3 @ 3 (another order
#: of the three terms, FMA): that moves the result by a few ulp of those sums, far below this.
_SLACK = 1e-9
#: the largest array the batch reads: a bigger one costs check_mesh nothing but its work, and
#: is left to it (its memory as before: the batch would copy it, its normals in float64)
_MOST_ROWS = 1 << 16
#: the distinct rows one batch concatenates (~90 bytes a row of temporaries: ~24 MB), so that a
#: scene of many small meshes is checked in bounded memory, a batch at a time
_BATCH_ROWS = 1 << 18


def _distinct(arrays: list) -> tuple[list, np.ndarray]:
    """The distinct objects of `arrays` (by identity: meshes instanced from one glTF mesh hold
    the same arrays), and for each entry of `arrays` the index of its distinct one."""
    index: dict[int, int] = {}
    which = [index.setdefault(i, len(index)) for i in map(id, arrays)]
    unique = list({id(a): a for a in arrays}.values())  # in the order `index` numbered them
    return unique, np.array(which, np.intp)


def _of_form(arrays: list, width: int, dtype) -> tuple[list[int], np.ndarray]:
    """Which of `arrays` the batch reads (numpy arrays of `dtype`, N×`width`, N > 0: check_mesh
    decides for any other), and every one's length (-1 for the others)."""
    usable, lengths = [], np.full(len(arrays), -1, np.int64)
    for k, a in enumerate(arrays):
        if (type(a) is np.ndarray and a.dtype == dtype and a.ndim == 2 and a.shape[1] == width
                and 0 < len(a) <= _MOST_ROWS):
            usable.append(k)
            lengths[k] = len(a)
    return usable, lengths


def _reduced(ufunc, arrays: list, values: np.ndarray) -> np.ndarray:
    """`ufunc` reduced over each of `arrays`' rows in `values`, their concatenation."""
    lengths = np.fromiter((len(a) for a in arrays), np.intp, len(arrays))
    return ufunc.reduceat(values, np.concatenate(([0], np.cumsum(lengths)[:-1])), axis=0)


def sound_meshes(meshes: list, materials: int, limit: float) -> list[bool]:
    """Per mesh of `meshes`: True when check_mesh(mesh, materials) certainly passes it and
    changes nothing (`limit`: core.numeric's MAX_COORDINATE); False: not known, check_mesh
    decides. The checks, as check_mesh and check_placement make them: positions finite,
    indices within the vertices, normals finite and not zero-length (else repaired), uvs
    finite, one normal and uv a vertex; the material an index of the scene's; the transform
    finite, affine, within ±limit; the placed bounds within ±limit."""
    sound = [False] * len(meshes)
    chosen, rows, known = [], 0, set()
    for k, mesh in enumerate(meshes):
        if isinstance(mesh, Mesh):
            t, m = mesh.transform, mesh.material
            if (type(t) is np.ndarray and t.shape == (4, 4) and t.dtype == np.float64
                    and type(m) is int and 0 <= m < materials):
                chosen.append(k)
                p = mesh.positions  # (what it is: _sound finds out; a list, None, ...)
                if type(p) is np.ndarray and id(p) not in known and len(p) <= _MOST_ROWS:
                    known.add(id(p))  # (the arrays this batch holds so far)
                    rows += len(p)
        if rows > _BATCH_ROWS or (k == len(meshes) - 1 and chosen):
            for j, passed in zip(chosen, _sound([meshes[j] for j in chosen], limit)):
                sound[j] = passed
            chosen, rows, known = [], 0, set()
    return sound


def _sound(group: list, limit: float) -> list[bool]:
    """sound_meshes of `group`, meshes of eligible types, transforms and materials."""
    positions, p_of = _distinct([m.positions for m in group])
    indices, i_of = _distinct([m.indices for m in group])
    normals, n_of = _distinct([m.normals for m in group])
    uvs, uv_of = _distinct([m.uvs for m in group])

    # positions: finite, and each array's bounds (check_placement's lo, float64, and hi)
    usable, p_count = _of_form(positions, 3, np.float32)
    p_ok, lo, hi = np.zeros(len(positions), bool), np.zeros((len(positions), 3)), np.zeros(
        (len(positions), 3))
    if usable:
        arrays = [positions[k] for k in usable]
        values = np.concatenate(arrays)
        lo[usable] = _reduced(np.minimum, arrays, values)
        hi[usable] = _reduced(np.maximum, arrays, values)
        p_ok[usable] = _reduced(np.logical_and, arrays, np.isfinite(values).all(axis=1))
    # indices: within the vertices of each mesh that uses them (uint32: none below 0)
    usable, _ = _of_form(indices, 3, np.uint32)
    top = np.full(len(indices), np.iinfo(np.int64).max, np.int64)
    if usable:
        arrays = [indices[k] for k in usable]
        top[usable] = _reduced(np.maximum, arrays, np.concatenate(arrays).max(axis=1))
    # normals: finite and not zero-length, by repair_normals' own test (row by row, the same
    # float64 sums: the same answer for every row)
    usable, n_count = _of_form(normals, 3, np.float32)
    n_ok = np.zeros(len(normals), bool)
    if usable:
        arrays = [normals[k] for k in usable]
        stacked = np.concatenate(arrays).astype(np.float64)
        length = np.sqrt(np.add.reduce(stacked * stacked, axis=1))
        n_ok[usable] = _reduced(np.logical_and, arrays, np.isfinite(length) & (length >= 1e-12))
    usable, uv_count = _of_form(uvs, 2, np.float32)
    uv_ok = np.zeros(len(uvs), bool)
    if usable:
        arrays = [uvs[k] for k in usable]
        uv_ok[usable] = _reduced(np.logical_and, arrays,
                                 np.isfinite(np.concatenate(arrays)).all(axis=1))

    count = p_count[p_of]
    ok = p_ok[p_of] & n_ok[n_of] & uv_ok[uv_of] & (top[i_of] < count)
    ok &= (n_count[n_of] == count) & (uv_count[uv_of] == count)
    # transforms: affine4's and check_placement's checks, all meshes at once
    t = np.stack([m.transform for m in group])
    with np.errstate(invalid="ignore", over="ignore"):  # what is not finite is refused here
        ok &= np.isfinite(t).all(axis=(1, 2))
        ok &= (np.abs(t[:, 3] - (0.0, 0.0, 0.0, 1.0)) <= 1e-6).all(axis=1)
        ok &= np.abs(t).max(axis=(1, 2)) <= limit
        m3, move = t[:, :3, :3], t[:, :3, 3]
        lo, hi = lo[p_of], hi[p_of]
        mid, half = (lo + hi) / 2, (hi - lo) / 2
        centre = np.einsum("kij,kj->ki", m3, mid) + move
        reach = np.abs(centre) + np.einsum("kij,kj->ki", np.abs(m3), half)
        # what rounding can move: a fraction of the sums of the terms' magnitudes
        terms = np.einsum("kij,kj->ki", np.abs(m3), np.abs(mid) + half) + np.abs(move)
        ok &= (reach + _SLACK * terms).max(axis=1) <= limit
    return ok.tolist()
