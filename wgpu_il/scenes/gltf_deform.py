"""Deformed glTF meshes at the file's pose, when the file is read: morph targets at their
default weights (3.7.2.2) and skins (3.7.3).

Morph targets: POSITION and NORMAL plus Σ w_i · the target's displacement, with the node's
`weights`, else the mesh's (animated weights are skipped: animation.py).

Skins: a skinned mesh's vertices go through its joints' world matrices, and the transform of
the node carrying the mesh is ignored, as the spec requires. Linear blend skinning on the CPU:
v' = Σ_k w_k · (world(joint_k) · inverseBind_k) · v, over every JOINTS_n / WEIGHTS_n set.

Normals are carried by the inverse transpose of the blended 3×3 (as a node's transform carries
them; Mesh normalises them), and a triangle whose blended matrix mirrors has its winding
reversed, as a mirroring node transform does. Animations move nodes, not the skinned
vertices: a skinned mesh stays at the file's pose (animation.py; the reader says so).
"""

from __future__ import annotations

import numpy as np


def joint_matrices(reader, skin_index, worlds: dict, node_index: int) -> np.ndarray:
    """(J, 4, 4) world(joint_k) · inverseBind_k of glTF skins[skin_index]."""
    skin = reader.item("skins", skin_index, f"nodes[{node_index}].skin")
    joints = skin.get("joints")
    if not isinstance(joints, list) or not joints:
        raise reader.error(f"skins[{skin_index}] needs a non-empty joints array")
    missing = [j for j in joints if j not in worlds]
    if missing:
        raise reader.error(f"skins[{skin_index}] has joint nodes[{missing[0]!r}], which is not in "
                           "the scene's node hierarchy")
    if skin.get("inverseBindMatrices") is None:  # glTF: identity matrices
        inverse_bind = np.tile(np.eye(4), (len(joints), 1, 1))
    else:
        raw = reader.accessor(skin["inverseBindMatrices"], f"skins[{skin_index}] "
                              "inverseBindMatrices").astype(np.float64)
        # glTF (skin.schema.json): the accessor's count MUST be at least the joints' (one file
        # may share a longer accessor between skins): joint k takes matrix k, the rest unused
        if raw.shape[1:] != (16,) or len(raw) < len(joints):
            raise reader.error(f"skins[{skin_index}].inverseBindMatrices must be at least "
                               f"{len(joints)} MAT4, one per joint; has shape {raw.shape}")
        inverse_bind = raw[:len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
        if not np.all(np.isfinite(inverse_bind)):
            raise reader.error(f"skins[{skin_index}].inverseBindMatrices are not finite")
    return np.stack([worlds[j] for j in joints]) @ inverse_bind


def skin_vertices(reader, attributes: dict, matrices: np.ndarray, positions, normals, what,
                  decoded=None):
    """World-space (positions, normals, mirrored per vertex) of a skinned primitive; `decoded`:
    the attributes a KHR_draco_mesh_compression primitive's Draco data holds, read in place of
    their accessors (which only describe the decoded data). Such a primitive was drawn in its
    bind pose through its node's transform (said in a warning), though its joints and weights
    are in the decoded data."""
    def read(key, as_float):
        if decoded and key in decoded:
            return decoded[key]
        return reader.accessor(attributes[key], f"{what} {key}", as_float=as_float)

    n = len(positions)
    blended = np.zeros((n, 4, 4))
    sets = 0
    while f"JOINTS_{sets}" in attributes and f"WEIGHTS_{sets}" in attributes:
        joints, weights = read(f"JOINTS_{sets}", False), read(f"WEIGHTS_{sets}", True)
        if joints.shape != (n, 4) or weights.shape != (n, 4):
            raise reader.error(f"{what} JOINTS_{sets} and WEIGHTS_{sets} must be VEC4, one per "
                               "vertex")
        if joints.dtype.kind != "u":
            # joint numbers stored as floats or signed integers (a Draco attribute of
            # DT_FLOAT32, an accessor of FLOAT) were refused as "refers past its joints"
            source = "its Draco data holds" if decoded and f"JOINTS_{sets}" in decoded \
                else "its accessor holds"
            kind = "floats" if joints.dtype.kind == "f" else "signed integers"
            raise reader.error(f"{what} JOINTS_{sets}: {source} {kind} ({joints.dtype}), but joint "
                               "numbers must be unsigned integers (glTF: UNSIGNED_BYTE or "
                               "UNSIGNED_SHORT); re-export the skin with integer joints")
        if joints.size and int(joints.max()) >= len(matrices):
            raise reader.error(f"{what} JOINTS_{sets} refers past its skin's {len(matrices)} "
                               "joints")
        blended += np.einsum("vc,vcij->vij", weights.astype(np.float64),
                             matrices[joints.astype(np.int64)])
        sets += 1
    if sets == 0:
        raise reader.error(f"{what} is on a node with a skin but has no JOINTS_0/WEIGHTS_0")
    p = np.einsum("vij,vj->vi", blended[:, :3, :3], positions.astype(np.float64))
    p += blended[:, :3, 3]
    if not np.all(np.isfinite(p)):
        raise reader.error(f"{what}: skinned positions are not finite")
    m3 = blended[:, :3, :3]
    det = np.linalg.det(m3)
    mirrored = det < 0
    if normals is not None:
        # Normals go through the inverse transpose, as a node's transform carries them
        # (scene.normal_matrix): the blended 3×3 itself tilts a sloped face's normal the wrong
        # way under a non-uniformly scaled joint (squash and stretch). The cofactor matrix with
        # det's sign is |det|·(M⁻¹)ᵀ (Mesh normalises the length) and stays defined for a
        # singular blend.
        a, b, c = m3[:, :, 0], m3[:, :, 1], m3[:, :, 2]
        cofactor = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=2)
        cofactor[mirrored] *= -1
        normals = np.einsum("vij,vj->vi", cofactor, normals.astype(np.float64)).astype(np.float32)
    return p.astype(np.float32), normals, mirrored


def unmirrored(indices: np.ndarray, mirrored: np.ndarray) -> np.ndarray:
    """Triangle-list `indices` with the winding of each triangle whose first vertex's blended
    matrix mirrors reversed, as a mirroring node transform's is."""
    if len(indices) == 0 or len(indices) % 3:
        return indices
    flip = np.repeat(mirrored[indices[0::3].astype(np.int64)], 3)
    swapped = indices.reshape(-1, 3)[:, [0, 2, 1]].reshape(-1)
    return np.where(flip, swapped, indices)


def morphed(reader, prim, weights, positions, normals, what):
    """POSITION and NORMAL at the morph targets' weights (glTF 3.7.2.2: the attribute plus
    Σ w_i · the target's displacement); the accessors' cached arrays stay as read."""
    targets = prim.get("targets", [])
    if not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
        raise reader.error(f"{what}.targets must be an array of objects")
    n = len(positions)
    for i, target in enumerate(targets):
        w = weights[i] if i < len(weights) else 0.0
        if w == 0.0:
            continue
        where = f"{what}.targets[{i}]"
        offset = reader.vertex_attribute(target, "POSITION", 3, where, n)
        if offset is not None:
            positions = (positions + np.float32(w) * offset).astype(np.float32)
        offset = reader.vertex_attribute(target, "NORMAL", 3, where, n)
        if offset is not None and normals is not None:
            normals = (normals + np.float32(w) * offset).astype(np.float32)
    return positions, normals

def node_weights(reader, node: dict, mesh: dict, index: int) -> list[float]:
    """The morph weights node `index` renders its mesh with: its own, else the mesh's."""
    weights = node.get("weights", mesh.get("weights", []))
    if type(weights) is list and not weights:  # the usual case, without numpy's checks
        return []
    if (not isinstance(weights, list) or not all(isinstance(w, (int, float))
                                                 and not isinstance(w, bool) for w in weights)
            or not np.all(np.isfinite(np.asarray(weights, np.float64)))):
        raise reader.error(f"nodes[{index}]: morph target weights must be finite numbers")
    return [float(w) for w in weights]
