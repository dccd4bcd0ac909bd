"""frame/replay.py: a frame's passes recorded once and replayed while its key holds. Replayed
frames are bit for bit the frames recorded afresh (moving camera and light, with and without
indirect shadows, a pool overflow in flight), whatever changes the key records again (the
module switches the passes read too), frames of built-in passes are never compared again, and
the check mode (every frame recorded and compared with what its key would replay) finds a key that
misses an input."""

import dataclasses

import numpy as np
import pytest

from wgpu_il.frame import encoder as frame_encoder
from wgpu_il.frame import replay as frame_replay
from wgpu_il.frame.loop import FrameRequest
from wgpu_il.frame.replay import FrameReplay, ReplayMismatch
from wgpu_il.gpu import render_passes
from wgpu_il.scene import Camera
from wgpu_il.scenes.builtins import make_cornell, make_occluder

#: a frame replays only with its compute passes shared and its calls and render passes native
#: (WGPU_IL_SEPARATE_PASSES, WGPU_IL_PLAIN_CALLS, WGPU_IL_PLAIN_RENDER_PASSES or
#: WGPU_IL_FRAME_REPLAY=0 record every frame)
REPLAYS = (frame_replay.ENABLED and frame_encoder.NATIVE_CALLS and render_passes.CACHED
           and not frame_encoder.SEPARATE_PASSES)
pytestmark = [pytest.mark.gpu,
              pytest.mark.skipif(not REPLAYS, reason="frames are recorded every time here")]

SMALL = dict(rsm_size=32, kernel=5, vpl_level=0)


@pytest.fixture(autouse=True)
def _replays_counted(monkeypatch):
    """These tests count replays: a suite run with WGPU_IL_CHECK_REPLAY=1 (every frame
    recorded and checked) still replays here, but where a test turns check mode on itself."""
    monkeypatch.setattr(frame_replay, "CHECK", False)
BUFFERS = ("direct", "il.upsampled", "indirect")


def requests(scene, count, still=3):
    """`still` frames of the scene's own camera and light, then a camera that dollies and a
    light that swings (every frame differs)."""
    cam, light = scene.camera, scene.light
    target = cam.position + cam.forward
    out = [FrameRequest() for _ in range(still)]
    for i in range(1, count + 1):
        eye = cam.position + np.array([0.04 * i, 0.02 * i, 0.0])
        camera = Camera.look_at(eye, target, yfov_degrees=np.degrees(cam.yfov))
        moved = dataclasses.replace(light, position=light.position + np.array([0.03 * i, 0, 0]))
        out.append(FrameRequest(camera=camera, light=moved))
    return out


def renderer(replay: bool, **kw):
    from wgpu_il import Renderer

    r = Renderer(40, 32, **{**SMALL, **kw})
    r.replay.enabled = replay
    return r


def recorded_and_replayed(scene, make_requests, shadows: str, count: int):
    """(replayed frames, recorded ones, buffers read) of `make_requests(scene, count)`, rendered
    by a renderer that records every frame and by one that replays all but the first two (the
    first makes the passes' buffers and builds the structure, the second is recorded): with
    indirect shadows the blocked IL is read back too."""
    seq = make_requests(scene, count)
    buffers = BUFFERS + (("shadow.blocked",) if shadows != "off" else ())
    recorded = renderer(False, shadows=shadows)
    expected = list(recorded.frames(scene, seq, buffers=buffers))
    replayed = renderer(True, shadows=shadows)
    got = list(replayed.frames(scene, seq, buffers=buffers))
    assert recorded.replay.replayed == 0
    assert replayed.replay.replayed == len(seq) - 2
    return got, expected, buffers


@pytest.mark.parametrize("shadows", ["off", "grid"])
def test_replayed_frames_equal_recorded_ones(shadows):
    """Three still frames, then five of a moving camera and light, through the pipelined loop:
    with replay, all but the first two frames are replayed (the first makes the passes' buffers
    and builds the grid, the second is recorded for replay), and every image and buffer equals
    the frames recorded every time."""
    got, expected, buffers = recorded_and_replayed(make_cornell(), requests, shadows, 5)
    for i, (a, b) in enumerate(zip(got, expected)):
        np.testing.assert_array_equal(a.image, b.image, err_msg=f"frame {i}")
        for name in buffers:
            np.testing.assert_array_equal(a.buffers[name], b.buffers[name], err_msg=name)
        assert set(a.timings) == set(b.timings)
        if shadows != "off":
            assert a.stats["segments_traced"] == b.stats["segments_traced"] > 0
            assert a.stats["grid_nodes"] == b.stats["grid_nodes"]
    assert not np.array_equal(got[0].image, got[-1].image)


def test_what_changes_the_key_records_again():
    """A still frame replays; new settings, a new size and a moved mesh record afresh (then
    replay again), and a frame of other settings in between drops the recording."""
    scene = make_cornell()
    r = renderer(True, shadows="grid")
    counts = []

    def frame(**changes):
        if changes:
            r.configure(**changes)
        r.render(scene, buffers=())
        counts.append((r.replay.recorded, r.replay.replayed))

    frame()
    frame()  # the grid kept: recorded (the first frame built it)
    frame()  # replayed
    assert counts == [(1, 0), (2, 0), (2, 1)]
    frame(exposure=1.0)  # the tonemap's params
    frame()
    assert counts[-2:] == [(3, 1), (3, 2)]
    frame(width=48, height=32)  # new textures, new sizes: the passes' buffers grow
    frame()  # recorded for replay
    frame()
    assert counts[-3:] == [(4, 2), (5, 2), (5, 3)]
    moved = np.eye(4)
    moved[:3, 3] = (0.01, 0.0, 0.0)
    scene.set_transform(scene.meshes[0].name, moved)
    frame()  # a new geometry version: the grid builds again
    frame()  # kept: recorded
    frame()
    assert counts[-3:] == [(6, 3), (7, 3), (7, 4)]


def test_pool_overflow_in_flight_with_replay():
    """A 16-node pool overflowing in the first frames in flight (recover="flag"): replayed
    frames are flagged as the recorded ones are, and once the pool has grown every frame equals
    render()'s."""
    from wgpu_il import Renderer

    scene = make_occluder()
    kw = dict(rsm_size=32, kernel=5, vpl_level=0, shadows="grid")
    reference = Renderer(48, 40, **kw).render(scene, buffers=())
    live = Renderer(48, 40, node_capacity=16, **kw)
    frames = list(live.frames(scene, [None] * 8, depth=3, recover="flag"))
    flagged = [f.stats["overflowed"] for f in frames]
    assert flagged[0] and not any(flagged[4:]), flagged
    assert live.replay.replayed > 0
    for f in frames[4:]:
        np.testing.assert_array_equal(f.color, reference.color)


@pytest.mark.parametrize("shadows", ["off", "grid"])
def test_check_mode_finds_every_frame_what_its_key_replays(shadows):
    """Check mode over still frames, a moving camera and light, a settings change and a pool
    overflow: every frame whose key matched recorded exactly the log it would have replayed."""
    scene = make_occluder()
    r = renderer(True, shadows=shadows, node_capacity=16)
    r.replay.check = True
    list(r.frames(scene, requests(scene, 4), depth=3, recover="flag"))
    r.configure(exposure=0.5)
    list(r.frames(scene, requests(scene, 2), depth=3, recover="rerender"))
    assert r.replay.replayed == 0 and r.replay.checked >= 6


def test_check_mode_finds_a_key_that_misses_an_input(monkeypatch):
    """A key blind to the settings: the tonemap's new exposure records another uniform slot
    than the log of the same key holds, and check mode says so."""
    scene = make_cornell()
    r = renderer(True, shadows="off")
    r.replay.check = True
    original = FrameReplay.key

    def blind(self, encoder, ctx, passes, hooks):
        key, keep = original(self, encoder, ctx, passes, hooks)
        return (None if key is None else "the same"), keep

    monkeypatch.setattr(FrameReplay, "key", blind)
    r.render(scene, buffers=())
    r.render(scene, buffers=())  # the same frame: it checks
    r.configure(exposure=1.5)
    with pytest.raises(ReplayMismatch, match="uniform slots"):
        r.render(scene, buffers=())


def _changes(scene):
    """Changes of every input a frame's preparation or its replay key could miss, each
    `change(scene, renderer, view)` with `view` the frames' {"camera", "light"} (None: the
    scene's own)."""
    cam = scene.camera

    def camera(s, r, view):
        eye = cam.position + np.array([0.05, 0.03, 0.0])
        view["camera"] = Camera.look_at(eye, cam.position + cam.forward, yfov_degrees=40.0)

    def light_in_place(s, r, view):  # the scene's own light, its array edited in place
        s.light.position[2] += 0.03

    def light_passed(s, r, view):
        view["light"] = dataclasses.replace(s.light, position=s.light.position
                                            + np.array([0.04, 0, 0]))

    def passed_light_in_place(s, r, view):
        view["light"].intensity *= 0.8

    def settings(s, r, view):
        r.configure(exposure=0.7, kernel=3)

    def size(s, r, view):
        r.resize(44, 36)

    def mesh_moved(s, r, view):
        moved = np.eye(4)
        moved[:3, 3] = (0.02, 0.0, 0.01)
        s.set_transform(s.meshes[-1].name, moved)

    def transform_in_place(s, r, view):
        s.meshes[-2].transform[0, 3] += 0.015

    def material_in_place(s, r, view):
        s.materials[s.meshes[0].material].base_color[:3] *= 0.5

    return [camera, light_in_place, light_passed, passed_light_in_place, settings, size,
            mesh_moved, transform_in_place, material_in_place]


@pytest.mark.parametrize("shadows", ["off", "grid"])
@pytest.mark.parametrize("pipelined", [False, True])
def test_a_change_between_frames_reaches_the_next_frame(shadows, pipelined):
    """Still frames (replayed), then each input changed in turn (camera, the scene's light
    edited in place, a light passed and then edited in place, settings, size, a moved mesh,
    a transform and a material colour edited in place): the first frame after each change
    equals a fresh renderer's frame of the changed state, through render() and through the
    pipelined loop, and the frames after it replay again. No frame is stale."""
    from wgpu_il import Renderer

    scene = make_cornell()
    r = renderer(True, shadows=shadows)
    view = {"camera": None, "light": None}

    def frames():
        request = FrameRequest(camera=view["camera"], light=view["light"])
        if pipelined:
            return list(r.frames(scene, [request] * 3, buffers=BUFFERS))
        return [r.render(scene, view["camera"], view["light"], buffers=BUFFERS)
                for _ in range(3)]

    before = frames()[-1]
    assert r.replay.replayed > 0
    for change in _changes(scene):
        replayed = r.replay.replayed
        change(scene, r, view)
        got = frames()
        s = r.settings
        fresh = Renderer(s.width, s.height, **{f.name: getattr(s, f.name)
                                               for f in dataclasses.fields(s)
                                               if f.name not in ("width", "height")})
        want = fresh.render(scene, view["camera"], view["light"], buffers=BUFFERS)
        assert not np.array_equal(got[0].image, before.image), change.__name__
        for i, f in enumerate(got):  # the first frame after the change, and the replayed ones
            np.testing.assert_array_equal(f.image, want.image, err_msg=f"{change.__name__} {i}")
            for name in BUFFERS:
                np.testing.assert_array_equal(f.buffers[name], want.buffers[name],
                                              err_msg=f"{change.__name__} {i}: {name}")
        assert r.replay.replayed > replayed, f"{change.__name__}: replays again after it"
        before = got[-1]


def test_consecutive_passes_share_their_boundary_timestamp():
    """Inside the frame's shared compute pass a pass begins at the end timestamp of the one
    before it: fewer queries than two a pass, every pass still timed (the same names as with
    separate compute passes), the passes' times adding up to at most the frame's."""
    scene = make_cornell()
    r = renderer(True, shadows="grid")
    if not r.timer.enabled:
        pytest.skip("no timestamps on this adapter")
    frames = list(r.frames(scene, [None] * 4))
    queries, names = r.timer.queries, r.timer.names
    assert len(queries) == len(names) and r.timer.query_count < 2 * len(names)
    shared = [i for i in range(1, len(queries)) if queries[i][0] == queries[i - 1][1]]
    assert len(shared) >= 8, queries  # the compute passes after the raster ones
    assert sorted({q for pair in queries for q in pair}) == list(range(r.timer.query_count))
    r.shared_compute_passes = False  # one compute pass each: two timestamps each
    separate = r.render(scene, buffers=())
    assert r.timer.query_count == 2 * len(r.timer.names)
    for f in frames[1:]:  # (the first builds the grid: one more pass)
        assert list(f.timings) == list(separate.timings)
        passes = [v for k, v in f.timings.items() if k != "frame"]
        assert all(np.isfinite(v) and v >= 0 for v in passes)
        assert sum(passes) <= f.timings["frame"] * 1.001 + 1e-3


def test_the_blocked_stats_are_zeroed_by_each_frame():
    """The blocked trace's counters start each frame at zero (the frame's first trace zeroes
    them inside its compute pass): garbage written into them between frames changes nothing,
    replayed or not."""
    scene = make_cornell()
    r = renderer(True, shadows="grid")
    reference = [r.render(scene, buffers=()) for _ in range(3)][-1]
    assert r.replay.replayed > 0
    stats = r.passes["blocked"].stats
    for _ in range(2):
        r.device.queue.write_buffer(stats, 0, np.full(stats.size // 4, 7777, np.uint32))
        f = r.render(scene, buffers=())
        for key in ("segments_traced", "max_dda_steps", "max_triangle_tests", "mean_dda_steps"):
            assert f.stats[key] == reference.stats[key], key
    (piped,) = list(r.frames(scene, [None]))[-1:]
    assert piped.stats["segments_traced"] == reference.stats["segments_traced"]


def light_set_requests(scene, count, still=3):
    """Frames of three lights (the ceiling spot, a point light, a sun): `still` frames as they
    are, then the spot swinging and the point light rising (every frame differs)."""
    from wgpu_il import DirectionalLight, PointLight

    spot = scene.light
    bulb = PointLight(position=(0.1, 0.3, 0.1), intensity=0.05, name="bulb")
    sun = DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.5, name="sun")
    out = [FrameRequest(lights=[spot, bulb, sun]) for _ in range(still)]
    for i in range(1, count + 1):
        moved = dataclasses.replace(spot, position=spot.position + np.array([0.02 * i, 0, 0]))
        risen = dataclasses.replace(bulb, position=(0.1, 0.3 + 0.01 * i, 0.1))
        out.append(FrameRequest(lights=[moved, risen, sun]))
    return out


@pytest.mark.parametrize("shadows", ["off", "grid"])
def test_several_light_views_replay_as_recorded(shadows):
    """A frame of several light views (a spot, a point light's six faces, a sun,
    the light sums between them: eight views) replays too: all but the first two frames of a sequence with
    moving lights, every image and buffer bit for bit the frames recorded every time, and the
    light views' stats (the shared trace budget's thinning among them) the same."""
    got, expected, buffers = recorded_and_replayed(make_cornell(), light_set_requests, shadows, 4)
    for i, (a, b) in enumerate(zip(got, expected)):
        assert a.stats["light_views"] == 8
        np.testing.assert_array_equal(a.image, b.image, err_msg=f"frame {i}")
        for name in buffers:
            np.testing.assert_array_equal(a.buffers[name], b.buffers[name], err_msg=name)
        assert a.stats.get("trace_thinning") == b.stats.get("trace_thinning")
        if shadows != "off":
            assert a.stats["segments_traced"] == b.stats["segments_traced"] > 0
    assert not np.array_equal(got[0].image, got[-1].image)


@pytest.mark.filterwarnings("ignore:max_shadowed_lights=1")
def test_light_view_changes_record_again_and_check_mode_agrees():
    """Check mode over frames of several lights whose key changes: a light over the shadow
    budget (its unshadowed direct light), a brighter sun that changes the views' shares of the
    trace budget (its thinning, hence the blocked trace's pipelines), a light added: each
    frame whose key matched recorded exactly what it would have replayed; and replaying, each
    such change records afresh and then replays."""
    scene = make_cornell()
    seq = light_set_requests(scene, 0, still=3)
    spot, bulb, sun = seq[0].lights
    bright = dataclasses.replace(sun, intensity=sun.intensity * 40)
    second = dataclasses.replace(spot, position=spot.position + np.array([0.1, 0, 0]))
    steps = [([spot, bulb, sun], {}), ([spot, bulb, bright], {}),
             ([spot, bulb, bright], {"max_shadowed_lights": 1}), ([spot, bulb, sun, second], {})]
    for check in (True, False):
        r = renderer(True, shadows="grid")
        r.replay.check = check
        thinning, done = [], []
        for lights, changes in steps:
            if changes:
                r.configure(**changes)
            for _ in range(3):
                before = (r.replay.recorded, r.replay.replayed)
                f = r.render(scene, lights=lights, buffers=())
                done.append("replayed" if r.replay.replayed > before[1] else "recorded")
            thinning.append(f.stats.get("trace_thinning"))
        if check:
            assert r.replay.replayed == 0 and r.replay.checked >= len(steps)
        else:  # each step's first frame is recorded (its key is new), its last replayed
            assert done[0::3] == ["recorded"] * len(steps), done
            assert done[2::3] == ["replayed"] * len(steps), done
    assert thinning[0] != thinning[1]  # the brighter sun took more of the trace budget


def test_frames_of_built_in_passes_are_never_recorded_again():
    """The re-verification of recordings with added passes (FrameReplay.reverify_every) costs
    a frame of built-in passes alone nothing: however low it is set, every still frame after
    the first two replays, one light or several."""
    scene = make_cornell()
    for lights in (None, light_set_requests(scene, 0, still=1)[0].lights):
        r = renderer(True, shadows="grid")
        r.replay.reverify_every = 2
        for _ in range(8):
            r.render(scene, lights=lights, buffers=())
        assert (r.replay.recorded, r.replay.replayed) == (2, 6), lights
        assert r.replay.verified == r.replay.reverified == 0


def _switched_frames(module, name, value, kw, lights=None):
    """Frames of a renderer whose replay is on, with the module switch `name` flipped to
    `value` between two of them: (replayed?, frame) of each frame after the flip, and a fresh
    renderer's frame with the switch so (the flip restored after)."""
    import warnings

    from wgpu_il import Renderer

    scene, buffers = make_cornell(), ("direct", "il.upsampled", "indirect")
    old = getattr(module, name)
    r = Renderer(40, 32, **{**SMALL, **kw})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the light budget's one warning
        try:
            for _ in range(3):
                r.render(scene, lights=lights, buffers=buffers)
            assert r.replay.replayed == 1
            setattr(module, name, value)
            got = []
            for _ in range(3):
                before = r.replay.replayed
                f = r.render(scene, lights=lights, buffers=buffers)
                got.append((r.replay.replayed > before, f))
            want = Renderer(40, 32, **{**SMALL, **kw}).render(scene, lights=lights, buffers=buffers)
        finally:
            setattr(module, name, old)
    return got, want, buffers


@pytest.mark.parametrize("switch", ["FUSE_FAR_FIELD", "FAR_THIN", "LIGHTS_PER_DISPATCH",
                                    "direct_batch.ENABLED"])
def test_a_module_switch_flipped_between_frames_records_the_next_frame(switch):
    """The passes read a few module switches where they record (environment variables at
    import, which tests and notebooks set on the module): the far field fused into the blocked
    IL's trace, a thinned view's far field at half its C, the direct-only lights' batch and its
    lights per dispatch. Flipped between two frames of one renderer, the next frame was a
    replay of the recording made before (FUSE_FAR_FIELD: no far field pass, the fused trace's
    far field; LIGHTS_PER_DISPATCH: the old split) while nothing else changed: now it is
    recorded, it is a fresh renderer's frame with the switch so, and the frames after replay
    again."""
    from test_direct_batch import _lights as batch_lights
    from test_trace_budget import _lights as budget_lights

    from wgpu_il.passes import direct_batch, far_field

    hybrid = dict(il="hybrid", shadows="grid", rsm_size=64, vpl_level=1)
    module, name, value, kw, lights = {
        "FUSE_FAR_FIELD": (far_field, "FUSE_FAR_FIELD", not far_field.FUSE_FAR_FIELD, hybrid, None),
        "FAR_THIN": (far_field, "FAR_THIN", not far_field.FAR_THIN, hybrid, budget_lights()[1]),
        "LIGHTS_PER_DISPATCH": (direct_batch, "LIGHTS_PER_DISPATCH", 1,
                                dict(max_il_lights=2, max_shadowed_lights=2), batch_lights(12)),
        "direct_batch.ENABLED": (direct_batch, "ENABLED", not direct_batch.ENABLED,
                                 dict(max_il_lights=2, max_shadowed_lights=2), batch_lights(12)),
    }[switch]
    got, want, buffers = _switched_frames(module, name, value, kw, lights)
    done = [replayed for replayed, _ in got]
    assert not done[0] and done[-1], (switch, done)  # recorded (then kept, or once more), replayed
    def passes(frame):  # the fresh renderer's first frame also builds the grid
        return [k for k in frame.timings if k not in ("frame", "grid_build")]

    for i, (_, f) in enumerate(got):
        assert passes(f) == passes(want), (switch, i)
        np.testing.assert_array_equal(f.image, want.image, err_msg=f"{switch} {i}")
        for each in buffers:
            np.testing.assert_array_equal(f.buffers[each], want.buffers[each],
                                          err_msg=f"{switch} {i}: {each}")
