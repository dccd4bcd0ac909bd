"""glTF files written by other exporters (trimesh, pygltflib + DracoPy), loaded and rendered.

Geometry and materials are checked against the arrays the files were made from; the
extensions (KHR_draco_mesh_compression, KHR_texture_transform) against numpy references; the
refusals (EXT_meshopt_compression, unknown required extensions) and the extensionsUsed warning
as one line each. A Blender-exported file is not among them: no Blender runs offline here.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
import pytest
from PIL import Image

from wgpu_il import Camera, Renderer, SpotLight
from wgpu_il.errors import SceneError
from wgpu_il.scenes.load import load_scene

pygltflib = pytest.importorskip("pygltflib")
trimesh = pytest.importorskip("trimesh")

LIGHT = SpotLight(position=[0, 3, 0], direction=[0, -1, 0], intensity=20.0, color=[1, 1, 1],
                  inner_cone_angle=math.radians(40), outer_cone_angle=math.radians(60))
# Straight down on the unit quad [-1, 1]² at y = 0: image right is +x, image down is +z.
CAMERA = Camera.look_at((0, 2.2, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=50)

QUAD_POSITIONS = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], np.float32)
QUAD_UVS = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)  # glTF: v down, u along +x
QUAD_INDICES = np.array([0, 2, 1, 0, 3, 2], np.uint32)  # counter-clockwise seen from +y


def _halves_texture(size=8):
    """Left half red, right half green (u < 0.5 red)."""
    img = np.zeros((size, size, 4), np.uint8)
    img[:, : size // 2] = (255, 0, 0, 255)
    img[:, size // 2:] = (0, 255, 0, 255)
    return img


def _png(img) -> bytes:
    import imageio.v3 as iio

    return iio.imwrite("<bytes>", img, extension=".png")


def _write_pygltflib(path, positions, indices, uvs=None, texture=None, texture_ext=None,
                     draco=False, extensions_used=(), extensions_required=(), color=(1, 1, 1, 1)):
    """A one-primitive glTF written with pygltflib; `draco` compresses the primitive with
    DracoPy and writes only the Draco bufferView (accessors without bufferViews)."""
    G = pygltflib
    blob = bytearray()
    views, accessors = [], []

    def add_view(data: bytes) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append(G.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data)))
        blob.extend(data)
        return len(views) - 1

    def add_accessor(array, ctype, atype, with_view=True) -> int:
        acc = G.Accessor(componentType=ctype, count=len(array), type=atype)
        if with_view:
            acc.bufferView = add_view(np.ascontiguousarray(array).tobytes())
        if atype == "VEC3":
            acc.min, acc.max = array.min(0).tolist(), array.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    attributes = G.Attributes()
    prim_ext = {}
    if draco:
        import DracoPy

        encoded = DracoPy.encode(positions.astype(np.float64), indices.reshape(-1, 3).astype(np.int64),
                                 quantization_bits=16, preserve_order=True,
                                 tex_coord=None if uvs is None else uvs.astype(np.float64))
        decoded = DracoPy.decode(encoded)
        ids = {a["attribute_type"]: a["unique_id"] for a in decoded.attributes}  # 0 position, 3 uv
        prim_ext["KHR_draco_mesh_compression"] = {"bufferView": add_view(encoded),
                                                  "attributes": {"POSITION": ids[0]}}
        if uvs is not None:
            prim_ext["KHR_draco_mesh_compression"]["attributes"]["TEXCOORD_0"] = ids[3]
    attributes.POSITION = add_accessor(positions, G.FLOAT, "VEC3", with_view=not draco)
    if uvs is not None:
        attributes.TEXCOORD_0 = add_accessor(uvs, G.FLOAT, "VEC2", with_view=not draco)
    index_accessor = add_accessor(indices, G.UNSIGNED_INT, "SCALAR", with_view=not draco)
    pbr = G.PbrMetallicRoughness(baseColorFactor=list(color))
    images, textures = [], []
    if texture is not None:
        images.append(G.Image(bufferView=add_view(_png(texture)), mimeType="image/png"))
        textures.append(G.Texture(source=0))
        pbr.baseColorTexture = G.TextureInfo(index=0)
        if texture_ext is not None:
            pbr.baseColorTexture.extensions = {"KHR_texture_transform": texture_ext}
    prim = G.Primitive(attributes=attributes, indices=index_accessor, material=0, extensions=prim_ext)
    doc = G.GLTF2(
        scene=0, scenes=[G.Scene(nodes=[0])], nodes=[G.Node(mesh=0)],
        meshes=[G.Mesh(primitives=[prim])], materials=[G.Material(pbrMetallicRoughness=pbr)],
        accessors=accessors, bufferViews=views, buffers=[G.Buffer(byteLength=len(blob))],
        images=images, textures=textures,
        extensionsUsed=list(extensions_used), extensionsRequired=list(extensions_required))
    doc.set_binary_blob(bytes(blob))
    doc.save_binary(str(path))
    return path


def _albedo(scene, size=32):
    frame = Renderer(size, size, rsm_size=32, kernel=3).render(scene, CAMERA, LIGHT,
                                                              buffers=["gbuffer.albedo"])
    assert np.all(np.isfinite(frame.color)) and frame.color.max() > 0
    return frame.buffers["gbuffer.albedo"][..., :3]


def _world_triangles(mesh):
    p = mesh.positions @ mesh.transform[:3, :3].T + mesh.transform[:3, 3]
    return np.sort(p[mesh.indices.reshape(-1, 3)].reshape(-1, 9), axis=0)


# --- trimesh


def test_trimesh_glb_geometry_material_and_render(tmp_path):
    from trimesh.exchange.gltf import export_glb
    from trimesh.visual.material import PBRMaterial

    box = trimesh.creation.box(extents=(0.6, 0.4, 0.6))
    box.apply_translation((0.2, 0.2, -0.1))
    box.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(baseColorFactor=[51, 204, 102, 255]))
    floor = trimesh.Trimesh(QUAD_POSITIONS * 3, QUAD_INDICES.reshape(-1, 3), process=False)
    floor.visual = trimesh.visual.TextureVisuals(
        uv=QUAD_UVS * np.array([1, -1]) + np.array([0, 1]),  # trimesh keeps v up; export flips it
        material=PBRMaterial(baseColorTexture=Image.fromarray(_halves_texture()),
                             baseColorFactor=[255, 255, 255, 255]))
    path = tmp_path / "trimesh.glb"
    path.write_bytes(export_glb(trimesh.Scene({"box": box, "floor": floor})))

    scene = load_scene(path, light=LIGHT)
    by_size = sorted(scene.meshes, key=lambda m: m.indices.size)
    assert [m.indices.size // 3 for m in by_size] == [2, 12]
    floor_mesh, box_mesh = by_size
    assert np.allclose(_world_triangles(box_mesh), np.sort(box.triangles.reshape(-1, 9), axis=0), atol=1e-6)
    assert np.allclose(_world_triangles(floor_mesh), np.sort(floor.triangles.reshape(-1, 9), axis=0), atol=1e-6)
    # the floor's UVs back in glTF's convention (v down), per triangle corner (trimesh wrote
    # no normals: each triangle has its own vertices, for its flat normal)
    assert np.allclose(floor_mesh.uvs[floor_mesh.indices.ravel()],
                       QUAD_UVS[np.ravel(QUAD_INDICES)], atol=1e-6)
    box_material = scene.materials[box_mesh.material]
    assert np.allclose(box_material.base_color[:3], np.array([51, 204, 102]) / 255, atol=2e-3)
    texture = scene.materials[floor_mesh.material].texture
    assert texture is not None and np.array_equal(texture[..., :3], _halves_texture()[..., :3])

    albedo = _albedo(scene)
    # the floor around the box: left of the image red, right green (the texture's halves)
    left, right = albedo[2:6, 1:4].reshape(-1, 3).mean(0), albedo[26:30, 28:31].reshape(-1, 3).mean(0)
    assert left[0] > 0.9 and left[1] < 0.05, left
    assert right[1] > 0.9 and right[0] < 0.05, right


# --- pygltflib: texture transform


@pytest.mark.parametrize("ext", [
    {"offset": [0.5, 0.0]},
    {"offset": [0.25, -0.5], "rotation": 0.7, "scale": [2.0, 0.5]},
    {"rotation": math.pi / 2, "texCoord": 0},
])
def test_texture_transform_matches_a_numpy_reference(tmp_path, ext):
    path = _write_pygltflib(tmp_path / "tt.glb", QUAD_POSITIONS, QUAD_INDICES, QUAD_UVS,
                            texture=_halves_texture(), texture_ext=ext,
                            extensions_used=["KHR_texture_transform"])
    (mesh,) = load_scene(path, light=LIGHT).meshes
    # T·R·S with R = [[cos, sin], [-sin, cos]]: counter-clockwise in v-down UV space, as the
    # sample model TextureTransformTest and three.js/Babylon.js/CesiumGltf read it (the README's
    # GLSL listing has the opposite sign: KhronosGroup/glTF issue 1563)
    ox, oy = ext.get("offset", [0, 0])
    sx, sy = ext.get("scale", [1, 1])
    r = ext.get("rotation", 0.0)
    u, v = QUAD_UVS[:, 0] * sx, QUAD_UVS[:, 1] * sy
    expected = np.stack([math.cos(r) * u + math.sin(r) * v + ox, -math.sin(r) * u + math.cos(r) * v + oy], 1)
    # per triangle corner: the file has no normals, so each triangle has its own (flat) vertices
    assert np.allclose(mesh.uvs[mesh.indices.ravel()], expected[np.ravel(QUAD_INDICES)], atol=1e-6)


def test_texture_rotation_turns_uv_counter_clockwise_in_v_down_space(tmp_path):
    # a quarter turn "counter-clockwise" in glTF's UV space (u right, v DOWN) takes +u to −v:
    # uv (1, 0) → (0, −1) and (0, 1) → (1, 0), as CesiumGltf's u' = u cos + v sin,
    # v' = v cos − u sin (the README's GLSL listing, sign flipped, gave (0, 1) and (−1, 0))
    path = _write_pygltflib(tmp_path / "rot.glb", QUAD_POSITIONS, QUAD_INDICES, QUAD_UVS,
                            texture=_halves_texture(), texture_ext={"rotation": math.pi / 2},
                            extensions_used=["KHR_texture_transform"])
    (mesh,) = load_scene(path, light=LIGHT).meshes
    uv_of = {tuple(QUAD_UVS[i]): tuple(mesh.uvs[j]) for i, j in
             zip(np.ravel(QUAD_INDICES), mesh.indices.ravel())}
    assert np.allclose(uv_of[(1.0, 0.0)], (0.0, -1.0), atol=1e-6), uv_of
    assert np.allclose(uv_of[(0.0, 1.0)], (1.0, 0.0), atol=1e-6), uv_of


def test_texture_offset_swaps_the_rendered_halves(tmp_path):
    plain = _write_pygltflib(tmp_path / "plain.glb", QUAD_POSITIONS, QUAD_INDICES, QUAD_UVS,
                             texture=_halves_texture())
    shifted = _write_pygltflib(tmp_path / "shifted.glb", QUAD_POSITIONS, QUAD_INDICES, QUAD_UVS,
                               texture=_halves_texture(), texture_ext={"offset": [0.5, 0.0]},
                               extensions_used=["KHR_texture_transform"],
                               extensions_required=["KHR_texture_transform"])
    a, b = _albedo(load_scene(plain, light=LIGHT)), _albedo(load_scene(shifted, light=LIGHT))
    # away from the seams (u = 0.5 and the wrap at u = 0/1, which linear filtering blends)
    for img, (left, right) in ((a, ("r", "g")), (b, ("g", "r"))):
        lmean, rmean = img[8:24, 6:11].reshape(-1, 3).mean(0), img[8:24, 21:26].reshape(-1, 3).mean(0)
        channel = {"r": 0, "g": 1}
        assert lmean[channel[left]] > 0.9 and rmean[channel[right]] > 0.9, (lmean, rmean)


# --- pygltflib + DracoPy


def test_draco_mesh_decodes_to_the_source_arrays_and_renders(tmp_path):
    pytest.importorskip("DracoPy")
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5)), -1).reshape(-1, 2)
    positions = np.stack([grid[:, 0], 0.1 * np.sin(3 * grid[:, 0]) * np.cos(2 * grid[:, 1]), grid[:, 1]],
                         1).astype(np.float32)
    uvs = ((grid + 1) / 2).astype(np.float32)
    quads = [(r * 5 + c, (r + 1) * 5 + c, (r + 1) * 5 + c + 1, r * 5 + c + 1) for r in range(4) for c in range(4)]
    indices = np.array([[a, b, c, a, c, d] for a, b, c, d in quads], np.uint32).reshape(-1)
    path = _write_pygltflib(tmp_path / "draco.glb", positions, indices, uvs, texture=_halves_texture(),
                            draco=True, extensions_used=["KHR_draco_mesh_compression"],
                            extensions_required=["KHR_draco_mesh_compression"], color=(0.5, 0.7, 0.9, 1))
    (mesh,) = load_scene(path, light=LIGHT).meshes
    # 16-bit quantization over a 2 m range: ≤ 2/65535 per coordinate; per triangle corner (no
    # normals in the file: each triangle has its own vertices, for its flat normal)
    corners = mesh.indices.reshape(-1)
    assert len(corners) == len(indices)
    assert np.abs(mesh.positions[corners] - positions[indices]).max() < 4e-5
    assert np.abs(mesh.uvs[corners] - uvs[indices]).max() < 1e-3
    scene = load_scene(path, light=LIGHT)
    assert np.allclose(scene.materials[0].base_color, [0.5, 0.7, 0.9, 1])
    albedo = _albedo(scene)
    assert albedo[16, 4, 0] > 0.4 and albedo[16, 27, 1] > 0.6  # red half × 0.5, green half × 0.7


def test_draco_reads_the_attributes_and_morph_targets_outside_its_data(tmp_path):
    """KHR_draco_mesh_compression: "If additional attributes are defined in primitive's
    attributes, but not defined in KHR_draco_mesh_compression's attributes, then the loader
    must process the additional attributes as usual"; morph targets are ordinary accessors too.
    A NORMAL and TEXCOORD_0 outside the Draco data were dropped (flat normals, uv (0, 0) with a
    warning), and morph targets at non-zero weights without a word."""
    DracoPy = pytest.importorskip("DracoPy")
    from test_loader import GltfBuilder

    encoded = DracoPy.encode(QUAD_POSITIONS.astype(np.float64),
                             QUAD_INDICES.reshape(-1, 3).astype(np.int64), quantization_bits=16,
                             preserve_order=True)
    decoded = DracoPy.decode(encoded)
    order = np.asarray(decoded.points, np.float32).reshape(-1, 3)  # the decoded vertex order
    index = [int(np.argmin(np.abs(QUAD_POSITIONS - p).sum(1))) for p in order]
    normals = np.float32([[0, 1, 0], [0.6, 0.8, 0], [0, 0.8, 0.6], [-0.6, 0.8, 0]])[index]
    uvs, lift = QUAD_UVS[index], np.float32([[0, 0.5 * k, 0] for k in range(4)])[index]
    b = GltfBuilder()
    position_id = decoded.attributes[0]["unique_id"]
    prim = {"attributes": {"POSITION": b.add("accessors", {"componentType": 5126, "count": 4,
                                                           "type": "VEC3"}),
                           "NORMAL": b.accessor(normals), "TEXCOORD_0": b.accessor(uvs)},
            "indices": b.add("accessors", {"componentType": 5125, "count": 6, "type": "SCALAR"}),
            "targets": [{"POSITION": b.accessor(lift)}],
            "extensions": {"KHR_draco_mesh_compression": {
                "bufferView": b.view(encoded), "attributes": {"POSITION": position_id}}}}
    b.add("textures", {"source": b.png(np.full((2, 2, 3), 200))})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    prim["material"] = 0
    b.add("nodes", {"mesh": b.add("meshes", {"primitives": [prim], "weights": [0.5]})})
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing dropped, nothing to say
        mesh, = load_scene(b.write(tmp_path), light=LIGHT).meshes
    np.testing.assert_allclose(mesh.positions, order + 0.5 * lift, atol=4e-5)
    np.testing.assert_allclose(mesh.normals, normals, atol=1e-6)
    np.testing.assert_array_equal(mesh.uvs, uvs)


@pytest.mark.parametrize("weights_in", ["draco float", "draco normalized uint8", "accessor"])
def test_a_skinned_draco_mesh_is_drawn_at_its_joints_pose(tmp_path, weights_in):
    """A KHR_draco_mesh_compression primitive on a skinned node, its JOINTS_0 (and WEIGHTS_0)
    in the Draco data, was drawn unskinned in its bind pose through its node's transform (here
    10 m off its skeleton), with a warning, though the decoded data holds what skinning needs:
    it is skinned as the same primitive without Draco is (test_gltf_primitives). WEIGHTS_0 is
    read from the Draco data (float, or normalized unsigned bytes as its accessor says), or
    from an ordinary accessor outside it."""
    DracoPy = pytest.importorskip("DracoPy")
    from test_loader import TRIANGLE, GltfBuilder

    joints = np.uint8([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0]])
    weights = np.float32([[1, 0, 0, 0], [1, 0, 0, 0], [0.5, 0.5, 0, 0]])
    in_draco = {"JOINTS_0": (5, joints)}
    weights_accessor = {"componentType": 5126, "count": 3, "type": "VEC4"}
    if weights_in == "draco float":
        in_draco["WEIGHTS_0"] = (6, weights)
    elif weights_in == "draco normalized uint8":
        in_draco["WEIGHTS_0"] = (6, np.uint8(np.round(weights * 255)))
        weights_accessor.update(componentType=5121, normalized=True)
    encoded = DracoPy.encode(np.float64(TRIANGLE), np.int64([[0, 1, 2]]), quantization_bits=16,
                             preserve_order=True,
                             generic_attributes={i: a for i, a in in_draco.values()})
    decoded = DracoPy.decode(encoded)
    np.testing.assert_allclose(np.reshape(decoded.points, (-1, 3)), TRIANGLE, atol=4e-5)
    b = GltfBuilder()
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, :3, 3] = (0, 0, -2)  # joint 1 stands at z = 2 in the bind pose
    ibm_accessor = b.accessor(ibm.transpose(0, 2, 1).reshape(2, 16), kind="MAT4")
    ids = {"POSITION": decoded.get_attribute_by_type(DracoPy.AttributeType.POSITION)["unique_id"],
           **{key: i for key, (i, _) in in_draco.items()}}
    attributes = {"POSITION": b.add("accessors", {"componentType": 5126, "count": 3, "type": "VEC3"}),
                  "JOINTS_0": b.add("accessors", {"componentType": 5121, "count": 3, "type": "VEC4"}),
                  "WEIGHTS_0": (b.add("accessors", weights_accessor) if "WEIGHTS_0" in in_draco
                                else b.accessor(weights, kind="VEC4"))}
    prim = {"attributes": attributes,
            "indices": b.add("accessors", {"componentType": 5125, "count": 3, "type": "SCALAR"}),
            "extensions": {"KHR_draco_mesh_compression": {"bufferView": b.view(encoded),
                                                          "attributes": ids}}}
    skeleton = b.add("nodes", {"translation": [0, 1, 0], "children": [2]})  # joint 0
    b.add("skins", {"joints": [0, 2], "inverseBindMatrices": ibm_accessor})
    b.add("nodes", {"mesh": b.mesh(prim), "skin": 0, "translation": [10, 0, 0]})
    b.add("nodes", {"translation": [0, -1, 2]})  # joint 1, world (0, 0, 2)
    b.doc["scenes"] = [{"nodes": [skeleton, 1]}]
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing dropped, nothing to say
        mesh, = load_scene(b.write(tmp_path), light=LIGHT).meshes
    # vertex 2: w·(0, 2, 0) through joint 0 + w·(0, 1, 0) through joint 1, w = 0.5 (128/255
    # as normalized bytes); 16-bit positions over 1 m
    w = 128 / 255 if weights_in == "draco normalized uint8" else 0.5
    np.testing.assert_allclose(mesh.world_positions()[mesh.indices[0]],
                               [[0, 1, 0], [1, 0, 0], [0, 3 * w, 0]], atol=1e-4)


def test_draco_joints_stored_as_floats_are_refused_for_what_they_are(tmp_path):
    """JOINTS_0 in the Draco data as float32 (a Draco DT_FLOAT32 attribute) was refused as
    "refers past its skin's 2 joints", though every joint number is 0 or 1: the wrong reason,
    and no hint at the fix. As is a JOINTS_0 accessor of FLOAT outside Draco."""
    DracoPy = pytest.importorskip("DracoPy")
    from test_loader import TRIANGLE, GltfBuilder

    joints = np.float32([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0]])
    weights = np.float32([[1, 0, 0, 0], [1, 0, 0, 0], [0.5, 0.5, 0, 0]])
    for in_draco in (True, False):
        encoded = DracoPy.encode(np.float64(TRIANGLE), np.int64([[0, 1, 2]]), preserve_order=True,
                                 generic_attributes={5: joints} if in_draco else None)
        decoded = DracoPy.decode(encoded)
        b = GltfBuilder()
        ids = {"POSITION": decoded.get_attribute_by_type(DracoPy.AttributeType.POSITION)["unique_id"]}
        if in_draco:
            ids["JOINTS_0"] = 5
        attributes = {"POSITION": b.add("accessors", {"componentType": 5126, "count": 3, "type": "VEC3"}),
                      "JOINTS_0": (b.add("accessors", {"componentType": 5121, "count": 3, "type": "VEC4"})
                                   if in_draco else b.accessor(joints, kind="VEC4")),
                      "WEIGHTS_0": b.accessor(weights, kind="VEC4")}
        prim = {"attributes": attributes,
                "indices": b.add("accessors", {"componentType": 5125, "count": 3, "type": "SCALAR"}),
                "extensions": {"KHR_draco_mesh_compression": {"bufferView": b.view(encoded),
                                                              "attributes": ids}}}
        b.add("skins", {"joints": [1, 2]})
        b.add("nodes", {"mesh": b.mesh(prim), "skin": 0})
        b.add("nodes", {})
        b.add("nodes", {"translation": [0, 0, 2]})
        b.doc["scenes"] = [{"nodes": [0, 1, 2]}]
        b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
        source = "its Draco data" if in_draco else "its accessor"
        with pytest.raises(SceneError, match=rf"JOINTS_0: {source} holds floats \(float32\), but "
                           r"joint numbers must be unsigned integers") as info:
            load_scene(b.write(tmp_path), light=LIGHT)
        assert "refers past" not in str(info.value)


def _signed_draco(values, normalized_flag, data_type=1, attribute_id=5):
    """Draco bytes of TRIANGLE with a generic attribute `values` (N×2, |v| <= 127) stored as a
    signed Draco type (1: DT_INT8, 3: DT_INT16), its Draco normalized flag as given. DracoPy
    encodes no signed attributes: it writes them as DT_UINT8 and the attribute header (type,
    data type, components, normalized, id) is patched; the integer decoder reads the same
    values back."""
    import DracoPy
    from test_loader import TRIANGLE

    stored = np.asarray(values)
    assert stored.min() >= 0  # the unsigned bytes DracoPy encodes; negatives are patched below
    encoded = bytearray(DracoPy.encode(np.float64(TRIANGLE), np.int64([[0, 1, 2]]), preserve_order=True,
                                       generic_attributes={attribute_id: np.uint8(stored)}))
    header = bytes([4, 2, stored.shape[1], 0, attribute_id])
    at = encoded.index(header)
    assert encoded.find(header, at + 1) < 0
    encoded[at + 1], encoded[at + 3] = data_type, int(normalized_flag)
    return bytes(encoded)


def _draco_uv_gltf(tmp_path, encoded, decoded):
    """A glTF of one Draco triangle whose TEXCOORD_0 (Draco id 5) has a BYTE normalized accessor
    (KHR_mesh_quantization), from `encoded` (and its DracoPy decoding, for POSITION's id)."""
    import DracoPy
    from test_loader import GltfBuilder

    b = GltfBuilder()
    ids = {"POSITION": decoded.get_attribute_by_type(DracoPy.AttributeType.POSITION)["unique_id"],
           "TEXCOORD_0": 5}
    prim = {"attributes": {
                "POSITION": b.add("accessors", {"componentType": 5126, "count": 3, "type": "VEC3"}),
                "TEXCOORD_0": b.add("accessors", {"componentType": 5120, "normalized": True,
                                                  "count": 3, "type": "VEC2"})},
            "indices": b.add("accessors", {"componentType": 5125, "count": 3, "type": "SCALAR"}),
            "extensions": {"KHR_draco_mesh_compression": {"bufferView": b.view(encoded),
                                                          "attributes": ids}}}
    b.add("nodes", {"mesh": b.mesh(prim)})
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression",
                                                             "KHR_mesh_quantization"]
    return b.write(tmp_path)


@pytest.mark.parametrize("draco_flag", [True, False])
def test_draco_signed_normalized_uvs_follow_the_accessor_whatever_dracos_flag(tmp_path, draco_flag):
    """A BYTE normalized TEXCOORD_0 (KHR_mesh_quantization) in Draco DT_INT8 data: DracoPy
    hands signed Draco attributes over as floats, divided by 127 only when the encoder set
    Draco's own normalized flag. Without that flag the UVs came out as 0..100 instead of
    0..100/127; the accessor ("must match the decompressed data") now decides."""
    DracoPy = pytest.importorskip("DracoPy")

    stored = np.int8([[0, 0], [100, 0], [0, 50]])
    encoded = _signed_draco(stored, draco_flag)
    decoded = DracoPy.decode(encoded)
    raw = np.asarray(decoded.get_attribute_by_unique_id(5)["data"]).reshape(3, 2)
    np.testing.assert_allclose(raw, stored / 127 if draco_flag else stored, rtol=1e-6)  # as DracoPy gives
    path = _draco_uv_gltf(tmp_path, encoded, decoded)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # told apart: nothing to say
        mesh, = load_scene(path, light=LIGHT).meshes
    np.testing.assert_allclose(mesh.uvs, stored / 127, rtol=1e-6)


def test_draco_unsigned_positions_are_read_by_id_as_their_accessor_says(tmp_path):
    """POSITION came from DracoPy's `points`, floats that skip the accessor: UNSIGNED_SHORT
    normalized positions (KHR_mesh_quantization) stored as Draco integers were drawn 65535
    times too large. They are read by their id, as the integers stored, then normalized."""
    DracoPy = pytest.importorskip("DracoPy")
    from test_loader import GltfBuilder

    stored = np.uint32([[0, 0, 0], [65535, 0, 0], [0, 32768, 0]])
    encoded = DracoPy.encode(stored, np.int64([[0, 1, 2]]), preserve_order=True)
    position_id = DracoPy.decode(encoded).get_attribute_by_type(DracoPy.AttributeType.POSITION)["unique_id"]
    b = GltfBuilder()
    prim = {"attributes": {"POSITION": b.add("accessors", {"componentType": 5123, "normalized": True,
                                                           "count": 3, "type": "VEC3"})},
            "indices": b.add("accessors", {"componentType": 5125, "count": 3, "type": "SCALAR"}),
            "extensions": {"KHR_draco_mesh_compression": {"bufferView": b.view(encoded),
                                                          "attributes": {"POSITION": position_id}}}}
    b.add("nodes", {"mesh": b.mesh(prim)})
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression",
                                                             "KHR_mesh_quantization"]
    mesh, = load_scene(b.write(tmp_path), light=LIGHT).meshes
    np.testing.assert_allclose(mesh.positions, stored / 65535, rtol=1e-6)


def test_draco_accessor_values_recover_signed_integers_and_say_the_ambiguous_case():
    """extensions.draco_accessor_values on hand-built decoded attributes, as DracoPy gives a
    Draco DT_INT8 / DT_INT16 attribute (floats: ÷ the type's maximum when Draco's normalized
    flag is set). A fraction means Draco divided, |v| > 1 that it did not; values all in
    {-1, 0, 1} fit both, are read as the accessor's normalized says and warned."""
    from wgpu_il.scenes.gltf_extensions import draco_accessor_values

    byte_norm = {"componentType": 5120, "normalized": True}
    stored = np.float64([[-127, 0], [64, 127], [-128, 5]])
    for draco_flag in (True, False):
        given = (stored / 127 if draco_flag else stored).astype(np.float32)
        values, warning = draco_accessor_values(given, 1, byte_norm, "t")
        np.testing.assert_allclose(values, np.maximum(stored / 127, -1), rtol=1e-6)
        assert warning is None
        # the same integers under a BYTE accessor that is not normalized: the integers
        values, warning = draco_accessor_values(given, 1, {"componentType": 5120}, "t")
        np.testing.assert_allclose(values, stored, atol=1e-4)
    short = np.float64([[-32767, 1000], [3, 0]])
    values, _ = draco_accessor_values((short / 32767).astype(np.float32), 3,
                                      {"componentType": 5122, "normalized": True}, "t")
    np.testing.assert_allclose(values, short / 32767, rtol=1e-5)
    # all -1, 0 or 1: stored ±1 (no flag) or ±127 (flag): as the accessor says, said aloud
    unit = np.float32([[1, 0], [0, -1]])
    values, warning = draco_accessor_values(unit, 1, byte_norm, "t TEXCOORD_0")
    np.testing.assert_array_equal(values, unit)
    assert warning and "t TEXCOORD_0" in warning and "int8" in warning and "re-encode" in warning
    values, warning = draco_accessor_values(unit, 1, {"componentType": 5120}, "t")
    np.testing.assert_array_equal(values, unit)
    assert warning
    zeros, warning = draco_accessor_values(np.zeros((2, 2), np.float32), 1, byte_norm, "t")
    assert warning is None and not zeros.any()  # both readings agree
    # unsigned Draco data come as integers: no guess, normalized by the accessor's type
    values, warning = draco_accessor_values(np.uint8([[255, 0]]), 2,
                                            {"componentType": 5121, "normalized": True}, "t")
    np.testing.assert_allclose(values, [[1, 0]])
    assert warning is None
    # float data or a FLOAT accessor: as decoded
    values, _ = draco_accessor_values(np.float32([[0.25, 3]]), 9, byte_norm, "t")
    np.testing.assert_array_equal(values, [[0.25, 3]])
    # integers the accessor's type cannot hold: the accessor does not match the data
    with pytest.raises(ValueError, match=r"t: the Draco data holds values from 0 to 300, outside "
                                         r"its accessor's componentType 5121"):
        draco_accessor_values(np.uint32([[300, 0]]), 4, {"componentType": 5121, "normalized": True}, "t")


def test_an_ambiguous_signed_draco_uv_set_is_warned_through_the_loader(tmp_path):
    """Through the reader: a DT_INT8 TEXCOORD_0 stored as 0 and 127 with Draco's flag set
    reaches us as 0.0 and 1.0, which stored 0 and 1 without the flag would too: one warning
    naming the file and the attribute, read as its normalized accessor says."""
    DracoPy = pytest.importorskip("DracoPy")

    stored = np.uint8([[0, 0], [127, 0], [0, 127]])
    encoded = _signed_draco(stored, normalized_flag=True)
    decoded = DracoPy.decode(encoded)
    path = _draco_uv_gltf(tmp_path, encoded, decoded)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh, = load_scene(path, light=LIGHT).meshes
    texts = [str(w.message) for w in caught]
    assert len(texts) == 1 and texts[0].startswith("scene.gltf: meshes[0].primitives[0] TEXCOORD_0: "
                                                   "its Draco data holds int8 values"), texts
    np.testing.assert_allclose(mesh.uvs, stored / 127, rtol=1e-6)


def test_draco_without_dracopy_names_the_package(tmp_path, monkeypatch):
    pytest.importorskip("DracoPy")
    path = _write_pygltflib(tmp_path / "d.glb", QUAD_POSITIONS, QUAD_INDICES, draco=True,
                            extensions_used=["KHR_draco_mesh_compression"],
                            extensions_required=["KHR_draco_mesh_compression"])
    monkeypatch.setitem(sys.modules, "DracoPy", None)  # import DracoPy now raises ImportError
    with pytest.raises(SceneError, match=r"d\.glb: .*DracoPy") as info:
        load_scene(path, light=LIGHT)
    assert "\n" not in str(info.value)


def test_corrupt_draco_bytes_are_one_line(tmp_path):
    pytest.importorskip("DracoPy")
    path = _write_pygltflib(tmp_path / "d.glb", QUAD_POSITIONS, QUAD_INDICES, draco=True,
                            extensions_required=["KHR_draco_mesh_compression"])
    raw = bytearray(path.read_bytes())
    start = raw.index(b"DRACO")
    raw[start + 12: start + 40] = b"\xff" * 28
    path.write_bytes(bytes(raw))
    with pytest.raises(SceneError, match=r"Draco data could not be decoded|past its|entries for"):
        load_scene(path, light=LIGHT)


# --- refusals and warnings


def test_meshopt_required_is_refused_saying_no_decoder(tmp_path):
    path = _write_pygltflib(tmp_path / "m.glb", QUAD_POSITIONS, QUAD_INDICES,
                            extensions_used=["EXT_meshopt_compression"],
                            extensions_required=["EXT_meshopt_compression"])
    with pytest.raises(SceneError, match=r"EXT_meshopt_compression.*no maintained Python decoder"):
        load_scene(path, light=LIGHT)


def test_unknown_required_extension_is_refused_by_name(tmp_path):
    path = _write_pygltflib(tmp_path / "x.glb", QUAD_POSITIONS, QUAD_INDICES,
                            extensions_used=["EXT_made_up"], extensions_required=["EXT_made_up"])
    with pytest.raises(SceneError, match=r"requires the glTF extension EXT_made_up"):
        load_scene(path, light=LIGHT)


def test_unread_used_extensions_are_warned_not_dropped(tmp_path):
    path = _write_pygltflib(tmp_path / "u.glb", QUAD_POSITIONS, QUAD_INDICES,
                            extensions_used=["KHR_materials_sheen", "KHR_texture_transform",
                                             "KHR_materials_emissive_strength"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scene(path, light=LIGHT)
    texts = [str(w.message) for w in caught]
    assert any("KHR_materials_sheen" in t and "KHR_texture_transform" not in t for t in texts), texts
    assert not any("KHR_materials_emissive_strength" in t for t in texts), texts  # read (issue 15)


def test_cli_warns_in_one_line_and_refuses_in_one_line(tmp_path, capfd):
    """Through the CLI's main() in this process (two subprocesses paid wgpu's start and the
    pipelines' compilation: 16 s); capfd reads the file descriptors, so a line that bypasses
    sys.stderr still counts."""
    from wgpu_il.cli import main

    used = _write_pygltflib(tmp_path / "u.glb", QUAD_POSITIONS, QUAD_INDICES,
                            extensions_used=["KHR_materials_sheen"])
    refused = _write_pygltflib(tmp_path / "m.glb", QUAD_POSITIONS, QUAD_INDICES,
                               extensions_required=["EXT_meshopt_compression"])
    light = "--light", "spot:0,3,0:0,0,0:20:60"
    base = ["render", "--width", "32", "--height", "32", *light, "--camera", "0,2.2,0.001:0,0,0"]
    capfd.readouterr()
    code = main([*base, str(used), "-o", str(tmp_path / "u.png")])
    stderr = capfd.readouterr().err
    assert code == 0, stderr
    assert [ln for ln in stderr.splitlines() if ln] == [
        ln for ln in stderr.splitlines() if ln.startswith("wgpu-il: warning: ") and "KHR_materials_sheen" in ln]
    assert stderr.count("\n") == 1
    code = main([*base, str(refused), "-o", str(tmp_path / "m.png")])
    stderr = capfd.readouterr().err
    lines = [ln for ln in stderr.splitlines() if ln]
    assert code == 1 and len(lines) == 1 and "EXT_meshopt_compression" in lines[0], stderr
    assert not (tmp_path / "m.png").exists()
