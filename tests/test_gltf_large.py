"""Big-ish glTF node hierarchies (scenes/gltf_nodes.py makes every node's matrices in
whole-array operations): what the loader places where, against a plain numpy computation
written here (axis-angle rotations by Rodrigues' formula, the hierarchy walked by parent
links), not the loader's own code. And the hierarchy's refusals, the same on big files.
No timing here: the figures are benchmarks/gltf_load.py's."""

import math
import warnings

import numpy as np
import pytest

from wgpu_il import SceneError, load_scene
from wgpu_il.scenes.animation import evaluate

from conftest import BOX_FACES, GltfDoc


def rodrigues(axis, angle) -> np.ndarray:
    """3×3 rotation by `angle` about unit `axis` (independent of any quaternion code)."""
    k = np.asarray(axis, np.float64)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross


def quaternion(axis, angle) -> list[float]:
    s = math.sin(angle / 2)
    return [axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2)]


class Doc(GltfDoc):
    """A glTF document with one base64 buffer: `meshes` boxes of different sizes, `materials`
    base colours."""

    def __init__(self, meshes: int, materials: int):
        super().__init__([{"name": f"mat{k}", "pbrMetallicRoughness": {
            "baseColorFactor": [(k + 1) / (materials + 1), 0.5, 1 - k / materials, 1.0]}}
            for k in range(materials)])
        self.corners = []
        for m in range(meshes):
            size = 0.1 + 0.01 * m
            corners = np.array([(x, y, z) for x in (-size, size) for y in (-size, 2 * size)
                                for z in (-size, size)], np.float32)
            prims = [{"attributes": {"POSITION": self.accessor(corners, 5126, "VEC3")},
                      "indices": self.accessor(np.array(BOX_FACES, "<u2"), 5123, "SCALAR"),
                      "material": m % materials}]
            if m % 5 == 4:  # a second primitive, its own material
                prims.append(dict(prims[0], material=(m + 1) % materials))
            self.doc["meshes"].append({"name": f"box{m}", "primitives": prims})
            self.corners.append(corners)


def random_node(rng, k: int, spread: float) -> tuple[dict, np.ndarray]:
    """A node of random TRS (or, one in seven, a matrix) and its local matrix, by hand;
    scales within 1 ± `spread` (a long chain's product of them stays near 1)."""
    t = rng.uniform(-1, 1, 3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = float(rng.uniform(-math.pi, math.pi))
    s = rng.uniform(1 - spread, 1 + spread, 3) * (-1 if k % 11 == 3 else 1)  # now and then a mirror
    local = np.eye(4)
    local[:3, :3] = rodrigues(axis, angle) @ np.diag(s)
    local[:3, 3] = t
    if k % 7 == 0:
        return {"matrix": local.T.reshape(-1).tolist()}, local  # column-major
    node = {}
    if k % 3:
        node["translation"] = t.tolist()
    else:
        local[:3, 3] = 0
    if k % 4:
        node["rotation"] = quaternion(axis, angle)
    else:
        local[:3, :3] = np.diag(s)
    if k % 5:
        node["scale"] = s.tolist()
    else:
        local[:3, :3] = local[:3, :3] @ np.diag(1 / s)
    return node, local


def world_matrices(parents: list, locals_: list) -> list[np.ndarray]:
    """parent's world · local, down the parent links."""
    world = [None] * len(parents)
    for i in range(len(parents)):
        chain = [i]
        while parents[chain[-1]] is not None and world[parents[chain[-1]]] is None:
            chain.append(parents[chain[-1]])
        for j in reversed(chain):
            world[j] = locals_[j] if parents[j] is None else world[parents[j]] @ locals_[j]
    return world


def check_meshes(scene, doc: Doc, worlds, mesh_of: dict):
    """Every node's primitives: one Mesh each, named after the node, at its world matrix, of
    its glTF mesh's corners, with its primitive's material."""
    by_name = {m.name: m for m in scene.meshes}
    expected = 0
    for node, m in mesh_of.items():
        prims = doc.doc["meshes"][m]["primitives"]
        for k, prim in enumerate(prims):
            name = f"n{node}" if len(prims) == 1 else f"n{node}.{k}"
            mesh = by_name[name]
            np.testing.assert_allclose(mesh.transform, worlds[node], rtol=0, atol=1e-9)
            # (no NORMAL: each triangle its own corners, for its flat normal)
            np.testing.assert_array_equal(mesh.positions[mesh.indices].reshape(-1, 3),
                                          doc.corners[m][BOX_FACES])
            assert mesh.triangle_count == 12
            want = doc.doc["materials"][prim["material"]]["pbrMetallicRoughness"]["baseColorFactor"]
            np.testing.assert_allclose(scene.materials[mesh.material].base_color, want, atol=1e-7)
            expected += 1
    assert len(scene.meshes) == expected


def chain_doc(count: int, every: int = 100):
    rng = np.random.default_rng(7)
    doc = Doc(meshes=10, materials=4)
    parents, locals_, mesh_of = [], [], {}
    for k in range(count):
        node, local = random_node(rng, k, spread=0.03)
        node["name"] = f"n{k}"
        if k + 1 < count:
            node["children"] = [k + 1]
        if k % every == every - 1:
            node["mesh"] = mesh_of[k] = (k // every) % 10
        doc.doc["nodes"].append(node)
        parents.append(k - 1 if k else None)
        locals_.append(local)
    doc.doc["scenes"][0]["nodes"] = [0]
    return doc, parents, locals_, mesh_of


def test_chain_of_2000_nodes_placed_as_composed_by_hand(tmp_path):
    doc, parents, locals_, mesh_of = chain_doc(2000, every=100)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning for a valid file
        scene = load_scene(doc.write(tmp_path / "chain.gltf"))
    worlds = world_matrices(parents, locals_)
    check_meshes(scene, doc, worlds, mesh_of)
    assert len(scene.nodes) == 2000
    assert [n.parent for n in scene.nodes] == parents


def test_tree_of_500_nodes_instancing_20_meshes(tmp_path):
    rng = np.random.default_rng(11)
    doc = Doc(meshes=20, materials=6)
    parents, locals_, mesh_of = [], [], {}
    # a random tree in document order: each node's parent an earlier node (three roots)
    for k in range(500):
        node, local = random_node(rng, k, spread=0.5)
        node["name"] = f"n{k}"
        parent = None if k < 3 else int(rng.integers(0, k))
        if parent is not None:
            doc.doc["nodes"][parent].setdefault("children", []).append(k)
        if k % 3 != 1:  # most nodes instance a mesh, 20 meshes ~ 17 times each
            node["mesh"] = mesh_of[k] = int(rng.integers(0, 20))
        doc.doc["nodes"].append(node)
        parents.append(parent)
        locals_.append(local)
    doc.doc["scenes"][0]["nodes"] = [0, 1, 2]
    scene = load_scene(doc.write(tmp_path / "tree.gltf"))
    worlds = world_matrices(parents, locals_)
    check_meshes(scene, doc, worlds, mesh_of)
    # the walk's order: depth-first from the roots, children in document order
    order, stack = [], [0, 1, 2][::-1]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend(reversed(doc.doc["nodes"][k].get("children", [])))
    expected = [f"n{k}" for k in order if k in mesh_of
                for _ in doc.doc["meshes"][mesh_of[k]]["primitives"]]
    assert [m.name.split(".")[0] for m in scene.meshes] == expected
    # instances of one mesh share its arrays, read-only: nothing of one can change another's
    firsts = {}
    for node, m in mesh_of.items():
        mesh = next(x for x in scene.meshes if x.name in (f"n{node}", f"n{node}.0"))
        assert not mesh.positions.flags.writeable and not mesh.indices.flags.writeable
        first = firsts.setdefault(m, mesh)
        assert first is mesh or np.shares_memory(first.positions, mesh.positions)
    # the animation graph composes the same matrices node by node (animation.py's own
    # code): a first evaluate moves nothing, to the bit
    before = [m.transform.copy() for m in scene.meshes]
    evaluate(scene, 0.0)
    for b, m in zip(before, scene.meshes):
        np.testing.assert_array_equal(b, m.transform)


@pytest.mark.parametrize("edit, says", [
    (lambda nodes: nodes[1500].update(translation=[0, float("nan"), 0]),
     "nodes[1500] has a non-finite translation, rotation or scale"),
    (lambda nodes: nodes[1700].update(rotation=[0, 0, 0, 0]),
     "nodes[1700].rotation is not a unit quaternion"),
    (lambda nodes: nodes[900].update(matrix=[1] * 16),
     "nodes[900] has a malformed transform: matrix must have 16 finite numbers, its last row"),
    (lambda nodes: nodes[1200].update(scale=[1, "2", 1], translation=[1, 2]),
     "nodes[1200] has a malformed transform: cannot reshape array of size 2 into shape (3,)"),
    (lambda nodes: nodes[1999].update(children=[1000]),
     "nodes[1000] is reached twice: the node hierarchy has a cycle or a node with two parents"),
    # the first refusal in the walk's order is the one said: the transform comes before the
    # cycle found below it
    (lambda nodes: (nodes[1999].update(children=[1000]), nodes[10].update(scale=[1, math.inf, 1])),
     "nodes[10] has a non-finite translation, rotation or scale"),
    (lambda nodes: (nodes[30].update(scale=[1, math.inf, 1]), nodes[20].update(children=[9999])),
     "a scene or node refers to nodes[9999], but the file has 2000"),
])
def test_big_hierarchies_refused_in_the_same_words(tmp_path, edit, says):
    doc, *_ = chain_doc(2000)
    edit(doc.doc["nodes"])
    path = doc.write(tmp_path / "bad.gltf")
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert says in str(e.value)
    assert "\n" not in str(e.value)


def test_check_scene_checks_shared_memory_per_view():
    """check_scene checks an array's values once for the meshes that share them (instances):
    keyed by the memory each view reads, so another part of the same memory, another
    placement of the same positions or shared bad normals are still found, mesh by mesh."""
    from wgpu_il import Material, Mesh, Scene
    from wgpu_il.core.numeric import check_scene

    big = np.zeros((16, 3), np.float32)
    big[:8] = np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T
    big[8:] = big[:8]
    big[12] = np.nan
    big.flags.writeable = False  # read-only memory: the meshes view it, uncopied
    faces = np.array(BOX_FACES, np.uint32).reshape(-1, 3)

    def scene(*meshes):
        return Scene(meshes=list(meshes), materials=[Material()])

    a, b = Mesh("a", big[:8], faces), Mesh("b", big[:8], faces)
    assert np.shares_memory(a.positions, big) and np.shares_memory(b.positions, big)
    check_scene(scene(a, b))
    b.positions = big[8:]  # the same array's other half: NaN
    with pytest.raises(SceneError, match="mesh 'b': positions contain NaN"):
        check_scene(scene(a, b))
    placed = np.diag([6e8, 1, 1, 1])
    placed[0, 3] = 6e8  # the node within ±1e9, its box (0..1 → 6e8..1.2e9) not
    c = Mesh("c", a.positions, faces, transform=placed)
    with pytest.raises(SceneError, match="mesh 'c': its world-space bounds reaches 1.2e\\+09"):
        check_scene(scene(a, c))
    flat = np.zeros((8, 3), np.float32)
    flat.flags.writeable = False
    d, e = (Mesh(name, a.positions, faces, normals=np.ones((8, 3), np.float32)) for name in "de")
    d.normals = e.normals = flat  # zero-length: regenerated for each mesh, each said
    with pytest.warns(UserWarning) as said:
        assert check_scene(scene(d, e)) == 16
    assert [str(w.message).split(":")[0] for w in said] == ["mesh 'd'", "mesh 'e'"]
