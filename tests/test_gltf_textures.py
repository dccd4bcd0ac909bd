"""Texture images as a scene file stores them (no GPU): every PNG pixel format decodes to the
8-bit RGBA texel a viewer shows. Reference: the 8-bit image the test encodes, exactly."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from PIL import Image
from test_loader import GltfBuilder

from wgpu_il.scenes.load import load_scene

GREY = np.array([[0, 17, 128, 255], [200, 3, 90, 254]], np.uint8)


def textured_triangle(b: GltfBuilder, image: int):
    b.add("textures", {"source": image})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    uv = b.accessor([[0, 0], [1, 0], [0, 1]])
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0, TEXCOORD_0=uv))})


def test_a_16_bit_grey_png_decodes_to_its_8_bit_values(tmp_path):
    """PIL opens a 16-bit greyscale PNG as mode I;16, and convert("RGBA") clips it at 255 of
    65535: every texel above 0.4 % grey came out white."""
    b = GltfBuilder()
    wide = GREY.astype(np.uint16) * 257  # the 8-bit values, exactly, in 16 bits
    path = tmp_path / "grey16.png"
    Image.fromarray(wide).save(path)
    assert Image.open(path).mode.startswith("I;16")
    b.add("images", {"uri": "grey16.png"})
    textured_triangle(b, 0)
    texture = load_scene(b.write(tmp_path, mode="bin")).materials[0].texture
    for channel in range(3):
        np.testing.assert_array_equal(texture[..., channel], GREY)
    assert np.all(texture[..., 3] == 255)


def test_an_8_bit_grey_png_still_decodes(tmp_path):
    b = GltfBuilder()
    grey = b.png(GREY)
    textured_triangle(b, grey)
    texture = load_scene(b.write(tmp_path)).materials[0].texture
    np.testing.assert_array_equal(texture[..., 0], GREY)


def test_an_obj_map_kd_of_16_bit_grey_decodes_too(tmp_path):
    Image.fromarray(GREY.astype(np.uint16) * 257).save(tmp_path / "t.png")
    (tmp_path / "t.mtl").write_text("newmtl tex\nKd 1 1 1\nmap_Kd t.png\n")
    (tmp_path / "t.obj").write_text("mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\n"
                                    "vt 1 1\nusemtl tex\nf 1/1 2/2 3/3\n")
    texture = load_scene(tmp_path / "t.obj").materials[0].texture
    np.testing.assert_array_equal(texture[..., 1], GREY)


def load_warnings(path) -> list[str]:
    with pytest.warns(UserWarning) as caught:
        load_scene(path)
    messages = [str(w.message) for w in caught]
    assert all("\n" not in m for m in messages)
    return messages


def test_what_the_renderer_does_not_draw_is_said_in_one_line_each(tmp_path):
    """Vertex colours, alpha modes and non-REPEAT / NEAREST samplers change what a glTF viewer
    shows, and were dropped without a word: a vertex-coloured mesh rendered white, leaves cut
    out by alphaMode MASK rendered as opaque cards. One line each, naming where."""
    b = GltfBuilder()
    b.add("samplers", {"wrapS": 33071, "wrapT": 33648, "magFilter": 9728})
    b.add("samplers", {})  # the defaults (REPEAT, linear): nothing to say
    image = b.png(np.full((2, 2, 4), 200, np.uint8))
    b.add("textures", {"source": image, "sampler": 0})
    b.add("textures", {"source": image, "sampler": 1})
    b.add("materials", {"name": "leaf", "alphaMode": "MASK",
                        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    b.add("materials", {"name": "glass", "alphaMode": "BLEND",
                        "pbrMetallicRoughness": {"baseColorTexture": {"index": 1}}})
    b.add("materials", {"name": "opaque", "alphaMode": "OPAQUE"})
    uv = b.accessor([[0, 0], [1, 0], [0, 1]])
    colours = b.accessor(np.float32([[1, 0, 0], [0, 1, 0], [0, 0, 1]]))
    mesh = b.mesh(b.primitive(material=0, TEXCOORD_0=uv, COLOR_0=colours),
                  b.primitive(material=1, TEXCOORD_0=uv), b.primitive(material=2))
    b.add("nodes", {"mesh": mesh})
    messages = load_warnings(b.write(tmp_path))
    assert len(messages) == 3, messages
    colour, alpha, sampler = sorted(messages, key=lambda m: ("COLOR_0" not in m, "alpha" not in m))
    assert "meshes[0].primitives[0]" in colour and "COLOR_0" in colour
    assert "'leaf'" in alpha and "'glass'" in alpha and "'opaque'" not in alpha
    assert "MASK" in alpha and "BLEND" in alpha and "opaque" in alpha
    assert "samplers[0]" in sampler and "samplers[1]" not in sampler
    assert "CLAMP_TO_EDGE" in sampler and "MIRRORED_REPEAT" in sampler and "NEAREST" in sampler


def test_the_vertex_colour_line_names_the_colour_sets_the_file_has(tmp_path):
    """A primitive with COLOR_1 and no COLOR_0 was warned as "vertex colours (COLOR_0) are not
    drawn": the line named a set the file does not have. Each primitive is named with its own."""
    b = GltfBuilder()
    colours = b.accessor(np.float32([[1, 0, 0], [0, 1, 0], [0, 0, 1]]))
    b.add("nodes", {"mesh": b.mesh(b.primitive(COLOR_1=colours),
                                   b.primitive(COLOR_0=colours, COLOR_1=colours))})
    messages = load_warnings(b.write(tmp_path))
    assert messages == ["scene.gltf: vertex colours are not drawn, only the material's base "
                        "colour: meshes[0].primitives[0] (COLOR_1), meshes[0].primitives[1] "
                        "(COLOR_0, COLOR_1)"], messages


def test_a_plain_file_has_nothing_to_say(tmp_path):
    b = GltfBuilder()
    b.add("samplers", {"wrapS": 10497, "magFilter": 9729, "minFilter": 9987})
    b.add("textures", {"source": b.png(np.full((2, 2, 4), 200, np.uint8)), "sampler": 0})
    b.add("materials", {"alphaMode": "OPAQUE",
                        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    textured_triangle_uv = b.accessor([[0, 0], [1, 0], [0, 1]])
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0, TEXCOORD_0=textured_triangle_uv))})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scene(b.write(tmp_path))


def test_an_emissive_texture_beyond_the_gpus_limit_is_one_line():
    """The GPU's texture limit was checked for base colour textures only: a wide emissive
    texture reached create_texture and ended in wgpu's validation error."""
    from wgpu_il.core.limits import check_scene_for_gpu
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.scene import Material, Mesh, Scene

    class SmallGpu:  # what check_scene_for_gpu reads of a gpu.device.Gpu
        name, limits = "a GPU of 4096² textures", {}

        def limit(self, name):
            return 4096

    wide = np.zeros((2, 4097, 4), np.uint8)
    glow = Material("glow", emissive=[1, 1, 1], emissive_texture=wide)
    scene = Scene([Mesh("tri", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])], [glow])
    with pytest.raises(DeviceLimitError, match=r"material 'glow': its emissive texture is 4097×2"):
        check_scene_for_gpu(scene, SmallGpu())
    glow.emissive = np.zeros(3, np.float32)  # not emitting: its texture is never uploaded
    check_scene_for_gpu(scene, SmallGpu())


def test_every_upload_checks_the_textures_against_the_gpu():
    """The check ran in `wgpu-il render` and `animate` only: Renderer.render (the Python API,
    the viewer, batch) ended in wgpu's GPUValidationError for a texture past the limit."""
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.gpu.device import get_gpu
    from wgpu_il.gpu.scene import GpuScene, material_layout
    from wgpu_il.scene import Material, Mesh, Scene

    gpu = get_gpu()
    wide = np.zeros((1, gpu.limit("max-texture-dimension-2d") + 1, 4), np.uint8)
    scene = Scene([Mesh("tri", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])],
                  [Material("wide", texture=wide)])
    with pytest.raises(DeviceLimitError, match="material 'wide': its texture is"):
        GpuScene(gpu, scene, material_layout(gpu.device))
