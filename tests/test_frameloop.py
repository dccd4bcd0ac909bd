"""Frames in flight (issue 14): the pipelined loop's frames against single render() calls, late
shadow checks on a deliberate pool overflow, frame bookkeeping, and a bounded read-back ring."""

import dataclasses

import numpy as np
import pytest

from wgpu_il.frame.loop import FrameLoop, FrameRequest
from wgpu_il.scene import Camera
from wgpu_il.scenes.builtins import make_cornell, make_occluder

pytestmark = pytest.mark.gpu

SMALL = dict(rsm_size=32, kernel=5, vpl_level=0)


def moving_requests(scene, count):
    """A camera that dollies and a light that swings: every frame differs."""
    cam, light = scene.camera, scene.light
    target = cam.position + cam.forward
    out = []
    for i in range(count):
        eye = cam.position + np.array([0.04 * i, 0.02 * i, 0.0])
        camera = Camera.look_at(eye, target, yfov_degrees=np.degrees(cam.yfov))
        moved = dataclasses.replace(light, position=light.position + np.array([0.03 * i, 0, 0]))
        out.append(FrameRequest(camera=camera, light=moved))
    return out


@pytest.mark.parametrize("shadows,direct", [("off", "map"), ("grid", "map"), ("bvh", "map"),
                                            ("auto", "map"), ("off", "traced"), ("bvh", "traced")])
def test_pipelined_frames_equal_single_renders(shadows, direct):
    """Frames in flight (depth 3) are bit for bit the frames render() gives one at a time, for a
    moving camera and light, with and without indirect shadows (grid, BVH, the "auto" alias) and
    traced direct shadows; timings and stats (the late-checked counters) follow along."""
    from wgpu_il import Renderer

    scene = make_cornell()
    requests = moving_requests(scene, 5)
    kw = dict(shadows=shadows, direct_shadows=direct, **SMALL)
    single = Renderer(40, 32, **kw)
    expected = [single.render(scene, q.camera, q.light, buffers=()) for q in requests]
    piped = Renderer(40, 32, **kw)
    got = list(piped.frames(scene, requests, depth=3))
    assert len(got) == len(expected)
    for i, (a, b) in enumerate(zip(got, expected)):
        np.testing.assert_array_equal(a.color, b.color, err_msg=f"frame {i}")
        np.testing.assert_array_equal(a.image, b.image, err_msg=f"frame {i}")
        assert a.stats["frame_index"] == i and not a.stats["overflowed"]
        assert set(a.timings) == set(b.timings)
        if shadows != "off":
            assert a.stats["segments_traced"] == b.stats["segments_traced"] > 0
            for key in ("grid_nodes", "bvh_max_walk", "shadow_structure"):
                assert a.stats.get(key) == b.stats.get(key), key
    # consecutive frames differ: the comparison would notice frames swapped in the ring
    assert not np.array_equal(got[0].color, got[-1].color)


def test_timings_belong_to_their_frame():
    """Alternating shadows on/off between frames in flight: only the frames recorded with
    shadows carry the blocked pass's timing and the trace's statistics."""
    from wgpu_il import Renderer

    scene = make_cornell()
    r = Renderer(40, 32, **SMALL)
    loop = FrameLoop(r, depth=3, read_image=False)
    on = []
    frames = []
    for i in range(6):
        if len(loop.pending) == loop.depth:
            frames.append(loop.collect())
        r.configure(shadows="grid" if i % 2 else "off")
        on.append(i % 2 == 1)
        loop.submit(scene)
    frames += loop.drain()
    assert [f.stats["frame_index"] for f in frames] == list(range(6))
    for f, shadows in zip(frames, on):
        assert ("segments_traced" in f.stats) == shadows
        if r.timer.enabled:
            assert ("blocked" in f.timings) == shadows


def test_shadow_structure_stats_follow_each_frames_settings():
    """shadows switched between "auto" and "grid" while frames are in flight: a frame names the
    structure "auto" picked (and why) when its own settings were "auto", as render() does,
    whatever the renderer's settings are when it is collected (before: none of the "auto"
    frames did, and the "grid" frame after one did)."""
    from wgpu_il import Renderer

    scene = make_cornell()
    r = Renderer(24, 16, rsm_size=16, kernel=3, vpl_level=0)
    loop = FrameLoop(r, depth=2, read_image=False)
    modes = ["auto", "grid", "auto", "bvh"]
    frames = []
    for mode in modes:
        if len(loop.pending) == loop.depth:
            frames.append(loop.collect())
        r.configure(shadows=mode)
        loop.submit(scene)
    frames += loop.drain()
    for mode, f in zip(modes, frames):
        assert ("shadow_structure" in f.stats) == (mode == "auto"), mode
        assert ("shadow_structure_why" in f.stats) == (mode == "auto"), mode
    assert frames[0].stats["shadow_structure"] == "grid"  # a small scene on lavapipe


def test_structure_and_emissive_stats_are_each_frames_own():
    """`grid` and `emissive_vpls` changed between frames in flight (cornell_lamp, grid shadows):
    each frame reports its own grid N and emissive VPL count, as render() does, not those of
    the frame recorded after it (before: frame 0 said N 16 and 64 VPLs, frame 1 N 8 and 16)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell_lamp

    scene = make_cornell_lamp()
    changes = [dict(grid=8, emissive_vpls=16), dict(grid=16, emissive_vpls=64),
               dict(grid=8, emissive_vpls=16)]
    kw = dict(rsm_size=16, kernel=3, vpl_level=0, shadows="grid")
    r, single = Renderer(24, 16, **kw), Renderer(24, 16, **kw)
    loop = FrameLoop(r, depth=2, read_image=False)
    frames, expected = [], []
    for change in changes:
        if len(loop.pending) == loop.depth:
            frames.append(loop.collect())
        r.configure(**change)
        loop.submit(scene)
        single.configure(**change)
        expected.append(single.render(scene, buffers=(), read_image=False))
    frames += loop.drain()
    for i, (a, b) in enumerate(zip(frames, expected)):
        for key in ("grid", "emissive_vpls", "grid_nodes", "shadow_offset", "segments_traced"):
            assert a.stats[key] == b.stats[key], (i, key)
    assert [f.stats["grid"] for f in frames] == [8, 16, 8]


def test_pool_overflow_in_flight_is_flagged_and_recovered():
    """A 16-node pool overflows in the first frames in flight. Live (recover="flag"): those
    frames come back flagged, the pool grows, later frames are complete and equal render()'s.
    Offscreen (recover="rerender"): no frame is wrong, every one equals render()'s."""
    from wgpu_il import Renderer

    scene = make_occluder()
    kw = dict(rsm_size=32, kernel=5, vpl_level=0, shadows="grid")
    reference = Renderer(48, 40, **kw).render(scene, buffers=())

    live = Renderer(48, 40, node_capacity=16, **kw)
    frames = list(live.frames(scene, [None] * 6, depth=3, recover="flag"))
    flagged = [f.stats["overflowed"] for f in frames]
    assert flagged[0] and not any(flagged[3:]), flagged
    for f in frames[3:]:
        np.testing.assert_array_equal(f.color, reference.color)
    assert live.grid_pass.capacity >= 1.25 * frames[-1].stats["grid_nodes"] > 16

    offscreen = Renderer(48, 40, node_capacity=16, **kw)
    frames = list(offscreen.frames(scene, [None] * 4, depth=2, recover="rerender"))
    assert frames[0].stats.get("rerendered")
    for f in frames:
        np.testing.assert_array_equal(f.color, reference.color)


@pytest.mark.parametrize("recover", ["rerender", "flag"])
def test_overflow_in_flight_keeps_render_stats(recover):
    """shadows="auto" (the grid here) with a 16-node pool overflowing in all 3 frames in flight:
    the pool grows once, so every frame reports render()'s grid_rebuilds (1), and a re-rendered
    frame still names the structure "auto" picked and why (it ran with the auto settings, not
    the resolved ones)."""
    from wgpu_il import Renderer

    scene = make_occluder()
    kw = dict(rsm_size=32, kernel=5, vpl_level=0, shadows="auto", node_capacity=16)
    single = Renderer(32, 24, **kw)
    expected = [single.render(scene, buffers=()) for _ in range(4)]
    got = list(Renderer(32, 24, **kw).frames(scene, [None] * 4, depth=3, recover=recover))
    assert [f.stats["overflowed"] for f in got] == [True] * 3 + [False]
    for i, (a, b) in enumerate(zip(got, expected)):
        for key in ("shadow_structure", "shadow_structure_why", "grid_rebuilds",
                    "grid_capacity"):
            assert a.stats.get(key) == b.stats[key], (i, key)
        if recover == "rerender" or i == 3:
            np.testing.assert_array_equal(a.color, b.color, err_msg=f"frame {i}")


def test_overflow_in_flight_with_temporal_equals_render_sequence():
    """temporal=0.5, a moving camera and light, a 16-node pool overflowing in the first 3
    frames in flight (recover="rerender"): every frame is bit for bit the frame of render()
    called once per request. Before, the re-rendered frame 0 blended frame 2's history (rel.
    RMSE 0.0086 against render()'s) and frame 3 that of the re-rendered frame 0 (0.012)."""
    from wgpu_il import Renderer

    scene = make_occluder()
    requests = moving_requests(scene, 5)
    kw = dict(rsm_size=32, kernel=5, vpl_level=0, shadows="grid", node_capacity=16,
              temporal=0.5)
    single = Renderer(32, 24, **kw)
    expected = [single.render(scene, q.camera, q.light, buffers=()) for q in requests]
    loop = FrameLoop(Renderer(32, 24, **kw), depth=3)
    got = list(loop.run(scene, requests))
    assert [f.stats.get("rerendered", False) for f in got] == [True] * 3 + [False] * 2
    assert [f.stats["frame_index"] for f in got] == list(range(5)) and loop.collected == 5
    for i, (a, b) in enumerate(zip(got, expected)):
        np.testing.assert_array_equal(a.color, b.color, err_msg=f"frame {i}")


@pytest.mark.parametrize("depth", [2, 3])
def test_a_long_sequence_goes_on_after_a_temporal_re_render(depth):
    """After an overflow with the temporal filter, the frames in flight are re-rendered and
    wait in `ready`; run() then submitted until the ring was full, collected one of the ready
    ones (which frees no slot) and the next submit raised "the ring is full". Every request
    comes out, each render()'s frame of the same sequence."""
    from wgpu_il import Renderer

    scene = make_occluder()
    requests = moving_requests(scene, 3 * depth + 2)
    kw = dict(rsm_size=32, kernel=5, vpl_level=0, shadows="grid", node_capacity=16,
              temporal=0.5)
    single = Renderer(32, 24, **kw)
    expected = [single.render(scene, q.camera, q.light, buffers=()) for q in requests]
    loop = FrameLoop(Renderer(32, 24, **kw), depth=depth)
    got = list(loop.run(scene, requests))
    assert any(f.stats.get("rerendered", False) for f in got)
    assert [f.stats["frame_index"] for f in got] == list(range(len(requests)))
    for i, (a, b) in enumerate(zip(got, expected)):
        np.testing.assert_array_equal(a.color, b.color, err_msg=f"frame {i}")


def test_ring_stays_bounded():
    """120 pipelined frames: the read-back ring holds depth slots whatever the frame count,
    and the device's live buffer count does not grow (from frame 20 to frame 119: a ring that
    grew per frame, or per lap of its depth-3 slots, grows by dozens over those 99 frames; the
    300 frames this ran before took ~8 s on lavapipe)."""
    from wgpu_il import Renderer

    scene = make_cornell()
    r = Renderer(16, 16, rsm_size=16, kernel=3, vpl_level=0, shadows="grid")
    loop = FrameLoop(r, depth=3, buffers=["direct"], read_image=True)
    counts = []
    for i, _ in enumerate(loop.run(scene, [None] * 120)):
        if i in (20, 119):
            counts.append((loop.buffer_count(), loop.buffer_bytes()))
    # one buffer per slot: counters and timestamps, then hdr, display and direct (16 rows each)
    assert counts[0] == counts[1] and counts[0][0] == 3
    assert counts[0][1] == 3 * (4352 + 16 * (256 + 256 + 256))
    assert loop.collected == 120 and not loop.pending
    assert loop.wall_fps() > 0


@pytest.mark.parametrize("shadows", ["off", "bvh"])
def test_traced_direct_checks_read_the_frames_own_counters(shadows):
    """The traced direct shadows' checks of a frame in flight read that frame's copies of the
    cut-trace counter and of the BVH state block (not the buffers, which later frames overwrite):
    a copy saying a trace was cut short raises DeviceLimitError (never a silently lit pixel), and
    the BVH's max walk is the copy's."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.frame.counters import state_key

    scene = make_cornell()
    r = Renderer(24, 16, shadows=shadows, direct_shadows="traced", **SMALL)
    loop = FrameLoop(r, depth=2)
    frame = loop.submit(scene)
    counters, bvh_state = frame.counters, state_key(frame.ctx.direct_bvh)
    direct = frame.direct[0].stats_key
    assert direct in counters and bvh_state in counters
    states = [key for key in counters.offsets if isinstance(key, tuple) and key[0] == "state"]
    # one BVH for both (bvh): its state block is copied once; off: the direct shadows' alone
    assert states == [bvh_state]
    small = np.zeros(counters.end, np.uint8)
    counters.words(small, bvh_state)[0] = 7  # max_walk of the frame's copy
    loop._late_direct_check(frame, small)
    assert frame.ctx.direct_bvh.last_state["max_walk"] == 7
    counters.words(small, direct)[0] = 3
    with pytest.raises(DeviceLimitError, match="3 pixels"):
        loop._late_direct_check(frame, small)
    assert frame.ctx.direct_bvh.late_state is None  # set only for the check
    out = loop.collect()  # the real copies: complete, and the walk render() measures
    assert not out.stats["overflowed"]
    walk = frame.ctx.direct_bvh.last_state["max_walk"]
    r.render(scene, buffers=())
    assert walk == frame.ctx.direct_bvh.last_state["max_walk"] != 7


def test_traced_direct_checks_every_light_kind(monkeypatch):
    """direct_shadows="traced" with a spot and a point light: each light kind has its own
    DirectTracedPass (its own shader, its own cut-trace counter). Every one is carried in the
    frame's counters and checked (a cut-short count in the point light's raises, in render()
    and in frames()), and each is cleared by the frame (a stale count does not raise)."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.passes.direct_traced import DirectTracedPass
    from wgpu_il.scene import PointLight

    scene = make_cornell()
    lights = [scene.light, PointLight(position=np.array([0.1, 0.45, 0.1]), intensity=0.5)]
    r = Renderer(24, 16, shadows="off", direct_shadows="traced", **SMALL)
    r.render(scene, lights=lights, buffers=())
    directs = {p.light_kind_key[0]: p for p in r._pass_cache.values()
               if isinstance(p, DirectTracedPass)}
    assert set(directs) == {"spot", "point"}
    for p in directs.values():  # stale counts, from before the frame
        r.device.queue.write_buffer(p.stats, 0, np.full(4, 5, np.uint32))
    checked = []
    check = DirectTracedPass.check
    monkeypatch.setattr(DirectTracedPass, "check", lambda self, *args: (
        checked.append(self.light_kind_key[0]), check(self, *args))[1])
    r.render(scene, lights=lights, buffers=())
    assert sorted(checked) == ["point", "spot"]

    loop = FrameLoop(r, depth=2)
    frame = loop.submit(scene, FrameRequest(lights=lights))
    keys = [directs[kind].stats_key for kind in ("spot", "point")]
    assert all(key in frame.counters for key in keys) and keys[0] != keys[1]
    small = np.zeros(frame.counters.end, np.uint8)
    frame.counters.words(small, keys[1])[0] = 3
    with pytest.raises(DeviceLimitError, match="3 pixels"):
        loop._late_direct_check(frame, small)
    loop.collect()


def test_pipelined_multi_light_frames_equal_single_renders():
    """Several lights (a spot and a point light: seven light views) through frames() with
    FrameRequest(lights=[...]) are bit for bit render(lights=[...]); the single-light form
    (light=) and a list passed as light= give the same frames."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight

    scene = make_cornell()
    point = PointLight(position=np.array([0.1, 0.45, 0.1]), intensity=0.5)
    requests = [FrameRequest(camera=q.camera, lights=[q.light, point])
                for q in moving_requests(scene, 3)]
    kw = dict(shadows="grid", **SMALL)
    single = Renderer(40, 32, **kw)
    expected = [single.render(scene, q.camera, lights=q.lights, buffers=()) for q in requests]
    assert expected[0].stats["light_views"] == 7 and expected[0].stats["lights"] == 2
    got = list(Renderer(40, 32, **kw).frames(scene, requests, depth=3))
    as_light = [FrameRequest(camera=q.camera, light=q.lights) for q in requests]
    got_list = list(Renderer(40, 32, **kw).frames(scene, as_light, depth=2))
    for i, (a, b, c) in enumerate(zip(got, expected, got_list)):
        np.testing.assert_array_equal(a.color, b.color, err_msg=f"frame {i}")
        np.testing.assert_array_equal(c.color, b.color, err_msg=f"frame {i}")
        assert a.stats["light_views"] == 7
    assert not np.array_equal(got[0].color, got[-1].color)


def test_pipelined_frames_with_proxy_shadows():
    """shadows="proxies" keeps no structure setup (nothing is built on the GPU): the loop's
    late checks must not need one (it raised AttributeError, which stopped gpu_targets.sh's
    BVH curve step at its first proxies configuration). Frames equal render()'s."""
    from wgpu_il import Renderer

    scene = make_cornell()
    requests = moving_requests(scene, 2)
    renderer = Renderer(16, 16, shadows="proxies", **SMALL)
    expected = [renderer.render(scene, q.camera, q.light, buffers=()) for q in requests]
    got = list(renderer.frames(scene, requests, depth=2))
    for a, b in zip(got, expected):
        np.testing.assert_array_equal(a.color, b.color)
        assert a.stats["segments_traced"] == b.stats["segments_traced"] > 0
        assert not a.stats["overflowed"]


def test_wall_clock_starts_at_the_first_submit():
    """Issue 14's wall-clock FPS runs from the first submit to the last frame done: the first
    frame's preparation and recording (here a 0.5 s `prepare`) come before it and do not count."""
    import time

    from wgpu_il import Renderer

    scene = make_cornell()
    renderer = Renderer(8, 8, il="off", rsm_size=16)
    renderer.render(scene, buffers=())  # pipelines made

    def slow(_scene):
        time.sleep(0.5)

    loop = FrameLoop(renderer, depth=2, read_image=False)
    t0 = time.perf_counter()
    frames = list(loop.run(scene, [FrameRequest(prepare=slow), None]))
    total = time.perf_counter() - t0
    assert len(frames) == 2 and total >= 0.5
    assert loop.last_done - loop.first_submit < total - 0.45
    assert loop.wall_fps() == pytest.approx(2 / (loop.last_done - loop.first_submit))


def test_a_frame_loop_used_out_of_order_says_what_to_do():
    """API audit 13: FrameLoop(depth="2") ended in "'<' not supported between instances of 'str'
    and 'int'", and collect() with nothing in flight in deque's "pop from an empty deque"."""
    from wgpu_il import Renderer
    from wgpu_il.errors import SettingsError

    r = Renderer(16, 16, shadows="off", **SMALL)
    for depth in ("2", 0, 1.5):
        with pytest.raises(SettingsError, match=r"^frames in flight \(depth\) must be an integer in 1"):
            FrameLoop(r, depth=depth)
    loop = FrameLoop(r, depth=np.int64(2))
    with pytest.raises(RuntimeError, match=r"^no frame in flight to collect: submit\(\) one first$"):
        loop.collect()
    scene = make_cornell()
    loop.submit(scene)
    assert loop.collect().color.shape == (16, 16, 3)
    with pytest.raises(RuntimeError, match="no frame in flight"):
        loop.collect()
