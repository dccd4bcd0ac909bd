"""The second indirect bounce (bounces=2, passes/bounce2.py): the GPU's secondary VPLs, their dense
list and its gather against the numpy mirror (reference/bounce2.py) on fresh random scenes, the
list's count in Frame.stats with frames in flight too (carried in the frame loop's slot with
the other counters, no read-back buffer of its own); the radiometry
pinned on a uniformly lit floor and wall (the flux of the tiles = ρ·E1·area, the wall's E2 =
the floor's form-factor integral); bounces=1 bit-identical; settings refused in one line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_indirect import random_scene, seeds, vpl_buffers

from wgpu_il.errors import SettingsError
from wgpu_il.reference import bounce2 as ref


def _first_bounce(frame):
    """The shadowed first-bounce irradiance the secondary VPLs re-emit (before E2 is added)."""
    e1 = frame.buffers["bounce2.first"][..., :3]
    if "shadow.blocked" in frame.buffers:
        e1 = e1 - frame.buffers["shadow.blocked"][..., :3]
    return np.maximum(e1, 0)


@pytest.mark.parametrize("grid, shadows", [(4, "off"), (3, "grid")])
def test_secondary_vpls_and_gather_match_numpy(grid, shadows):
    """bounce2.* (2G×G) = the numpy tiles of the frame's own G-buffer and first bounce; the
    VPL list = the map's VPLs, bit for bit, in row-major slot order, and nothing past its count
    (poison mode: a gather reading past the count would add NaN); the ¼-res E2 = the numpy gather of that list;
    il.upsampled = first bounce + upsampled E2; the frame again is bit-identical."""
    from wgpu_il import Renderer

    for seed in seeds(1):
        scene = random_scene(seed)
        renderer = Renderer(40, 30, bounces=2, bounce2_grid=grid, shadows=shadows, rsm_size=64,
                            poison=True)
        frame = renderer.render(scene)
        b = frame.buffers
        got = vpl_buffers(frame, "bounce2")
        assert got[0].shape[:2] == (grid, 2 * grid)
        ties = {}
        want = ref.secondary_vpls(b["gbuffer.position"], b["gbuffer.normal"],
                                  b["gbuffer.albedo"], _first_bounce(frame), scene.camera, grid,
                                  ties)
        # a group's position is its pixel nearest its mean: where two pixels tie (to float32
        # rounding; seed 1960118423 has one), the GPU's pick must be one of them
        for slot, candidates in ties.items():
            picked = got[0][slot][:3]
            if len(candidates) > 1 and np.abs(candidates - picked).max(-1).min() < 1e-5:
                want[0][slot][:3] = picked
        # a tile's split may hang on a float32 rounding (near-tied brightest pixels, a normal at
        # the split cosine): its two groups' total is the same either way, so compare that first
        total_got = got[2][:, :grid] + got[2][:, grid:]
        total_want = want[2][:, :grid] + want[2][:, grid:]
        np.testing.assert_allclose(total_got, total_want, rtol=2e-4, atol=1e-7,
                                   err_msg=f"tile flux + area, seed={seed}")
        same = np.tile((got[0][..., 3] == want[0][..., 3])[:, :grid]
                       & (got[0][..., 3] == want[0][..., 3])[:, grid:], (1, 2))
        assert same.mean() > 0.8, f"seed={seed}: tiles split differently: {np.argwhere(~same)}"
        for name, g, w in zip(("position", "flux"), (got[0], got[2]), (want[0], want[2])):
            np.testing.assert_allclose(g[same], w[same], rtol=2e-4, atol=1e-6,
                                       err_msg=f"bounce2.{name} seed={seed}")
        lit = same & (want[0][..., 3] != 0)
        np.testing.assert_allclose(got[1][lit][:, :3], want[1][lit][:, :3], atol=1e-4)
        listed = ref.vpl_list(*got)
        count = frame.stats["bounce2_vpls"]
        assert count == len(listed[0]) > 0
        assert count < 2 * grid * grid, f"seed={seed}: no empty slot to skip, the check is idle"
        for name, w in zip(("position", "normal", "flux"), listed):
            packed = b[f"bounce2.list_{name}"].reshape(-1, 4)  # VPL i at texel i, row-major
            np.testing.assert_array_equal(packed[:count], w, err_msg=f"list {name}, seed={seed}")
            assert np.isnan(packed[count:]).all(), f"list {name} written past its count"
        low = b["bounce2.lowres"].shape[1::-1]
        assert frame.stats["bounce2_vpl_slots"] == low[0] * low[1] * count
        e2 = ref.gather(b["gbuffer.position"], b["gbuffer.normal"], *listed, low)
        lowres = b["bounce2.lowres"][..., :3]
        assert not np.isnan(lowres).any(), f"bounce2.lowres unwritten (seed={seed})"
        err = np.abs(lowres - e2) / (np.abs(e2) + 1e-4 * np.abs(e2).max())
        print(f"seed={seed}: {int((want[0][..., 3] != 0).sum())} VPLs, E2 max rel. error "
              f"{err.max():.2e}, E2/E1 {e2.mean() / max(_first_bounce(frame).mean(), 1e-30):.3f}")
        assert err.max() < 1e-3 and e2.max() > 0, f"seed={seed}"
        added = b["il.upsampled"][..., :3] - b["bounce2.first"][..., :3]
        assert added.min() >= -1e-6 and added.max() > 0
        again = renderer.render(scene, buffers=["bounce2.lowres"])
        assert np.array_equal(again.buffers["bounce2.lowres"], b["bounce2.lowres"])
        assert np.array_equal(again.image, frame.image) and np.array_equal(again.color, frame.color)


def test_vpl_count_of_each_frame_in_flight():
    """Frames in flight (Renderer.frames, depth 3) each report their own list's count: a camera
    that moves from frame to frame changes it, and each equals render()'s for that camera."""
    from wgpu_il import Camera, Renderer

    scene = _corner_scene()
    cameras = [Camera.look_at((x, 1.6, 3.2), (0, 0.55, -0.3), yfov_degrees=60)
               for x in (0.0, 2.5, -2.5, 4.0)]
    renderer = Renderer(48, 40, bounces=2, bounce2_grid=8, shadows="off", rsm_size=64)
    alone = [renderer.render(scene, camera=c, buffers=()).stats["bounce2_vpls"] for c in cameras]
    piped = [f.stats["bounce2_vpls"] for f in renderer.frames(scene, [(c, None) for c in cameras],
                                                              depth=3, read_image=False)]
    print(f"VPLs per frame: {alone}")
    assert piped == alone and len(set(alone)) > 1


#: Frame.stats keys only the frame loop sets (its bookkeeping, not the frame's counters)
LOOP_ONLY_STATS = ("frame_index", "overflowed", "submit_ms")


def test_counters_of_frames_in_flight_travel_in_their_slot():
    """The second bounce's VPL count travels in the frame loop's slot with the other counters
    (frame/counters.py): frames in flight (depth 3, 2 and 1, a camera and a spot light that move, so
    the count changes from frame to frame; indirect shadows on, so the blocked pass's counters
    and the grid's state block share the region) report every stat render() gives for the
    same frame, and no pass keeps a read-back buffer of its own (a per-frame one would grow
    with the frames in flight)."""
    import wgpu

    from wgpu_il import Camera, Renderer, SpotLight

    scene = _corner_scene()
    requests = [(Camera.look_at((x, 1.6, 3.2), (0, 0.55, -0.3), yfov_degrees=60),
                 SpotLight.look_at((-x / 2, 1.5, 0.5), (x / 4, 0, -0.5 * (i % 2)), intensity=1.0))
                for i, x in enumerate((0.0, 2.5, -2.5, 4.0, 1.0))]
    kw = dict(bounces=2, bounce2_grid=8, shadows="grid", rsm_size=32, kernel=5, vpl_level=0)
    renderer = Renderer(40, 32, **kw)
    expected = [renderer.render(scene, camera=c, light=light, buffers=()).stats
                for c, light in requests]
    counts = [st["bounce2_vpls"] for st in expected]
    print(f"VPLs per frame: {counts}")
    assert len(set(counts)) > 2, counts
    for depth in (3, 2, 1):
        got = [f.stats for f in renderer.frames(scene, requests, depth=depth, read_image=False)]
        assert len(got) == len(expected)
        for i, (a, b) in enumerate(zip(got, expected)):
            assert not a["overflowed"]
            a = {k: v for k, v in a.items() if k not in LOOP_ONLY_STATS}
            assert a == b, f"depth {depth}, frame {i}: {set(a.items()) ^ set(b.items())}"
    readback = [(where, buf) for p in renderer._pass_cache.values()
                for where, buf in _buffers_in(p, type(p).__name__)
                if buf.usage & wgpu.BufferUsage.MAP_READ]
    assert not readback, readback


def _buffers_in(obj, where, depth=4):
    """(where, buffer) of every GPU buffer `obj` (a pass) holds: in its attributes, its
    sub-passes' (the gather's compaction) and the containers they hold."""
    import wgpu

    from wgpu_il.passes.base import Pass

    if isinstance(obj, wgpu.GPUBuffer):
        yield where, obj
    elif depth and isinstance(obj, Pass):
        for name, value in vars(obj).items():
            yield from _buffers_in(value, f"{where}.{name}", depth - 1)
    elif depth and isinstance(obj, (dict, list, tuple)):
        values = obj.values() if isinstance(obj, dict) else obj
        for i, value in enumerate(values):
            yield from _buffers_in(value, f"{where}[{i}]", depth - 1)


def _corner_scene():
    """A 2×2 m floor (y = 0, x, z ∈ [−1, 1]) and a 2×2 m wall (z = −1, y ∈ [0, 2]) of albedo
    0.5, both wholly in view."""
    from wgpu_il import Camera, Material, Mesh, Scene, SpotLight

    floor = Mesh("floor", positions=[[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]],
                 indices=[[0, 2, 1], [0, 3, 2]])
    wall = Mesh("wall", positions=[[-1, 0, -1], [1, 0, -1], [1, 2, -1], [-1, 2, -1]],
                indices=[[0, 1, 2], [0, 2, 3]])
    camera = Camera.look_at((0, 1.6, 3.2), (0, 0.55, -0.3), yfov_degrees=60)
    light = SpotLight.look_at((0, 1.5, 0.5), (0, 0, 0), intensity=1.0)
    return Scene([floor, wall], [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], [light],
                 name="corner")


def test_uniform_floor_lights_the_wall_by_its_form_factor():
    """With E1 = 1 W/m² written everywhere, every tile re-emits ρ·E1·(its visible area): the
    VPLs' flux sums to ρ·E1·(4 + 4 m²), and the wall's E2 (¼ res) is the floor's: M/π ∫ cos
    cos / r² dA with M = ρ·E1 = 0.5 (the wall's own, coplanar VPLs add nothing)."""
    from wgpu_il import Renderer

    scene = _corner_scene()
    renderer = Renderer(128, 128, bounces=2, bounce2_grid=32, shadows="off", rsm_size=64)
    frame = renderer.render(scene, buffers=["gbuffer.position", "gbuffer.normal"])
    # the first bounce replaced by E1 = 1 everywhere, then the second bounce's passes alone
    ctx = renderer.frame_context
    device = renderer.device
    ones = np.ones((128, 128, 4), np.float32)
    device.queue.write_texture({"texture": ctx.textures.texture("il.upsampled")}, ones,
                               {"bytes_per_row": 128 * 16, "rows_per_image": 128}, (128, 128, 1))
    from wgpu_il.gpu import resources as g
    from wgpu_il.passes.bounce2 import BOUNCE2_PASSES

    encoder = device.create_command_encoder()
    renderer.uniforms.rewind(ctx.uniform_mark)
    for p in renderer.active_passes():
        if isinstance(p, BOUNCE2_PASSES[:2]):
            p.record(encoder, ctx)
    renderer.uniforms.flush(device.queue)
    device.queue.submit([encoder.finish()])
    names = ("bounce2.flux", "bounce2.position", "bounce2.lowres")
    out = g.read_textures(device, {n: ctx.textures.texture(n) for n in names})
    flux, lowres = out["bounce2.flux"], out["bounce2.lowres"]
    area = flux[..., 3].sum()
    emitted = flux[..., 0].sum()
    print(f"visible area {area:.4f} m² (8), flux {emitted:.4f} W (4)")
    assert abs(area - 8.0) < 0.08 and abs(emitted - 4.0) < 0.04
    position, normal = frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"]
    errors, total_got, total_want = [], 0.0, 0.0
    for qx, qy, x, n in ref.lowres_receivers(position, normal, lowres.shape[1::-1]):
        if n[2] < 0.99 or x[1] < 0.25 or abs(x[0]) > 0.75:
            continue  # the wall, away from the corner and its sides (the disk's cosines)
        want = ref.plate_irradiance(0.5, x, n, (-1, 0, -1), (0, 0, 2), (2, 0, 0), samples=200)
        got = float(lowres[qy, qx, 0])
        errors.append(got / want - 1)
        total_got, total_want = total_got + got, total_want + want
    errors = np.abs(errors)
    print(f"{len(errors)} wall receivers: energy {total_got / total_want:.4f}, "
          f"mean |error| {errors.mean():.4f}, max {errors.max():.4f}")
    assert len(errors) > 100
    assert abs(total_got / total_want - 1) < 0.03 and errors.max() < 0.08


def test_plate_irradiance_is_the_closed_form():
    """The analytic case's quadrature against a closed form: a receiver facing a parallel
    a×b rectangle at distance c above its corner (Howell's catalogue, B-3: differential element
    to a parallel rectangle), to 0.1 %."""
    a, b, c = 1.0, 1.0, 0.5  # rectangle a × b, receiver above its corner at distance c
    x, y = a / c, b / c
    closed = (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
              + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / (2 * math.pi)
    got = ref.plate_irradiance(1.0, (0, 0, c), (0, 0, -1), (0, 0, 0), (a, 0, 0), (0, b, 0),
                               samples=400)
    assert abs(got / closed - 1) < 1e-3


def test_one_bounce_is_bit_identical_and_two_add_light():
    """bounces=1 is the frame without the second bounce's passes, bit for bit, also after a
    renderer ran bounces=2; bounces=2 only adds light, and with two lights (summed first)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    renderer = Renderer(48, 40, rsm_size=64)
    one = renderer.render(scene, buffers=["indirect"])
    assert not any(p.name.startswith("bounce2") for p in renderer.active_passes())
    renderer.configure(bounces=2)
    two = renderer.render(scene, buffers=["indirect"])
    renderer.configure(bounces=1)
    again = renderer.render(scene, buffers=["indirect"])
    assert np.array_equal(one.color, again.color) and np.array_equal(one.image, again.image)
    gained = two.buffers["indirect"][..., :3].sum() / one.buffers["indirect"][..., :3].sum()
    print(f"indirect with the second bounce: {gained:.3f}× the first's")
    assert np.all(two.color >= one.color - 1e-4) and 1.05 < gained < 2.0
    light = scene.lights[0]
    lights = Renderer(48, 40, rsm_size=64, bounces=2).render(
        scene, lights=[light, light], buffers=["il.upsampled", "bounce2.first"])
    added = lights.buffers["il.upsampled"][..., :3] - lights.buffers["bounce2.first"][..., :3]
    assert added.min() >= -1e-5 and added.sum() > 0


def test_frames_of_several_views_do_not_carry_the_last_second_bounce():
    """With several light views the second bounce's upsampler (a FarUpsamplePass) was also
    recorded in the views' upsampling, before this frame's second bounce: it added the last
    frame's into il.upsampled, and a reused renderer's repeated frame crept 4–9 % brighter.
    The same frame again is a fresh renderer's, bit for bit."""
    from wgpu_il import Renderer, SpotLight
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    lights = [SpotLight.look_at([0, 0.45, 0.1], [0, 0, 0]),
              SpotLight.look_at([0.1, 0.45, 0.1], [0, 0, 0])]
    kw = dict(rsm_size=32, kernel=3, shadows="off", bounces=2)
    fresh = Renderer(32, 24, **kw).render(scene, lights=lights, buffers=()).color
    reused = Renderer(32, 24, **kw)
    for _ in range(3):
        np.testing.assert_array_equal(reused.render(scene, lights=lights, buffers=()).color, fresh)


@pytest.mark.parametrize("changes, words", [({"bounces": 3}, "bounces must be 1 or 2"),
                                            ({"bounces": True}, "bounces must be an integer"),
                                            ({"bounce2_grid": 0}, "bounce2_grid must be in 1..64"),
                                            ({"bounce2_grid": 65}, "bounce2_grid must be in"),
                                            ({"bounces": 2, "bounce2_grid": 1, "width": 1200,
                                              "height": 1000}, "tiles of a 1200×1000 image"),
                                            # 2^20 - 1 pixels: 4·16384 + 24 loop iterations a
                                            # lane, past lavapipe's 65,535 (misplaced VPLs)
                                            ({"bounces": 2, "bounce2_grid": 1, "width": 1023,
                                              "height": 1025}, "at most 1048128")])
def test_bad_settings_are_one_line(changes, words):
    from wgpu_il.settings import RenderSettings

    with pytest.raises(SettingsError, match=words) as info:
        RenderSettings(**changes)
    assert "\n" not in str(info.value)


def test_the_largest_tile_is_within_the_loop_limit():
    """BOUNCE2_MAX_TILE is the largest tile whose lanes stay within lavapipe's 65,535 loop
    iterations (4 loops of ⌈tile/64⌉ and 4 reductions of 6, bounce2_vpls.wgsl); a tile that
    large is accepted, and so is any tile with the IL off (no second bounce runs)."""
    from wgpu_il.settings import BOUNCE2_MAX_TILE, RenderSettings

    def iterations(tile):
        return 4 * -(-tile // 64) + 24

    assert iterations(BOUNCE2_MAX_TILE) <= 65535 < iterations(BOUNCE2_MAX_TILE + 1)
    RenderSettings(width=1024, height=BOUNCE2_MAX_TILE // 1024, bounces=2, bounce2_grid=1)
    RenderSettings(width=1023, height=1025, bounces=2, bounce2_grid=1, il="off")
