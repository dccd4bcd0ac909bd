"""glTF primitives as the spec reads them (no GPU): normals a file leaves out, triangle strips
and fans, and the UV set a texture names. Each case is a hand-built file (test_loader's
GltfBuilder) checked against the spec's own rule, computed here in numpy."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_loader import TRIANGLE, GltfBuilder

from wgpu_il.errors import SceneError
from wgpu_il.scenes.load import load_scene

#: a floor triangle (face normal +Y) and a wall triangle (face normal −Z) sharing the edge 0–1
CORNER = [[0, 0, 0], [1, 0, 0], [0, 0, -1], [0, 1, 0]]
CORNER_INDICES = [0, 1, 2, 0, 3, 1]


def face_normals(mesh) -> np.ndarray:
    """(T, 3) unit face normals of `mesh`'s triangles, counter-clockwise front."""
    p = mesh.positions.astype(np.float64)[mesh.indices]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_a_primitive_without_normals_gets_flat_normals(tmp_path):
    """glTF 2.0 §3.7.2.1: "When normals are not specified, client implementations MUST
    calculate flat normals". Shared vertices were given smooth (averaged) normals: the
    corner's two faces shaded as one curved surface, 45° off at the shared edge."""
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(b.primitive(positions=CORNER, indices=CORNER_INDICES))})
    mesh, = load_scene(b.write(tmp_path)).meshes

    faces = face_normals(mesh)
    np.testing.assert_allclose(faces, [[0, 1, 0], [0, 0, -1]], atol=1e-7)
    # every corner of every triangle carries its face's normal
    np.testing.assert_allclose(mesh.normals[mesh.indices], np.repeat(faces[:, None], 3, 1),
                               atol=1e-6)
    # the triangles themselves are unchanged
    np.testing.assert_array_equal(mesh.positions[mesh.indices],
                                  np.float32(CORNER)[np.reshape(CORNER_INDICES, (-1, 3))])


def test_a_primitive_with_normals_keeps_them_shared(tmp_path):
    b = GltfBuilder()
    normals = b.accessor(np.tile(np.float32([0, 1, 0]), (4, 1)))
    b.add("nodes", {"mesh": b.mesh(b.primitive(positions=CORNER, indices=CORNER_INDICES,
                                               NORMAL=normals))})
    mesh, = load_scene(b.write(tmp_path)).meshes
    assert len(mesh.positions) == 4
    np.testing.assert_array_equal(mesh.normals, np.tile([0, 1, 0], (4, 1)))


def spec_triangles(mode: int, vertices) -> np.ndarray:
    """glTF 3.7.2.1's topology formulas, written out: strip p_i = {v_i, v_(i+1+i%2),
    v_(i+2-i%2)}, fan p_i = {v_(i+1), v_(i+2), v_0}."""
    v, n = list(vertices), len(vertices)
    if mode == 5:
        return np.array([[v[i], v[i + 1 + i % 2], v[i + 2 - i % 2]] for i in range(n - 2)])
    return np.array([[v[i + 1], v[i + 2], v[0]] for i in range(n - 2)])


@pytest.mark.parametrize("mode", [5, 6])
@pytest.mark.parametrize("indexed", [False, True])
def test_triangle_strips_and_fans_are_triangulated(tmp_path, mode, indexed):
    """TRIANGLE_STRIP and TRIANGLE_FAN are triangles too (glTF 3.7.2.1), yet such primitives
    were skipped with a warning, and a file of only strips was refused ("contains no triangle
    meshes")."""
    ring = [[np.cos(a), 0.0, -np.sin(a)] for a in np.linspace(0, np.pi, 5)]
    positions = [[0, 0, 0]] + ring if mode == 6 else [[x, 0, z] for x in range(3) for z in (0, -1)]
    order = list(range(len(positions)))[::-1] if indexed else list(range(len(positions)))
    b = GltfBuilder()
    prim = {"attributes": {"POSITION": b.accessor(positions)}, "mode": mode}
    if indexed:
        prim["indices"] = b.accessor(order, 5123)
    b.add("nodes", {"mesh": b.mesh(prim)})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing skipped, nothing to say
        mesh, = load_scene(b.write(tmp_path)).meshes
    expected = np.float32(positions)[spec_triangles(mode, order)]
    np.testing.assert_array_equal(mesh.positions[mesh.indices], expected)


@pytest.mark.parametrize("info", [{"texCoord": 1}, {}])
def test_a_texture_on_uvs_the_primitive_lacks_is_warned(tmp_path, info):
    """A baseColorTexture reading TEXCOORD_1 (or TEXCOORD_0) of a primitive without that
    attribute was sampled at uv (0, 0) for every vertex, without a word: one flat colour."""
    b = GltfBuilder()
    b.add("textures", {"source": b.png(np.full((2, 2, 4), 200, np.uint8))})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, **info}}})
    uv0 = b.accessor([[0, 0], [1, 0], [0, 1]])
    attributes = {"TEXCOORD_0": uv0} if info else {}
    b.add("nodes", {"mesh": b.mesh(*(b.primitive(material=0, **attributes) for _ in range(2)))})
    name = f"TEXCOORD_{info.get('texCoord', 0)}"
    with pytest.warns(UserWarning, match=rf"meshes\[0\]\.primitives\[0\] \(no {name}\)") as caught:
        load_scene(b.write(tmp_path))
    # one line for the file, however many primitives lack the UVs
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    assert f"meshes[0].primitives[1] (no {name})" in str(caught[0].message)


@pytest.mark.parametrize("indexed", [False, True])
@pytest.mark.parametrize("left_over", [1, 2])
def test_a_partial_last_triangle_is_left_out_and_said(tmp_path, indexed, left_over):
    """TRIANGLES with 3n + 1 or 3n + 2 indices (or vertices): the Khronos validator warns
    (MESH_PRIMITIVE_INCOMPATIBLE_MODE), it does not refuse, and viewers draw the n whole
    triangles (WebGL's drawElements leaves the rest). The whole file was refused ("has 7
    indices, not a multiple of 3")."""
    quad = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 2, 0]]
    order = [0, 1, 2, 0, 2, 3, 4, 3][:6 + left_over]
    b = GltfBuilder()
    if indexed:
        prim = b.primitive(positions=quad, indices=order)
    else:
        prim = b.primitive(positions=np.float32(quad)[order], indices=None)
    b.add("nodes", {"mesh": b.mesh(prim)})
    with pytest.warns(UserWarning, match=r"not a multiple of 3 are drawn without the 1 or 2 left "
                                         rf"over: meshes\[0\]\.primitives\[0\] \({6 + left_over} "):
        mesh, = load_scene(b.write(tmp_path)).meshes
    np.testing.assert_array_equal(mesh.positions[mesh.indices].reshape(-1, 3, 3),
                                  np.float32(quad)[[[0, 1, 2], [0, 2, 3]]])


@pytest.mark.parametrize("kind", ["VEC3", "VEC2"])
def test_indices_that_are_not_scalar_are_refused_naming_the_accessor(tmp_path, kind):
    """glTF 3.7.2.1: a primitive's indices accessor MUST be SCALAR. A VEC3 (or VEC2) one was
    flattened into a triangle list and drawn, a guess another reader need not share (one that
    honours its element count draws a third of it): refused in one line naming the accessor."""
    b = GltfBuilder()
    prim = b.primitive(positions=[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], indices=None)
    order = np.uint32([0, 1, 2, 0, 2, 3]).reshape(-1, int(kind[-1]))
    prim["indices"] = b.accessor(order, 5125, kind=kind)
    b.add("nodes", {"mesh": b.mesh(prim)})
    with pytest.raises(SceneError, match=rf"meshes\[0\]\.primitives\[0\]\.indices is accessors"
                                         rf"\[{prim['indices']}\] of type '{kind}', but glTF "
                                         r"requires indices to be SCALAR") as info:
        load_scene(b.write(tmp_path))
    assert "\n" not in str(info.value)


def test_many_skipped_primitives_are_one_line(tmp_path):
    """A CAD export with hundreds of LINES primitives printed a warning line for each."""
    b = GltfBuilder()
    lines = [{"attributes": {"POSITION": b.accessor([[0, 0, 0], [1, 0, 0]])}, "mode": mode}
             for mode in [0] + [1] * 9 + [3]]
    b.add("nodes", {"mesh": b.mesh(b.primitive(), *lines)})
    with pytest.warns(UserWarning) as caught:
        scene = load_scene(b.write(tmp_path))
    assert len(scene.meshes) == 1
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and "\n" not in messages[0], messages
    assert "meshes[0].primitives[1] (mode 0, POINTS)" in messages[0]
    assert "meshes[0].primitives[2] (mode 1, LINES)" in messages[0] and "and 5 more" in messages[0]


@pytest.mark.parametrize("node_weights, lift", [(None, 0.5), ([1.0], 1.0), ([0.0], 0.0)])
def test_morph_targets_at_their_default_weights(tmp_path, node_weights, lift):
    """glTF 3.7.2.2: a primitive's rendered positions are POSITION + Σ w_i · target_i, with
    the node's `weights` if it has them, else the mesh's. The targets were ignored without a
    word: a face exported with a default expression rendered neutral."""
    b = GltfBuilder()
    target = b.accessor(np.float32([[0, 0, 0], [0, 0, 0], [0, 1, 0]]))
    prim = b.primitive()
    prim["targets"] = [{"POSITION": target}]
    mesh = b.add("meshes", {"primitives": [prim], "weights": [0.5]})
    node = {"mesh": mesh}
    if node_weights is not None:
        node["weights"] = node_weights
    b.add("nodes", node)
    mesh, = load_scene(b.write(tmp_path)).meshes
    np.testing.assert_allclose(mesh.positions[mesh.indices[0]],
                               [[0, 0, 0], [1, 0, 0], [0, 1 + lift, 0]], atol=1e-7)


def test_a_skinned_mesh_is_drawn_at_its_joints_pose(tmp_path):
    """glTF 3.7.3: a skinned mesh's vertices are Σ_k w_k · (world(joint_k) · inverseBind_k) · v,
    and the transform of the node that carries the mesh MUST be ignored. Skins were ignored:
    a character was drawn in its bind-space coordinates through its node's transform (here 10 m
    off to the side) instead of where its skeleton stands."""
    b = GltfBuilder()
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, :3, 3] = (0, 0, -2)  # joint 1 stands at z = 2 in the bind pose: J1 = identity
    ibm_accessor = b.accessor(ibm.transpose(0, 2, 1).reshape(2, 16), kind="MAT4")  # column-major
    joints = b.accessor(np.uint8([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0]]), 5121, kind="VEC4")
    weights = b.accessor(np.float32([[1, 0, 0, 0], [1, 0, 0, 0], [0.5, 0.5, 0, 0]]), kind="VEC4")
    prim = b.primitive(JOINTS_0=joints, WEIGHTS_0=weights)
    skeleton = b.add("nodes", {"translation": [0, 1, 0], "children": [2]})  # joint 0
    b.add("skins", {"joints": [0, 2], "inverseBindMatrices": ibm_accessor})
    b.add("nodes", {"mesh": b.mesh(prim), "skin": 0, "translation": [10, 0, 0]})
    b.add("nodes", {"translation": [0, -1, 2]})  # joint 1, world (0, 0, 2)
    b.doc["scenes"] = [{"nodes": [skeleton, 1]}]
    mesh, = load_scene(b.write(tmp_path)).meshes
    world = mesh.world_positions()[mesh.indices[0]]
    np.testing.assert_allclose(world, [[0, 1, 0], [1, 0, 0], [0, 1.5, 0]], atol=1e-6)

    # an animation of the mesh's node must not move it (placed by its joints), and the file is
    # told that its skinned meshes stay at the file's pose
    times = b.accessor(np.float32([0, 1]))
    moves = b.accessor(np.float32([[10, 0, 0], [20, 0, 0]]))
    b.add("animations", {"samplers": [{"input": times, "output": moves}],
                         "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]})
    with pytest.warns(UserWarning, match=r"skinned meshes are drawn at the file's pose.*nodes\[1\]"):
        scene = load_scene(b.write(tmp_path, "animated"))
    scene.evaluate(1.0)
    np.testing.assert_allclose(scene.meshes[0].world_positions()[mesh.indices[0]], world, atol=1e-6)


@pytest.mark.parametrize("extra", [1, 3])
def test_an_inverse_bind_accessor_longer_than_the_joints_is_valid(tmp_path, extra):
    """glTF's skin schema: inverseBindMatrices' `accessor.count` MUST be greater than or equal
    to the number of joints; joint k takes matrix k. A longer accessor (one shared by several
    skins) was refused as malformed ("must be 1 MAT4, one per joint"); a shorter one still is."""
    ibm = np.tile(np.eye(4), (1 + extra, 1, 1))
    ibm[0, :3, 3] = (0, 0, -2)  # joint 0 stands at z = 2 in the bind pose
    ibm[1:, :3, 3] = (99, 99, 99)  # never used: no joint 1
    b = GltfBuilder()
    ibm_accessor = b.accessor(ibm.transpose(0, 2, 1).reshape(-1, 16), kind="MAT4")
    prim = b.primitive(JOINTS_0=b.accessor(np.zeros((3, 4), np.uint8), 5121, kind="VEC4"),
                       WEIGHTS_0=b.accessor(np.float32([[1, 0, 0, 0]] * 3), kind="VEC4"))
    b.add("skins", {"joints": [b.add("nodes", {"translation": [0, 0, 2]})],
                    "inverseBindMatrices": ibm_accessor})
    b.add("nodes", {"mesh": b.mesh(prim), "skin": 0})
    mesh, = load_scene(b.write(tmp_path)).meshes
    np.testing.assert_allclose(mesh.world_positions(), TRIANGLE, atol=1e-6)

    b.doc["nodes"] += [{} for _ in range(extra + 1)]  # joints 1.. (roots of the scene)
    b.doc["skins"][0]["joints"] = [0] + list(range(2, 3 + extra))  # more joints than matrices
    with pytest.raises(SceneError, match=r"inverseBindMatrices must be at least"):
        load_scene(b.write(tmp_path, "short"))


@pytest.mark.parametrize("scale", [[1, 4, 1], [-1, 4, 1]])
def test_a_skinned_normal_goes_through_the_inverse_transpose(tmp_path, scale):
    """A normal is carried by (M⁻¹)ᵀ, through a joint's matrix as through a node's: the sloped
    plane x + y = 1 under a joint scaled (1, 4, 1) is x + y/4 = 1, normal ∝ (1, 1/4, 0). The
    skinned normals went through the blended matrix itself, ∝ (1, 4, 0): tilted the wrong way
    (shaded as if facing up), unlike the same mesh under a node of that scale."""
    plane = [[1, 0, 0], [0, 1, 0], [1, 0, 1]]
    normals = np.tile(np.float32([1, 1, 0]) / np.sqrt(2), (3, 1))
    loaded = []
    for skinned in (True, False):
        b = GltfBuilder()
        skin = dict(JOINTS_0=b.accessor(np.zeros((3, 4), np.uint8), 5121, kind="VEC4"),
                    WEIGHTS_0=b.accessor(np.float32([[1, 0, 0, 0]] * 3), kind="VEC4"))
        prim = b.primitive(positions=plane, NORMAL=b.accessor(normals), **(skin if skinned else {}))
        if skinned:
            b.add("skins", {"joints": [b.add("nodes", {"scale": scale})]})
            b.add("nodes", {"mesh": b.mesh(prim), "skin": 0})
        else:
            b.add("nodes", {"mesh": b.mesh(prim), "scale": scale})
        mesh, = load_scene(b.write(tmp_path, f"skinned{skinned}")).meshes
        loaded.append(mesh)
    expected = np.float64([scale[0], 1 / scale[1], 0])  # (M⁻¹)ᵀ·(1, 1, 0), M = diag(scale)
    for mesh in loaded:
        np.testing.assert_allclose(mesh.world_normals(), np.tile(expected / np.linalg.norm(expected),
                                                                 (3, 1)), atol=1e-6)


def test_unsharing_for_flat_normals_is_checked_against_the_memory_budget(tmp_path, monkeypatch):
    """A small file of many indices into few vertices unshares into ~100 B an index: refused
    in one line before allocating, beyond the budget (here 1 MiB), naming the fix."""
    from wgpu_il.core.limits import BUDGET_ENV, ResourceLimitError

    b = GltfBuilder()
    prim = b.primitive(indices=None)
    prim["indices"] = b.accessor(np.tile(np.uint8([0, 1, 2]), 4000), 5121)  # 12 kB of file
    b.add("nodes", {"mesh": b.mesh(prim)})
    path = b.write(tmp_path)
    monkeypatch.setenv(BUDGET_ENV, "1")
    with pytest.raises(ResourceLimitError, match="flat normals.*add NORMAL"):
        load_scene(path)
