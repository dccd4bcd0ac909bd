"""Frames in flight: the pipelined frame loop behind `Renderer.frames()` (the viewer, `animate`,
`bench`).

render() waits for its own frame: the shadow structure's counters, the timestamps and the image
are read back before it returns, so CPU and GPU take turns (H100, cornell 1280×1024: GPU 1.03 ms
a frame, 3.34 ms wall per render()). Here frame i is recorded and submitted while frames
i-1 … i-depth+1 are still on the GPU. Everything a frame reads back (timestamps, the structure's
state block, the blocked pass's counters, the requested textures) is copied, in the frame's own
command buffer, into read-back buffers of a ring of `depth` slots and mapped asynchronously
(GPUBuffer.map_async); frame i is collected (mapped, checked, turned into a Frame) just before
frame i+depth is submitted into its slot. The queue runs submissions in order, so the frames in
flight can share every texture, uniform, query set and structure buffer: only the read-back
buffers need one copy per slot, and the ring bounds them (no growth over any number of frames).

Indirect-shadow checks are done late, on the frame's own copy of the counters: a pool overflow
(or loops cut short by the driver) grows the structure (or splits the VPL chunks) for the frames
recorded from then on. The overflowed frame itself is never returned as correct: with
recover="rerender" (offscreen sequences) it is rendered again by render(), which checks and
re-renders until complete; with recover="flag" (live loops) it is returned with
stats["overflowed"] = True and the next frames are right. The traced direct shadows
(direct_shadows="traced") are checked late too, on the frame's copies of their cut-trace counter
and of the BVH's state block; what those find raises (DeviceLimitError, PoolOverflowError), as in
render(). A structure without a state block is checked synchronously at collection.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import wgpu

from . import gpu as g
from .errors import SceneError
from .passes.blocked import BlockedLightPass
from .passes.direct_traced import DirectTracedPass, direct_traced_on

#: bytes of the blocked pass's counters (passes/blocked.py BINDINGS "stats") and of a structure
#: build's state block (passes/structures/base.py StructureBuild.state)
BLOCKED_STATS_BYTES = 48
STATE_BYTES = 16
#: bytes of the traced direct shadows' counters (passes/direct_traced.py BINDINGS "stats")
DIRECT_STATS_BYTES = 16


@dataclass
class FrameRequest:
    """One frame of a pipelined sequence: camera and light (None: the scene's), and `prepare`,
    called with the scene just before the frame is recorded (and again should the frame be
    rendered once more after an overflow), for what changes the scene itself (an animation's
    time, mesh transforms); when it returns a (camera, light) pair, those are the frame's.
    `lights` (a list) renders several lights, as render(lights=...); `light` may be one light
    or a list too (prepare may return (camera, [lights])). None: the scene's lights."""

    camera: object = None
    light: object = None
    prepare: object = None
    tag: object = None
    lights: object = None


_END = object()


def prepared(request: FrameRequest, scene):
    """Run the request's `prepare` on `scene`; the frame's (camera, light or list of lights)."""
    camera = request.camera
    light = request.light if request.lights is None else list(request.lights)
    if request.prepare is not None:
        chosen = request.prepare(scene)
        if chosen is not None:
            camera, light = chosen
    return camera, light


def as_request(item) -> FrameRequest:
    if isinstance(item, FrameRequest):
        return item
    if item is None:
        return FrameRequest()
    camera, light = item
    return FrameRequest(camera=camera, light=light)


class _Slot:
    """One ring slot's read-back buffer: the frame's timestamps, the structures' state blocks
    (one per light view for a light-space structure) and the blocked pass's counters, then the
    textures read back (256-byte aligned rows, so each texture starts aligned): one buffer and
    one map per frame. It grows to the largest frame it has held and stays."""

    def __init__(self, device):
        self.device = device
        self.buffer = None  # made by the first layout(), at the size of its frame

    def _allocate(self, size: int):
        if self.buffer is not None:
            # destroying a buffer waits for the GPU (27 ms on lavapipe): it happens only when a
            # frame reads back more than any before it in this slot
            self.buffer.destroy()
        self.buffer = self.device.create_buffer(label="frame read-back", size=size,
                                                usage=wgpu.BufferUsage.COPY_DST
                                                | wgpu.BufferUsage.MAP_READ)

    def layout(self, textures: dict, small_bytes: int) -> dict:
        """name → offset of each texture in the buffer, after `small_bytes` of counters (grown
        to hold them all)."""
        offsets, offset = {}, aligned_small_bytes(small_bytes)  # textures start 256-aligned
        for name, tex in textures.items():
            offsets[name] = offset
            offset += g.texture_row_bytes(tex) * tex.size[1]
        if self.buffer is None or offset > self.buffer.size:
            self._allocate(offset)
        return offsets

    def buffer_count(self) -> int:
        return int(self.buffer is not None)


def aligned_small_bytes(small_bytes: int) -> int:
    return -(-small_bytes // 256) * 256


def map_for_reading(buffer):
    """buffer.map_async for reading. wgpu-py submits an empty command buffer first unless told
    "READ_NOSYNC" (its own mode for buffers written by work already submitted, as ours are:
    ~55 µs a map on lavapipe); older or newer wgpu-py without that mode: plain READ."""
    try:
        return buffer.map_async("READ_NOSYNC")
    except (KeyError, ValueError, TypeError):
        return buffer.map_async(wgpu.MapMode.READ)


@dataclass
class _InFlight:
    """A submitted frame waiting to be collected."""

    index: int
    request: FrameRequest
    slot: _Slot
    ctx: object
    timer_names: list
    #: (structure, where its state block lies in slot.buffer), view 0's first: every light
    #: view's instance of a light-space structure, else the one structure; () without a block
    state_offsets: tuple
    stats_offset: int | None     # where the blocked pass's counters lie
    direct_offset: int | None    # where the traced direct pass's counters lie
    direct_state_offset: int | None  # its BVH's state block (view 0's when it is the structure)
    direct: object               # the frame's DirectTracedPass (of its light kind), or None
    textures: dict               # name → texture copied into slot.buffer
    offsets: dict                # name → its offset there
    buffers: object              # the Frame.buffers asked for ("all", names or ())
    cpu_ms: float                # upload and recording (Python), not the submit
    submitted: float
    small_bytes: int             # the counters before the textures in slot.buffer
    submit_ms: float = 0.0       # queue.submit (the driver)
    promises: list = field(default_factory=list)


class FrameLoop:
    """Keeps `depth` frames in flight (see the module docstring). `submit` records and submits
    a frame, `collect` returns the oldest one's Frame, `run` does both over a sequence."""

    def __init__(self, renderer, depth: int = 3, buffers=(), read_image: bool = True,
                 recover: str = "rerender"):
        if depth < 1:
            raise SceneError(f"frames in flight must be at least 1, got {depth}")
        if recover not in ("rerender", "flag"):
            raise SceneError(f"recover must be 'rerender' or 'flag', got {recover!r}")
        self.renderer = renderer
        self.depth = depth
        self.buffers = buffers
        self.read_image = read_image
        self.recover = recover
        self.slots = [_Slot(renderer.device) for _ in range(depth)]
        self.pending: deque[_InFlight] = deque()
        self.submitted = 0
        self.collected = 0
        self.overflowed = 0
        self.rerendered = 0
        self.first_submit: float | None = None
        self.last_done: float | None = None

    # -- one frame -----------------------------------------------------------------------------

    def submit(self, scene, request=None, buffers=None) -> _InFlight:
        """Record and submit the next frame (the ring must have room: `collect` the oldest
        first). `buffers`: this frame's Frame.buffers, if not the loop's."""
        if len(self.pending) >= self.depth:
            raise RuntimeError("the ring is full: collect() the oldest frame first")
        r = self.renderer
        request = as_request(request)
        t0 = time.perf_counter()
        camera, light = prepared(request, scene)
        ctx, passes = r.begin_frame(scene, camera, light)
        if self.first_submit is None:
            self.first_submit = t0
        structure = ctx.structure
        buffers = self.buffers if buffers is None else buffers
        names = self._texture_names(self.renderer.readable_passes(ctx, passes), structure,
                                    buffers)
        slot = self.slots[self.submitted % self.depth]
        encoder = r.encode_frame(ctx)
        timer_names = list(r.timer.names)
        textures = {n: r.textures.texture(n) for n in names}
        structures = r.frame_structures(ctx) if structure is not None else []
        with_state = [each for each in structures
                      if getattr(each, "state", None) is not None and hasattr(each, "read_state")]
        small_bytes = (r.timer.bytes_per_frame + STATE_BYTES * len(with_state)
                       + BLOCKED_STATS_BYTES + DIRECT_STATS_BYTES + STATE_BYTES)
        # (re)allocates the slot's buffer before any copy into it
        offsets = slot.layout(textures, small_bytes)
        offset = r.timer.copy_to(encoder, slot.buffer, 0)
        state_offsets, stats_offset = [], None
        if structure is not None:
            for each in with_state:  # every light view's instance of a light-space structure
                state_offsets.append((each, offset))
                encoder.copy_buffer_to_buffer(each.state, 0, slot.buffer, offset, STATE_BYTES)
                offset += STATE_BYTES
            blocked = r._instance_of(BlockedLightPass, ctx.settings)
            stats_offset = offset
            encoder.copy_buffer_to_buffer(blocked.stats, 0, slot.buffer, offset,
                                          BLOCKED_STATS_BYTES)
            offset += BLOCKED_STATS_BYTES
        direct = direct_offset = direct_state_offset = None
        if direct_traced_on(ctx.settings):
            # the traced direct shadows' cut-trace counter and their BVH's state block, checked
            # late as the indirect shadows' (DirectTracedPass.check)
            direct = next(p for p in passes if isinstance(p, DirectTracedPass))
            direct_offset = offset
            encoder.copy_buffer_to_buffer(direct.stats, 0, slot.buffer, offset, DIRECT_STATS_BYTES)
            offset += DIRECT_STATS_BYTES
            if ctx.direct_bvh is structure and state_offsets:
                direct_state_offset = state_offsets[0][1]
            else:
                direct_state_offset = offset
                encoder.copy_buffer_to_buffer(ctx.direct_bvh.state, 0, slot.buffer, offset,
                                              STATE_BYTES)
                offset += STATE_BYTES
        for name, tex in textures.items():
            g.copy_texture_to(encoder, tex, slot.buffer, offsets[name])
        command_buffer = encoder.finish()
        t1 = time.perf_counter()
        # the driver's time: on lavapipe (Mesa 22.3) a submit waits for the frame before it to
        # finish, so there it holds most of a frame; elsewhere it queues and returns
        r.device.queue.submit([command_buffer])
        t2 = time.perf_counter()
        frame = _InFlight(self.submitted, request, slot, ctx, timer_names, tuple(state_offsets),
                          stats_offset, direct_offset, direct_state_offset, direct, textures,
                          offsets, buffers, (t1 - t0) * 1e3, t2, small_bytes,
                          submit_ms=(t2 - t1) * 1e3)
        # mapped asynchronously: the device's poll thread resolves these when the frame is done
        frame.promises = [map_for_reading(slot.buffer)]
        self.pending.append(frame)
        self.submitted += 1
        return frame

    def _texture_names(self, passes, structure, buffers) -> list[str]:
        debug = structure.debug_buffer if structure is not None else None
        if debug is not None and buffers != "all" and debug in buffers:
            raise SceneError(f"buffer {debug!r} is read from the structure after the frame: "
                             "use render(), not the pipelined frames()")
        return self.renderer.readback_names(passes, buffers, self.read_image)

    def collect(self):
        """The oldest frame in flight as a Frame (waits for it if it is not done yet)."""
        frame = self.pending.popleft()
        for promise in frame.promises:
            promise.sync_wait()
        self.last_done = time.perf_counter()
        slot, r, ctx = frame.slot, self.renderer, frame.ctx
        buf = slot.buffer
        small = np.frombuffer(buf.read_mapped(0, aligned_small_bytes(frame.small_bytes)),
                              np.uint8).copy()
        data = {name: g.texture_from_mapped(buf, tex, frame.offsets[name])
                for name, tex in frame.textures.items()}
        buf.unmap()
        timings = g.timings_ms(frame.timer_names, small[:16 * len(frame.timer_names)].tobytes())
        if frame.direct_offset is not None:
            self._late_direct_check(frame, small)
        complete, shadow_stats = True, {}
        if ctx.structure is not None:
            complete, shadow_stats = self._late_shadow_check(frame, small)
        self.collected += 1
        if not complete:
            self.overflowed += 1
            if self.recover == "rerender":
                return self._rerender(frame)
        out = r.make_frame(ctx, data, frame.buffers, timings, shadow_stats, frame.cpu_ms)
        out.stats["frame_index"] = frame.index
        out.stats["overflowed"] = not complete
        out.stats["submit_ms"] = frame.submit_ms
        return out

    def _late_shadow_check(self, frame, small: np.ndarray):
        """The structures' (every light view's, for a light-space one) and the blocked pass's
        checks on this frame's own counters. A check that fails grows that structure (or splits
        the VPL chunks) for the frames recorded next; returns (complete, shadow stats)."""
        r, ctx = self.renderer, frame.ctx
        traces = r.trace_passes(ctx)  # the lights' trace and the emissive view's, if traced
        complete = True
        for structure, at in frame.state_offsets:
            structure.late_state = [int(w) for w in small[at:at + STATE_BYTES].view(np.uint32)]
            try:
                complete = structure.check() and complete  # each view's checked, each grows
            finally:
                structure.late_state = None
        if not frame.state_offsets:
            complete = ctx.structure.check()  # a structure without a state block: checked now
        words = small[frame.stats_offset:frame.stats_offset + BLOCKED_STATS_BYTES].view(np.uint32)
        st = traces[0].read_stats(words)
        if complete:
            complete = all([each.check(st) for each in traces])  # each splits its own VPLs
        return complete, r.shadow_stats(ctx, traces, st)

    def _late_direct_check(self, frame, small: np.ndarray):
        """The traced direct shadows' checks (BVH build, traces cut short) on this frame's own
        counters; what they find cannot be fixed by re-rendering, so it raises, as render() does."""
        ctx = frame.ctx
        direct, bvh = frame.direct, ctx.direct_bvh
        at = frame.direct_state_offset
        bvh.late_state = [int(w) for w in small[at:at + STATE_BYTES].view(np.uint32)]
        try:
            at = frame.direct_offset
            direct.check(ctx, small[at:at + DIRECT_STATS_BYTES].view(np.uint32))
        finally:
            bvh.late_state = None

    def _rerender(self, frame):
        """An overflowed frame again, through render() (which checks and re-renders until the
        frame is complete), after the frames in flight (the queue keeps their order)."""
        r = self.renderer
        camera, light = prepared(frame.request, frame.ctx.scene)
        settings = r.settings
        r.settings = frame.ctx.settings
        try:
            out = r.render(frame.ctx.scene, camera, light, buffers=frame.buffers,
                           read_image=self.read_image)
        finally:
            r.settings = settings
        self.rerendered += 1
        out.stats["frame_index"] = frame.index
        out.stats["overflowed"] = True
        out.stats["rerendered"] = True
        return out

    # -- a sequence ----------------------------------------------------------------------------

    def run(self, scene, requests):
        """Yield a Frame per request, in order, `depth` frames in flight. The next request is
        taken only after the oldest frame was collected (a re-render may have set the scene back
        to that frame's state)."""
        requests = iter(requests)
        while True:
            if len(self.pending) >= self.depth:
                yield self.collect()
            request = next(requests, _END)
            if request is _END:
                break
            self.submit(scene, request)
        while self.pending:
            yield self.collect()

    def drain(self) -> list:
        """Collect every frame still in flight."""
        return [self.collect() for _ in range(len(self.pending))]

    def wall_fps(self) -> float | None:
        """Frames collected per wall second, first submit to the last frame done."""
        if self.first_submit is None or self.last_done is None or not self.collected:
            return None
        return self.collected / max(self.last_done - self.first_submit, 1e-9)

    def buffer_count(self) -> int:
        """Read-back buffers the ring holds (one per slot)."""
        return sum(s.buffer_count() for s in self.slots)

    def buffer_bytes(self) -> int:
        """Bytes of the ring's read-back buffers."""
        return sum(int(s.buffer.size) for s in self.slots if s.buffer is not None)
