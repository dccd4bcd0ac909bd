"""Emissive surfaces (issue 15): glTF emissiveFactor × emissiveTexture × emissiveStrength is the
radiance L_e the camera sees, added to the frame in W/(sr·m²) (numpy expectations), it changes
nothing else, the loader and export-scene read and write it, and Mitsuba's `area` emitter of
the same radiance agrees."""

import json
import math
import warnings

import numpy as np
import pytest

QUAD_HALF = 1.0  # the emissive quad spans x ∈ [−1, 1], y ∈ [0.5, 1.5] at z = 0, facing +Z


def emissive_quad_scene(emissive=(0.5, 2.0, 7.0), strength=3.0, texture=None, uvs=None,
                        base_texture=None):
    """A grey floor lit by a spot, and an emissive quad facing the camera (uv origin top-left)."""
    from wgpu_il import Camera, Material, Mesh, Scene, SpotLight

    from conftest import plane_mesh

    quad = Mesh("emitter", positions=[[-1, 1.5, 0], [1, 1.5, 0], [1, 0.5, 0], [-1, 0.5, 0]],
                indices=[[0, 3, 2], [0, 2, 1]], material=1,
                normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
                uvs=uvs if uvs is not None else [[0, 0], [1, 0], [1, 1], [0, 1]])
    materials = [Material("grey", [0.5, 0.5, 0.5, 1]),
                 Material("lamp", [0.3, 0.3, 0.3, 1] if base_texture is None else [1, 1, 1, 1],
                          texture=base_texture, emissive=emissive, emissive_strength=strength,
                          emissive_texture=texture)]
    light = SpotLight(position=[0, 3, 1], direction=[0, -1, 0], intensity=8.0,
                      outer_cone_angle=math.radians(50), inner_cone_angle=math.radians(30))
    camera = Camera.look_at((0, 1, 3), (0, 1, 0), yfov_degrees=50)
    return Scene([plane_mesh(5.0), quad], materials, [camera], [light], name="emissive quad")


def quad_pixels(position, margin=0.03):
    """Pixels that see the quad's interior (away from its edges), and their uv."""
    x, y, z, w = (position[..., k] for k in range(4))
    inside = ((w > 0) & (np.abs(z) < 1e-4) & (np.abs(x) < QUAD_HALF - margin)
              & (y > 0.5 + margin) & (y < 1.5 - margin))
    return inside, np.stack([(x + 1) / 2, 1.5 - y], -1)


def srgb_to_linear(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def bilinear_repeat(texture_linear, uv):
    """Bilinear sampling with repeat wrapping, texel centres at (i + ½)/size (WebGPU)."""
    h, w = texture_linear.shape[:2]
    x, y = uv[..., 0] * w - 0.5, uv[..., 1] * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]

    def texel(i, j):
        return texture_linear[j % h, i % w]

    return ((1 - fx) * (1 - fy) * texel(x0, y0) + fx * (1 - fy) * texel(x0 + 1, y0)
            + (1 - fx) * fy * texel(x0, y0 + 1) + fx * fy * texel(x0 + 1, y0 + 1))


def render(scene, width=64, height=48, buffers=("direct", "indirect", "gbuffer.position"),
           **settings):
    from wgpu_il import Renderer

    settings.setdefault("il", "off")
    return Renderer(width, height, **settings).render(scene, buffers=list(buffers))


def test_emissive_quad_is_exactly_its_radiance():
    """L_e = emissiveFactor × strength, to float32 rounding, where the quad is seen; elsewhere
    the frame is direct light only (IL off)."""
    scene = emissive_quad_scene()
    frame = render(scene)
    inside, _ = quad_pixels(frame.buffers["gbuffer.position"])
    assert inside.sum() > 400
    emitted = frame.color - frame.buffers["direct"][..., :3]
    expected = np.float32([0.5, 2.0, 7.0]) * np.float32(3.0)
    np.testing.assert_allclose(emitted[inside], np.broadcast_to(expected, emitted[inside].shape),
                               rtol=1e-6)
    # the floor, and the sky, emit nothing
    seen = frame.buffers["gbuffer.position"][..., 3] > 0
    quad_any = seen & (np.abs(frame.buffers["gbuffer.position"][..., 2]) < 1e-4)
    assert np.all(emitted[~quad_any] == 0)


def srgb_rounding_bound(linear):
    """Half a 10-bit step of the sRGB curve (common/emissive_texel.wgsl), relative to `linear`:
    the largest |L(s ± ½ step) / L(s) − 1| of the exact piecewise curve. The derivative of the
    power segment alone, 2.4·h/(s + 0.055), is under it in the linear segment (s ≤ 0.04045,
    L ≤ 0.0031: there it is h/s), where a dark texel failed this test 1 run in ~10 (2.4 % against
    1.9 %, on one random texture in 400)."""
    linear = np.asarray(linear, np.float64)
    srgb = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    half_step = 0.5 / 1023
    up = srgb_to_linear(srgb + half_step) / linear - 1
    down = 1 - srgb_to_linear(np.maximum(srgb - half_step, 0)) / linear
    return np.maximum(up, down)


def test_emissive_texture_times_factor_times_strength():
    """The emissive texture is sRGB-decoded, sampled bilinearly with repeat at the quad's uvs
    (glTF origin top-left) and multiplied by factor and strength.

    Against the GPU's own sample of the texture (the same texture as the base colour, read
    from the 16-bit G-buffer albedo): within the emissive texel's 10-bit sRGB rounding. Against
    numpy's exact decode and bilinear sample: within lavapipe's approximate sRGB decode of
    sampled textures (1.8 % on an sRGB 30/255 texel, measured here: the base colour texture
    shares it) and its 8-bit sub-texel weights. Three textures: flat, random, and random dark
    (the sRGB curve's linear segment, where the 10-bit rounding is coarsest)."""
    factor, strength = np.float32([0.8, 1.0, 0.5]), 4.0
    flat = np.full((3, 5, 4), [200, 90, 30, 255], np.uint8)
    seed = np.random.SeedSequence().entropy
    print(f"random texture seed {seed}")  # to replay a failure
    rng = np.random.default_rng(seed)
    varied = rng.integers(0, 256, (4, 6, 4), dtype=np.uint8)
    # and dark texels every run: the sRGB curve's linear segment (≤ 10/255) rounds coarsest
    dark = rng.integers(0, 11, (4, 6, 4), dtype=np.uint8)
    varied[..., 3] = dark[..., 3] = 255
    tiled = np.array([[0, 0], [2, 0], [2, 1.5], [0, 1.5]])
    for texture, uvs in ((flat, None), (varied, tiled), (dark, tiled)):
        scene = emissive_quad_scene(factor, strength, texture, uvs, base_texture=texture)
        frame = render(scene, 96, 72, buffers=["direct", "gbuffer.position", "gbuffer.albedo"])
        inside, uv = quad_pixels(frame.buffers["gbuffer.position"])
        emitted = (frame.color - frame.buffers["direct"][..., :3])[inside]
        gpu_texel = frame.buffers["gbuffer.albedo"][..., :3][inside].astype(np.float64)
        expected = gpu_texel * factor * strength
        # a texel the 16-bit albedo rounds to 0 is under half a 10-bit step too: it emits 0
        black = gpu_texel == 0
        assert np.all(emitted[black] == 0)
        relative = np.abs(emitted[~black] / expected[~black] - 1)
        # + the G-buffer albedo's 16-bit rounding (half a step), relative, and float32 pow
        texel = gpu_texel[~black]
        bound = srgb_rounding_bound(texel) + (0.5 / 65535) / texel + 1e-5
        print(f"emissive texel vs the GPU's sample: max {relative.max():.2e} relative, "
              f"{relative.max() / bound[relative.argmax()]:.2f} of its bound")
        assert np.all(relative <= bound)

        exact = bilinear_repeat(srgb_to_linear(texture[..., :3] / 255.0),
                                uv[inside] * ([2.0, 1.5] if uvs is not None else 1.0))
        exact = exact * factor * strength
        rel_rmse = np.sqrt(np.mean((emitted - exact) ** 2) / np.mean(exact ** 2))
        print(f"emissive texture vs numpy's decode and bilinear sample: rel. RMSE {rel_rmse:.2e}")
        # lavapipe samples dark sRGB texels coarsest: the base colour of the same texture is
        # 2.6 % rel. RMSE from numpy on the dark one (0.13-0.23 % on the others), measured here
        rmse_bound, max_bound = (0.05, 0.06) if texture is dark else (6e-3, 0.02)
        assert rel_rmse < rmse_bound and np.abs(emitted - exact).max() < max_bound * exact.max()
        if texture is not flat:
            assert emitted.std() > 0.2 * emitted.mean()  # the texture shows
            # the wrong decode (sRGB values read as linear) would be far off
            wrong = bilinear_repeat(texture[..., :3] / 255.0, uv[inside] * [2.0, 1.5]) * factor * strength
            assert np.sqrt(np.mean((emitted - wrong) ** 2) / np.mean(exact ** 2)) > 0.1


@pytest.mark.parametrize("il", ["off", "hybrid"])
def test_zero_emission_changes_nothing(il):
    """Emission seen by the camera only adds to the pixels that see the emitter (with
    emissive_vpls = 0 it lights nothing: tests/test_emissive_vpls.py has the lighting): every
    other pixel is bit-identical to the scene without it, and a material with an emissive
    texture but a zero factor renders bit-identically to one without either."""
    lit = emissive_quad_scene()
    dark = emissive_quad_scene(emissive=(0, 0, 0))
    settings = {"il": il, "emissive_vpls": 0}
    a, b = render(lit, **settings), render(dark, **settings)
    position = a.buffers["gbuffer.position"]
    on_quad = (position[..., 3] > 0) & (np.abs(position[..., 2]) < 1e-4)
    assert on_quad.sum() > 400
    np.testing.assert_array_equal(a.color[~on_quad], b.color[~on_quad])
    np.testing.assert_array_equal(a.buffers["indirect"], b.buffers["indirect"])
    texture = np.full((2, 2, 4), 255, np.uint8)
    c = render(emissive_quad_scene(emissive=(0, 0, 0), texture=texture), **settings)
    np.testing.assert_array_equal(c.color, b.color)


def test_emission_is_added_once_with_several_lights():
    """The composite runs once after the light loop: two lights add their direct light, the
    emission is counted once."""
    from wgpu_il import DirectionalLight

    scene = emissive_quad_scene()
    scene.lights.append(DirectionalLight([0.2, -1, -0.3], intensity=0.5))
    frame = render(scene)
    inside, _ = quad_pixels(frame.buffers["gbuffer.position"])
    emitted = (frame.color - frame.buffers["direct"][..., :3])[inside]
    np.testing.assert_allclose(emitted, np.broadcast_to(np.float32([1.5, 6.0, 21.0]), emitted.shape),
                               rtol=1e-6)


# ----------------------------------------------------------------------------- glTF in and out


def test_gltf_emissive_factor_texture_strength_are_read(tmp_path):
    """emissiveFactor, emissiveTexture (its own texCoord when there is no base colour texture)
    and KHR_materials_emissive_strength; the extension is no longer warned as ignored."""
    from test_loader import GltfBuilder

    from wgpu_il.scenes.load import load_scene

    pixels = np.array([[[255, 0, 0, 255], [0, 255, 0, 255]], [[0, 0, 255, 255], [9, 99, 199, 255]]],
                      np.uint8)
    b = GltfBuilder()
    b.add("textures", {"source": b.png(pixels)})
    b.add("materials", {"name": "lamp", "emissiveFactor": [1.0, 0.5, 0.25],
                        "emissiveTexture": {"index": 0, "texCoord": 1},
                        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 40.0}}})
    b.add("materials", {"name": "glow", "emissiveFactor": [0.2, 0.3, 0.4]})
    b.add("materials", {"name": "plain"})
    uv0 = b.accessor([[0, 0], [0, 0], [0, 0]])
    uv1 = b.accessor([[0, 0], [1, 0], [0, 1]])
    mesh = b.mesh(b.primitive(material=0, TEXCOORD_0=uv0, TEXCOORD_1=uv1), b.primitive(material=1),
                  b.primitive(material=2))
    b.add("nodes", {"mesh": mesh})
    b.doc["extensionsUsed"] = ["KHR_materials_emissive_strength"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning at all
        scene = load_scene(b.write(tmp_path))
    lamp, glow, plain = scene.materials
    np.testing.assert_array_equal(lamp.emissive, np.float32([1.0, 0.5, 0.25]))
    assert lamp.emissive_strength == 40.0 and lamp.emits
    np.testing.assert_array_equal(lamp.emissive_radiance, np.float32([40, 20, 10]))
    np.testing.assert_array_equal(lamp.emissive_texture, pixels)
    np.testing.assert_array_equal(scene.meshes[0].uvs, [[0, 0], [1, 0], [0, 1]])  # TEXCOORD_1
    np.testing.assert_array_equal(glow.emissive_radiance, np.float32([0.2, 0.3, 0.4]))
    assert glow.emissive_texture is None and not plain.emits


def test_gltf_emissive_texture_on_other_uvs_than_the_base_colour_is_warned(tmp_path):
    from test_loader import GltfBuilder

    from wgpu_il.scenes.load import load_scene

    b = GltfBuilder()
    b.add("textures", {"source": b.png(np.full((2, 2, 4), 200, np.uint8))})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
                        "emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": 0, "texCoord": 1}})
    uv0, uv1 = b.accessor([[0, 0], [1, 0], [0, 1]]), b.accessor([[0, 0], [0, 0], [0, 0]])
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0, TEXCOORD_0=uv0, TEXCOORD_1=uv1))})
    with pytest.warns(UserWarning, match=r"materials\[0\]\.emissiveTexture reads other UVs"):
        scene = load_scene(b.write(tmp_path))
    np.testing.assert_array_equal(scene.meshes[0].uvs, [[0, 0], [1, 0], [0, 1]])


@pytest.mark.parametrize("bad, message", [
    ({"emissiveFactor": [1, 2]}, r"emissiveFactor must be 3 numbers"),
    ({"emissiveFactor": [1, -1, 0]}, r"emissive must be 3 non-negative"),
    ({"extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": "x"}}},
     r"emissiveStrength must be a number"),
    ({"emissiveFactor": [1, 1, 1],
      "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": -2}}},
     r"emissive strength must be a non-negative"),
])
def test_gltf_bad_emission_is_one_line(tmp_path, bad, message):
    from test_loader import GltfBuilder

    from wgpu_il.errors import SceneError
    from wgpu_il.scenes.load import load_scene

    b = GltfBuilder()
    b.add("materials", bad)
    b.add("nodes", {"mesh": b.mesh(b.primitive(material=0))})
    with pytest.raises(SceneError, match=message):
        load_scene(b.write(tmp_path))


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_export_scene_writes_emission_back(tmp_path, suffix):
    """export-scene writes emissiveFactor in [0, 1] (the spec's range), the strength above 1 in
    KHR_materials_emissive_strength, the emissive texture and the UVs it needs; reading the
    file back gives the same L_e and the same image."""
    from test_loader import assert_same_scene

    from wgpu_il import Material
    from wgpu_il.scenes.export import export_gltf
    from wgpu_il.scenes.load import load_scene

    texture = np.random.default_rng(5).integers(0, 256, (3, 4, 4), dtype=np.uint8)
    scene = emissive_quad_scene(texture=texture)
    scene.materials.append(Material("dim", emissive=[0.1, 0.2, 0.3]))
    scene.meshes[0].material = 2
    path = export_gltf(scene, tmp_path / f"lamp{suffix}")
    back = load_scene(path)
    assert_same_scene(scene, back)
    if suffix == ".gltf":
        doc = json.loads(path.read_text())
        lamp, dim = doc["materials"][1], doc["materials"][2]
        assert max(lamp["emissiveFactor"]) == 1.0
        assert lamp["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] == 21.0
        assert "emissiveTexture" in lamp and "extensions" not in dim
        np.testing.assert_allclose(dim["emissiveFactor"], [0.1, 0.2, 0.3], rtol=1e-6)
        assert "KHR_materials_emissive_strength" in doc["extensionsUsed"]
        assert "emissiveFactor" not in doc["materials"][0]
    a, b = render(scene), render(back)
    np.testing.assert_allclose(b.color, a.color, rtol=1e-5, atol=1e-6)


# ----------------------------------------------------------------------------- Mitsuba


def test_emission_matches_mitsuba_area_emitter():
    """glTF emission mapped to Mitsuba's `area` emitter with `radiance` = factor × strength ×
    texture (linear bitmap, bilinear, repeat): the camera's direct view of the emissive quad
    agrees with ours (pixels away from the quad's edges), and a constant factor exactly."""
    from test_fidelity import _mitsuba

    from wgpu_il.fidelity.reference import render_emission

    _mitsuba()
    rng = np.random.default_rng(11)
    texture = rng.integers(0, 256, (4, 6, 4), dtype=np.uint8)
    texture[..., 3] = 255
    uvs = np.array([[0, 0], [2, 0], [2, 1.5], [0, 1.5]], np.float32)
    for scene in (emissive_quad_scene(), emissive_quad_scene((0.8, 1.0, 0.5), 4.0, texture, uvs)):
        w, h = 80, 60
        reference, mesh = render_emission(scene, w, h)
        frame = render(scene, w, h)
        inside, _ = quad_pixels(frame.buffers["gbuffer.position"])
        inside &= mesh == 1
        assert inside.sum() > 800
        ours = (frame.color - frame.buffers["direct"][..., :3])[inside]
        theirs = reference[inside]
        rel_rmse = np.sqrt(np.mean((ours - theirs) ** 2) / np.mean(theirs ** 2))
        print(f"emission vs Mitsuba ({'textured' if scene.materials[1].emissive_texture is not None else 'factor'}):"
              f" rel. RMSE {rel_rmse:.2e}")
        # textured: lavapipe's approximate sRGB decode and 8-bit sub-texel weights (as the base
        # colour texture's comparison in test_fidelity.py)
        assert rel_rmse < (1e-6 if scene.materials[1].emissive_texture is None else 6e-3)
        # Mitsuba sees no emission anywhere else (the floor is not an emitter)
        assert np.all(reference[mesh == 0] == 0)


def test_double_sided_emission_matches_mitsuba_from_behind():
    """A double-sided emissive quad seen from behind: we show its emission (either face of a
    double-sided material emits), and so does the Mitsuba reference, whose `area` emitter is
    one-sided, through the back copy mitsuba_scene gives such a mesh (without it the reference
    saw 0 there). A single-sided one stays dark from behind in both."""
    from test_fidelity import _mitsuba

    from wgpu_il import Camera
    from wgpu_il.fidelity.reference import render_emission

    _mitsuba()
    for double_sided in (True, False):
        scene = emissive_quad_scene((0.8, 1.0, 0.5), 4.0)
        scene.materials[1].double_sided = double_sided
        scene.cameras = [Camera.look_at((0, 1, -3), (0, 1, 0), yfov_degrees=50)]
        w, h = 80, 60
        reference, mesh = render_emission(scene, w, h)
        frame = render(scene, w, h)
        inside, _ = quad_pixels(frame.buffers["gbuffer.position"])
        ours = (frame.color - frame.buffers["direct"][..., :3])
        if double_sided:
            inside &= mesh == 1  # the back copy's hits count as the quad's
            assert inside.sum() > 800
            expected = 4.0 * np.array([0.8, 1.0, 0.5])
            np.testing.assert_allclose(reference[inside], np.broadcast_to(expected, (inside.sum(), 3)),
                                       rtol=1e-5)
            np.testing.assert_allclose(ours[inside], reference[inside], rtol=1e-5, atol=1e-6)
        else:
            behind = mesh == 1
            assert behind.sum() > 800  # Mitsuba hits the quad, but it sends nothing backwards
            assert np.all(reference[behind] == 0)
            assert np.all(np.abs(ours[behind]) < 1e-6)


def test_path_traced_reference_refuses_emissive_scenes_in_one_line():
    """render_reference traces delta lights only: an emitting scene is refused, not compared
    wrongly (its emission is checked through render_emission instead)."""
    from test_fidelity import _mitsuba

    from wgpu_il.errors import WgpuIlError
    from wgpu_il.fidelity.reference import render_reference

    _mitsuba()
    with pytest.raises(WgpuIlError, match=r"has emissive materials and punctual lights, which the path-"):
        render_reference(emissive_quad_scene(), 8, 8, 2)
