"""Many meshes loaded and checked at once (scenes/gltf.py `instance`, core/mesh_checks.py):
what reaches the GPU is what it was when every mesh was built and checked on its own, and
every refusal, repair and message of check_scene is the one-mesh-at-a-time check's, naming
the same mesh. No timing here: the figures are benchmarks/gltf_load.py's
(benchmarks/results/gltf-load-cpu-2026-12-18b.md)."""

import hashlib
import math
import warnings

import numpy as np
import pytest

from wgpu_il import Material, Mesh, Scene, SceneError, load_scene
from wgpu_il.core import mesh_checks, numeric
from wgpu_il.core.mesh_checks import sound_meshes
from wgpu_il.core.numeric import MAX_COORDINATE, check_mesh, check_scene
from wgpu_il.gpu.scene import world_geometry

from conftest import BOX_FACES, GltfDoc


def box(size: float, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([(x + offset[0], y + offset[1], z + offset[2]) for x in (-size, size)
                     for y in (-size, 2 * size) for z in (-size, size)], np.float32)


class Doc(GltfDoc):
    """A glTF document with one base64 buffer, two materials (the second double-sided)."""

    def __init__(self):
        super().__init__([{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.5, 0.2, 1]}},
                          {"doubleSided": True}])


def many_meshes(path):
    """Four glTF meshes, one of two primitives, on 40 nodes (some nested, mirrored, flattened
    by a zero scale, with other morph weights): instanced primitives, a primitive without
    NORMAL (flat normals), one with a zero-length normal (repaired), uint16 and uint32
    indices, UVs and none, a morph target."""
    d = Doc()
    corners = box(0.2)
    normals = corners / np.linalg.norm(corners, axis=1, keepdims=True)
    uvs = (corners[:, :2] + 0.5).astype(np.float32)
    faces16 = np.array(BOX_FACES, np.uint16)
    p0, n0, t0 = (d.accessor(a, 5126, kind) for a, kind in
                  ((corners, "VEC3"), (normals, "VEC3"), (uvs, "VEC2")))
    i16 = d.accessor(faces16, 5123, "SCALAR")
    i32 = d.accessor(faces16.astype(np.uint32), 5125, "SCALAR")
    bad = normals.copy()
    bad[3] = 0.0  # a zero-length normal: regenerated from the geometry, with a warning
    p1 = d.accessor(box(0.1, (0.5, 0.0, 0.0)), 5126, "VEC3")
    nbad = d.accessor(bad, 5126, "VEC3")
    offset = d.accessor(np.tile(np.float32([0.0, 0.3, 0.0]), (8, 1)), 5126, "VEC3")
    d.doc["meshes"] = [
        {"name": "box", "primitives": [{"attributes": {"POSITION": p0, "NORMAL": n0,
                                                       "TEXCOORD_0": t0},
                                        "indices": i16, "material": 0}]},
        {"name": "flat", "primitives": [{"attributes": {"POSITION": p1}, "indices": i32,
                                         "material": 1}]},
        {"name": "pair", "primitives": [
            {"attributes": {"POSITION": p0, "NORMAL": n0}, "indices": i16, "material": 1},
            {"attributes": {"POSITION": p1, "NORMAL": nbad, "TEXCOORD_0": t0}, "indices": i32}]},
        {"name": "morph", "weights": [0.5], "primitives": [{
            "attributes": {"POSITION": p0, "NORMAL": n0}, "indices": i16, "material": 0,
            "targets": [{"POSITION": offset}]}]},
    ]
    rng = np.random.default_rng(17)
    nodes, roots = d.doc["nodes"], []
    for k in range(40):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = float(rng.uniform(-math.pi, math.pi))
        s = math.sin(angle / 2)
        node = {"mesh": k % 4, "translation": rng.uniform(-3, 3, 3).tolist(),
                "rotation": [*(axis * s).tolist(), math.cos(angle / 2)],
                "scale": (rng.uniform(0.5, 2, 3) * (-1 if k % 7 == 3 else 1)).tolist()}
        if k == 9:
            node["scale"] = [1.0, 0.0, 1.0]  # flattened: its normals from the flat geometry
        if k % 4 == 3 and k % 8 == 7:
            node["weights"] = [0.25]
        nodes.append(node)
        if k % 5 == 4:
            nodes[k - 1].setdefault("children", []).append(k)  # nested under the one before
        else:
            roots.append(k)
    d.doc["scenes"][0]["nodes"] = roots
    return d.write(path)


def packed(scene) -> tuple:
    """What the upload packs (gpu.scene.world_geometry): world positions, normals, uvs,
    triangles, and per mesh its draw."""
    p, n, uv, tri, draws = world_geometry(scene)
    return p, n, uv, tri, [(d.first_index, d.index_count, d.material, d.double_sided) for d in draws]


def digest(arrays) -> str:
    h = hashlib.sha256()
    for a in arrays[:4]:
        h.update(a.dtype.str.encode() + str(a.shape).encode() + a.tobytes())
    h.update(repr(arrays[4]).encode())
    return h.hexdigest()


def load_recorded(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path)
    return scene, [str(w.message) for w in caught]


#: packed(load_scene(many_meshes(...))) as main's e2a258b gave it (before meshes were
#: instanced and checked in batches), by `digest`
BEFORE = "e1e9c878231bdabff9970c07cb2c5b1227ab1aa6e3afdb7d834bdd3a7e9d09a1"


def test_instances_share_their_first_meshs_arrays(tmp_path):
    """A primitive drawn on many nodes: one set of arrays, each instance its own transform
    and name (check_scene reads each distinct array once)."""
    scene, _ = load_recorded(many_meshes(tmp_path / "many.gltf"))
    boxes = [m for m in scene.meshes if m.triangle_count and m.material == 0
             and len(m.uvs) and np.any(m.uvs)]
    assert len(boxes) >= 5
    assert all(m.positions is boxes[0].positions and m.indices is boxes[0].indices
               and m.normals is boxes[0].normals for m in boxes)
    assert len({id(m.transform) for m in boxes}) == len(boxes)
    assert len({m.name for m in scene.meshes}) == len(scene.meshes)
    assert not any(a.flags.writeable for m in scene.meshes
                   for a in (m.positions, m.normals, m.uvs, m.indices))


def test_packed_arrays_as_one_mesh_at_a_time(tmp_path):
    """What the GPU gets of a loaded many-mesh scene equals what it gets when every mesh is
    built from copies of its arrays by Mesh() and checked by check_mesh on its own (the
    slow path), to the bit; and the warnings are the same lines."""
    scene, said = load_recorded(many_meshes(tmp_path / "many.gltf"))
    rebuilt = Scene(meshes=[Mesh(m.name, m.positions.copy(), m.indices.copy(), m.material,
                                 m.normals.copy(), m.uvs.copy(), m.transform.copy())
                            for m in scene.meshes], materials=scene.materials)
    for m in rebuilt.meshes:
        check_mesh(m, len(rebuilt.materials))
    got, want = packed(scene), packed(rebuilt)
    for a, b in zip(got[:4], want[:4]):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    assert got[4] == want[4]
    # the zero-length normal regenerated once per mesh that holds it (10 nodes of "pair")
    repaired = [s for s in said if "zero-length" in s]
    assert len(repaired) == 10 and all("1 of 8 normals" in s for s in repaired)


def test_packed_arrays_as_before(tmp_path):
    """The same scene packs to the bit what main's e2a258b packed (its digest, `BEFORE`)."""
    scene, said = load_recorded(many_meshes(tmp_path / "many.gltf"))
    assert digest(packed(scene)) == BEFORE


# ------------------------------------------------------------------ check_scene in batches


def city(count: int = 30) -> Scene:
    """`count` meshes sharing one set of arrays, each its own transform (a glTF instance)."""
    first = Mesh("m0", box(0.3), np.array(BOX_FACES, np.uint32).reshape(-1, 3), 0,
                 uvs=np.zeros((8, 2), np.float32))
    meshes = [first]
    for k in range(1, count):
        t = np.eye(4)
        t[:3, 3] = (k, 0.0, -k)
        meshes.append(Mesh(f"m{k}", first.positions, first.indices, k % 2, first.normals,
                           first.uvs, t))
    return Scene(meshes=meshes, materials=[Material("a"), Material("b")])


def one_at_a_time(scene):
    """check_scene as it was: check_mesh on every mesh in order (its error, its repairs)."""
    seen = {}
    return sum(check_mesh(m, len(scene.materials), seen) for m in scene.meshes)


def nan_positions(m):
    p = m.positions.copy()
    p[2, 1] = np.nan
    object.__setattr__(m, "positions", p)


def index_past(m):
    i = m.indices.copy()
    i[4, 2] = 8
    object.__setattr__(m, "indices", i)


def zero_normal(m):
    n = m.normals.copy()
    n[5] = 0.0
    m.normals = n


def nan_normal(m):
    n = m.normals.copy()
    n[1, 0] = np.nan
    m.normals = n


def inf_uv(m):
    uv = m.uvs.copy()
    uv[0, 0] = np.inf
    m.uvs = uv


def set_transform(value):
    def edit(m):
        t = m.transform.copy()
        t[value[0]] = value[1]
        m.transform = t
    return edit


def reach(limit_offset):
    """A translation that puts the box's farthest corner at MAX_COORDINATE + offset along x."""
    def edit(m):
        t = m.transform.copy()
        t[0, 3] = MAX_COORDINATE + limit_offset - 0.3
        m.transform = t
    return edit


EDITS = {
    "positions NaN": nan_positions,
    "positions infinite": lambda m: object.__setattr__(
        m, "positions", np.where(np.arange(8)[:, None] == 6, np.float32(np.inf), m.positions)),
    "index past the vertices": index_past,
    "zero-length normal (repaired)": zero_normal,
    "NaN normal (repaired)": nan_normal,
    "uv infinite": inf_uv,
    "transform NaN": set_transform(((1, 1), np.nan)),
    "transform not affine": set_transform(((3, 0), 0.5)),
    "transform nearly affine": set_transform(((3, 2), 1e-7)),
    "transform beyond the limit": set_transform(((2, 3), 2e9)),
    "scaled beyond the limit": set_transform(((0, 0), 1e10)),
    "bounds exactly at the limit": reach(0.0),
    "bounds past the limit": reach(1e3),
    "material out of range": lambda m: setattr(m, "material", 2),
    "material a bool": lambda m: setattr(m, "material", True),
    "material a float": lambda m: setattr(m, "material", 1.0),
    "positions a list": lambda m: object.__setattr__(m, "positions", m.positions.tolist()),
    "positions None": lambda m: object.__setattr__(m, "positions", None),
    "normals a scalar": lambda m: object.__setattr__(m, "normals", np.float32(1.0)),
    "positions float64": lambda m: object.__setattr__(m, "positions",
                                                      m.positions.astype(np.float64)),
    "indices int64": lambda m: object.__setattr__(m, "indices", m.indices.astype(np.int64)),
    "indices float": lambda m: object.__setattr__(m, "indices", m.indices.astype(np.float32)),
    "uvs short": lambda m: object.__setattr__(m, "uvs", m.uvs[:5]),
    "transform a list": lambda m: setattr(m, "transform", m.transform.tolist()),
    "transform float32": lambda m: setattr(m, "transform", m.transform.astype(np.float32)),
    "no triangles": lambda m: object.__setattr__(m, "indices", np.zeros((0, 3), np.uint32)),
    "a mesh of no vertices": lambda m: [object.__setattr__(m, a, np.zeros((0, w), np.float32))
                                        for a, w in (("positions", 3), ("normals", 3),
                                                     ("uvs", 2))]
                                       + [object.__setattr__(m, "indices",
                                                             np.zeros((0, 3), np.uint32))],
}


def outcome(check, scene):
    """(error message or None, repairs, warnings) of check(scene)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = (None, check(scene))
        except SceneError as e:
            result = (str(e), None)
    return (*result, [str(w.message) for w in caught])


@pytest.mark.parametrize("where", [0, 17, 29])
@pytest.mark.parametrize("edit", list(EDITS))
def test_check_scene_as_one_mesh_at_a_time(edit, where):
    """One mesh of 30 edited after it was made (as the Python API may): check_scene refuses,
    repairs and warns exactly as check_mesh one mesh at a time does, naming that mesh."""
    a, b = city(), city()
    EDITS[edit](a.meshes[where])
    EDITS[edit](b.meshes[where])
    batch = outcome(check_scene, a)
    assert batch == outcome(one_at_a_time, b)  # (and no raw numpy warning from the batch)
    if batch[0] is not None:
        assert f"'m{where}'" in batch[0] and "\n" not in batch[0]


def test_the_first_failing_mesh_is_named():
    """Two meshes refused for different reasons: the error is the first one's in scene order."""
    scene = city()
    EDITS["transform NaN"](scene.meshes[12])
    EDITS["positions NaN"](scene.meshes[20])
    with pytest.raises(SceneError, match="^mesh 'm12': transform must be finite numbers"):
        check_scene(scene)


def test_sound_meshes_skip_the_one_mesh_checks(monkeypatch):
    """A sound scene of instanced meshes is checked without check_mesh (a dozen numpy calls
    a mesh: ~1 s for 20,000); an edited mesh alone goes through it."""
    calls = []
    real = numeric.check_mesh
    monkeypatch.setattr(numeric, "check_mesh", lambda m, *a: calls.append(m.name) or real(m, *a))
    scene = city()
    assert check_scene(scene) == 0 and calls == []
    EDITS["zero-length normal (repaired)"](scene.meshes[7])
    with pytest.warns(UserWarning, match="^mesh 'm7': 1 of 8 normals are NaN"):
        assert check_scene(scene) == 1
    assert calls == ["m7"]


def test_sound_meshes_is_conservative_at_the_limit():
    """World bounds within rounding of MAX_COORDINATE are left to check_mesh (the batch's
    products may round otherwise than its 3×3 @ 3), which passes them when within."""
    scene = city(3)
    reach(-1e-3)(scene.meshes[1])
    assert sound_meshes(scene.meshes, 2, MAX_COORDINATE) == [True, False, True]
    assert check_scene(scene) == 0


def test_sound_meshes_in_bounded_batches(monkeypatch):
    """The batch concatenates at most _BATCH_ROWS distinct rows at a time (its temporaries, ~90
    bytes a row, stay bounded for a scene of many small meshes), and leaves an array over
    _MOST_ROWS to check_mesh (which checks a big mesh in the memory it took before)."""
    faces = np.array(BOX_FACES, np.uint32).reshape(-1, 3)
    scene = Scene(meshes=[Mesh(f"m{k}", box(0.3, (k, 0, 0)), faces) for k in range(10)])
    batches = []
    real = mesh_checks._sound
    monkeypatch.setattr(mesh_checks, "_sound", lambda g, lim: batches.append(len(g)) or real(g, lim))
    monkeypatch.setattr(mesh_checks, "_BATCH_ROWS", 20)  # 8 rows a mesh: 3 meshes a batch
    assert sound_meshes(scene.meshes, 1, MAX_COORDINATE) == [True] * 10
    assert batches == [3, 3, 3, 1]
    EDITS["positions NaN"](scene.meshes[7])
    assert sound_meshes(scene.meshes, 1, MAX_COORDINATE) == [True] * 7 + [False] + [True] * 2
    with pytest.raises(SceneError, match="^mesh 'm7': positions contain NaN or infinity$"):
        check_scene(scene)
    monkeypatch.setattr(mesh_checks, "_MOST_ROWS", 4)  # every array "big": check_mesh's
    assert sound_meshes(scene.meshes[:7], 1, MAX_COORDINATE) == [False] * 7
    assert check_scene(Scene(meshes=scene.meshes[:7])) == 0


def test_mesh_takes_a_read_only_float32_array_as_it_is():
    """Mesh keeps a read-only float32 N×3 array given (a loader's) as itself: no view, no copy
    (8,000 primitives made 24,000 of each); a writable one is still copied."""
    p = box(0.2)
    p.flags.writeable = False
    mesh = Mesh("m", p, np.array(BOX_FACES, np.uint32).reshape(-1, 3))
    assert mesh.positions is p
    q = box(0.2)
    assert Mesh("n", q, np.array(BOX_FACES, np.uint32).reshape(-1, 3)).positions is not q
    # a subclass (np.matrix, np.memmap, ...) is still made a plain array, as before

    class Sub(np.ndarray):
        pass

    m = Mesh("s", box(0.2).view(Sub), np.array(BOX_FACES, np.uint32).reshape(-1, 3))
    assert type(m.positions) is np.ndarray and m.positions.shape == (8, 3)
