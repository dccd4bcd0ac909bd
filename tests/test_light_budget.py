"""The light budget (issue 15): `max_shadowed_lights` lights (scene order; a point light counts
once for its six faces) get a shadow map and indirect shadows; the others are lit directly with
visibility 1 (their shadow map is never rasterised) and their IL is not shadowed. The renderer
says so once per light set (a warning, one line on the command line) and in Frame.stats."""

import math
import warnings

import numpy as np
import pytest

from wgpu_il.errors import SettingsError

from conftest import box_mesh, plane_mesh, spot_radiance

#: the blocker between the lights and the floor (a 1 m × 1 m slab 0.9…1.0 m high)
BLOCKER = (np.array([-0.5, 0.9, -0.5]), np.array([0.5, 1.0, 0.5]))
LIGHT_AT = np.array([0.0, 2.0, 0.0])


def _blocked_scene():
    """A red spot and a green point light 2 m above a floor, a slab between them and the floor,
    the camera low enough to see the floor under the slab."""
    from wgpu_il import Camera, Material, Scene, SpotLight
    from wgpu_il.scene import PointLight

    spot = SpotLight(position=LIGHT_AT, direction=[0, -1, 0], intensity=8.0, color=[1, 0, 0],
                     inner_cone_angle=math.radians(50), outer_cone_angle=math.radians(70),
                     name="red spot")
    point = PointLight(position=LIGHT_AT, intensity=5.0, color=[0, 1, 0], name="green bulb")
    camera = Camera.look_at((3.5, 0.55, 0.3), (0, 0, 0), yfov_degrees=60)
    scene = Scene([plane_mesh(half=6.0), box_mesh(*BLOCKER, name="slab")],
                  [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], [spot, point], name="slab")
    return scene, spot, point


def _segment_hits_box(x, light, lo, hi):
    """Per point of x (…×3): the segment x → light crosses the box [lo, hi] (slab test)."""
    d = light - x
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - x) / d, (hi - x) / d
    t_near = np.nanmax(np.minimum(t0, t1), axis=-1)
    t_far = np.nanmin(np.maximum(t0, t1), axis=-1)
    return (t_near <= t_far) & (t_far > 0) & (t_near < 1)


def _analytic_direct(x, light, albedo=0.5):
    """L = ρ/π · c·I · f(α) · cos θ / r² on the floor (normal +y), unshadowed (numpy)."""
    from wgpu_il import SpotLight

    up = np.array([0.0, 1.0, 0.0])
    if isinstance(light, SpotLight):
        return spot_radiance(light, albedo, x, up)
    v = light.position - x  # a point light: no cone
    r2 = (v**2).sum(-1)
    cos_theta = np.maximum((v @ up) / np.sqrt(r2), 0)
    return albedo / np.pi * light.radiant_color * (cos_theta / r2)[..., None]


@pytest.mark.gpu
def test_a_light_over_the_shadow_budget_lights_what_a_shadowed_one_leaves_dark(monkeypatch):
    """max_shadowed_lights=1: the red spot (first) is shadowed by the slab, the green point light
    (second) is not: on the floor under the slab red is 0 and green the analytic unshadowed
    ρ/π·I·cos θ/r²; outside the shadow both are analytic. The point light's six shadow maps are
    never rasterised; one warning says what was done, and Frame.stats counts it."""
    from wgpu_il import Renderer
    from wgpu_il.passes.shadow_map import ShadowMapPass

    scene, spot, point = _blocked_scene()
    rasterised = []
    record = ShadowMapPass.record
    monkeypatch.setattr(ShadowMapPass, "record",
                        lambda self, encoder, ctx: (rasterised.append(ctx.light.name),
                                                    record(self, encoder, ctx)))
    r = Renderer(64, 48, il="off", rsm_size=64, max_shadowed_lights=1)
    with pytest.warns(UserWarning, match=r"^max_shadowed_lights=1: 1 of 2 lights are lit without "
                                         r"shadows \(no shadow map, no indirect shadows\): "
                                         r"green bulb$"):
        frame = r.render(scene, buffers=["direct", "gbuffer.position"])
    assert rasterised == ["red spot"]  # one shadow map, not 1 + 6
    assert frame.stats["lights"] == 2 and frame.stats["light_views"] == 7
    assert frame.stats["shadowed_lights"] == 1
    position = frame.buffers["gbuffer.position"]
    x = position[..., :3].astype(np.float64)
    floor = (position[..., 3] > 0) & (np.abs(x[..., 1]) < 1e-3)
    margin = np.array([0.08, 0.0, 0.08])  # stay clear of the PCF penumbra
    under = floor & _segment_hits_box(x, LIGHT_AT, BLOCKER[0] + margin, BLOCKER[1] - margin)
    open_floor = floor & ~_segment_hits_box(x, LIGHT_AT, BLOCKER[0] - margin, BLOCKER[1] + margin)
    assert under.sum() > 30 and open_floor.sum() > 300, (under.sum(), open_floor.sum())
    direct = frame.buffers["direct"][..., :3].astype(np.float64)
    red, green = _analytic_direct(x, spot), _analytic_direct(x, point)

    def rel(got, want, where):
        return np.abs(got[where] - want[where]).max() / want[where].max()

    assert direct[under][:, 0].max() < 1e-3 * red[under][:, 0].max()  # the spot: dark
    assert rel(direct[..., 1], green[..., 1], under) < 0.01, rel(direct[..., 1], green[..., 1], under)
    assert rel(direct[..., 1], green[..., 1], open_floor) < 0.01
    assert rel(direct[..., 0], red[..., 0], open_floor) < 0.01
    # without the budget the point light is shadowed too: its light under the slab is gone
    r.configure(max_shadowed_lights=None)
    shadowed = r.render(scene, buffers=["direct"]).buffers["direct"][..., :3]
    assert shadowed[under][:, 1].max() < 1e-3 * green[under][:, 1].max()
    assert shadowed.shape == direct.shape


@pytest.mark.gpu
def test_over_the_shadow_budget_the_il_stays_and_only_the_first_is_blocked():
    """Cornell box, two spots, grid shadows, max_shadowed_lights=1: the IL is the sum of each
    alone (the budget does not change it), the blocked IL is the first light's alone (the second
    traces none), and its direct light is at least its shadowed one (visibility 1), more where
    the boxes shadow it. The same lights again: no second warning."""
    from wgpu_il import Renderer, SpotLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    a = scene.light
    b = SpotLight(position=(0.2, 0.4, 0.2), direction=(-1, -0.6, -1), intensity=0.3,
                  color=(1, 0.7, 0.5), outer_cone_angle=math.radians(50),
                  inner_cone_angle=math.radians(30), name="second")
    parts = ["direct", "il.upsampled", "shadow.blocked"]
    r = Renderer(40, 32, shadows="grid", rsm_size=64)
    alone = [r.render(scene, lights=[x], buffers=parts).buffers for x in (a, b)]
    r.configure(max_shadowed_lights=1)
    with pytest.warns(UserWarning, match="max_shadowed_lights=1: 1 of 2 lights.*: second"):
        both = r.render(scene, lights=[a, b], buffers=parts)
    assert both.stats["shadowed_lights"] == 1 and both.stats["il_lights"] == 2
    il = alone[0]["il.upsampled"][..., :3] + alone[1]["il.upsampled"][..., :3]
    np.testing.assert_allclose(both.buffers["il.upsampled"][..., :3], il, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(both.buffers["shadow.blocked"][..., :3],
                                  alone[0]["shadow.blocked"][..., :3])
    assert alone[1]["shadow.blocked"][..., :3].max() > 0  # the second light would block some
    direct = both.buffers["direct"][..., :3]
    shadowed_sum = alone[0]["direct"][..., :3] + alone[1]["direct"][..., :3]
    assert (direct >= shadowed_sum - 1e-6 * shadowed_sum.max()).all()
    assert (direct - shadowed_sum).max() > 1e-3 * shadowed_sum.max()  # the boxes' shadows gone
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r.render(scene, lights=[a, b], buffers=())


def test_max_shadowed_lights_is_at_least_one():
    from wgpu_il.settings import RenderSettings

    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(SettingsError, match="max_shadowed_lights must be an integer ≥ 1"):
            RenderSettings(max_shadowed_lights=bad)
    assert RenderSettings(max_shadowed_lights=3).max_shadowed_lights == 3


def test_the_budget_warning_is_one_line_on_the_command_line(tmp_path, capsys):
    from wgpu_il.cli import main

    out = tmp_path / "four.png"
    code = main(["render", "cornell4", "-o", str(out), "--width", "16", "--height", "16",
                 "--rsm-size", "64", "--max-shadowed-lights", "2", "--max-il-lights", "3"])
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code == 0 and out.exists(), err
    assert lines == ["wgpu-il: warning: max_il_lights=3: 1 of 4 lights are lit directly only (no "
                     "indirect light): sun; max_shadowed_lights=2: 2 of 4 lights are lit without "
                     "shadows (no shadow map, no indirect shadows): bulb, sun"], err
    for raw in ("Traceback", "UserWarning", "warnings.warn", "renderer.py"):
        assert raw not in err
    code = main(["render", "cornell4", "-o", str(out), "--max-shadowed-lights", "0"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "max_shadowed_lights must be an integer ≥ 1" in err


@pytest.mark.gpu
def test_a_light_space_structure_serves_the_one_shadowed_light():
    """shadows="lightmap" is built in one light's space, one map per traced light view: with
    max_shadowed_lights=1 only the first light builds and traces one, and the blocked IL is the
    first light's alone; without the budget both lights' blocked IL is there."""
    from wgpu_il import Renderer, SpotLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    a = scene.light
    b = SpotLight(position=(0.2, 0.4, 0.2), direction=(-1, -0.6, -1), intensity=0.3,
                  outer_cone_angle=math.radians(50), name="second")
    r = Renderer(32, 32, shadows="lightmap", rsm_size=64)
    traced_both = r.render(scene, lights=[a, b], buffers=["shadow.blocked"])
    first = r.render(scene, lights=[a], buffers=["shadow.blocked"]).buffers["shadow.blocked"]
    assert first[..., :3].max() > 0
    assert traced_both.stats["lightmap_views"] == 2
    assert traced_both.buffers["shadow.blocked"][..., :3].sum() > first[..., :3].sum() * 1.001
    r.configure(max_shadowed_lights=1)
    with pytest.warns(UserWarning, match="max_shadowed_lights=1"):
        both = r.render(scene, lights=[a, b], buffers=["shadow.blocked", "hdr"])
    np.testing.assert_array_equal(both.buffers["shadow.blocked"], first)
    assert np.isfinite(both.buffers["hdr"]).all()


@pytest.mark.gpu
def test_traced_direct_shadows_skip_the_unshadowed_light():
    """direct_shadows="traced" (no shadow map at all): the light over the budget is lit with
    visibility 1 (the slab's shadow is gone from it only), the first keeps its traced shadow."""
    from wgpu_il import Renderer

    scene, spot, point = _blocked_scene()
    r = Renderer(48, 36, il="off", direct_shadows="traced", rsm_size=64)
    alone = r.render(scene, lights=[spot], buffers=["direct", "gbuffer.position"]).buffers
    r.configure(max_shadowed_lights=1)
    with pytest.warns(UserWarning, match="max_shadowed_lights=1"):
        both = r.render(scene, buffers=["direct", "gbuffer.position"]).buffers
    x = both["gbuffer.position"][..., :3].astype(np.float64)
    floor = (both["gbuffer.position"][..., 3] > 0) & (np.abs(x[..., 1]) < 1e-3)
    green = _analytic_direct(x, point)[..., 1]
    rel = np.abs(both["direct"][..., 1] - green)[floor].max() / green[floor].max()
    assert rel < 0.01, rel
    np.testing.assert_allclose(both["direct"][..., 0], alone["direct"][..., 0], rtol=1e-5,
                               atol=1e-7)
    margin = np.array([0.05, 0.0, 0.05])
    under = floor & _segment_hits_box(x, LIGHT_AT, BLOCKER[0] + margin, BLOCKER[1] - margin)
    assert under.sum() > 10 and both["direct"][..., 0][under].max() == 0


@pytest.mark.gpu
def test_the_same_light_object_twice_is_two_members_of_the_budget():
    """lights=[L, L] is two lights (both are rendered, their light summed), so the budgets cut
    the second as they cut an equal copy: with max_il_lights=1 it casts no IL, with
    max_shadowed_lights=1 it traces nothing, and the stats and the warning say so. (The review
    of 2026-12-17 found the budget deciding by identity: the second L counted as the first, the
    frame's IL was twice the budget's, il_lights said 1 and no warning was given.)"""
    import copy

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    light = scene.light
    parts = ["indirect", "shadow.blocked"]
    for budget in ({"max_il_lights": 1}, {"max_shadowed_lights": 1}):
        r = Renderer(40, 32, shadows="grid", rsm_size=64, **budget)
        with pytest.warns(UserWarning, match=f"{next(iter(budget))}=1: 1 of 2 lights"):
            same = r.render(scene, lights=[light, light], buffers=parts)
        with pytest.warns(UserWarning, match=f"{next(iter(budget))}=1: 1 of 2 lights"):
            twin = r.render(scene, lights=[light, copy.copy(light)], buffers=parts)
        for name in parts:
            np.testing.assert_array_equal(same.buffers[name], twin.buffers[name], err_msg=name)
        for stat in ("lights", "il_lights", "shadowed_lights", "light_views"):
            assert same.stats[stat] == twin.stats[stat], (budget, stat)
        assert (same.stats["il_lights"], same.stats["shadowed_lights"]) == (
            (1, 2) if "max_il_lights" in budget else (2, 1))


def test_view_members_follow_the_lights_by_position():
    """Each light view's budget member: a point light's six faces one member, the same point
    light object twice two members, UNLIT none (no GPU: views as light_views makes them)."""
    from types import SimpleNamespace

    from wgpu_il.frame.plan import LightPlan
    from wgpu_il.lights.budget import LightBudget
    from wgpu_il.lights.emissive import UNLIT
    from wgpu_il.scene import PointLight
    from wgpu_il.settings import RenderSettings

    point, spot = PointLight(position=[0, 1, 0], intensity=1.0), SimpleNamespace(name="spot")

    def views_of(lights):
        return [(light, None, SimpleNamespace(face=face), b"")
                for light in lights for face in (range(6) if light is point else (-1,))]

    budget = LightBudget.of(RenderSettings(max_il_lights=1), [point, point, spot])
    plan = LightPlan((point, point, spot), (None,) * 3, budget, False)
    assert plan.view_members(views_of([point, point, spot])) == [0] * 6 + [1] * 6 + [2]
    assert plan.light_stats(views_of([point, point, spot]))[3] == 6  # the first point's faces
    alone = LightPlan((UNLIT,), (None,), LightBudget.of(RenderSettings(), []), False)
    assert alone.view_members(views_of([UNLIT])) == [None]
