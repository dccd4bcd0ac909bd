"""glTF material properties and small malformations the loader used to pass over without a
word (audit 10, issues 7 and 17): metallic/roughness, normal and occlusion maps and material
extensions (Lambertian shading ignores them: one warning line per file), baseColorFactor above
1, an undecodable image, extensionsRequired given as a string, and a light on a zero-scale node.
No GPU."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from test_loader import GltfBuilder

from wgpu_il.errors import SceneError
from wgpu_il.scene import SpotLight
from wgpu_il.scenes.load import load_scene

LIGHT = SpotLight.look_at((0, 3, 0), (0, 0, 0))


def _triangles(b: GltfBuilder, materials: list[dict]):
    for i, mat in enumerate(materials):
        b.add("materials", mat)
        b.add("nodes", {"mesh": b.mesh(b.primitive(material=i), name=f"m{i}")})


def _warnings(path, **kw) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scene(path, light=LIGHT, **kw)
    return [str(w.message) for w in caught]


def test_unshaded_material_properties_are_named_in_one_line(tmp_path):
    b = GltfBuilder()
    b.add("images", {"uri": "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAf"
                            "FcSJAAAADUlEQVR42mP8z8DwHwAFBQIAX8jx0gAAAABJRU5ErkJggg=="})
    b.add("textures", {"source": 0})
    mirror = {"metallicFactor": 1.0, "roughnessFactor": 0.0}
    _triangles(b, [
        {"name": "mirror", "pbrMetallicRoughness": mirror, "normalTexture": {"index": 0},
         "occlusionTexture": {"index": 0}},
        {"name": "chrome", "pbrMetallicRoughness": mirror, "normalTexture": {"index": 0},
         "occlusionTexture": {"index": 0}},
        {"name": "textured", "pbrMetallicRoughness": {"metallicRoughnessTexture": {"index": 0}}},
        {"name": "blender metal", "pbrMetallicRoughness": {"roughnessFactor": 0.4}},
        {"name": "half", "pbrMetallicRoughness": {"metallicFactor": 0.5}},
        {"name": "paint", "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1},
                                         "KHR_materials_emissive_strength": {"emissiveStrength": 2}}},
    ])
    b.doc["extensionsUsed"] = ["KHR_materials_clearcoat", "KHR_materials_emissive_strength"]
    texts = _warnings(b.write(tmp_path, "m"))
    # said once: the clearcoat is named with its material, not again as an unread extension
    assert texts == [
        "m.gltf: material properties ignored (wgpu_il shades Lambertian diffuse: base colour and "
        "emission only): metallic/roughness, normalTexture, occlusionTexture of materials[0] "
        "'mirror', materials[1] 'chrome'; metallic/roughness of materials[2] 'textured', "
        "materials[3] 'blender metal', materials[4] 'half'; KHR_materials_clearcoat of "
        "materials[5] 'paint'"], texts


@pytest.mark.parametrize("pbr", [{}, {"metallicFactor": 1.0, "roughnessFactor": 1.0},
                                 {"metallicFactor": 0.0, "roughnessFactor": 0.3},
                                 {"metallicFactor": 0, "metallicRoughnessTexture": {"index": 0}}])
def test_a_diffuse_material_says_nothing(tmp_path, pbr):
    """glTF's default metallicFactor is 1, but a file at the defaults, unset or written out,
    means diffuse (the reason is in GltfReader._unshaded); a dielectric's roughness, or a
    texture under a metallicFactor of 0, changes nothing diffuse shading could show."""
    b = GltfBuilder()
    b.add("images", {"uri": "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAf"
                            "FcSJAAAADUlEQVR42mP8z8DwHwAFBQIAX8jx0gAAAABJRU5ErkJggg=="})
    b.add("textures", {"source": 0})
    _triangles(b, [{"name": "plain", "pbrMetallicRoughness": pbr}])
    assert _warnings(b.write(tmp_path, "d")) == []


def test_base_colour_above_one_is_warned(tmp_path):
    b = GltfBuilder()
    _triangles(b, [{"name": "bright", "pbrMetallicRoughness": {"baseColorFactor": [5, 5, 0.5, 1]}},
                   {"name": "fine", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}])
    assert _warnings(b.write(tmp_path, "c")) == [
        "c.gltf: baseColorFactor components above 1 (glTF keeps them in [0, 1]) are drawn as 1: "
        "materials[0] 'bright' (5, 5, 0.5, 1)"]


def test_an_undecodable_image_is_named_without_a_python_repr(tmp_path):
    b = GltfBuilder()
    b.add("images", {"bufferView": b.view(b"not an image at all"), "mimeType": "image/png"})
    b.add("textures", {"source": 0})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    uv = b.accessor([[0, 0], [1, 0], [0, 1]])
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0, TEXCOORD_0=uv))})
    with pytest.raises(SceneError) as error:
        load_scene(b.write(tmp_path, "g"), light=LIGHT)
    assert str(error.value) == "g.gltf: images[0] is not a decodable PNG or JPEG image"


@pytest.mark.parametrize("key", ["extensionsRequired", "extensionsUsed"])
def test_extension_lists_given_as_a_string_are_malformed(tmp_path, key):
    """"KHR_foo" instead of ["KHR_foo"] was read as no extension: a file that requires one
    rendered as if it required nothing."""
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc[key] = "KHR_foo"
    with pytest.raises(SceneError, match=rf"^s\.gltf: malformed glTF: '{key}' must be an array "
                                         r"of extension names, got \"KHR_foo\""):
        load_scene(b.write(tmp_path, "s"), light=LIGHT)


@pytest.mark.parametrize("kind", ["spot", "directional"])
def test_a_zero_scale_light_node_shines_where_its_rotation_points(tmp_path, kind):
    """Scale 0 left no rotation in the node's world matrix, and the light shone down some
    rotation the SVD picked (the parent's −Z) instead of its own."""
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": kind}]}}
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    turn = [0, 0, math.sin(math.radians(30)), math.cos(math.radians(30))]  # 60° about +Z
    child = b.add("nodes", {"rotation": [-math.sqrt(0.5), 0, 0, math.sqrt(0.5)],  # −Z → −Y
                            "scale": [0, 0, 0], "translation": [0, 2, 0],
                            "extensions": {"KHR_lights_punctual": {"light": 0}}})
    b.add("nodes", {"rotation": turn, "scale": [2, 2, 2], "children": [child]})
    b.add("scenes", {"nodes": [0, 2]})
    light, = load_scene(b.write(tmp_path, "z")).lights
    a = math.radians(60)
    np.testing.assert_allclose(light.direction, [math.sin(a), -math.cos(a), 0], atol=1e-9)
    if kind == "spot":  # the position is the world matrix's, as for any scale
        np.testing.assert_allclose(light.position, [-4 * math.sin(a), 4 * math.cos(a), 0], atol=1e-9)


def test_an_animated_zero_scale_node_keeps_its_rotation_for_its_light_and_camera(tmp_path):
    """The loader kept a zero-scale node's rotation, but each animated frame re-posed its light
    and camera with rigid() of the emptied world matrix: the spot turned to the parent's −Z at
    the first evaluate() and the camera looked elsewhere."""
    from wgpu_il.scenes.animation import evaluate

    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh()})
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "spot"}]}}
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}})
    turn = [0, 0, math.sin(math.radians(30)), math.cos(math.radians(30))]  # 60° about +Z
    child = b.add("nodes", {"rotation": [-math.sqrt(0.5), 0, 0, math.sqrt(0.5)],  # −Z → −Y
                            "scale": [0, 0, 0], "translation": [0, 2, 0], "camera": 0,
                            "extensions": {"KHR_lights_punctual": {"light": 0}}})
    b.add("nodes", {"rotation": turn, "scale": [2, 2, 2], "children": [child]})
    b.add("scenes", {"nodes": [0, 2]})
    times = b.accessor([0.0, 1.0], min=[0.0], max=[1.0])
    moves = b.accessor([[0, 2, 0], [0, 4, 0]])
    b.add("animations", {"samplers": [{"input": times, "output": moves}],
                         "channels": [{"sampler": 0, "target": {"node": child,
                                                                "path": "translation"}}]})
    scene = load_scene(b.write(tmp_path, "za"))
    a = math.radians(60)
    down = [math.sin(a), -math.cos(a), 0]  # the child's −Y turned 60° about +Z
    for t in (None, 0.5, 1.0):
        if t is not None:
            evaluate(scene, t)
        light, = scene.lights
        np.testing.assert_allclose(light.direction, down, atol=1e-9)
        look = -scene.camera.world_from_camera[:3, 2]  # a camera looks down its −Z
        np.testing.assert_allclose(look, down, atol=1e-9)
    # at t = 1 the child sits at (0, 4, 0) in its parent, which scales by 2 and turns 60°
    np.testing.assert_allclose(light.position, [-8 * math.sin(a), 8 * math.cos(a), 0], atol=1e-9)


@pytest.mark.parametrize("value", ["false", 0, 1, None, []])
def test_a_double_sided_that_is_no_boolean_is_refused(tmp_path, value):
    """`"doubleSided": "false"` was read as bool("false"): the material drawn two-sided."""
    b = GltfBuilder()
    _triangles(b, [{"doubleSided": value}])
    with pytest.raises(SceneError, match=r"materials\[0\]\.doubleSided must be true or false"):
        load_scene(b.write(tmp_path), light=LIGHT)


@pytest.mark.parametrize("mode, said", [("WEIRD", '"WEIRD", not a glTF alphaMode'),
                                        ([], "[], not a glTF alphaMode"),
                                        ("BLEND", "BLEND")])
def test_an_alpha_mode_glTF_does_not_define_is_said_drawn_opaque(tmp_path, mode, said):
    """An alphaMode other than OPAQUE, MASK or BLEND was drawn opaque without a word."""
    b = GltfBuilder()
    _triangles(b, [{"alphaMode": mode}])
    texts = _warnings(b.write(tmp_path))
    line, = [t for t in texts if "alphaMode" in t]
    assert "rendered opaque" in line and said in line, line
