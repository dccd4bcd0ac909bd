"""Several lights per frame (issue 15): every light has its own shadow map, RSM, IL and blocked
IL, summed by passes/light_sum.py. Superposition pins it: two lights together equal the sum of
each alone, part by part (direct, IL, blocked IL) to float tolerance; the composite of the
sums is direct + ρ/π·max(IL − blocked, 0) of the summed parts."""

import math

import numpy as np
import pytest

from wgpu_il.errors import SettingsError

PARTS = ["direct", "il.upsampled", "shadow.blocked"]
SMALL = dict(rsm_size=64)


def _second_spot():
    from wgpu_il import SpotLight

    return SpotLight(position=(0.2, 0.4, 0.2), direction=(-1, -0.6, -1), intensity=0.3,
                     color=(1, 0.7, 0.5), outer_cone_angle=math.radians(50),
                     inner_cone_angle=math.radians(30), name="second")


@pytest.mark.gpu
@pytest.mark.parametrize("il", ["hybrid", "kernel"])
def test_two_lights_are_the_sum_of_each_alone(il):
    from wgpu_il import DirectionalLight, Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    a, b = scene.light, _second_spot()
    sun = DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.5)
    # each view traced as if alone: the shared trace budget thins a view by its share of the
    # frame's lights (tests/test_trace_budget.py), which alone it does not have
    r = Renderer(48, 40, il=il, shadows="grid", trace_budget="per-light", **SMALL)
    # the low-res parts too: the views are summed there, then upsampled and blurred once
    lowres = ["il.lowres", "shadow.blocked_lowres"] + (["il.far_lowres"] if il == "hybrid" else [])
    names = PARTS + lowres + ["hdr", "gbuffer.albedo"]
    alone = [r.render(scene, lights=[x], buffers=names).buffers for x in (a, b, sun)]
    together = r.render(scene, lights=[a, b, sun], buffers=names)
    assert together.stats["lights"] == 3
    for part in PARTS + lowres:
        summed = sum(f[part][..., :3] for f in alone)
        got = together.buffers[part][..., :3]
        scale = np.abs(summed).max()
        assert scale > 0, part  # every part has light in it: the test can fail
        rel = np.abs(got - summed).max() / scale
        assert rel < 1e-5, (part, rel)
    # each light contributes: none of them was dropped
    for f in alone:
        assert f["direct"][..., :3].sum() > 1e-3 * together.buffers["direct"][..., :3].sum()
    t = together.buffers
    net = np.maximum(t["il.upsampled"][..., :3] - t["shadow.blocked"][..., :3], 0)
    expected = t["direct"][..., :3] + t["gbuffer.albedo"][..., :3] / np.pi * net
    np.testing.assert_allclose(t["hdr"][..., :3], expected, rtol=1e-5, atol=1e-6)


@pytest.mark.gpu
def test_light_order_does_not_matter():
    """A point light before a spot (and a sun) aborted the process: the spot's trace grew the
    blocked pass's buffer of partial sums and destroyed the one the point light's faces had
    just bound (a panic in wgpuQueueSubmit). Every order renders the same light, to float
    summation order."""
    from wgpu_il import DirectionalLight, PointLight, Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    lights = [PointLight(position=(0.0, 0.3, 0.0), intensity=0.2), scene.light,
              DirectionalLight(direction=(0.2, -1.0, 0.1), intensity=0.5)]
    r = Renderer(32, 24, shadows="grid", **SMALL)  # il="hybrid", the default
    images = [r.render(scene, lights=[lights[k] for k in order], buffers=()).color
              for order in ((0, 1, 2), (1, 0, 2), (2, 1, 0), (0, 2, 1))]
    for image in images[1:]:
        assert np.all(np.isfinite(image))
        rel = np.sqrt(np.mean((image - images[0]) ** 2) / np.mean(images[0] ** 2))
        assert rel < 1e-4, rel


@pytest.mark.gpu
def test_one_light_is_unchanged_by_the_light_loop():
    """A single-light frame takes the old path: bit-identical to render(light=...), also after
    several-light frames in the same renderer (bind groups per light buffer)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    r = Renderer(32, 32, shadows="grid", **SMALL)
    first = r.render(scene, buffers=PARTS + ["hdr"]).buffers
    r.render(scene, lights=[scene.light, _second_spot()], buffers=())
    again = r.render(scene, light=scene.light, buffers=PARTS + ["hdr"]).buffers
    for name in first:
        assert np.array_equal(first[name], again[name]), name


@pytest.mark.gpu
def test_cornell4_renders_every_light():
    from wgpu_il import Renderer
    from wgpu_il.scenes.load import load_scene

    scene = load_scene("cornell4")
    assert len(scene.lights) == 4
    kinds = sorted(type(x).__name__ for x in scene.lights)
    assert kinds == ["DirectionalLight", "PointLight", "SpotLight", "SpotLight"]
    frame = Renderer(32, 32, shadows="grid", **SMALL).render(scene)
    assert frame.stats["lights"] == 4 and frame.stats["light_views"] == 9
    assert np.isfinite(frame.color).all()
    assert frame.color.mean() > 0


def test_choose_lights_names_what_it_leaves_out():
    from wgpu_il.scenes.load import choose_lights, load_scene

    assert len(choose_lights(load_scene("cornell4")).lights) == 4
    assert len(choose_lights(load_scene("cornell4"), "all").lights) == 4
    with pytest.warns(UserWarning, match=r"rendering 2 of the scene's 4 lights \(--lights 2\); "
                                         r"not rendered: bulb, sun"):
        assert len(choose_lights(load_scene("cornell4"), "2").lights) == 2
    with pytest.warns(UserWarning, match="rendering 1 of"):
        assert len(choose_lights(load_scene("cornell4"), "first").lights) == 1
    with pytest.raises(SettingsError, match="--lights must be all, first or a count"):
        choose_lights(load_scene("cornell4"), "0")


def test_repeated_light_options_are_all_rendered(tmp_path, capsys):
    from wgpu_il.cli import main

    out = tmp_path / "two.png"
    code = main(["render", "cornell", "-o", str(out), "--width", "16", "--height", "16",
                 "--rsm-size", "64", "--light", "spot:0,0.5,0:0,0,0:1",
                 "--light", "directional:0,-1,-1:0.5"])
    err = capsys.readouterr().err
    assert code == 0 and out.exists() and "warning" not in err  # --light replaces, as it says
    code = main(["render", "cornell4", "-o", str(out), "--width", "16", "--height", "16",
                 "--rsm-size", "64", "--lights", "3"])
    err = capsys.readouterr().err
    assert code == 0 and "rendering 3 of the scene's 4 lights (--lights 3); not rendered: sun" in err


def test_multi_light_gltf_round_trip(tmp_path):
    """2 spots, 1 point and 1 directional light written by our exporter load back, every one."""
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.export import export_gltf
    from wgpu_il.scenes.load import load_scene

    scene = _four_kinds_scene()
    path = tmp_path / "four.gltf"
    export_gltf(scene, path)
    loaded = load_scene(path)
    assert [type(x).__name__ for x in loaded.lights] == [type(x).__name__ for x in scene.lights]
    for a, b in zip(scene.lights, loaded.lights):
        assert a.name == b.name and a.intensity == pytest.approx(b.intensity)
        np.testing.assert_allclose(a.color, b.color)
        for attr in ("position", "direction"):
            if hasattr(a, attr):
                np.testing.assert_allclose(getattr(a, attr), getattr(b, attr), atol=1e-6)
    assert isinstance(loaded.lights[2], PointLight) and loaded.lights[2].range == 3.0


def _four_kinds_scene():
    from wgpu_il import DirectionalLight, SpotLight
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    scene.lights += [_second_spot(),
                     PointLight(position=[0.1, 0.3, 0.1], intensity=0.05, range=3.0, name="bulb"),
                     DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.5, name="sun")]
    assert isinstance(scene.lights[0], SpotLight)
    return scene


@pytest.mark.gpu
def test_four_kinds_direct_light_matches_numpy_without_occluders():
    """The direct light of 2 spots, 1 point and 1 directional light over a plane (nothing casts
    a shadow) against the numpy sum of L = ρ/π·c·I·f(α)·cos θ/r² (glTF cone and range window)."""
    from wgpu_il import Camera, DirectionalLight, Material, Renderer, Scene, SpotLight
    from wgpu_il.scene import PointLight

    from conftest import plane_mesh

    lights = [SpotLight(position=[0, 2, 0], direction=[0.2, -1, 0], intensity=10.0,
                        inner_cone_angle=0.3, outer_cone_angle=0.6),
              SpotLight(position=[1, 1, 1], direction=[-1, -1, -1], intensity=4.0,
                        color=[0.5, 1, 0.2], inner_cone_angle=0.2, outer_cone_angle=0.9),
              PointLight(position=[-1, 0.7, 0.3], intensity=2.0, color=[1, 0.6, 0.3], range=3.0),
              DirectionalLight(direction=[0.3, -1, 0.2], intensity=0.4)]
    camera = Camera.look_at((0, 4, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=70)
    scene = Scene([plane_mesh()], [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], lights,
                  name="plane")
    frame = Renderer(48, 48, il="off").render(scene, buffers=["direct", "gbuffer.position"])
    assert frame.stats["light_views"] == 1 + 1 + 6 + 1
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    expected = np.zeros_like(x)
    for light in lights:
        if isinstance(light, DirectionalLight):
            cos = max(-light.direction[1], 0.0)
            expected += 0.5 / np.pi * light.radiant_color * cos
            continue
        v = light.position - x
        r2 = (v**2).sum(-1)
        to_light = v / np.sqrt(r2)[..., None]
        f = np.ones(r2.shape)
        if isinstance(light, SpotLight):
            cos_i, cos_o = math.cos(light.inner_cone_angle), math.cos(light.outer_cone_angle)
            cos_a = -(to_light @ light.direction)
            f = np.clip((cos_a - cos_o) / max(1e-3, cos_i - cos_o), 0, 1) ** 2
        if light.range is not None:
            f = f * np.clip(1 - (r2 / light.range**2) ** 2, 0, 1) ** 2
        expected += 0.5 / np.pi * light.radiant_color * (f * np.maximum(to_light[..., 1], 0)
                                                         / r2)[..., None]
    direct = frame.buffers["direct"][..., :3]
    rel = np.abs(direct - expected) / np.maximum(expected, 1e-6)
    assert expected.min() > 0 and rel.max() < 0.01, rel.max()


@pytest.mark.gpu
def test_traced_direct_shadows_sum_over_lights():
    """direct_shadows="traced" (one BVH build a frame, traced for every light): superposition."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    point = PointLight(position=[0.1, 0.3, 0.1], intensity=0.05)
    r = Renderer(32, 32, il="off", direct_shadows="traced", **SMALL)
    a = r.render(scene, lights=[scene.light], buffers=["direct"]).buffers["direct"]
    b = r.render(scene, lights=[point], buffers=["direct"]).buffers["direct"]
    ab = r.render(scene, lights=[scene.light, point], buffers=["direct"]).buffers["direct"]
    summed = a[..., :3] + b[..., :3]
    assert b[..., :3].max() > 0
    assert np.abs(ab[..., :3] - summed).max() < 1e-5 * summed.max()


@pytest.mark.gpu
def test_max_il_lights_keeps_the_others_direct_only():
    """max_il_lights=1: the second light is lit directly (direct = sum of both) but casts no
    indirect light (IL and blocked IL = the first light's alone); one warning names it, once."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    a, b = scene.light, _second_spot()
    r = Renderer(40, 32, shadows="grid", **SMALL)
    alone = [r.render(scene, lights=[x], buffers=PARTS).buffers for x in (a, b)]
    r.configure(max_il_lights=1)
    with pytest.warns(UserWarning, match=r"max_il_lights=1: 1 of 2 lights are lit directly "
                                         r"only \(no indirect light\): second"):
        both = r.render(scene, lights=[a, b], buffers=PARTS)
    assert both.stats["il_lights"] == 1
    np.testing.assert_allclose(both.buffers["direct"][..., :3],
                               alone[0]["direct"][..., :3] + alone[1]["direct"][..., :3],
                               rtol=1e-5, atol=1e-7)
    for part in ("il.upsampled", "shadow.blocked"):
        np.testing.assert_array_equal(both.buffers[part][..., :3], alone[0][part][..., :3])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same lights again: no second warning
        r.render(scene, lights=[a, b], buffers=())
    with pytest.raises(SettingsError, match="max_il_lights must be an integer ≥ 1"):
        r.configure(max_il_lights=0)
