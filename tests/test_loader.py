"""Scene loading and export (no GPU): hand-written glTF/GLB/OBJ files, round trips through
export_gltf, every error path, and the built-in scenes' geometry."""

from __future__ import annotations

import base64
import copy
import io
import json
import math
import os
import struct

import numpy as np
import pytest
from PIL import Image

from wgpu_il.errors import SceneError, SettingsError
from wgpu_il.scene import Camera, DirectionalLight, Material, Mesh, PointLight, Scene, SpotLight
from wgpu_il.scenes.builtins import (
    BUILTIN_SCENES,
    OCCLUDER_CLEAR_REGION,
    OCCLUDER_SHADOW_REGION,
    OCCLUDER_WALL_CENTRE,
    make_cornell,
    make_occluder,
)
from wgpu_il.scenes.export import export_gltf
from wgpu_il.scenes.load import load_scene, parse_camera_spec, parse_light_spec, require_camera_and_light

S2 = math.sqrt(0.5)
DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
          5126: np.float32}
KINDS = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}
TRIANGLE = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]


# ----------------------------------------------------------------------------- helpers


class GltfBuilder:
    """Assembles a glTF document and its one binary buffer by hand, as each test needs."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "bufferViews": [], "accessors": []}

    def add(self, key, item) -> int:
        self.doc.setdefault(key, []).append(item)
        return len(self.doc[key]) - 1

    def view(self, data: bytes, stride=None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride:
            view["byteStride"] = stride
        self.blob += data
        return self.add("bufferViews", view)

    def accessor(self, array, ctype=5126, kind=None, **extra) -> int:
        a = np.asarray(array, DTYPES[ctype])
        kind = kind or KINDS[a.shape[1] if a.ndim == 2 else 1]
        return self.add("accessors", {"bufferView": self.view(a.tobytes()), "componentType": ctype,
                                      "count": len(a), "type": kind, **extra})

    def primitive(self, positions=TRIANGLE, indices=(0, 1, 2), material=None, **attributes):
        prim = {"attributes": {"POSITION": self.accessor(positions), **attributes}}
        if indices is not None:
            prim["indices"] = self.accessor(indices, 5125)
        if material is not None:
            prim["material"] = material
        return prim

    def mesh(self, *primitives, name="tri") -> int:
        return self.add("meshes", {"name": name, "primitives": list(primitives) or [self.primitive()]})

    def png(self, pixels) -> int:
        out = io.BytesIO()
        Image.fromarray(np.asarray(pixels, np.uint8)).save(out, "PNG")
        return self.add("images", {"bufferView": self.view(out.getvalue()), "mimeType": "image/png"})

    def write(self, folder, stem="scene", mode="data"):
        """mode: 'data' (.gltf, base64 buffer), 'bin' (.gltf + separate .bin), 'glb'."""
        doc, blob = copy.deepcopy(self.doc), bytes(self.blob)
        if mode == "glb":
            doc["buffers"] = [{"byteLength": len(blob)}]
            path = folder / f"{stem}.glb"
            path.write_bytes(glb_bytes(doc, blob))
            return path
        if mode == "bin":  # a name with a space checks that the URI is percent-decoded
            (folder / f"{stem} data.bin").write_bytes(blob)
            doc["buffers"] = [{"byteLength": len(blob), "uri": f"{stem}%20data.bin"}]
        else:
            doc["buffers"] = [{"byteLength": len(blob), "uri": "data:application/octet-stream;"
                               "base64," + base64.b64encode(blob).decode()}]
        path = folder / f"{stem}.gltf"
        path.write_text(json.dumps(doc, indent=2))
        return path


def glb_bytes(doc, blob: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def rot_y(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def segment_hits(p0, p1, triangles) -> bool:
    """Brute-force Möller–Trumbore: does the open segment p0→p1 cross any (T, 3, 3) triangle?"""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    a0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-12
    inv = 1.0 / np.where(ok, det, 1.0)
    s = p0 - a0
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * (q @ d)
    t = inv * np.einsum("ij,ij->i", e2, q)
    return bool(np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < 1 - 1e-9)))


def world_triangles(mesh) -> np.ndarray:
    return mesh.world_positions().astype(np.float64)[mesh.indices]


def region_centre(region):
    xmin, xmax, zmin, zmax = region
    return np.array([(xmin + xmax) / 2, 0.0, (zmin + zmax) / 2])


def one_triangle_scene(tmp_path, stem="scene", mode="data", **doc):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc.update(doc)
    return b, b.write(tmp_path, stem, mode)


# ----------------------------------------------------------------------------- glTF content


@pytest.mark.parametrize("mode", ["data", "bin", "glb"])
def test_nested_node_transforms_trs_and_matrix(tmp_path, mode):
    b = GltfBuilder()
    mesh = b.mesh()
    b.add("nodes", {"name": "parent", "translation": [1, 2, 3], "rotation": [0, S2, 0, S2],
                    "scale": [2, 2, 2], "children": [1]})
    b.add("nodes", {"name": "child", "mesh": mesh,  # column-major: translation (0, 0, 1)
                    "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1]})
    b.add("nodes", {"mesh": mesh})  # unnamed root: named after its mesh
    b.add("scenes", {"nodes": [0, 2]})
    scene = load_scene(b.write(tmp_path, mode=mode))

    assert [m.name for m in scene.meshes] == ["child", "tri"]
    # Worked by hand: child (0,0,1) offset, ×2, 90° about +Y maps (x,y,z) → (z,y,−x), + (1,2,3).
    np.testing.assert_allclose(scene.mesh("child").world_positions(),
                               [[3, 2, 3], [3, 2, 1], [3, 4, 3]], atol=1e-6)
    np.testing.assert_allclose(scene.mesh("tri").transform, np.eye(4))
    np.testing.assert_array_equal(scene.mesh("tri").positions, TRIANGLE)
    assert scene.name == f"scene.{'glb' if mode == 'glb' else 'gltf'}"


def test_a_node_with_both_matrix_and_trs_is_placed_by_its_matrix_and_said(tmp_path):
    """glTF 5.25: a node has a matrix or TRS, not both. Such a file is read as three.js and
    Blender read it (the matrix, here rotated and non-uniformly scaled, places the node), and the
    TRS it drops is said in one line; it was dropped without a word."""
    b = GltfBuilder()
    matrix = np.eye(4)
    matrix[:3, :3] = rot_y(30) @ np.diag([1.0, 2.0, 3.0])
    matrix[:3, 3] = [1, 2, 3]
    b.add("nodes", {"mesh": b.mesh(), "matrix": matrix.T.reshape(-1).tolist()})  # column-major
    b.add("nodes", {"mesh": b.mesh(), "matrix": matrix.T.reshape(-1).tolist(),
                    "translation": [5, 5, 5], "scale": [2, 2, 2]})
    with pytest.warns(UserWarning, match=r"both a matrix and translation.*placed by their "
                                         r"matrix.*: nodes\[1\]$") as caught:
        scene = load_scene(b.write(tmp_path))
    assert len(caught) == 1
    for mesh in scene.meshes:
        np.testing.assert_allclose(mesh.transform, matrix, atol=1e-12)


def test_default_scene_and_root_nodes(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"name": "a", "mesh": b.mesh()})
    b.add("nodes", {"name": "b", "mesh": 0, "children": [2]})
    b.add("nodes", {"name": "c", "mesh": 0})
    b.add("scenes", {"nodes": [0]})
    b.add("scenes", {"nodes": [1]})
    b.doc["scene"] = 1
    assert [m.name for m in load_scene(b.write(tmp_path, "chosen")).meshes] == ["b", "c"]
    del b.doc["scene"]  # no default: scene 0
    assert [m.name for m in load_scene(b.write(tmp_path, "first")).meshes] == ["a"]
    del b.doc["scenes"]  # no scenes at all: every root node
    assert [m.name for m in load_scene(b.write(tmp_path, "roots")).meshes] == ["a", "b", "c"]


def test_perspective_camera_pose_and_parameters(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.add("cameras", {"type": "orthographic",
                      "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 9}})
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.5,
                                                            "znear": 0.05, "zfar": 100.0}})
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.9, "znear": 0.2}})
    b.add("nodes", {"camera": 0})  # orthographic comes first in traversal: skipped
    b.add("nodes", {"translation": [1, 0, 0], "scale": [3, 3, 3], "children": [3]})
    b.add("nodes", {"camera": 1, "translation": [0, 1, 2], "rotation": [0, S2, 0, S2]})
    b.add("nodes", {"camera": 2})
    b.add("scenes", {"nodes": [0, 1, 2, 4]})
    with pytest.warns(UserWarning, match="orthographic"):
        scene = load_scene(b.write(tmp_path))

    cam = scene.camera
    assert (cam.yfov, cam.aspect, cam.znear, cam.zfar) == (0.7, 1.5, 0.05, 100.0)
    np.testing.assert_allclose(cam.position, [1, 3, 6], atol=1e-12)  # (1,0,0) + 3·(0,1,2)
    np.testing.assert_allclose(cam.world_from_camera[:3, :3], rot_y(90), atol=1e-12)  # no scale
    np.testing.assert_allclose(cam.forward, [-1, 0, 0], atol=1e-12)
    second = scene.cameras[1]
    assert (second.yfov, second.aspect, second.znear, second.zfar) == (0.9, None, 0.2, None)


def test_spot_and_directional_lights(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "name": "key", "color": [1.0, 0.5, 0.25], "intensity": 12.5, "range": 10.0,
         "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}},
        {"type": "directional"},
        {"type": "spot"},
        {"type": "point", "name": "bulb", "intensity": 3.0, "range": 4.0}]}}
    light = lambda i: {"KHR_lights_punctual": {"light": i}}  # noqa: E731
    b.add("nodes", {"translation": [1, 2, 3], "rotation": [-S2, 0, 0, S2], "extensions": light(0)})
    b.add("nodes", {"rotation": [0, S2, 0, S2], "scale": [5, 5, 5], "extensions": light(1)})
    b.add("nodes", {"extensions": light(2)})
    b.add("nodes", {"extensions": light(3)})
    scene = load_scene(b.write(tmp_path))

    spot, sun, plain, bulb = scene.lights  # every light of the file, in node order
    assert isinstance(spot, SpotLight) and isinstance(sun, DirectionalLight)
    np.testing.assert_allclose(spot.position, [1, 2, 3])
    np.testing.assert_allclose(spot.direction, [0, -1, 0], atol=1e-12)  # −90° about X: −Z → −Y
    np.testing.assert_array_equal(spot.color, [1.0, 0.5, 0.25])
    assert (spot.intensity, spot.inner_cone_angle, spot.outer_cone_angle, spot.range, spot.name) == (
        12.5, 0.2, 0.6, 10.0, "key")
    np.testing.assert_allclose(sun.direction, [-1, 0, 0], atol=1e-12)  # 90° about Y: −Z → −X
    assert sun.intensity == 1.0 and list(sun.color) == [1, 1, 1]
    assert (plain.intensity, plain.inner_cone_angle, plain.outer_cone_angle, plain.range) == (
        1.0, 0.0, math.pi / 4, None)
    np.testing.assert_allclose(plain.direction, [0, 0, -1])
    assert isinstance(bulb, PointLight) and (bulb.intensity, bulb.range, bulb.name) == (
        3.0, 4.0, "bulb")


@pytest.mark.parametrize("scale", [[-1, 1, 1], [1, -1, 1], [1, 1, -1], [-2, 3, 0.5]],
                         ids=["mirror-x", "mirror-y", "mirror-z", "scaled-mirror"])
def test_a_mirrored_node_aims_its_light_and_camera_along_its_transformed_minus_z(tmp_path, scale):
    """KHR_lights_punctual: a light inherits its node's transform, so it shines along the
    node's world matrix applied to −Z (three.js parents a target at (0, 0, −1); Blender aims a
    light along its object's −Z), which a mirror across Z turns round. A camera looks down the
    same axis with the node's +Y up. Before the fix the pose was the polar decomposition's
    rotation with an arbitrary column flipped for a mirror: under this rotation the light shone
    127° away from that axis (scaled-mirror: 180°, straight back), the camera looked as far off."""
    axis, angle = np.array([0.2, 0.9, 0.4]) / np.linalg.norm([0.2, 0.9, 0.4]), 1.1
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rotation = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k  # Rodrigues
    along = -np.sign(scale[2]) * rotation[:, 2]  # R·S·(0, 0, −1), normalised
    up = np.sign(scale[1]) * rotation[:, 1]
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "spot"}]}}
    pose = {"translation": [1, 2, 3], "scale": scale,
            "rotation": [*(axis * math.sin(angle / 2)), math.cos(angle / 2)]}
    b.add("nodes", {**pose, "extensions": {"KHR_lights_punctual": {"light": 0}}})
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.05}})
    b.add("nodes", {**pose, "camera": 0})
    scene = load_scene(b.write(tmp_path))
    np.testing.assert_allclose(scene.light.direction, along, atol=1e-12)
    np.testing.assert_allclose(scene.light.position, [1, 2, 3], atol=1e-12)
    camera = scene.camera.world_from_camera[:3, :3]
    np.testing.assert_allclose(scene.camera.forward, along, atol=1e-12)
    np.testing.assert_allclose(camera[:, 1], up, atol=1e-12)  # (its image stays unmirrored)
    np.testing.assert_allclose(camera.T @ camera, np.eye(3), atol=1e-12)
    assert np.linalg.det(camera) > 0
    # posed again (an animation, set_node_transform: scenes/animation.py), the same aim
    scene.set_node_transform(scene.nodes[1].name, translation=[1, 2, 3])
    np.testing.assert_allclose(scene.light.direction, along, atol=1e-12)


def test_a_sheared_node_aims_its_lights_and_camera_along_its_transformed_minus_z(tmp_path):
    """KHR_lights_punctual: spot and directional lights "emit light in the direction of the
    local -z axis", scale counting "for its effect on the inherited node orientation": under a
    parent scaled (1, 4, 1) a child turned 45° about X has its −Z at 76° above the horizon, not
    45°. The pose was the polar decomposition's nearest rotation, which under shear is neither:
    the lights shone (and the camera looked) 31° away from the node's −Z."""
    a = math.radians(45)
    along = np.diag([1.0, 4.0, 1.0]) @ [0, math.sin(a), -math.cos(a)]
    along /= np.linalg.norm(along)
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "spot"},
                                                             {"type": "directional"}]}}
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.05}})
    child = {"rotation": [math.sin(a / 2), 0, 0, math.cos(a / 2)]}
    for carried in ({"extensions": {"KHR_lights_punctual": {"light": 0}}},
                    {"extensions": {"KHR_lights_punctual": {"light": 1}}}, {"camera": 0}):
        b.add("nodes", {"scale": [1, 4, 1], "children": [len(b.doc["nodes"]) + 1]})
        b.add("nodes", {**child, **carried})
    scene = load_scene(b.write(tmp_path))
    for light in scene.lights:
        np.testing.assert_allclose(light.direction, along, atol=1e-12)
    np.testing.assert_allclose(scene.camera.forward, along, atol=1e-12)
    camera = scene.camera.world_from_camera[:3, :3]
    np.testing.assert_allclose(camera.T @ camera, np.eye(3), atol=1e-12)
    assert np.linalg.det(camera) > 0
    # posed again (an animation frame recomposes the world matrices), the same aim
    scene.evaluate(0.0)
    np.testing.assert_allclose(scene.lights[0].direction, along, atol=1e-12)


def test_a_point_light_alone_is_enough(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point"}]}}
    b.add("nodes", {"translation": [0, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}})
    scene = load_scene(b.write(tmp_path, "bulb"))
    assert isinstance(scene.light, PointLight)
    np.testing.assert_allclose(scene.light.position, [0, 2, 0])


@pytest.mark.parametrize("mode", ["data", "glb"])
def test_materials_factor_double_sided_texture(tmp_path, mode):
    pixels = np.array([[[255, 0, 0, 255], [0, 255, 0, 128]],
                       [[0, 0, 255, 255], [10, 20, 30, 40]]], np.uint8)
    b = GltfBuilder()
    b.add("textures", {"source": b.png(pixels)})
    b.add("materials", {"name": "painted", "doubleSided": True, "pbrMetallicRoughness": {
        "baseColorFactor": [0.123456, 0.5, 0.75, 1.0], "baseColorTexture": {"index": 0}}})
    b.add("materials", {})
    uv = b.accessor([[0, 0], [1, 0], [0, 1]])
    mesh = b.mesh(b.primitive(material=0, TEXCOORD_0=uv), b.primitive(material=1), b.primitive())
    b.add("nodes", {"mesh": mesh})
    scene = load_scene(b.write(tmp_path, mode=mode))

    assert [m.name for m in scene.meshes] == ["tri.0", "tri.1", "tri.2"]
    assert [m.material for m in scene.meshes] == [0, 1, 2]
    painted, plain, default = scene.materials
    assert painted.name == "painted" and painted.double_sided is True
    assert painted.base_color[0] == np.float32(0.123456)
    np.testing.assert_array_equal(painted.base_color, np.float32([0.123456, 0.5, 0.75, 1.0]))
    np.testing.assert_array_equal(painted.texture, pixels)
    np.testing.assert_array_equal(scene.meshes[0].uvs, [[0, 0], [1, 0], [0, 1]])
    assert plain.double_sided is False and plain.texture is None
    np.testing.assert_array_equal(plain.base_color, [1, 1, 1, 1])
    # A primitive without material gets the appended glTF default: white, single-sided.
    np.testing.assert_array_equal(default.base_color, [1, 1, 1, 1])
    assert default.double_sided is False


def test_texture_from_external_png(tmp_path):
    pixels = np.arange(3 * 4 * 3, dtype=np.uint8).reshape(3, 4, 3)
    Image.fromarray(pixels).save(tmp_path / "albedo.png")
    b = GltfBuilder()
    b.add("images", {"uri": "albedo.png"})
    b.add("textures", {"source": 0})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    uv = b.accessor([[0, 0], [1, 0], [0, 1]])
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0, TEXCOORD_0=uv))})
    texture = load_scene(b.write(tmp_path, mode="bin")).materials[0].texture
    assert texture.shape == (3, 4, 4)
    np.testing.assert_array_equal(texture[..., :3], pixels)
    assert np.all(texture[..., 3] == 255)


def test_accessor_stride_normalized_sparse_and_non_indexed(tmp_path):
    b = GltfBuilder()
    # POSITION and NORMAL interleaved in one bufferView with byteStride 24.
    interleaved = np.hstack([np.float32(TRIANGLE), np.tile(np.float32([0, 0, 1]), (3, 1))])
    view = b.view(interleaved.tobytes(), stride=24)
    pos = b.add("accessors", {"bufferView": view, "componentType": 5126, "count": 3, "type": "VEC3"})
    nrm = b.add("accessors", {"bufferView": view, "byteOffset": 12, "componentType": 5126,
                              "count": 3, "type": "VEC3"})
    uv = b.accessor([[0, 0], [65535, 0], [0, 32768]], 5123, normalized=True)
    indices = b.accessor([2, 1, 0], 5121)  # uint8 indices
    # Sparse on top of "no bufferView" (all zeros): vertices 1 and 2 set.
    sparse = b.add("accessors", {"componentType": 5126, "count": 3, "type": "VEC3", "sparse": {
        "count": 2, "indices": {"bufferView": b.view(np.uint16([1, 2]).tobytes()), "componentType": 5123},
        "values": {"bufferView": b.view(np.float32([[2, 0, 0], [0, 2, 0]]).tobytes())}}})
    mesh = b.mesh(
        {"attributes": {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv}, "indices": indices},
        {"attributes": {"POSITION": sparse}},  # non-indexed
        {"attributes": {"POSITION": pos}, "mode": 1})  # LINES: skipped
    b.add("nodes", {"mesh": mesh})
    with pytest.warns(UserWarning, match="mode 1"):
        scene = load_scene(b.write(tmp_path))

    first, second = scene.meshes
    np.testing.assert_array_equal(first.positions, TRIANGLE)
    np.testing.assert_array_equal(first.normals, np.tile([0, 0, 1], (3, 1)))
    np.testing.assert_allclose(first.uvs, [[0, 0], [1, 0], [0, 32768 / 65535]])
    np.testing.assert_array_equal(first.indices, [[2, 1, 0]])
    np.testing.assert_array_equal(second.positions, [[0, 0, 0], [2, 0, 0], [0, 2, 0]])
    np.testing.assert_array_equal(second.indices, [[0, 1, 2]])


def test_only_non_triangle_primitives_is_an_error(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(dict(b.primitive(), mode=0))})
    with pytest.warns(UserWarning, match="POINTS"), \
            pytest.raises(SceneError, match=r"points\.gltf.*no triangle meshes"):
        load_scene(b.write(tmp_path, "points"))


def test_obj_with_mtl_keeps_exact_kd(tmp_path):
    (tmp_path / "box.mtl").write_text("newmtl paint\nKd 0.123456 0.5 0.75\n"
                                      "newmtl other\nKd 0.2 0.3 0.4\n")
    (tmp_path / "box.obj").write_text(
        "mtllib box.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "usemtl paint\nf 1/1 2/2 3/3\nusemtl other\nf 1/1 3/3 4/4\n")
    scene = load_scene(tmp_path / "box.obj")
    assert scene.camera is None and scene.light is None and scene.triangle_count == 2
    by_name = {m.name: m for m in scene.materials}
    assert set(by_name) == {"paint", "other"}
    np.testing.assert_array_equal(by_name["paint"].base_color, np.float32([0.123456, 0.5, 0.75, 1]))
    np.testing.assert_array_equal(by_name["other"].base_color, np.float32([0.2, 0.3, 0.4, 1]))
    assert all(m.double_sided for m in scene.materials)  # OBJ has no culling convention
    for mesh in scene.meshes:
        mat = scene.materials[mesh.material]
        expected = {"paint": [[0, 0, 0], [1, 0, 0], [1, 1, 0]],
                    "other": [[0, 0, 0], [1, 1, 0], [0, 1, 0]]}[mat.name]
        np.testing.assert_array_equal(world_triangles(mesh)[0], expected)
        # OBJ's v grows upward, glTF's (ours) downward.
        np.testing.assert_allclose(mesh.uvs[:, 1], 1 - mesh.positions[:, 1])


def test_obj_texture_and_normals(tmp_path):
    Image.fromarray(np.full((2, 3, 3), [10, 20, 30], np.uint8)).save(tmp_path / "t.png")
    (tmp_path / "t.mtl").write_text("newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd t.png\n")
    (tmp_path / "t.obj").write_text("mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\n"
                                    "vt 1 1\nvn 0.6 0 0.8\nusemtl tex\nf 1/1/1 2/2/1 3/3/1\n")
    scene = load_scene(tmp_path / "t.obj")
    texture = scene.materials[0].texture
    assert texture.shape == (2, 3, 4) and tuple(texture[0, 0]) == (10, 20, 30, 255)
    np.testing.assert_allclose(scene.meshes[0].normals, np.tile([0.6, 0, 0.8], (3, 1)), atol=1e-6)


# ----------------------------------------------------------------------------- overrides, specs


def test_camera_and_light_arguments_come_first(tmp_path):
    cam, light = Camera.look_at((0, 0, 5), (0, 0, 0)), SpotLight.look_at((0, 3, 0), (0, 0, 0))
    scene = load_scene("cornell", camera=cam, light=light)
    assert scene.camera is cam and scene.light is light
    assert len(scene.cameras) == 2 and len(scene.lights) == 2
    _, path = one_triangle_scene(tmp_path, "bare")
    with pytest.raises(SceneError, match=r"'bare\.gltf' has no camera.*--camera EX,EY,EZ:TX,TY,TZ"):
        require_camera_and_light(load_scene(path))
    with pytest.raises(SceneError, match=r"has no light: .*spot, point or directional.*"
                                         r"--light spot:PX.* or --light point:PX.* or --light "
                                         r"directional:DX"):
        require_camera_and_light(load_scene(path, camera=cam))
    assert require_camera_and_light(load_scene(path, camera=cam, light=light)) == (cam, light)


def test_builtin_name_yields_to_an_existing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_scene("cornell").name == "cornell"
    (tmp_path / "cornell").write_text("not a scene")
    with pytest.raises(SceneError, match="cornell.*unknown extension"):
        load_scene("cornell")


def test_parse_camera_spec():
    cam = parse_camera_spec("0,1,3:0,0.5,0:40")
    np.testing.assert_allclose(cam.position, [0, 1, 3])
    np.testing.assert_allclose(cam.forward, np.array([0, -0.5, -3]) / math.hypot(0.5, 3))
    assert cam.yfov == pytest.approx(math.radians(40))
    assert parse_camera_spec("1,2,3:4,5,6").yfov == pytest.approx(math.radians(45))
    for bad in ["1,2:0,0,0", "a,b,c:0,0,0", "1,2,3", "1,2,3:4,5,6:7:8", "0,0,0:0,0,0", "0,0,1:0,0,0:180"]:
        with pytest.raises(SettingsError, match="EX,EY,EZ:TX,TY,TZ|YFOV|zero"):
            parse_camera_spec(bad)


def test_parse_light_spec():
    spot = parse_light_spec("spot:0,2,0:0,0,0:10:50:20")
    assert isinstance(spot, SpotLight) and spot.intensity == 10
    np.testing.assert_allclose(spot.direction, [0, -1, 0])
    assert spot.outer_cone_angle == pytest.approx(math.radians(50))
    assert spot.inner_cone_angle == pytest.approx(math.radians(20))
    default = parse_light_spec("spot:0,2,0:1,0,0:3")
    assert (default.outer_cone_angle, default.inner_cone_angle) == (pytest.approx(math.pi / 4), 0.0)
    sun = parse_light_spec("directional:0,-1,-1:3.5")
    assert isinstance(sun, DirectionalLight) and sun.intensity == 3.5
    np.testing.assert_allclose(sun.direction, np.array([0, -1, -1]) / math.sqrt(2))
    for bad in ["spot:0,2,0:0,0,0", "point:0,0,0", "directional:0,-1:2", "spot:0,2,0:0,0,0:x",
                "directional:0,0,0:1", "spot:0,2,0:0,0,0:1:30:40", ""]:
        with pytest.raises(SettingsError, match="spot:PX|directional:DX|light"):
            parse_light_spec(bad)


# ----------------------------------------------------------------------------- round trips


def assert_same_scene(a: Scene, b: Scene):
    assert [m.name for m in a.meshes] == [m.name for m in b.meshes]
    for ma, mb in zip(a.meshes, b.meshes):
        np.testing.assert_allclose(world_triangles(mb), world_triangles(ma), atol=1e-6)
        np.testing.assert_allclose(mb.world_normals(), ma.world_normals(), atol=1e-6)
        np.testing.assert_array_equal(mb.uvs, ma.uvs)
        assert mb.flips_winding() == ma.flips_winding()
        xa, xb = a.materials[ma.material], b.materials[mb.material]
        assert (xa.name, xa.double_sided) == (xb.name, xb.double_sided)
        np.testing.assert_array_equal(xb.base_color, xa.base_color)
        assert (xa.texture is None) == (xb.texture is None)
        if xa.texture is not None:
            np.testing.assert_array_equal(xb.texture, xa.texture)
        np.testing.assert_allclose(xb.emissive_radiance, xa.emissive_radiance, rtol=1e-6)
        assert (xa.emits and xa.emissive_texture is not None) == (xb.emissive_texture is not None)
        if xb.emissive_texture is not None:
            np.testing.assert_array_equal(xb.emissive_texture, xa.emissive_texture)
    assert len(a.cameras) == len(b.cameras)
    for ca, cb in zip(a.cameras, b.cameras):
        np.testing.assert_allclose(cb.world_from_camera, ca.world_from_camera, atol=1e-12)
        assert (ca.yfov, ca.aspect, ca.znear, ca.zfar) == (cb.yfov, cb.aspect, cb.znear, cb.zfar)
    assert [type(x) for x in a.lights] == [type(x) for x in b.lights]
    for la, lb in zip(a.lights, b.lights):
        if not isinstance(la, PointLight):  # a point light shines every way
            np.testing.assert_allclose(lb.direction, la.direction, atol=1e-12)
        np.testing.assert_array_equal(lb.color, la.color)
        assert (la.intensity, la.name) == (lb.intensity, lb.name)
        if isinstance(la, PointLight):
            np.testing.assert_allclose(lb.position, la.position, atol=1e-12)
            assert la.range == lb.range
        if isinstance(la, SpotLight):
            np.testing.assert_allclose(lb.position, la.position, atol=1e-12)
            assert (la.inner_cone_angle, la.outer_cone_angle, la.range) == (
                lb.inner_cone_angle, lb.outer_cone_angle, lb.range)


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_builtin_round_trip(tmp_path, name, suffix):
    original = load_scene(name)
    path = export_gltf(original, tmp_path / f"{name}{suffix}")
    assert_same_scene(original, load_scene(path))
    assert os.listdir(tmp_path) == [path.name]  # no temporary left behind


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_round_trip_texture_directional_mirror(tmp_path, suffix):
    rng = np.random.default_rng(1)
    texture = rng.integers(0, 256, (5, 7, 4), dtype=np.uint8)
    mirror = np.diag([-1.0, 2.0, 1.0, 1.0])
    mirror[:3, 3] = (0.5, 0, -1)
    scene = Scene(
        meshes=[Mesh("quad", [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
                     material=1, uvs=[[0, 1], [1, 1], [1, 0], [0, 0]], transform=mirror)],
        materials=[Material(), Material("tex", [0.123456, 0.2, 0.3, 0.5], texture, True)],
        cameras=[Camera.look_at((1, 2, 3), (0, 0, 0), yfov_degrees=30, aspect=1.25, zfar=50.0)],
        lights=[DirectionalLight((0.3, -1, 0.2), color=(1, 0.9, 0.8), intensity=4.0),
                SpotLight.look_at((0, 5, 0), (0.1, 0, 0), range=20.0)])
    path = export_gltf(scene, tmp_path / f"custom{suffix}")
    assert_same_scene(scene, load_scene(path))


def test_export_is_readable_by_trimesh(tmp_path):
    """An independent reader (trimesh's glTF loader) agrees with the exported geometry."""
    import trimesh

    scene = make_cornell()
    loaded = trimesh.load(export_gltf(scene, tmp_path / "c.glb"), force="scene", process=False)
    for node in loaded.graph.nodes_geometry:
        transform, geom = loaded.graph[node]
        ours = scene.mesh(geom)
        theirs = trimesh.transform_points(loaded.geometry[geom].vertices, transform)
        np.testing.assert_allclose(theirs[loaded.geometry[geom].faces], world_triangles(ours), atol=1e-6)
    assert len(loaded.graph.nodes_geometry) == len(scene.meshes)


def test_export_writes_standard_fields(tmp_path):
    doc = json.loads(export_gltf(make_occluder(), tmp_path / "o.gltf").read_text())
    assert doc["asset"]["version"] == "2.0" and doc["extensionsUsed"] == ["KHR_lights_punctual"]
    assert doc["buffers"][0]["uri"].startswith("data:application/octet-stream;base64,")
    for mesh in doc["meshes"]:
        prim = mesh["primitives"][0]
        pos = doc["accessors"][prim["attributes"]["POSITION"]]
        assert "min" in pos and "max" in pos
        assert doc["accessors"][prim["indices"]]["componentType"] == 5125
    spot = doc["extensions"]["KHR_lights_punctual"]["lights"][0]
    assert spot["type"] == "spot" and spot["spot"]["outerConeAngle"] == pytest.approx(math.radians(60))
    assert all(m["pbrMetallicRoughness"]["metallicFactor"] == 0.0 for m in doc["materials"])
    assert doc["cameras"][0]["type"] == "perspective"


# ----------------------------------------------------------------------------- export failures


def test_export_to_a_directory_fails_cleanly(tmp_path):
    (tmp_path / "taken.gltf").mkdir()
    with pytest.raises(SceneError, match=r"taken\.gltf.*directory"):
        export_gltf(make_cornell(), tmp_path / "taken.gltf")
    assert os.listdir(tmp_path) == ["taken.gltf"]
    with pytest.raises(SceneError, match=r"x\.gltf"):
        export_gltf(make_cornell(), tmp_path / "no" / "such" / "x.gltf")
    with pytest.raises(SceneError, match=r"x\.ply.*\.gltf or \.glb"):
        export_gltf(make_cornell(), tmp_path / "x.ply")


def test_export_failure_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "scene.glb"
    target.write_bytes(b"old")

    def full_disk(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full_disk)
    with pytest.raises(SceneError, match=r"scene\.glb.*no space left on the device"):
        export_gltf(make_cornell(), target)
    assert target.read_bytes() == b"old" and os.listdir(tmp_path) == ["scene.glb"]


@pytest.mark.parametrize("code", [22, 38, 5, 28])  # EINVAL, ENOSYS: cannot sync; EIO, ENOSPC
def test_export_where_fsync_fails(tmp_path, monkeypatch, code):
    """export-scene writes through output.files.save_bytes, as every output does: a file system that
    cannot sync (fsync's EINVAL or ENOSYS: some FUSE mounts) gets the whole file, where its
    own bare os.fsync failed the export; a real failure there (EIO; ENOSPC, as NFS may report
    a full disk) is one line, the good file already there untouched and no temporary left."""
    from wgpu_il.output import files as wio

    target = tmp_path / "scene.glb"
    export_gltf(make_occluder(), target)
    good = target.read_bytes()

    def fsync(fd):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(os, "fsync", fsync)
    if code in (22, 38):
        export_gltf(make_cornell(), target)
        assert load_scene(target).name == "scene.glb" and target.read_bytes() != good
        assert len(load_scene(target).meshes) == len(make_cornell().meshes)
    else:
        with pytest.raises(SceneError, match=rf"^cannot export to '{target}': "
                                             r"(input/output error|no space left on the device)$"):
            export_gltf(make_cornell(), target)
        assert target.read_bytes() == good
    assert os.listdir(tmp_path) == ["scene.glb"] and wio.live_temporaries() == []


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root can write into read-only folders")
def test_export_to_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(SceneError, match=r"s\.gltf.*[Pp]ermission"):
            export_gltf(make_cornell(), folder / "s.gltf")
        assert os.listdir(folder) == []
    finally:
        folder.chmod(0o700)


# ----------------------------------------------------------------------------- bad input


def _glb_header(version=2, length=None, body=b""):
    return b"glTF" + struct.pack("<II", version, length if length is not None else 12 + len(body)) + body


def _write(path, content):
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(SceneError, match=r"nope\.gltf.*does not exist"):
        load_scene(tmp_path / "nope.gltf")
    with pytest.raises(SceneError, match=r"mesh\.ply.*unknown extension"):
        load_scene(_write(tmp_path / "mesh.ply", "ply\n"))
    with pytest.raises(SceneError, match="does not exist.*cornell"):
        load_scene("kitchen")


def test_malformed_json_names_line_and_column(tmp_path):
    path = _write(tmp_path / "broken.gltf", '{\n  "asset": {"version": "2.0"},\n  "nodes": [,]\n}')
    with pytest.raises(SceneError, match=r"broken\.gltf.*malformed JSON.*line 3, column 13"):
        load_scene(path)


@pytest.mark.parametrize("content, telling", [
    (b"glTX" + bytes(16), "magic"),
    (b"glTF", "magic"),
    (_glb_header(version=1, body=bytes(8)), "version 1"),
    (_glb_header(length=4000, body=bytes(8)), "truncated"),
    (_glb_header(body=struct.pack("<II", 400, 0x4E4F534A) + b"{}  "), "chunk.*past the end"),
    (_glb_header(body=struct.pack("<II", 4, 0x004E4942) + bytes(4)), "first chunk must be the JSON"),
])
def test_invalid_glb_container(tmp_path, content, telling):
    with pytest.raises(SceneError, match=rf"bad\.glb.*{telling}"):
        load_scene(_write(tmp_path / "bad.glb", content))


def test_wrong_gltf_version(tmp_path):
    path = _write(tmp_path / "old.gltf", json.dumps({"asset": {"version": "1.0"}}))
    with pytest.raises(SceneError, match=r"old\.gltf.*version '1\.0'.*2\.x"):
        load_scene(path)
    with pytest.raises(SceneError, match=r"none\.gltf.*asset\.version"):
        load_scene(_write(tmp_path / "none.gltf", "{}"))


def test_accessor_and_buffer_view_out_of_range(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["accessors"][0]["count"] = 100
    with pytest.raises(SceneError, match=r"acc\.gltf.*accessors\[0\].*out of range of bufferViews\[0\]"):
        load_scene(b.write(tmp_path, "acc"))
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["bufferViews"][1]["byteLength"] = 4000
    with pytest.raises(SceneError, match=r"view\.glb.*bufferViews\[1\].*out of range of buffers\[0\]"):
        load_scene(b.write(tmp_path, "view", "glb"))
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["accessors"][1]["sparse"] = {"count": 1, "indices": {"bufferView": 0, "componentType": 5125},
                                       "values": {"bufferView": 0, "byteOffset": 400}}
    with pytest.raises(SceneError, match=r"sparse\.gltf.*sparse values.*out of range"):
        load_scene(b.write(tmp_path, "sparse"))


def test_bad_indices_and_references(tmp_path):
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(b.primitive(indices=[0, 1, 7]))})
    with pytest.raises(SceneError, match=r"idx\.gltf.*index refers past its 3 vertices"):
        load_scene(b.write(tmp_path, "idx"))
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=3))})
    with pytest.raises(SceneError, match=r"mat\.gltf.*material 3"):
        load_scene(b.write(tmp_path, "mat"))
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(), "children": [0]})
    b.add("scenes", {"nodes": [0]})
    with pytest.raises(SceneError, match=r"cycle\.gltf.*cycle"):
        load_scene(b.write(tmp_path, "cycle"))


@pytest.mark.parametrize("uri, telling", [
    ("/etc/hostname", "absolute path"),
    ("../outside.bin", "outside the scene's folder"),
    ("sub/../../outside.bin", "outside the scene's folder"),
    ("https://example.com/x.bin", "scheme"),
    ("missing.bin", "missing.bin.*does not exist"),
    ("sub", "'sub', which is a folder, not a file"),  # was "does not exist"
    ("", "'', which is a folder, not a file"),  # the scene's own folder
    ("x" * 300 + ".bin", r"cannot be read \(File name too long\)"),  # was an internal OSError
])
def test_buffer_uri_must_stay_inside_the_folder(tmp_path, uri, telling):
    folder = tmp_path / "scenes"
    (folder / "sub").mkdir(parents=True)
    (tmp_path / "outside.bin").write_bytes(bytes(64))
    b, _ = one_triangle_scene(folder, "esc")
    doc = dict(b.doc, buffers=[{"byteLength": len(b.blob), "uri": uri}])
    path = _write(folder / "esc.gltf", json.dumps(doc))
    with pytest.raises(SceneError, match=rf"esc\.gltf.*buffers\[0\].*{telling}"):
        load_scene(path)


def _unreadable(monkeypatch, name):
    """Path.read_bytes raises PermissionError for files called `name`, as for a file of mode
    000 when not root (these tests run as root too, where chmod would not do)."""
    import pathlib

    original = pathlib.Path.read_bytes

    def read_bytes(self):
        if self.name == name:
            raise PermissionError(13, "Permission denied", str(self))
        return original(self)
    monkeypatch.setattr(pathlib.Path, "read_bytes", read_bytes)


@pytest.mark.parametrize("unreadable", ["scene data.bin", "t.png"])
def test_an_unreadable_gltf_side_file_is_one_scene_error(tmp_path, monkeypatch, unreadable):
    """A buffer's .bin or an image's file without read permission: PermissionError reached
    the CLI as an internal error."""
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    Image.fromarray(np.full((2, 2, 3), 90, np.uint8)).save(tmp_path / "t.png")
    b.add("images", {"uri": "t.png"})
    b.add("textures", {"source": 0})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    b.doc["meshes"][0]["primitives"][0]["material"] = 0
    path = b.write(tmp_path, mode="bin")
    _unreadable(monkeypatch, unreadable)
    with pytest.raises(SceneError, match=rf"scene\.gltf: .*cannot read .*{unreadable}: "
                                         "Permission denied"):
        load_scene(path)


@pytest.mark.parametrize("unreadable", ["s.obj", "m.mtl", "t.png"])
def test_an_unreadable_obj_mtl_or_texture_is_one_scene_error(tmp_path, monkeypatch, unreadable):
    (tmp_path / "s.obj").write_text("mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 1 1 0\n"
                                    "vt 0 0\nvt 1 0\nvt 1 1\nf 1/1 2/2 3/3\n")
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 1 1 1\nmap_Kd t.png\n")
    Image.fromarray(np.full((2, 2, 3), 90, np.uint8)).save(tmp_path / "t.png")
    _unreadable(monkeypatch, unreadable)
    if unreadable == "t.png":  # trimesh opens the texture itself and drops what it cannot
        import PIL.Image
        import trimesh.visual.material  # noqa: F401  (so the patch below finds PIL loaded)

        monkeypatch.setattr(PIL.Image, "open", lambda *a, **k: (_ for _ in ()).throw(
            PermissionError(13, "Permission denied")))
    with pytest.raises(SceneError, match=rf"cannot read .*{unreadable}: Permission denied"):
        load_scene(tmp_path / "s.obj")


def test_an_obj_mtllib_naming_a_folder_is_warned_as_a_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "s.obj").write_text("mtllib sub\nv 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    with pytest.warns(UserWarning, match=r"mtllib refers to 'sub', which is a folder, not a file"):
        load_scene(tmp_path / "s.obj")


def test_image_uri_must_stay_inside_the_folder(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    Image.new("RGB", (2, 2)).save(tmp_path / "secret.png")
    b = GltfBuilder()
    b.add("images", {"uri": "../secret.png"})
    b.add("textures", {"source": 0})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0))})
    with pytest.raises(SceneError, match=r"img\.gltf.*images\[0\].*outside the scene's folder"):
        load_scene(b.write(folder, "img"))


def test_short_buffer_and_bad_base64(tmp_path):
    b, _ = one_triangle_scene(tmp_path)
    doc = dict(b.doc, buffers=[{"byteLength": 10_000, "uri": "data:application/octet-stream;base64,"
                                + base64.b64encode(bytes(b.blob)).decode()}])
    with pytest.raises(SceneError, match=r"short\.gltf.*byteLength 10000.*truncated"):
        load_scene(_write(tmp_path / "short.gltf", json.dumps(doc)))
    doc = dict(b.doc, buffers=[{"byteLength": 4, "uri": "data:application/octet-stream;base64,@@@@"}])
    with pytest.raises(SceneError, match=r"b64\.gltf.*base64"):
        load_scene(_write(tmp_path / "b64.gltf", json.dumps(doc)))


def test_json_of_the_wrong_shape(tmp_path):
    b = GltfBuilder()
    b.add("materials", {"pbrMetallicRoughness": 5})
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0))})
    with pytest.raises(SceneError, match=r"shape\.gltf.*malformed glTF while reading materials\[0\]"):
        load_scene(b.write(tmp_path, "shape"))
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(), "rotation": [0, 0, 0, 0]})
    with pytest.raises(SceneError, match=r"quat\.gltf.*nodes\[0\].*quaternion"):
        load_scene(b.write(tmp_path, "quat"))


def test_unsupported_light_type(tmp_path):
    """An unknown light type is not rendered, and the loader's warning says so (it used to
    refuse the whole file); with no other light the scene then has none."""
    b, _ = one_triangle_scene(tmp_path, "area", extensions={
        "KHR_lights_punctual": {"lights": [{"type": "area"}]}})
    b.add("nodes", {"extensions": {"KHR_lights_punctual": {"light": 0}}})
    path = b.write(tmp_path, "area")
    with pytest.warns(UserWarning, match=r"area\.gltf: 1 of the file's 1 lights are not rendered "
                                         r"in full\. not rendered: 'light0' \(lights\[0\]: type 'area'\)"):
        scene = load_scene(path)
    assert scene.lights == []


def test_escaping_mtllib_is_refused(tmp_path):
    folder = tmp_path / "objs"
    folder.mkdir()
    (tmp_path / "evil.mtl").write_text("newmtl x\nKd 1 0 0\n")
    path = _write(folder / "m.obj", "mtllib ../evil.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError, match=r"m\.obj.*mtllib.*outside the scene's folder"):
        load_scene(path)
    with pytest.raises(SceneError, match=r"empty\.obj.*no faces"):
        load_scene(_write(folder / "empty.obj", "# nothing\n"))


# ----------------------------------------------------------------------------- built-in scenes


def test_builtin_scene_contents():
    cornell, occluder = make_cornell(), make_occluder()
    assert [m.name for m in cornell.meshes] == [
        "floor", "ceiling", "back_wall", "left_wall", "right_wall", "tall_box", "short_box"]
    assert cornell.triangle_count == 34 and occluder.triangle_count == 26
    assert {"floor", "wall", "blocker"} == {m.name for m in occluder.meshes}
    for scene in (cornell, occluder):
        assert scene.camera is not None and isinstance(scene.light, SpotLight)
        assert not any(m.double_sided for m in scene.materials)
        assert scene.triangle_count < 200
    lo, hi = cornell.bounds()
    np.testing.assert_allclose(hi - lo, [0.555] * 3, atol=1e-6)


def _check_closed_outward(mesh):
    tris = world_triangles(mesh)
    centre = tris.reshape(-1, 3).mean(axis=0)
    face_n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert np.all(np.einsum("ij,ij->i", face_n, tris.mean(axis=1) - centre) > 0), mesh.name
    # Flat-shaded: vertex normals agree with the counter-clockwise winding.
    normals = mesh.world_normals()[mesh.indices].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals, face_n) > 0), mesh.name
    # Closed: every directed edge has exactly one opposite partner.
    key = lambda p: tuple(np.round(p, 5))  # noqa: E731
    edges = [(key(t[i]), key(t[(i + 1) % 3])) for t in tris for i in range(3)]
    assert sorted(edges) == sorted((b, a) for a, b in edges), mesh.name


def test_builtin_boxes_closed_and_walls_face_inward():
    cornell = make_cornell()
    for name in ("tall_box", "short_box"):
        _check_closed_outward(cornell.mesh(name))
    inside = np.array([0, 0.2775, 0])
    for name in ("floor", "ceiling", "back_wall", "left_wall", "right_wall"):
        tris = world_triangles(cornell.mesh(name))
        face_n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        assert np.all(face_n @ inside - np.einsum("ij,ij->i", face_n, tris[:, 0]) > 0), name
    occluder = make_occluder()
    for name in ("wall", "blocker"):
        _check_closed_outward(occluder.mesh(name))
    # The boxes do not overlap: no vertex of one lies inside the other's footprint.
    tall, short = (cornell.mesh(n) for n in ("tall_box", "short_box"))
    local = (np.c_[short.world_positions(), np.ones(24)] @ np.linalg.inv(tall.transform).T)[:, :3]
    assert not np.any(np.all(np.abs(local[:, [0, 2]]) < 0.0825, axis=1))


def test_cornell_light_gives_unit_floor_radiance():
    cornell = make_cornell()
    light = cornell.light
    np.testing.assert_allclose(light.direction, [0, -1, 0])
    r = light.position[1]
    assert 0.5 < r < 0.555
    albedo = cornell.materials[cornell.mesh("floor").material].base_color[:3]
    np.testing.assert_allclose(albedo / math.pi * light.intensity / r**2, 1.0, rtol=1e-5)
    assert light.outer_cone_angle == pytest.approx(math.radians(60))
    assert light.inner_cone_angle == pytest.approx(math.radians(45))


def test_occluder_regions_and_indirect_shadow_geometry():
    scene = make_occluder()
    floor, wall, blocker = (scene.mesh(n) for n in ("floor", "wall", "blocker"))
    floor_lo, floor_hi = floor.world_positions().min(0), floor.world_positions().max(0)
    assert floor_lo[1] == floor_hi[1] == 0
    for region in (OCCLUDER_SHADOW_REGION, OCCLUDER_CLEAR_REGION):
        xmin, xmax, zmin, zmax = region
        assert floor_lo[0] <= xmin < xmax <= floor_hi[0] and floor_lo[2] <= zmin < zmax <= floor_hi[2]
    wall_lo, wall_hi = wall.world_positions().min(0), wall.world_positions().max(0)
    wall_front = np.array([(wall_lo[0] + wall_hi[0]) / 2, (wall_lo[1] + wall_hi[1]) / 2, wall_hi[2]])
    np.testing.assert_allclose(wall_front, OCCLUDER_WALL_CENTRE, atol=1e-6)
    blocker_tris = world_triangles(blocker)
    for target in (wall_front, (wall_lo + wall_hi) / 2):  # face centre and box centre
        assert segment_hits(region_centre(OCCLUDER_SHADOW_REGION) + [0, 1e-4, 0], target, blocker_tris)
        assert not segment_hits(region_centre(OCCLUDER_CLEAR_REGION) + [0, 1e-4, 0], target, blocker_tris)
    # The camera sees both regions over the blocker.
    for region in (OCCLUDER_SHADOW_REGION, OCCLUDER_CLEAR_REGION):
        assert not segment_hits(scene.camera.position, region_centre(region), blocker_tris)


def _inside_cone(light, points) -> np.ndarray:
    to_p = np.asarray(points, float) - light.position
    cos = to_p @ light.direction / np.linalg.norm(to_p, axis=1)
    return cos > math.cos(light.outer_cone_angle)


def test_occluder_light_hits_the_wall_not_the_blocker_or_regions():
    scene = make_occluder()
    light = scene.light
    np.testing.assert_allclose(
        light.direction, (np.array(OCCLUDER_WALL_CENTRE) - light.position)
        / np.linalg.norm(np.array(OCCLUDER_WALL_CENTRE) - light.position))
    assert not np.any(_inside_cone(light, scene.mesh("blocker").world_positions()))
    for region in (OCCLUDER_SHADOW_REGION, OCCLUDER_CLEAR_REGION):
        xs, zs = np.meshgrid(np.linspace(*region[:2], 9), np.linspace(*region[2:], 9))
        grid = np.c_[xs.ravel(), np.zeros(xs.size), zs.ravel()]
        assert not np.any(_inside_cone(light, grid))
    # Most of the wall's lit face is inside the cone.
    xs, ys = np.meshgrid(np.linspace(-0.8, 0.8, 9), np.linspace(0.2, 1.3, 9))
    face = np.c_[xs.ravel(), ys.ravel(), np.full(xs.size, OCCLUDER_WALL_CENTRE[2])]
    assert np.mean(_inside_cone(light, face)) > 0.8
    # The camera's view contains the wall, the blocker and both regions (square image).
    view = np.linalg.inv(scene.camera.world_from_camera)
    pts = np.concatenate([scene.mesh("wall").world_positions(), scene.mesh("blocker").world_positions(),
                          [region_centre(OCCLUDER_SHADOW_REGION), region_centre(OCCLUDER_CLEAR_REGION)]])
    cam = (np.c_[pts, np.ones(len(pts))] @ view.T)[:, :3]
    assert np.all(cam[:, 2] < 0)
    ndc = cam[:, :2] / (-cam[:, 2:3] * math.tan(scene.camera.yfov / 2))
    assert np.all(np.abs(ndc) < 0.9)


def test_a_scene_name_too_long_for_the_file_system_is_one_scene_error(tmp_path):
    """A 300-byte file name: Path.exists() raised OSError ENAMETOOLONG, an internal error."""
    for name in (str(tmp_path / ("x" * 300 + ".gltf")), "y" * 300):
        with pytest.raises(SceneError, match=r"cannot be read: File name too long \(built-in"):
            load_scene(name)


@pytest.mark.parametrize("value", ["false", 0, None])
def test_an_accessor_normalized_that_is_no_boolean_is_refused(tmp_path, value):
    """`"normalized": "false"` was truthy: the integers were read divided by 255."""
    b = GltfBuilder()
    positions = b.accessor([[0, 0, 0], [200, 0, 0], [0, 200, 0]], 5121, normalized=value)
    b.add("nodes", {"mesh": b.mesh({"attributes": {"POSITION": positions}})})
    b.doc["extensionsUsed"] = ["KHR_mesh_quantization"]
    with pytest.raises(SceneError, match=r"accessors\[0\] \(.*POSITION\): normalized must be "
                                         r"true or false"):
        load_scene(b.write(tmp_path), light=SpotLight.look_at((0, 3, 0), (0, 0, 0)))
