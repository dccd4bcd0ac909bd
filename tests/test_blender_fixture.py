"""A real Blender-exported multi-light glTF file (issue 15's loader target, issue 17's "files
written by other exporters"): tests/fixtures/blender/multilight.glb, made by Blender 5.0.1's own
glTF exporter from make_multilight.py beside it (two spots, a point light and a sun).

- the loader yields the four lights of the right kinds, colours, intensities, places and
  directions: the Blender values of make_multilight.py through the exporter's documented
  conversion (W/(4π)·683 cd, W/m²·683 lx, Z-up → Y-up, spot_size/2 and spot_blend → cones),
  and warns about nothing;
- our direct light of the file, every light together and each light alone, against the
  committed Mitsuba reference (multilight.npz/.json, traced by `wgpu-il reference`), relative
  RMSE ≤ 0.05;
- the reference tooling's point light and range cutoff against their closed forms, and a
  two-light reference's per-light images against one-light references."""

import ast
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.scene import DirectionalLight, PointLight, SpotLight

FIXTURE = Path(__file__).parent / "fixtures" / "blender"
GLB = FIXTURE / "multilight.glb"
#: the exporter's "Standard" lighting mode: lm per W (io_scene_gltf2 PBR_WATTS_TO_LUMENS)
LUMENS_PER_WATT = 683.0
#: the issue's target, direct light against the path-traced reference
TARGET_REL_RMSE = 0.05


def _script_constants() -> dict:
    """LIGHTS, SUN_DIRECTION and EDGE_SPOTS of make_multilight.py, read without importing it
    (it needs bpy)."""
    tree = ast.parse((FIXTURE / "make_multilight.py").read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            name = getattr(node.targets[0], "id", None)
            if name in ("LIGHTS", "SUN_DIRECTION", "EDGE_SPOTS"):
                out[name] = ast.literal_eval(node.value)
    return out


def _y_up(v) -> np.ndarray:
    """Blender's Z-up (x, y, z) as glTF's Y-up (x, z, −y), the exporter's export_yup."""
    x, y, z = v
    return np.array([x, z, -y], np.float64)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def _load(path=GLB):
    from wgpu_il.scenes.load import load_scene

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(str(path))
    return scene, [str(w.message) for w in caught]


def test_loader_yields_every_blender_light_as_exported():
    constants = _script_constants()
    scene, caught = _load()
    assert caught == []  # nothing in Blender's output is unread or refused
    kinds = {"SPOT": SpotLight, "POINT": PointLight, "SUN": DirectionalLight}
    assert [light.name for light in scene.lights] == list(constants["LIGHTS"])
    for light, (name, spec) in zip(scene.lights, constants["LIGHTS"].items()):
        kind, location, target, energy, colour, size_deg, blend = spec
        assert type(light) is kinds[kind], name
        np.testing.assert_allclose(light.color, colour, rtol=1e-6, err_msg=name)
        if kind == "SUN":  # W/m² → lux
            assert light.intensity == pytest.approx(energy * LUMENS_PER_WATT, rel=1e-9)
            np.testing.assert_allclose(light.direction, _unit(_y_up(constants["SUN_DIRECTION"])),
                                       atol=1e-6)
            continue
        # W of an omnidirectional emitter → candela (spots too: Blender's spot is a masked point)
        assert light.intensity == pytest.approx(energy / (4 * math.pi) * LUMENS_PER_WATT, rel=1e-9)
        np.testing.assert_allclose(light.position, _y_up(location), atol=1e-6, err_msg=name)
        assert light.range is None  # no custom distance in Blender
        if kind == "SPOT":
            aim = _unit(_y_up(target) - _y_up(location))
            np.testing.assert_allclose(light.direction, aim, atol=1e-6, err_msg=name)
            outer = math.radians(size_deg) / 2
            assert light.outer_cone_angle == pytest.approx(outer, abs=1e-7)
            assert light.inner_cone_angle == pytest.approx(outer * (1 - blend), abs=1e-7)
    assert len(scene.cameras) == 1 and scene.camera.yfov == pytest.approx(math.radians(55), abs=1e-6)
    assert scene.materials[0].texture is not None  # the floor's packed checker image
    assert GLB.stat().st_size < 200_000


def test_render_cli_renders_every_light_without_warnings(tmp_path, capsys):
    from wgpu_il.cli import main

    out = tmp_path / "ml.png"
    code = main(["render", str(GLB), "--lights", "all", "-o", str(out), "--width", "64",
                 "--height", "48", "--il", "off", "--exposure", "-9"])
    _, err = capsys.readouterr()
    assert code == 0 and out.is_file()
    assert "warning" not in err.lower()


def test_blender_edge_spots_load_hard_edge_and_narrowed_half_sphere():
    """Blender's Spot Blend 0 (inner = outer) and Spot Size 180° (outer = π/2 rounded up in
    float32), both of which the loader once refused with the whole file: the hard edge is
    kept as it is, the half sphere narrowed to the widest cone one shadow map captures, and
    only that is warned."""
    from wgpu_il.scene import MAX_SPOT_OUTER_DEGREES

    edge = _script_constants()["EDGE_SPOTS"]
    scene, caught = _load(FIXTURE / "edge_spots.glb")
    hard, wide = scene.lights
    assert (hard.name, wide.name) == tuple(edge)
    assert hard.inner_cone_angle == hard.outer_cone_angle == pytest.approx(math.radians(20), abs=1e-7)
    widest = math.radians(MAX_SPOT_OUTER_DEGREES)
    assert wide.outer_cone_angle == widest
    assert wide.inner_cone_angle == pytest.approx(math.radians(90) * (1 - 0.3), abs=1e-6)
    assert len(caught) == 1 and "'HalfSphere'" in caught[0] and "clamped to 85°" in caught[0]
    # π/2 in float32 is glTF's 90° limit, not "90°, beyond glTF's 90°"
    assert "beyond glTF" not in caught[0], caught[0]
    for light, (location, energy, _, _) in zip(scene.lights, edge.values()):
        np.testing.assert_allclose(light.direction, [0, -1, 0], atol=1e-6)  # Blender's −Z
        np.testing.assert_allclose(light.position, _y_up(location), atol=1e-6)
        assert light.intensity == pytest.approx(energy / (4 * math.pi) * LUMENS_PER_WATT)


def test_blender_hard_edge_spot_direct_light_is_the_gltf_falloff():
    """The hard-edged spot's direct light on the plane: ρ/π·I·f(α)·cosθ/r² with the glTF
    falloff's scale 1/max(1e-3, cos inner − cos outer), inside the cone to 1 %, zero outside."""
    from wgpu_il import Renderer
    from wgpu_il.frame.view_uniforms import CameraAspectWarning

    scene, _ = _load(FIXTURE / "edge_spots.glb")
    hard = scene.lights[0]
    # the file's camera is 16:9; the check is per pixel, so the square image only has to say so
    with pytest.warns(CameraAspectWarning, match=r"a 171×96 image frames it as the camera does"):
        frame = Renderer(96, 96, il="off", poison=True).render(scene, lights=[hard])
    direct = frame.buffers["direct"][..., :3]
    assert not np.isnan(direct).any()
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    v = hard.position - x
    r2 = np.sum(v * v, -1)
    to_light = v / np.sqrt(r2)[..., None]
    cos_alpha = np.sum(-to_light * hard.direction, -1)
    co = math.cos(hard.outer_cone_angle)
    f = np.clip((cos_alpha - co) * 1e3, 0, 1) ** 2  # the scale's floor: cos inner = cos outer
    expected = 0.5 / math.pi * hard.radiant_color * (f * to_light[..., 1] / r2)[..., None]
    inside = cos_alpha > co + 2e-3  # past the 1e-3-wide ramp
    outside = cos_alpha < co - 1e-4
    assert inside.sum() > 300 and outside.sum() > 300
    np.testing.assert_allclose(direct[inside], expected[inside], rtol=0.01)
    assert np.all(direct[outside] == 0)


@pytest.fixture(scope="module")
def blender_fidelity():
    """compare_lights of the file against its committed reference at default settings
    (IL off: the direct light does not depend on it), and the same with only the first three
    lights: what the test would see if the loader dropped the sun."""
    from wgpu_il.fidelity.compare import compare_lights, relative_rmse, render_buffers
    from wgpu_il.fidelity.reference import load_reference
    from wgpu_il.renderer import Renderer

    scene, _ = _load()
    ref = load_reference(FIXTURE / "multilight.npz")
    renderer = Renderer(*ref.size, il="off")
    result = compare_lights(scene, ref, renderer)
    dropped = scene.copy()
    del dropped.lights[3:]
    direct, _, _ = render_buffers(dropped, ref, renderer)
    result["sun_dropped_rel_rmse"] = relative_rmse(direct, ref.direct, ref.valid)
    return result, ref


def test_blender_direct_light_matches_the_path_traced_reference(blender_fidelity):
    result, ref = blender_fidelity
    per_light = {each["name"]: round(each["direct_rel_rmse"], 4) for each in result["per_light"]}
    print(f"direct rel. RMSE all {result['direct_rel_rmse']:.4f}, per light {per_light}, "
          f"without the sun {result['sun_dropped_rel_rmse']:.4f}")
    assert len(result["per_light"]) == 4
    assert result["direct_rel_rmse"] <= TARGET_REL_RMSE
    for each in result["per_light"]:
        assert each["direct_rel_rmse"] <= TARGET_REL_RMSE, each
    # the measure would see a missing light: without the sun the image is far off
    assert result["sun_dropped_rel_rmse"] > 4 * TARGET_REL_RMSE
    # the per-light images add up to the whole (float16 storage: ~1e-3)
    total = ref.per_light_direct.sum(axis=0)
    assert np.abs(total - ref.direct).max() <= 2e-3 * ref.direct.max()


# ----------------------------------------------------------------------------- reference tooling


def _mitsuba():
    from wgpu_il.fidelity.mitsuba_scene import ReferenceUnavailable, import_mitsuba

    try:
        return import_mitsuba()
    except ReferenceUnavailable as e:
        pytest.skip(f"Mitsuba reference renderer unavailable ({e})")


def _plane_scene(lights):
    from wgpu_il import Camera, Material, Scene

    from conftest import plane_mesh

    camera = Camera.look_at((0, 4, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=60)
    return Scene([plane_mesh()], [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], lights,
                 name="plane")


@pytest.mark.parametrize("light_range", [None, 2.6], ids=["no-range", "range"])
def test_reference_point_light_over_plane_is_analytic(light_range):
    """L = ρ/π·I·cosθ/r²·window(r) at every pixel centre, window = clamp(1 − (r/range)⁴, 0, 1)²."""
    _mitsuba()
    from wgpu_il.fidelity.reference import NO_MESH, render_reference

    light = PointLight(position=[0.3, 1.5, -0.2], intensity=7.0, color=[1.0, 0.7, 0.4],
                       range=light_range)
    ref = render_reference(_plane_scene([light]), 40, 32, indirect=False)
    hit = ref.mesh != NO_MESH
    assert hit.mean() > 0.99
    x = ref.position.astype(np.float64)[hit]
    v = light.position - x
    r2 = np.sum(v * v, -1)
    cos_theta = v[:, 1] / np.sqrt(r2)
    window = 1.0 if light_range is None else np.clip(1 - (r2 / light_range**2) ** 2, 0, 1) ** 2
    expected = 0.5 / math.pi * light.radiant_color * (cos_theta / r2 * window)[:, None]
    np.testing.assert_allclose(ref.direct[hit], expected, rtol=2e-3, atol=2e-3 * expected.max())
    if light_range is not None:  # part of the plane lies beyond the range: black there
        assert np.any(r2 > light_range**2) and np.all(ref.direct[hit][r2 > light_range**2] == 0)


def test_two_light_reference_is_each_light_alone_summed(tmp_path):
    """A reference of a spot and a point light: its per-light images equal one-light
    references of each, `direct` is their sum, and the files keep them (save/load)."""
    _mitsuba()
    from wgpu_il.fidelity.reference import (
        ReferenceDataError,
        check_reference_matches,
        load_reference,
        render_reference,
        save_reference,
    )

    spot = SpotLight(position=[0, 2, 0], direction=[0, -1, 0], intensity=10.0,
                     color=[1.0, 0.8, 0.6], inner_cone_angle=math.radians(20),
                     outer_cone_angle=math.radians(40))
    point = PointLight(position=[1.0, 1.0, 0.5], intensity=3.0, color=[0.5, 0.7, 1.0], range=4.0)
    scene = _plane_scene([spot, point])
    both = render_reference(scene, 24, 20, indirect=False)
    assert both.direct_lights.shape == (2, 20, 24, 3)
    for light, image in zip(scene.lights, both.direct_lights):
        alone = render_reference(_plane_scene([light]), 24, 20, indirect=False)
        np.testing.assert_allclose(image, alone.direct, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(both.direct, both.direct_lights.sum(0), rtol=1e-6)
    assert both.info["lights"][1]["kind"] == "PointLight" and not both.has_indirect
    save_reference(both, tmp_path, "two")
    loaded = load_reference(tmp_path / "two.npz")
    check_reference_matches(loaded, scene)
    np.testing.assert_allclose(loaded.direct_lights, both.direct_lights, rtol=2e-3, atol=1e-6)
    # the fingerprint covers every light: moving the second one makes the reference stale
    moved = _plane_scene([spot, PointLight(position=[1.0, 1.2, 0.5], intensity=3.0,
                                           color=[0.5, 0.7, 1.0], range=4.0)])
    with pytest.raises(ReferenceDataError):
        check_reference_matches(loaded, moved)


def test_blender_indirect_light_with_grid_shadows_against_the_reference():
    """The four lights' one-bounce indirect light (default IL, grid indirect shadows) against
    the reference's (noise 0.0165): measured 0.054 rel. RMSE and 97.4 % of the energy; held to
    0.08 and 90–105 %, so that one light's IL left out (measured with max_il_lights=3: 0.249
    and 75.4 %) or IL without indirect shadows (the default shadows="off": 0.127, 110.1 %)
    fails."""
    from wgpu_il.fidelity.compare import compare
    from wgpu_il.fidelity.reference import load_reference

    scene, _ = _load()
    ref = load_reference(FIXTURE / "multilight.npz")
    assert ref.has_indirect and ref.info["indirect_noise_rel_rmse"] < 0.02
    result = compare(scene, ref, shadows="grid")
    print(f"indirect rel. RMSE {result['indirect_rel_rmse']:.4f}, "
          f"share {result['indirect_share']['whole']:.3f}")
    assert result["indirect_rel_rmse"] <= 0.08
    assert 0.90 <= result["indirect_share"]["whole"] <= 1.05
