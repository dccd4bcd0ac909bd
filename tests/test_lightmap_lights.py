"""The light-space map with several light views (issue 15: "the light-space map is per light"):
one map per view (a second spot, a point light's six cube faces), each built with its own
view's projection in the light loop right before that view's blocked IL. References: brute force
and the world-space grid (exact structures: the same blocked IL up to float rounding), each
light rendered alone (superposition), and each view's map against the single-light map of the
same light. Overflow is never silent: a pool too small for the second view's map only is
noticed and grown in render() and in the pipelined loop."""

import math

import numpy as np
import pytest

from wgpu_il.scenes.builtins import make_cornell

pytestmark = pytest.mark.gpu

#: small frames of the default IL mode (hybrid: the kernel's VPLs and the far field's coarse
#: ones are traced, so a point light's boxes block 19% of its IL here, the kernel's alone 1.4%);
#: the light map at 64² (the blocked IL's cost grows with the texels walked)
KW = dict(il="hybrid", rsm_size=32, kernel=7, shadow_scale=0.5, lightmap_size=64)
SIZE = (40, 32)
PARTS = ["direct", "il.upsampled", "shadow.blocked"]
LIGHTMAPS = ["lightmap", "lightmap-buckets"]


def second_spot():
    from wgpu_il import SpotLight

    return SpotLight(position=(0.2, 0.4, 0.2), direction=(-1, -0.6, -1), intensity=0.3,
                     color=(1, 0.7, 0.5), outer_cone_angle=math.radians(50),
                     inner_cone_angle=math.radians(30), name="second")


def point_light(scene):
    """A point light (six cube faces) below the ceiling spot."""
    from wgpu_il.scene import PointLight

    spot = scene.light
    return PointLight(position=tuple(np.asarray(spot.position) - [0, 0.3, 0]),
                      intensity=spot.intensity / 4, color=(0.8, 0.9, 1.0), name="bulb")


def light_sets():
    scene = make_cornell()
    return {"two spots": [scene.light, second_spot()], "point": [point_light(scene)],
            "spot+point": [scene.light, point_light(scene)]}


def render(mode, lights, buffers=PARTS + ["hdr"], **extra):
    from wgpu_il import Renderer

    r = Renderer(*SIZE, shadows=mode, **KW, **extra)
    return r, r.render(make_cornell(), lights=lights, buffers=buffers)


def assert_same_blocked(got, ref, what):
    """The exact structures' tolerance of the single-light tests (test_lightmap.py
    test_frame_equals_brute_force): the same segments traced, the blocked light equal up to
    float rounding, and so the image."""
    assert got.stats["segments_traced"] == ref.stats["segments_traced"], what
    for name in ("shadow.blocked", "hdr"):
        a, b = got.buffers[name][..., :3], ref.buffers[name][..., :3]
        print(f"  {what} {name}: max |difference| / max {np.abs(a - b).max() / np.abs(b).max():.2g}")
        np.testing.assert_allclose(got.buffers[name][..., :3], ref.buffers[name][..., :3],
                                   rtol=1e-5, atol=1e-7, err_msg=f"{what}: {name}")


@pytest.mark.parametrize("lights", ["two spots", "point", "spot+point"])
def test_lightmap_equals_brute_force_and_grid_with_several_views(lights):
    """Two spots (2 views), a point light (6) and both kinds (7): the light maps' blocked IL
    equals brute force's and the grid's."""
    chosen = light_sets()[lights]
    _, brute = render("brute", chosen)
    _, grid = render("grid", chosen)
    views = 2 if lights == "two spots" else 6 if lights == "point" else 7
    assert brute.stats["light_views"] == views
    blocked = brute.buffers["shadow.blocked"][..., :3]
    assert blocked.sum() > 0.01 * brute.buffers["il.upsampled"][..., :3].sum()  # can fail
    assert_same_blocked(grid, brute, "grid")
    for mode in LIGHTMAPS:
        r, f = render(mode, chosen)
        assert f.stats["lightmap_views"] == views and f.stats["lightmap_rebuilds"] == 0
        assert len({id(c.structure) for c in r.frame_context.light_views}) == views
        assert_same_blocked(f, brute, mode)
        print(f"{lights} {mode}: {views} maps, {f.stats['lightmap_nodes']} nodes in all, "
              f"{f.stats['segments_traced']} segments, blocked IL sum {blocked.sum():.4f}")


@pytest.mark.parametrize("mode", LIGHTMAPS)
def test_each_view_builds_its_own_map_before_its_trace(mode):
    """Each view's map holds exactly the lists of that light's map rendered alone (its own
    projection: not the first view's); the build is recorded in the light loop, once per view
    and right before that view's blocked IL, while the grid is built once before the loop."""
    a, b = light_sets()["two spots"]
    r, _ = render(mode, [a, b], buffers=())
    views = r.frame_context.light_views
    for view, light in zip(views, (a, b)):
        _, alone = render(mode, [light], buffers=["lightmap.occupancy"])
        np.testing.assert_array_equal(view.structure.occupancy(),
                                      alone.buffers["lightmap.occupancy"])
        assert view.structure.read_state()["nodes"] == alone.stats["lightmap_nodes"]
    assert not np.array_equal(views[0].structure.occupancy(), views[1].structure.occupancy())
    if r.timer.enabled:
        timed = [n for n in r.timer.names if n in ("lightmap_build", "blocked")]
        assert timed == ["lightmap_build", "blocked"] * 2, r.timer.names
        grid, _ = render("grid", [a, b], buffers=())
        timed = [n for n in grid.timer.names if n in ("grid_build", "blocked")]
        assert timed == ["grid_build", "blocked", "blocked"], grid.timer.names
    # beyond the max_il_lights budget a view traces nothing: it gets no map, nor a build
    with pytest.warns(UserWarning, match="max_il_lights=1: 1 of 2 lights"):
        budget, f = render(mode, [a, b], buffers=(), max_il_lights=1)
    assert f.stats["lightmap_views"] == 1 and len(budget.frame_structures(budget.frame_context)) == 1
    if budget.timer.enabled:
        assert budget.timer.names.count("lightmap_build") == 1


@pytest.mark.parametrize("lights", ["two spots", "spot+point"])
def test_lightmap_lights_together_are_the_sum_of_each_alone(lights):
    """Superposition with the light map: direct, IL and blocked IL of the lights together equal
    the sums of each light rendered alone (its map then being view 0's instance)."""
    from wgpu_il import Renderer

    chosen = light_sets()[lights]
    scene = make_cornell()
    # each view traced as if alone (the shared budget thins a view by its share of the frame's
    # lights: tests/test_trace_budget.py)
    r = Renderer(*SIZE, shadows="lightmap", trace_budget="per-light", **KW)
    alone = [r.render(scene, lights=[x], buffers=PARTS).buffers for x in chosen]
    together = r.render(scene, lights=chosen, buffers=PARTS).buffers
    for part in PARTS:
        summed = sum(f[part][..., :3] for f in alone)
        scale = np.abs(summed).max()
        assert scale > 0, part
        rel = np.abs(together[part][..., :3] - summed).max() / scale
        print(f"{lights} {part}: max |together − Σ alone| / max {rel:.2g}")
        assert rel < 1e-5, (part, rel)
    for f in alone:  # every light blocks some of its IL: none was traced through nothing
        assert f["shadow.blocked"][..., :3].sum() > 0


def pool_between_the_views():
    """The two spots' node counts (the ceiling spot's map needs fewer) and a node_capacity
    between them: only the second view's pool overflows."""
    lights = light_sets()["two spots"]
    r, normal = render("lightmap", lights)
    first, second = (c.structure.last_state["nodes"] for c in r.frame_context.light_views)
    assert first < second, (first, second)
    return lights, normal, (first + second) // 2


def test_overflow_in_the_second_view_grows_that_pool_and_rerenders():
    """render(): node_capacity fits view 1's map but not view 2's. That overflow is noticed,
    view 2's pool (only) grows, the frame is re-rendered: bit-identical to the estimated pool's."""
    lights, normal, capacity = pool_between_the_views()
    r, tiny = render("lightmap", lights, node_capacity=capacity)
    first, second = (c.structure for c in r.frame_context.light_views)
    assert first.rebuilds == 0 and first.capacity == capacity
    assert second.rebuilds == 1 and second.capacity >= 1.25 * second.last_state["nodes"] > capacity
    assert tiny.stats["lightmap_rebuilds"] == 1
    assert tiny.stats["lightmap_nodes"] == normal.stats["lightmap_nodes"]
    for name in PARTS + ["hdr"]:
        np.testing.assert_array_equal(tiny.buffers[name], normal.buffers[name], err_msg=name)


def test_overflow_in_the_second_view_in_flight_is_flagged_and_recovered():
    """frames(): the pipelined loop copies every view's state block into its ring slot. Live
    (recover="flag"): the frames recorded before the first was collected come back flagged,
    view 2's pool grows, the frames after are complete and equal render()'s. Offscreen
    (recover="rerender"): every frame equals render()'s."""
    from wgpu_il import Renderer

    lights, normal, capacity = pool_between_the_views()
    scene = make_cornell()
    live = Renderer(*SIZE, shadows="lightmap", node_capacity=capacity, **KW)
    frames = list(live.frames(scene, [(None, lights)] * 5, depth=2, recover="flag"))
    flagged = [f.stats["overflowed"] for f in frames]
    assert flagged[0] and not any(flagged[2:]), flagged
    for f in frames[2:]:
        np.testing.assert_array_equal(f.color, normal.color)
        assert f.stats["lightmap_nodes"] == normal.stats["lightmap_nodes"]
    first, second = (c.structure for c in live.frame_context.light_views)
    assert first.rebuilds == 0 and second.rebuilds >= 1 and second.capacity > capacity

    offscreen = Renderer(*SIZE, shadows="lightmap", node_capacity=capacity, **KW)
    frames = list(offscreen.frames(scene, [(None, lights)] * 3, depth=2, recover="rerender"))
    assert frames[0].stats.get("rerendered")
    for f in frames:
        np.testing.assert_array_equal(f.color, normal.color)
