"""frame/encoder.py: a frame's consecutive compute passes share one WebGPU compute pass, with each
pass's own timestamps written inside it. The frame is bit for bit the frame of separate passes,
Frame.timings names the same passes, and any other encoder command ends the shared pass."""

import numpy as np
import pytest


class FakePass:
    def __init__(self, log, name):
        self.log, self.name = log, name

    def __getattr__(self, command):
        return lambda *args: self.log.append((self.name, command, *args))


class FakeEncoder:
    def __init__(self):
        self.log, self.passes = [], 0

    def begin_compute_pass(self, label="", timestamp_writes=None):
        self.passes += 1
        self.log.append(("encoder", "begin_compute_pass", label, timestamp_writes))
        return FakePass(self.log, f"pass{self.passes}")

    def copy_buffer_to_buffer(self, *args):
        self.log.append(("encoder", "copy_buffer_to_buffer"))

    def finish(self):
        self.log.append(("encoder", "finish"))
        return "command buffer"


def writes(i):
    return {"query_set": "qs", "beginning_of_pass_write_index": 2 * i,
            "end_of_pass_write_index": 2 * i + 1}


def record(encoder, names, first=0):
    for i, name in enumerate(names, first):
        cp = encoder.begin_compute_pass(label=name, timestamp_writes=writes(i))
        cp.set_pipeline(f"{name} pipeline")
        cp.dispatch_workgroups(4, 2, 1)
        cp.end()


def test_consecutive_passes_share_one_and_other_commands_end_it(monkeypatch):
    from wgpu_il.frame import encoder as frame_encoder

    raw = FakeEncoder()
    monkeypatch.setattr(frame_encoder, "write_timestamp",
                        lambda cp, qs, index: raw.log.append((cp.name, "timestamp", index)))
    encoder = frame_encoder.FrameEncoder(raw, merge=True)
    record(encoder, ["a", "b"])
    encoder.copy_buffer_to_buffer("x", 0, "y", 0, 16)  # ends the shared pass first
    record(encoder, ["c"], first=2)
    assert encoder.finish() == "command buffer"
    assert encoder.compute_passes == raw.passes == 2
    commands = [entry[:3] for entry in raw.log]
    assert commands == [
        ("encoder", "begin_compute_pass", "compute"),
        ("pass1", "push_debug_group", "a"), ("pass1", "timestamp", 0),
        ("pass1", "set_pipeline", "a pipeline"), ("pass1", "dispatch_workgroups", 4),
        ("pass1", "timestamp", 1), ("pass1", "pop_debug_group"),
        ("pass1", "push_debug_group", "b"), ("pass1", "timestamp", 2),
        ("pass1", "set_pipeline", "b pipeline"), ("pass1", "dispatch_workgroups", 4),
        ("pass1", "timestamp", 3), ("pass1", "pop_debug_group"),
        ("pass1", "end"),
        ("encoder", "copy_buffer_to_buffer"),
        ("encoder", "begin_compute_pass", "compute"),
        ("pass2", "push_debug_group", "c"), ("pass2", "timestamp", 4),
        ("pass2", "set_pipeline", "c pipeline"), ("pass2", "dispatch_workgroups", 4),
        ("pass2", "timestamp", 5), ("pass2", "pop_debug_group"),
        ("pass2", "end"),
        ("encoder", "finish")]

    # merge off: every pass its own, with its timestamps at the pass's boundaries
    raw = FakeEncoder()
    encoder = frame_encoder.FrameEncoder(raw, merge=False)
    record(encoder, ["a", "b"])
    encoder.finish()
    assert raw.passes == 2
    assert [e[3] for e in raw.log if e[1] == "begin_compute_pass"] == [writes(0), writes(1)]


@pytest.mark.parametrize("shadows", ["off", "grid"])
def test_shared_compute_passes_render_the_same_frame(shadows):
    """The default gather plus the second bounce (the most compute passes a frame records),
    with separate and shared compute passes: the same pixels and buffers bit for bit, the same
    timed passes, and fewer real compute passes."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    # every frame the same passes: a static scene's second frame would keep the grid
    r = Renderer(48, 40, rsm_size=32, kernel=5, shadows=shadows, bounces=2, bounce2_grid=8,
                 structure_builds="every-frame")
    buffers = ["direct", "il.upsampled", "bounce2.lowres", "indirect"]
    if shadows != "off":
        buffers.append("shadow.blocked_lowres")
    frames, real = {}, {}
    for merge in (False, True):
        r.shared_compute_passes = merge
        frames[merge] = r.render(scene, buffers=buffers)
        ctx, _ = r.begin_frame(scene)
        encoder = r.encode_frame(ctx)
        r.device.queue.submit([encoder.finish()])
        real[merge] = encoder.compute_passes
    separate, shared = frames[False], frames[True]
    np.testing.assert_array_equal(shared.color, separate.color)
    for name in buffers:
        np.testing.assert_array_equal(shared.buffers[name], separate.buffers[name])
    if r.timer.enabled:
        assert list(shared.timings) == list(separate.timings)
        passes = {k: v for k, v in shared.timings.items() if k != "frame"}
        assert all(np.isfinite(v) and v >= 0 for v in passes.values())
        # the passes run one after another inside the shared pass: their sum is the frame's
        assert sum(passes.values()) <= shared.timings["frame"] * 1.001 + 1e-3
    print(f"shadows={shadows}: {real[False]} compute passes separate, {real[True]} shared")
    assert real[True] < real[False] // 2


def four_point_lights():
    """The Cornell box, four point lights (24 light views: 300 timed passes with grid shadows)
    and a 16×16 renderer with timestamps (else the test is skipped)."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.builtins import make_cornell

    lights = [PointLight(position=np.array([0.1 * k - 0.3, 0.45, 0.1]), intensity=0.2)
              for k in range(4)]
    # every frame times the same passes; shadow_scale ½: each view's far field is its own pass,
    # not fused into the blocked-IL trace (passes/far_field.py far_field_fused), as 300 counts
    r = Renderer(16, 16, rsm_size=16, kernel=3, vpl_level=0, shadows="grid", shadow_scale=0.5,
                 structure_builds="every-frame")
    if not r.timer.enabled:
        pytest.skip("no timestamps on this adapter")
    return make_cornell(), lights, r


def test_frames_of_more_passes_than_the_query_set_are_timed_whole():
    """Four point lights (24 light views, grid shadows) time 300 passes, more than the 256 the
    query set first holds: the frame is recorded again with a larger set, so render() and
    frames() give every pass's timing (before: RuntimeError 'too many timed passes in one
    frame'), and the frames in flight equal render()'s."""
    from wgpu_il.frame.loop import FrameRequest

    scene, lights, r = four_point_lights()
    frame = r.render(scene, lights=lights, buffers=())
    assert len(r.timer.names) == 300 and r.timer.max_passes == 512
    assert frame.stats["light_views"] == 24
    piped = list(r.frames(scene, [FrameRequest(lights=lights)] * 2, depth=2))
    for f in piped:
        np.testing.assert_array_equal(f.color, frame.color)
        assert list(f.timings) == list(frame.timings)
        assert f.timings["frame"] >= max(v for k, v in f.timings.items() if k != "frame")


def test_passes_past_the_query_set_limit_are_counted_and_said_once(monkeypatch):
    """Past GpuTimer.LIMIT_PASSES a frame's last passes go untimed: a warning says so once (not
    every frame), and each such frame's stats count them, in render() and in frames()."""
    import warnings

    from wgpu_il.frame.loop import FrameRequest
    from wgpu_il.gpu.resources import GpuTimer

    monkeypatch.setattr(GpuTimer, "LIMIT_PASSES", GpuTimer.MAX_PASSES)  # 256 < the 300 wanted
    scene, lights, r = four_point_lights()
    assert r.render(scene, buffers=()).stats["untimed_passes"] == 0  # one spot: all timed
    # the fix names fewer lights too: 1,000 lights of a kind added from outside, beyond both
    # budgets, still record ~3,000 passes (the built-in kinds' are batched:
    # passes/direct_batch.py), and a lower budget alone could not time them
    with pytest.warns(UserWarning, match=r"records 300 timed passes .* last 44 are untimed.* "
                                         r"or render fewer lights \(--lights N\)"):
        frame = r.render(scene, lights=lights, buffers=())
    assert frame.stats["untimed_passes"] == 44 and len(r.timer.names) == 256
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once per renderer, not once a frame
        piped = list(r.frames(scene, [FrameRequest(lights=lights)] * 2, depth=2))
    assert [f.stats["untimed_passes"] for f in piped] == [44, 44]
