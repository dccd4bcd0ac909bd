"""Direct light with traced shadows (direct_shadows="traced", issue 16): one segment per pixel to
the light through the GPU BVH, against float64 brute-force visibility of the same segments."""

import numpy as np
import pytest

from wgpu_il.scene import DirectionalLight, PointLight
from wgpu_il.scenes.builtins import make_cornell, make_occluder

SETTINGS = dict(rsm_size=64, kernel=7, vpl_level=0)


def expected_visibility(frame, renderer, scene, light):
    """Per foreground pixel: (lit: facing the light, inside its cone and not blocked by float64
    brute force over every triangle; grazing: the segment passes within rounding of an edge),
    for the segments the pass traces (lifted receiver → light, or far beyond the blockers)."""
    from wgpu_il.reference.visibility import segment_hits

    pos, nor = frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"]
    fg = pos[..., 3] > 0
    x, n = pos[fg][:, :3].astype(np.float64), nor[fg][:, :3].astype(np.float64)
    bvh = renderer.structure_for("bvh")
    p0 = x + bvh.setup.offset * n
    if isinstance(light, DirectionalLight):
        to_light = np.broadcast_to(-light.direction, x.shape)
        centre = (bvh.setup.lo + bvh.setup.hi) / 2
        far = np.linalg.norm(x - centre, axis=1) + 2 * np.linalg.norm(bvh.setup.hi - bvh.setup.lo) + 1
        p1 = p0 + to_light * far[:, None]
        in_cone = np.ones(len(x), bool)
    else:
        v = light.position - x
        to_light = v / np.linalg.norm(v, axis=1, keepdims=True)
        p1 = np.broadcast_to(light.position, x.shape)
        in_cone = (np.ones(len(x), bool) if isinstance(light, PointLight)
                   else (-to_light @ light.direction) > np.cos(light.outer_cone_angle) + 1e-4)
    gpu_scene = renderer.upload(scene)
    tris = gpu_scene.world_positions[gpu_scene.world_triangles].astype(np.float32)
    hit, graze = segment_hits(p0.astype(np.float32), p1.astype(np.float32), tris)
    facing = (n * to_light).sum(1) > 1e-4
    return fg, facing & in_cone & ~hit, hit, graze < 1


@pytest.mark.parametrize("make,light", [
    (make_cornell, None), (make_occluder, None),
    (make_occluder, DirectionalLight([0.3, -1.0, 0.6], intensity=2.0)),
    # a point light's six cube faces, each drawing half the shadow map's side (lights.kinds.POINT)
    (make_cornell, PointLight([0.12, 0.36, 0.1], intensity=0.3))])
def test_traced_direct_shadows_equal_brute_force_visibility(make, light):
    """Every non-grazing pixel is lit exactly when float64 brute force finds the light's segment
    clear (and the pixel faces the light inside its cone); lit pixels carry the full unshadowed
    radiance, which the shadow-mapped pass reaches where its PCF is fully lit."""
    from wgpu_il import Renderer

    scene = make()
    light = light or scene.light
    r = Renderer(96, 80, direct_shadows="traced", **SETTINGS)
    traced = r.render(scene, light=light)
    mapped = Renderer(96, 80, **SETTINGS).render(scene, light=light)
    fg, want_lit, hit, grazing = expected_visibility(traced, r, scene, light)
    radiance = traced.buffers["direct"][fg][:, :3].sum(1)
    ok = ~grazing
    wrong_dark = int((want_lit & (radiance == 0) & ok).sum())
    wrong_lit = int((~want_lit & (radiance > 0) & ok).sum())
    blocked = int((hit & ok).sum())
    m = mapped.buffers["direct"][fg][:, :3].sum(1)
    agree = float(((radiance > 0) == (m > 1e-4 * m.max())).mean())
    print(f"{scene.name}/{type(light).__name__}: {ok.sum()} pixels, {blocked} blocked by brute "
          f"force, {int(grazing.sum())} grazing; wrong: {wrong_dark} dark, {wrong_lit} lit; "
          f"lit/shadowed agreement with the shadow map {agree:.3f}")
    assert wrong_dark == 0 and wrong_lit == 0
    assert blocked > 100 and want_lit.sum() > 100, "the test sees both light and shadow"
    both = (radiance > 0) & (m > 0)
    ratio = m[both] / radiance[both]
    assert np.all(ratio <= 1 + 1e-5), "the shadow map let through more than the full radiance"
    assert np.median(ratio) == pytest.approx(1.0, abs=1e-5)
    assert agree > 0.9  # the map differs at its shadow edges (PCF, bias, texel size)


def test_one_bvh_serves_direct_and_indirect_shadows():
    """shadows="bvh" with traced direct shadows builds the BVH once per frame (before the direct
    pass; structure_builds="every-frame": a static scene's frames would keep the first) and
    gives the same blocked indirect light as with the shadow map."""
    from wgpu_il import Renderer

    scene = make_cornell()
    settings = dict(SETTINGS, rsm_size=32, shadows="bvh", shadow_scale=0.5)
    r = Renderer(48, 40, direct_shadows="traced", structure_builds="every-frame", **settings)
    first = r.render(scene)
    r.render(scene)
    assert r.structure_for("bvh").builds == 2
    mapped = Renderer(48, 40, **settings).render(scene)
    np.testing.assert_array_equal(first.buffers["shadow.blocked_lowres"],
                                  mapped.buffers["shadow.blocked_lowres"])


def test_traced_direct_shadows_setting_is_checked():
    from wgpu_il.errors import SettingsError
    from wgpu_il.settings import RenderSettings

    with pytest.raises(SettingsError, match="direct_shadows must be one of"):
        RenderSettings(direct_shadows="rays")


def test_cli_bvh_and_traced_direct_options(tmp_path):
    from wgpu_il.cli import main

    out = tmp_path / "cornell.png"
    assert main(["render", "cornell", "--width", "32", "--height", "24", "--rsm-size", "16",
                 "--kernel", "3", "--shadows", "bvh", "--bvh-refit", "--direct-shadows", "traced",
                 "-o", str(out)]) == 0
    assert out.stat().st_size > 0


def test_traced_direct_shadows_far_from_the_origin_have_no_acne():
    """The Cornell box moved 10 km away (x and z + 1e4 m: float32 positions there step by 1 mm):
    the pixels lit at the origin stay lit. The lift off the receiver (5e-4 of the scene's
    diagonal: 0.48 mm) was below the G-buffer position's rounding there, so segments started
    under their own surface (before: 202 of the 644 lit pixels dark; after: 3, at the shadow
    edges); the lift now has a floor of a few float32 steps of the largest coordinate."""
    from wgpu_il import Renderer
    from wgpu_il.scene import Camera, SpotLight

    def cornell_at(shift):
        scene = make_cornell()
        for mesh in scene.meshes:
            moved = np.array(mesh.transform, float)
            moved[:3, 3] += shift
            mesh.transform = moved
        light = scene.light
        scene.lights = [SpotLight(position=np.asarray(light.position) + shift,
                                  direction=light.direction, intensity=light.intensity,
                                  outer_cone_angle=light.outer_cone_angle,
                                  inner_cone_angle=light.inner_cone_angle)]
        scene.cameras = [Camera.look_at(np.array([0.0, 0.2775, 1.0775]) + shift,
                                        np.array([0.0, 0.2775, 0.0]) + shift, yfov_degrees=39.3)]
        return scene

    lit = {}
    for shift in (0.0, 1e4):
        r = Renderer(48, 40, direct_shadows="traced", il="off", rsm_size=16, kernel=3, vpl_level=0)
        direct = r.render(cornell_at(np.array([shift, 0.0, shift])), buffers=["direct"])
        lit[shift] = direct.buffers["direct"][..., :3].sum(-1) > 0
    lost = int((lit[0.0] & ~lit[1e4]).sum())
    print(f"lit at the origin {int(lit[0.0].sum())}, dark 10 km away {lost}; lift "
          f"{r.structure_for('bvh').setup.offset * 1e3:.2f} mm")
    assert lit[0.0].sum() > 400
    assert lost <= 0.01 * lit[0.0].sum()


def test_traced_direct_shadows_cut_short_raise_naming_the_fix(monkeypatch):
    """Segments whose BVH walk the loop bound cuts short (the pass's inner loop forced to one
    step: the walk then stops after ⌈n / 32768⌉ + 1 = 2 nodes, as lavapipe's 65,535-iteration
    limit stops a long walk) are counted on the GPU and raised after the frame, by render() and
    by frames(), never returned as lit pixels."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.passes import direct_traced

    monkeypatch.setattr(direct_traced, "LIST_CHUNK", 1)
    r = Renderer(16, 16, direct_shadows="traced", il="off", rsm_size=16, kernel=3, vpl_level=0)
    with pytest.raises(DeviceLimitError, match=r"\d+ pixels' shadow segments were cut short.*"
                                               r"direct_shadows='map'"):
        r.render(make_cornell(), buffers=())
    with pytest.raises(DeviceLimitError, match="cut short"):
        list(r.frames(make_cornell(), [None] * 3, depth=2, buffers=()))


def test_auto_direct_shadows_trace_through_the_bvh_when_the_indirect_shadows_do():
    """direct_shadows="auto" (the default): traced when the frame's indirect shadows go through
    the BVH (its one build serves both: the same frame as "traced"), the shadow map otherwise
    (the same frame as "map"), and the map when no indirect shadows are traced at all."""
    from wgpu_il import Renderer
    from wgpu_il.passes.direct import DirectLightPass
    from wgpu_il.passes.direct_traced import DirectTracedPass

    scene = make_cornell()
    settings = dict(SETTINGS, rsm_size=32, shadow_scale=0.5)
    for shadows, il, chosen in (("bvh", "kernel", "traced"), ("grid", "kernel", "map"),
                                ("bvh", "off", "map")):
        auto = Renderer(32, 24, shadows=shadows, il=il, **settings)
        frame = auto.render(scene, buffers=["direct"])
        explicit = Renderer(32, 24, shadows=shadows, il=il, direct_shadows=chosen, **settings)
        want = explicit.render(scene, buffers=["direct"])
        np.testing.assert_array_equal(frame.buffers["direct"], want.buffers["direct"])
        passes = auto.active_passes()
        assert any(isinstance(p, DirectTracedPass) for p in passes) == (chosen == "traced")
        assert any(type(p) is DirectLightPass for p in passes) == (chosen == "map")
