"""examples/add_light_kind.py: a light kind added outside the package (one module, one WGSL
file, one register_light_kind line), Mitsuba 3's linear `spot` emitter, renders on lavapipe as
its closed form says, alone, shadowed and together with a built-in spot; its view_power is the
integral of its falloff; unregistered, its light is a one-line SceneError again."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import box_mesh, spot_radiance

pytestmark = pytest.mark.gpu

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "add_light_kind.py"
UP = np.array([0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def example():
    from wgpu_il.gpu import layouts
    from wgpu_il.lights.kinds import LIGHT_KINDS, unregister_light_kind

    spec = importlib.util.spec_from_file_location("add_light_kind", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass resolves its annotations there
    try:
        spec.loader.exec_module(module)  # registers "linear-spot"
        assert LIGHT_KINDS[module.LinearSpotLight] is module.LINEAR_SPOT
        assert "struct LinearSpotLightUniforms" in layouts.wgsl_declarations()
        yield module
    finally:
        unregister_light_kind("linear-spot")
        sys.modules.pop(spec.name, None)
    assert all(k.name != "linear-spot" for k in LIGHT_KINDS.values())
    assert "LinearSpotLightUniforms" not in layouts.wgsl_declarations()


def _light(example, **kw):
    args = dict(position=[0, 2, 0], direction=[0, -1, 0], intensity=10.0, color=[1.0, 0.8, 0.6],
                cutoff_angle=math.radians(35), beam_width=math.radians(15))
    args.update(kw)
    return example.LinearSpotLight(**args)


def mitsuba_falloff(cos_alpha, beam, cutoff):
    """Mitsuba 3's SpotLight::falloff_curve (src/emitters/spot.cpp), written out again here:
    1 inside the beam, (cutoff − acos cos α)/(cutoff − beam) up to the cutoff, 0 beyond."""
    alpha = np.arccos(np.clip(cos_alpha, -1, 1))
    ramp = (cutoff - alpha) / max(cutoff - beam, 1e-30)
    return np.where(cos_alpha >= math.cos(beam), 1.0,
                    np.where(cos_alpha > math.cos(cutoff), ramp, 0.0))


def closed_form(light, albedo, x):
    """L = ρ/π·E, E = I·f(α)·cos θ/d² on the plane y = 0 (normal +y), unshadowed."""
    v = light.position - x
    d2 = np.sum(v * v, -1)
    to_light = v / np.sqrt(d2)[..., None]
    cos_alpha = np.sum(-to_light * light.direction / np.linalg.norm(light.direction), -1)
    f = mitsuba_falloff(cos_alpha, light.beam_width, light.cutoff_angle)
    cos_theta = np.maximum(to_light[..., 1], 0)
    return albedo / math.pi * light.radiant_color * (f * cos_theta / d2)[..., None], cos_alpha


@pytest.mark.parametrize("direct_shadows", ["map", "traced"])
def test_direct_light_is_mitsubas_spot(example, direct_shadows):
    """Per pixel within 1 % of ρ/π·I·f(α)·cos θ/d², with the shadow map and with traced
    shadows (every `<light>` pass compiles the example's WGSL); exactly 0 beyond the cutoff. The
    tolerance can fail: glTF's t² falloff (the built-in SpotLight's, inner = beam, outer =
    cutoff) and a ramp linear in cos α instead of α are both far outside it on the ramp."""
    from wgpu_il import Renderer

    light = _light(example)
    scene = example.plane_scene(light)
    r = Renderer(64, 64, il="off", direct_shadows=direct_shadows, shadows="bvh", poison=True)
    frame = r.render(scene, buffers=["direct", "gbuffer.position"])
    direct = frame.buffers["direct"][..., :3]
    assert not np.isnan(direct).any()
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    want, cos_alpha = closed_form(light, 0.5, x)
    lit = want[..., 0] > 0.02 * want[..., 0].max()
    assert lit.sum() > 1000
    rel = np.abs(direct - want)[lit] / want[lit]
    assert rel.max() < 0.01, rel.max()
    outside = cos_alpha < math.cos(light.cutoff_angle) - 1e-4
    assert outside.sum() > 100 and np.all(direct[outside] == 0)
    ci, co = math.cos(light.beam_width), math.cos(light.cutoff_angle)
    ramp = lit & (cos_alpha < ci - 0.01) & (cos_alpha > co + 0.01)
    assert ramp.sum() > 200
    f = mitsuba_falloff(cos_alpha, light.beam_width, light.cutoff_angle)[ramp]
    wrong = {"gltf t²": np.clip((cos_alpha[ramp] - co) / (ci - co), 0, 1) ** 2,
             "linear in cos": np.clip((cos_alpha[ramp] - co) / (ci - co), 0, 1)}
    for name, g in wrong.items():
        assert np.abs(g / f - 1).max() > 5 * 0.01, name  # this test would catch it


def _segment_hits_box(p0, p1, lo, hi):
    """Whether each segment p0 → p1 (…×3) passes through the box [lo, hi] (slab test)."""
    d = p1 - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - p0) / d, (hi - p0) / d
    near = np.nanmax(np.minimum(t0, t1), -1)
    far = np.nanmin(np.maximum(t0, t1), -1)
    return (near <= far) & (far > 0) & (near < 1)


def test_a_blocker_shadows_it(example):
    """A box between the light and the plane: traced direct shadows (exact) black out the
    pixels whose segment to the light passes through the box, and light the others as the
    closed form says (pixels next to the shadow's edge left out)."""
    from wgpu_il import Camera, Renderer

    light = _light(example)
    scene = example.plane_scene(light)
    scene.meshes.append(box_mesh([-0.2, 0.8, -0.2], [0.2, 1.0, 0.2], name="blocker"))
    # seen from the side: from above, the box would hide its own shadow
    scene.cameras[0] = Camera.look_at((2.2, 2.2, 0.4), (0, 0, 0), yfov_degrees=50)
    r = Renderer(64, 64, il="off", direct_shadows="traced", shadows="bvh", poison=True)
    frame = r.render(scene, buffers=["direct", "gbuffer.position"])
    direct = frame.buffers["direct"][..., :3]
    pos = frame.buffers["gbuffer.position"]
    on_plane = np.abs(pos[..., 1]) < 1e-4
    x = pos[..., :3].astype(np.float64)
    want, _ = closed_form(light, 0.5, x)
    hidden = _segment_hits_box(x, np.broadcast_to(light.position, x.shape),
                               np.array([-0.2, 0.8, -0.2]), np.array([0.2, 1.0, 0.2]))
    edge = np.zeros_like(hidden)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            edge |= np.roll(hidden, (dy, dx), (0, 1)) != hidden
    shadow = hidden & on_plane & ~edge
    lit = ~hidden & on_plane & ~edge & (want[..., 0] > 0.02 * want[..., 0].max())
    assert shadow.sum() > 50 and lit.sum() > 500
    assert np.all(direct[shadow] == 0)
    rel = np.abs(direct - want)[lit] / want[lit]
    assert rel.max() < 0.01, rel.max()


@pytest.mark.parametrize("beam,cutoff", [(15, 35), (0, 30), (40, 40), (5, 85)])
def test_view_power_is_the_integral_of_the_falloff(example, beam, cutoff):
    """view_power = luminance(I)·2π∫f(α) sin α dα: against a midpoint rule of 400,000 steps in
    α; on a 15°–35° ramp, 18 % above the glTF spot's power with inner = beam, outer = cutoff (another
    curve: the test can tell them apart)."""
    from wgpu_il.lights.kinds import SPOT, luminance
    from wgpu_il.scene import SpotLight

    light = _light(example, beam_width=math.radians(beam), cutoff_angle=math.radians(cutoff))
    c = light.cutoff_angle
    n = 400_000
    alpha = (np.arange(n) + 0.5) * (c / n)
    numeric = 2 * math.pi * np.sum(
        mitsuba_falloff(np.cos(alpha), light.beam_width, c) * np.sin(alpha)) * (c / n)
    power = example.LINEAR_SPOT.view_power(light, None)
    assert power == pytest.approx(luminance(light.radiant_color) * numeric, rel=1e-6)
    if (beam, cutoff) == (15, 35):
        gltf = SpotLight(light.position, light.direction, color=light.color,
                         intensity=light.intensity, inner_cone_angle=light.beam_width,
                         outer_cone_angle=c)
        assert abs(SPOT.view_power(gltf, None) / power - 1) > 0.05


def test_its_rsm_reflects_rho_times_its_flux(example):
    """The RSM (rsm.wgsl with the example's rsm_texel_measure and cone_falloff) of a light whose
    whole cone lands on the plane: Σ flux = ρ·I·cone_integral, the flux view_power weighs."""
    from wgpu_il import Renderer

    light = _light(example)
    scene = example.plane_scene(light, albedo=0.7)
    frame = Renderer(16, 16, rsm_size=64, il="kernel", shadows="off").render(
        scene, buffers=["rsm.flux"])
    flux = frame.buffers["rsm.flux"][..., :3].astype(np.float64).sum((0, 1))
    stored = np.round(0.7 * 65535) / 65535  # the RSM keeps albedo as 16-bit unorm
    share = flux / (stored * light.radiant_color * example.cone_integral(light))
    assert np.abs(share - 1).max() < 2e-3, share


def test_it_renders_with_a_built_in_spot_in_one_frame(example):
    """Two kinds in one frame, on the plane: the direct light is the sum of both closed forms
    (the linear spot's and spot_radiance's glTF one), two light views."""
    from wgpu_il import Renderer, SpotLight

    ours = _light(example, position=[-0.8, 2, 0])
    gltf = SpotLight(position=[0.8, 1.5, 0], direction=[0, -1, 0], intensity=6.0,
                     color=[0.6, 0.8, 1.0], inner_cone_angle=math.radians(20),
                     outer_cone_angle=math.radians(40))
    scene = example.plane_scene(ours)
    frame = Renderer(64, 64, il="off", poison=True).render(
        scene, lights=[ours, gltf], buffers=["direct", "gbuffer.position"])
    assert frame.stats["lights"] == 2 and frame.stats["light_views"] == 2
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    want = closed_form(ours, 0.5, x)[0] + spot_radiance(gltf, 0.5, x, UP)
    direct = frame.buffers["direct"][..., :3]
    lit = want[..., 0] > 0.02 * want[..., 0].max()
    assert lit.sum() > 1000
    assert (np.abs(direct - want)[lit] / want[lit]).max() < 0.01


def test_with_a_built_in_spot_it_is_the_sum_of_each_alone(example):
    """In the Cornell box with indirect light and indirect shadows: the two kinds together are
    the sum of each alone, part by part (direct, IL, blocked IL), to float tolerance, and the
    linear spot's own IL and blocked IL are not zero."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    ours = _light(example, position=[0.1, 0.45, 0.1], direction=[-0.3, -1, -0.2], intensity=0.2,
                  cutoff_angle=math.radians(50), beam_width=math.radians(20))
    parts = ["direct", "il.upsampled", "shadow.blocked"]
    r = Renderer(32, 24, rsm_size=64, il="hybrid", shadows="grid", trace_budget="per-light")
    alone = [r.render(scene, lights=[x], buffers=parts).buffers for x in (scene.light, ours)]
    together = r.render(scene, lights=[scene.light, ours], buffers=parts)
    assert together.stats["light_views"] == 2
    for part in parts:
        assert alone[1][part][..., :3].max() > 0, part
        summed = alone[0][part][..., :3] + alone[1][part][..., :3]
        got = together.buffers[part][..., :3]
        assert np.abs(got - summed).max() < 1e-5 * np.abs(summed).max(), part


def test_it_renders_as_mitsubas_own_spot_emitter(example):
    """The path-traced reference (wgpu_il.fidelity) lights the kind with Mitsuba's built-in
    `spot` plugin (LightKind.mitsuba): its direct light is the closed form, and the renderer's
    is Mitsuba's per pixel, a tilted light so the cone's footprint is no circle (measured: 0.55 %
    at most, at the cutoff's edge, where float32 acos meets the ramp's slope)."""
    from wgpu_il import Renderer
    from wgpu_il.fidelity.mitsuba_scene import ReferenceUnavailable, import_mitsuba
    from wgpu_il.fidelity.reference import NO_MESH, render_reference

    try:
        import_mitsuba()
    except ReferenceUnavailable as e:
        pytest.skip(f"Mitsuba reference renderer unavailable ({e})")
    light = _light(example, direction=[0, -1, 0.2])
    scene = example.plane_scene(light)
    ref = render_reference(scene, 48, 40, spp=2, indirect=False)
    hit = ref.mesh != NO_MESH
    want, _ = closed_form(light, 0.5, ref.position.astype(np.float64))
    peak = want.max()
    np.testing.assert_allclose(ref.direct[hit], want[hit], rtol=2e-3, atol=1e-4 * peak)
    ours = Renderer(48, 40, il="off").render(scene, buffers=["direct"]).buffers["direct"][..., :3]
    lit = hit & (ref.direct[..., 0] > 0.02 * ref.direct[..., 0].max())
    assert lit.sum() > 300
    assert (np.abs(ours - ref.direct)[lit] / ref.direct[lit]).max() < 0.01
    assert np.abs(ours - ref.direct).max() < 1e-3 * peak


def test_unregistered_it_is_a_one_line_scene_error(example):
    """Unregistered (or a light class no kind was registered for), render() raises the
    one-line SceneError naming the supported types, and load_scene(light=...) its SettingsError;
    registered again, it renders again (the renderer's cached plan does not keep the old kind)."""
    from wgpu_il import Renderer, load_scene
    from wgpu_il.errors import SceneError, SettingsError
    from wgpu_il.lights.kinds import light_type_names, register_light_kind, unregister_light_kind

    light = _light(example)
    scene = example.plane_scene(light)
    r = Renderer(16, 16, il="off")
    r.render(scene, buffers=())
    assert "LinearSpotLight" in light_type_names()
    unregister_light_kind(example.LINEAR_SPOT)
    try:
        with pytest.raises(SceneError, match=r"unsupported light type LinearSpotLight; "
                                             r"supported: SpotLight, PointLight, DirectionalLight"
                                             r" \(lights.register_light_kind adds a kind\)$"):
            r.render(scene, buffers=())
        with pytest.raises(SettingsError, match="light must be a SpotLight, PointLight "
                                                "or DirectionalLight, got LinearSpotLight"):
            load_scene("cornell", light=light)
    finally:
        register_light_kind(example.LINEAR_SPOT)
    r.render(scene, buffers=())
    assert load_scene("cornell", light=light).light is light

    class Unknown:  # no kind: a light type nobody registered
        name, color, intensity = "x", np.ones(3), 1.0

    with pytest.raises(SceneError, match="unsupported light type Unknown"):
        r.render(scene, lights=[Unknown()], buffers=())


def test_another_kind_under_its_name_gets_its_own_passes(example, tmp_path):
    """Unregistered, and another kind registered under the same name (here its WGSL with the
    falloff halved), the renderer that drew the first draws the second: its passes, packed
    uniforms and replays are keyed by the kind, not by the name (a name key gave the old
    kind's image)."""
    import dataclasses

    from wgpu_il import Renderer
    from wgpu_il.lights.kinds import register_light_kind, unregister_light_kind

    source = Path(example.LINEAR_SPOT.shader).read_text()
    falloff = "return clamp((light.cone.x - alpha) * light.cone.y, 0.0, 1.0);"
    assert source.count(falloff) == 1
    halved = tmp_path / "half_linear_spot.wgsl"
    halved.write_text(source.replace(falloff, f"return 0.5 * {falloff[len('return '):]}"))
    light = _light(example)
    scene = example.plane_scene(light)
    r = Renderer(32, 32, il="off")
    for _ in range(2):  # the second frame replays the first's recording
        before = r.render(scene, buffers=["direct"]).buffers["direct"][..., :3]
    unregister_light_kind(example.LINEAR_SPOT)
    try:
        register_light_kind(dataclasses.replace(example.LINEAR_SPOT, shader=str(halved)))
        for _ in range(2):
            after = r.render(scene, buffers=["direct"]).buffers["direct"][..., :3]
            lit = before > 0.02 * before.max()
            assert lit.sum() > 100
            np.testing.assert_allclose(after[lit], 0.5 * before[lit], rtol=1e-5)
    finally:
        unregister_light_kind("linear-spot")
        register_light_kind(example.LINEAR_SPOT)
    np.testing.assert_array_equal(r.render(scene, buffers=["direct"]).buffers["direct"][..., :3],
                                  before)


def test_its_angles_edited_after_a_frame_are_checked_by_the_next(example):
    """The kind's `check` runs where a frame packs values edited since it last rendered."""
    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError

    light = _light(example)
    scene = example.plane_scene(light)
    r = Renderer(16, 16, il="off")
    r.render(scene, buffers=())
    light.beam_width = light.cutoff_angle + 0.1
    with pytest.raises(SceneError, match="^light 'linear spot' angles must satisfy"):
        r.render(scene, buffers=())
    # one light of this kind passed as lights= is named as one light, as a built-in's is
    with pytest.raises(SceneError, match="^lights= takes a list of lights, got one "
                                         "LinearSpotLight: pass light="):
        r.render(scene, lights=_light(example), buffers=())


def test_a_kind_that_cannot_work_is_refused(example):
    """register_light_kind refuses (ValueError, nothing registered) a struct without the light
    view's fields first, one too wide for a light view's slot, a taken name and a missing
    shader file."""
    import dataclasses

    from wgpu_il.gpu.layouts import LIGHT_VIEW_FIELDS, Struct
    from wgpu_il.lights.kinds import LIGHT_KINDS, UNIFORM_BYTES, register_light_kind

    class Other:
        pass

    base = dataclasses.replace(example.LINEAR_SPOT, name="other", scene_type=Other,
                               struct=Struct("OtherUniforms", LIGHT_VIEW_FIELDS))
    wide = LIGHT_VIEW_FIELDS + [(f"v{i}", "vec4f") for i in range(UNIFORM_BYTES // 16)]
    cases = {"must begin with": dict(struct=Struct("OtherUniforms", [("x", "vec4f")])),
             "more than the": dict(struct=Struct("OtherUniforms", wide)),
             "the name 'spot'": dict(name="spot"),
             "does not exist": dict(shader=str(EXAMPLE.with_name("missing.wgsl")))}
    for message, change in cases.items():
        with pytest.raises(ValueError, match=message):
            register_light_kind(dataclasses.replace(base, **change))
    assert Other not in LIGHT_KINDS


def test_example_runs(example, capsys):
    frame, error, share = example.main(32, 24)
    assert error < 0.01 and np.abs(share - 1).max() < 5e-3
    assert "linear-spot on a plane" in capsys.readouterr().out
