"""Each blocked-IL trace of a frame (the lights' and the emissive meshes' view's) counts the
invocations the driver cut short in its own words of the shared stats block, splits its own VPL
chunks, sizes them by its own pixels and VPLs, and names its own settings when nothing fits:
emissive_shadow_scale / emissive_vpls for the emissive view, shadow_scale / rsm_size for the
lights'. The loops are cut for real: brute force against ~1,200 triangles, 64 VPLs an invocation
(64 × 1,212 tests > lavapipe's 65,535 loop iterations per invocation; 16 × 1,212 fit)."""

import numpy as np
import pytest
from test_emissive_vpls import lamp_scene

from wgpu_il.scenes.builtins import make_cornell

#: the tiny triangles under the floor that brute force tests for every unblocked segment
TRIANGLES = 1200


def on_lavapipe():
    from wgpu_il import Renderer

    return Renderer(8, 8).gpu.info.get("adapter_type") == "CPU"


def under_floor(scene, count, y=-0.05):
    """`count` tiny triangles below the floor: nothing blocks on them, but brute force tests
    every one for each unblocked segment."""
    from wgpu_il import Mesh

    k = np.arange(count)
    corner = np.c_[(k % 50) * 0.01 - 0.25, np.full(count, y), (k // 50) * 0.01 - 0.2]
    tris = corner[:, None, :] + np.array([[0, 0, 0], [0.004, 0, 0], [0, 0, 0.004]])[None]
    scene.meshes.append(Mesh("under_floor", tris.reshape(-1, 3),
                             np.arange(3 * count).reshape(-1, 3)))
    return scene


def test_emissive_trace_splits_its_own_vpls_and_names_its_own_settings():
    """Emitters only (the lights' trace has no VPL with flux): the emissive trace at
    emissive_shadow_scale 1 (8×8 pixels, the lights' 4×4) is cut short, retraces with its own
    16 VPLs an invocation (the lights' keeps 64); memory forcing all 64 again: one line naming
    emissive_shadow_scale and emissive_vpls and its own 64 pixels, not the lights' settings."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError

    if not on_lavapipe():
        pytest.skip("needs lavapipe's loop limit")
    scene = under_floor(lamp_scene(light=False, blocker=True), TRIANGLES)
    r = Renderer(8, 8, il="kernel", rsm_size=16, kernel=3, shadows="brute", shadow_scale=0.5,
                 emissive_vpls=64, emissive_shadow_scale=1.0)
    f = r.render(scene, buffers=())
    assert f.stats["emissive_blocked_retraces"] == 1 and f.stats["emissive_vpl_chunk"] == 16
    assert f.stats["blocked_retraces"] == 0 and f.stats["vpl_chunk"] == 64
    emissive = r.trace_passes(r.frame_context)[1]
    assert emissive.name == "emissive_blocked"
    emissive.storage_limit = 16 * 8 * 8  # one partial sum a pixel: 64 VPLs an invocation again
    with pytest.raises(DeviceLimitError) as e:
        r.render(scene, buffers=())
    message = str(e.value)
    print(message)
    assert "\n" not in message and message.startswith("the emissive meshes' blocked IL (brute)")
    assert message.endswith("lower emissive_shadow_scale or emissive_vpls")
    assert "(64 pixels, 64 VPLs each)" in message and "rsm_size" not in message


def test_lights_trace_names_its_own_settings():
    """The lights' trace cut short (Cornell box, kernel 7: 64 VPLs) with memory forcing 64 VPLs
    an invocation: its message names shadow_scale and the VPL count, not the emissive ones."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError

    if not on_lavapipe():
        pytest.skip("needs lavapipe's loop limit")
    scene = under_floor(make_cornell(), 2000)  # the walls block some segments early
    r = Renderer(24, 16, il="kernel", rsm_size=32, kernel=7, vpl_level=0, shadows="brute",
                 shadow_scale=0.5)
    r.passes["blocked"].storage_limit = 16 * 12 * 8
    with pytest.raises(DeviceLimitError) as e:
        r.render(scene, buffers=())
    message = str(e.value)
    print(message)
    assert message.startswith("blocked IL (brute)") and "(96 pixels, 64 VPLs each)" in message
    assert message.endswith("lower shadow_scale or the VPL count (il='kernel', smaller rsm_size)")
    assert "emissive" not in message


def test_frames_in_flight_check_each_trace_on_its_own_words():
    """A frame in flight's copy of the stats block: a cut-short count in the emissive trace's
    own word splits the emissive VPLs alone (the frame is incomplete), one in the lights' word
    the lights' alone, and the counts of both add up in Frame.stats' reading."""
    from wgpu_il import Renderer
    from wgpu_il.frame.loop import FrameLoop
    from wgpu_il.passes.blocked import OWN_STATS_WORDS

    r = Renderer(24, 16, il="kernel", rsm_size=16, kernel=3, vpl_level=0, shadows="grid",
                 grid=8, emissive_vpls=16)
    loop = FrameLoop(r, depth=2)
    frame = loop.submit(lamp_scene(blocker=True))
    lights, emissive = r.trace_passes(frame.ctx)
    assert (lights.own_stats, emissive.own_stats) == OWN_STATS_WORDS
    small = np.zeros(frame.counters.end, np.uint8)
    words = frame.counters.words(small, "blocked")  # a view: writing it writes `small`
    assert loop._late_shadow_check(frame, small)[0]
    words[emissive.own_stats + 2] = 5
    complete, stats = loop._late_shadow_check(frame, small)
    assert not complete and (emissive.chunk, lights.chunk) == (16, 64)
    assert stats["emissive_blocked_retraces"] == 1 and stats["blocked_retraces"] == 0
    words[lights.own_stats + 2] = 3
    words[emissive.own_stats + 2] = 0
    complete, stats = loop._late_shadow_check(frame, small)
    assert not complete and (emissive.chunk, lights.chunk) == (16, 16)
    words[emissive.own_stats + 2] = 2
    assert lights.read_stats(words)["truncated"] == 5
    loop.collect()


def test_frames_in_flight_split_the_vpls_once():
    """The lights' trace cut short at 64 VPLs an invocation, fitting at 16 (render(): one
    retrace), with 4 frames in flight, all recorded at 64: each frame's check sees the split
    an earlier frame's made since it was recorded and retraces with it, rather than splitting
    again (before the fix: 64 → 16 → 4 → 1, then DeviceLimitError 'even with one VPL each' at
    depth 4; chunk 1 for the rest of the sequence at depth 3)."""
    from wgpu_il import Renderer

    if not on_lavapipe():
        pytest.skip("needs lavapipe's loop limit")
    scene = under_floor(make_cornell(), 2000)
    kw = dict(il="kernel", rsm_size=32, kernel=7, vpl_level=0, shadows="brute",
              shadow_scale=0.5)
    expected = Renderer(24, 16, **kw).render(scene, buffers=())
    assert (expected.stats["vpl_chunk"], expected.stats["blocked_retraces"]) == (16, 1)
    frames = list(Renderer(24, 16, **kw).frames(scene, [None] * 5, depth=4))
    assert [f.stats.get("rerendered", False) for f in frames] == [True] * 4 + [False]
    for i, f in enumerate(frames):
        assert (f.stats["vpl_chunk"], f.stats["blocked_retraces"]) == (16, 1), i
        np.testing.assert_array_equal(f.color, expected.color, err_msg=f"frame {i}")
