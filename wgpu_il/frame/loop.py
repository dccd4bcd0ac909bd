"""Frames in flight: the pipelined frame loop behind `Renderer.frames()` (the viewer, `animate`,
`bench`).

render() waits for its own frame: the shadow structure's counters, the timestamps and the image
are read back before it returns, so CPU and GPU take turns (H100, cornell 1280×1024: GPU 1.03 ms
a frame, 3.34 ms wall per render()). Here frame i is recorded and submitted while frames
i-1 … i-depth+1 are still on the GPU. Everything a frame reads back (timestamps, the structure's
state block, the blocked pass's counters, the second bounce's VPL count, the requested textures)
is copied, in the frame's own command buffer, into read-back buffers of a ring of `depth` slots
and mapped asynchronously (GPUBuffer.map_async); frame i is collected (mapped, checked, turned
into a Frame) just before frame i+depth is submitted into its slot. The queue runs submissions
in order, so the frames in flight can share every texture, uniform, query set and structure
buffer: only the read-back buffers need one copy per slot, and the ring bounds them (no growth
over any number of frames).
The counters a frame carries, and where each lies in its slot, are what its passes declare
(frame/counters.py: `Pass.frame_counters`, laid out by `CounterLayout` after the timestamps):
those reported in Frame.stats (the second bounce's VPL count) are read from the frame's copy,
the others by the late checks below.

Indirect-shadow checks are done late, on the frame's own copy of the counters: a pool overflow
(or loops cut short by the driver) grows the structure (or splits the VPL chunks) for the frames
recorded from then on. The overflowed frame itself is never returned as correct: with
recover="rerender" (offscreen sequences) it is rendered again by render(), which checks and
re-renders until complete; with recover="flag" (live loops) it is returned with
stats["overflowed"] = True and the next frames are right. The traced direct shadows
(direct_shadows="traced") are checked late too, on the frame's copies of their cut-trace counter
and of the BVH's state block; what those find raises (DeviceLimitError, PoolOverflowError), as in
render(). A structure without a state block is checked synchronously at collection.

Teardown (`FrameLoop.release`): a frame in flight's pending map holds its read-back buffer
(wgpu-py keeps every unresolved promise, and the promise's handler the buffer) until the GPU
finishes it, so a sequence dropped or closed mid-way, or a renderer closed with one in flight,
freed that buffer only at some later moment (a test passed only because a slow gc.collect() gave
the map time to finish). release() waits for those maps, unmaps them and drops the ring's
buffers: run() does it whenever its generator ends (done, an error, close() or dropped), and
Renderer.close() for each of its loops (the RendererLock keeps them, weakly).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import wgpu

from ..core.arguments import buffer_request, frames_in_flight, prepared_pair, read_image_flag, request_pair
from ..core.threads import serialized
from ..errors import SceneError, SettingsError, WgpuIlError
from ..gpu import resources as g
from ..passes.base import temporal_on
from ..passes.direct_traced import DirectTracedPass
from ..scene import light_list
from .counters import CounterLayout, frame_counters, state_key
from .readback import DEBUG_IN_FRAMES


@dataclass
class FrameRequest:
    """One frame of a pipelined sequence: camera and light (None: the scene's), and `prepare`,
    called with the scene just before the frame is recorded (and again should the frame be
    rendered once more after an overflow), for what changes the scene itself (an animation's
    time, mesh transforms); when it returns a (camera, light) pair, those are the frame's.
    `lights` (a list) renders several lights, as render(lights=...); `light` may be one light
    or a list too (prepare may return (camera, [lights])). None: the scene's lights. `tag`: the
    caller's own, kept on the request while it is in flight (`FrameLoop.pending[i].request`,
    the viewer's); the Frame does not carry it: frames come back in request order, and
    Frame.stats["frame_index"] is the request's index."""

    camera: object = None
    light: object = None
    prepare: object = None
    tag: object = None
    lights: object = None


_END = object()


def prepared(request: FrameRequest, scene):
    """Run the request's `prepare` on `scene`; the frame's (camera, light or list of lights)."""
    camera = request.camera
    light = request.light if request.lights is None else light_list(request.lights)
    if request.prepare is not None:
        chosen = request.prepare(scene)
        if chosen is not None:
            camera, light = prepared_pair(chosen)
    return camera, light


def as_request(item) -> FrameRequest:
    if isinstance(item, FrameRequest):
        return item
    if item is None:
        return FrameRequest()
    camera, light = request_pair(item)
    return FrameRequest(camera=camera, light=light)


class _Slot:
    """One ring slot's read-back buffer: the frame's timestamps and counters (CounterLayout:
    the structures' state blocks, one per light view for a light-space structure, the blocked
    pass's and the traced direct shadows' counters, the second bounce's VPL count), then the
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
    """The timestamps and counters rounded up to 256 bytes, where the textures start; never 0:
    a frame that reads nothing back still maps its slot, which is how its end is waited for."""
    return max(-(-small_bytes // 256) * 256, 256)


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
    #: each timed pass's (begin, end) query (GpuTimer.queries: a pass may begin at the end of
    #: the one before it)
    timer_queries: list
    #: where each of the frame's counters lies in slot.buffer, after the timestamps
    counters: CounterLayout
    direct: list                 # the frame's DirectTracedPasses (one per light kind)
    textures: dict               # name → texture copied into slot.buffer
    offsets: dict                # name → its offset there
    buffers: object              # the Frame.buffers asked for ("all", names or ())
    cpu_ms: float                # upload and recording (Python), not the submit
    submitted: float
    submit_ms: float = 0.0       # queue.submit (the driver)
    untimed_passes: int = 0      # passes past the timer's query set (GpuTimer.untimed)
    #: each blocked-IL trace's chunking as this frame recorded it (BlockedLightPass.recorded):
    #: checked against it, a frame recorded before an earlier frame's check split the VPLs
    #: retraces with that split rather than splitting again
    trace_layouts: list = field(default_factory=list)
    #: the renderer's settings the frame was recorded with (ctx.settings has an alias such as
    #: shadows="auto" resolved): a re-render runs these, and reports the alias's choice
    settings: object = None
    #: each structure instance the frame traces with its setup then (grid N, box, offset):
    #: its check and Frame.stats read the frame's, not a later frame's
    setups: list = field(default_factory=list)
    promises: list = field(default_factory=list)


class FrameLoop:
    """Keeps `depth` frames in flight (see the module docstring). `submit` records and submits
    a frame, `collect` returns the oldest one's Frame, `run` does both over a sequence."""

    def __init__(self, renderer, depth: int = 3, buffers=(), read_image: bool = True,
                 recover: str = "rerender"):
        depth = frames_in_flight(depth)  # an int ≥ 1 ("2" met `<` in a raw TypeError)
        if recover not in ("rerender", "flag"):
            raise SettingsError(f"recover must be 'rerender' or 'flag', got {recover!r}")
        buffers, read_image = buffer_request(buffers), read_image_flag(read_image)
        renderer.check_buffers(buffers, read_image, pipelined=True)  # before the first frame
        self.renderer = renderer
        #: the renderer's (core/threads.py): a loop's frames and the renderer's own, one at a time
        self.lock = renderer.lock
        self.depth = depth
        self.buffers = buffers
        self.read_image = read_image
        self.recover = recover
        self.slots = [_Slot(renderer.device) for _ in range(depth)]
        self.pending: deque[_InFlight] = deque()
        #: frames rendered again already, to be returned before any in flight (_rerender)
        self.ready: deque = deque()
        self.submitted = 0
        self.collected = 0
        self.overflowed = 0
        self.rerendered = 0
        self._names = None  # (passes and buffers, the texture names they read back)
        self._counters = None  # the last frame's CounterLayout
        self.first_submit: float | None = None
        self.last_done: float | None = None
        self._releasing = threading.RLock()  # one release() at a time (a thread's, a finalizer's)
        renderer.lock.loops.add(self)  # close() releases the frames in flight (release)

    # -- one frame -----------------------------------------------------------------------------

    @serialized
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
        structure = ctx.structure
        buffers = self.buffers if buffers is None else buffers
        names = self._texture_names(self.renderer.readable_passes(ctx, passes), structure,
                                    buffers)
        slot = self.slots[self.submitted % self.depth]
        encoder = r.encode_frame(ctx)
        timer_names, timer_queries = r.timer.layout()
        textures = {n: r.textures.texture(n) for n in names}
        # every counter the frame's passes declare, after room for the most timestamps (the
        # last frame's layout when it was of the same counters: ~5 µs a frame on lavapipe)
        declared, start = frame_counters(passes, ctx), r.timer.bytes_per_frame
        counters = self._counters
        if counters is None or not counters.same(declared, start):
            counters = self._counters = CounterLayout(declared, start=start)
        # (re)allocates the slot's buffer before any copy into it
        offsets = slot.layout(textures, counters.end)
        r.timer.copy_to(encoder, slot.buffer, 0)
        counters.copy(encoder, slot.buffer)
        # checked late as the indirect shadows are: one per light kind, each its own counter
        direct = list(dict.fromkeys(p for p in passes if isinstance(p, DirectTracedPass)))
        for name, tex in textures.items():
            g.copy_texture_to(encoder, tex, slot.buffer, offsets[name])
        command_buffer = encoder.finish()
        t1 = time.perf_counter()
        # the wall clock of wall_fps (issue 14) starts here, at the first submit: the first
        # frame's preparation and recording come before the GPU has anything to do
        if self.first_submit is None:
            self.first_submit = t1
        # the driver's time: on lavapipe (Mesa 22.3) a submit waits for the frame before it to
        # finish, so there it holds most of a frame; elsewhere it queues and returns
        r.device.queue.submit([command_buffer])
        t2 = time.perf_counter()
        frame = _InFlight(self.submitted, request, slot, ctx, timer_names, timer_queries,
                          counters, direct, textures, offsets, buffers, (t1 - t0) * 1e3, t2,
                          submit_ms=(t2 - t1) * 1e3, settings=r.settings,
                          untimed_passes=r.timer.untimed)
        # mapped asynchronously: the device's poll thread resolves these when the frame is done
        frame.promises = [map_for_reading(slot.buffer)]
        if structure is not None:
            frame.trace_layouts = [each.recorded for each in r.trace_passes(ctx)]
            frame.setups = [(each, each.setup) for each in r.frame_structures(ctx)]
        self.pending.append(frame)
        self.submitted += 1
        return frame

    def _texture_names(self, passes, structure, buffers) -> list[str]:
        debug = structure.debug_buffer if structure is not None else None
        if debug is not None and buffers != "all" and debug in buffers:
            raise SceneError(f"buffer {debug!r} {DEBUG_IN_FRAMES}")
        # the same passes and buffers as the last frame: the same names (walking every pass's
        # outputs again took 7 µs a frame on lavapipe; the key holds the passes themselves)
        key = (tuple(passes), buffers if isinstance(buffers, str) else tuple(buffers))
        if self._names is None or self._names[0] != key:
            self._names = (key, self.renderer.readback_names(passes, buffers, self.read_image))
        return self._names[1]

    @serialized
    def collect(self):
        """The oldest frame in flight as a Frame (waits for it if it is not done yet)."""
        if self.ready:
            return self.ready.popleft()
        if not self.pending:  # deque's "pop from an empty deque" named neither cause nor fix
            raise RuntimeError("no frame in flight to collect: submit() one first")
        frame = self.pending.popleft()
        for promise in frame.promises:
            promise.sync_wait()
        self.last_done = time.perf_counter()
        slot, r, ctx = frame.slot, self.renderer, frame.ctx
        buf = slot.buffer
        small = np.frombuffer(buf.read_mapped(0, aligned_small_bytes(frame.counters.end)),
                              np.uint8).copy()
        data = {name: g.texture_from_mapped(buf, tex, frame.offsets[name])
                for name, tex in frame.textures.items()}
        buf.unmap()
        n = max((end for _, end in frame.timer_queries), default=-1) + 1
        timings = g.timings_ms(frame.timer_names, small[:8 * n].tobytes(), r.timer.period_ns,
                               frame.timer_queries)
        if frame.direct:
            self._late_direct_check(frame, small)
        complete, shadow_stats = True, {}
        if ctx.structure is not None:
            complete, shadow_stats = self._late_shadow_check(frame, small)
        self.collected += 1
        if not complete:
            self.overflowed += 1
            if self.recover == "rerender":
                return self._rerender(frame)
        out = r.make_frame(ctx, data, frame.buffers, timings, shadow_stats, frame.cpu_ms,
                           frame.counters.stats(small) | {"untimed_passes": frame.untimed_passes})
        out.stats["frame_index"] = frame.index
        out.stats["overflowed"] = not complete
        out.stats["submit_ms"] = frame.submit_ms
        return out

    def _late_shadow_check(self, frame, small: np.ndarray):
        """The structures' (every light view's, for a light-space one) and the blocked pass's
        checks on this frame's own counters and setups. A check that fails grows that structure
        (or splits the VPL chunks) for the frames recorded next; returns (complete, stats)."""
        current = [(each, each.setup) for each, _ in frame.setups]
        for each, setup in frame.setups:
            each.setup = setup
        try:
            return self._check_shadows(frame, small)
        finally:
            for each, setup in current:
                each.setup = setup

    def _check_shadows(self, frame, small: np.ndarray):
        r, ctx, counters = self.renderer, frame.ctx, frame.counters
        traces = r.trace_passes(ctx)  # the lights' trace and the emissive view's, if traced
        complete = True
        # view 0's first; those without a state block are checked now, from their buffers
        structures = r.frame_structures(ctx)
        with_state = [each for each in structures if state_key(each) in counters]
        for structure in with_state:
            structure.late_state = [int(w) for w in counters.words(small, state_key(structure))]
            try:
                complete = structure.check() and complete  # each view's checked, each grows
            finally:
                structure.late_state = None
        if not with_state:
            complete = ctx.structure.check()  # a structure without a state block: checked now
        st = traces[0].read_stats(counters.words(small, "blocked"))  # the traces' shared block
        if complete:
            complete = all([each.check(st, recorded)  # each splits its own VPLs, once
                            for each, recorded in zip(traces, frame.trace_layouts)])
        return complete, r.shadow_stats(ctx, traces, st)

    def _late_direct_check(self, frame, small: np.ndarray):
        """The traced direct shadows' checks (BVH build, traces cut short) on this frame's own
        counters; what they find cannot be fixed by re-rendering, so it raises, as render() does."""
        ctx, counters = frame.ctx, frame.counters
        bvh = ctx.direct_bvh
        bvh.late_state = [int(w) for w in counters.words(small, state_key(bvh))]
        try:
            for direct in frame.direct:  # each light kind's pass, on its own counter
                direct.check(ctx, counters.words(small, direct.stats_key))
        finally:
            bvh.late_state = None

    def _rerender(self, frame):
        """An overflowed frame again, through render() (which checks and re-renders until the
        frame is complete), after the frames in flight (the queue keeps their order). With the
        temporal filter, the frames in flight after it blended this frame's incomplete light
        and overwrote the history it blended: they are rendered again too, in order, each
        from the one before, and this frame from no history when it had none (the first
        frame's pool overflowing: then every frame is render()'s of the same sequence)."""
        if temporal_on(frame.ctx.settings):
            later = list(self.pending)
            self.pending.clear()
            for each in later:  # their slots are free again, their images unused
                for promise in each.promises:
                    promise.sync_wait()
                each.slot.buffer.unmap()
            if not frame.ctx.temporal[0]:
                self.renderer.reset_history()
            out = self._render_again(frame)
            self.ready.extend(self._render_again(each) for each in later)
            self.collected += len(later)
            return out
        return self._render_again(frame)

    def _render_again(self, frame):
        """`frame` rendered again with render(), with its request and settings."""
        r = self.renderer
        camera, light = prepared(frame.request, frame.ctx.scene)
        settings = r.settings
        r.settings = frame.settings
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
        try:
            while True:
                # the frames an overflow re-rendered (`ready`, older than any in flight) first: a
                # collect of one of them frees no slot, and the next submit found the ring full
                while self.ready or len(self.pending) >= self.depth:
                    yield self.collect()
                try:
                    request = next(requests, _END)
                    if request is _END:
                        break
                    self.submit(scene, request)
                except WgpuIlError:
                    # a bad request (or scene edit) refused: the frames in flight before it were
                    # right, and are given before the error (they were rendered, then lost: with
                    # 3 in flight, a sequence's last two good frames before it)
                    while self.pending or self.ready:
                        yield self.collect()
                    raise
            while self.pending or self.ready:
                yield self.collect()
        finally:  # done, raised, closed or dropped: nothing in flight outlives the generator
            self.release()

    def release(self) -> None:
        """Drop the frames in flight and the ring's read-back buffers, freed now: each pending
        map is waited for (its promise holds the buffer until it resolves) and unmapped. A later
        submit allocates the slots again. One thread at a time (a renderer's close() and a
        dropped generator's finalizer); a finalizer's run inside it, in the same thread, finds
        the frames the outer one has not popped yet."""
        # a generator collected in wgpu-py's poll thread (a gc there finds it in a cycle) must
        # wait neither for a map only that thread resolves (there the buffer goes when it
        # resolves) nor for a release() that waits for one
        in_poller = type(threading.current_thread()).__name__ == "PollThread"
        if not self._releasing.acquire(blocking=not in_poller):
            return  # another thread's release() frees them
        try:
            self._release(wait=not in_poller)
        finally:
            self._releasing.release()

    def _release(self, wait: bool) -> None:
        self.ready.clear()
        while self.pending:
            try:
                frame = self.pending.popleft()
            except IndexError:  # a finalizer's release() within this one took the last
                break
            buffer = frame.slot.buffer  # its own: a slot is reallocated only once collected
            if not wait or buffer is None:
                continue
            for promise in frame.promises:
                try:
                    promise.sync_wait()
                except Exception:  # a map that failed holds nothing to unmap
                    pass
            if buffer.map_state == "mapped":
                buffer.unmap()
        for slot in self.slots:
            slot.buffer = None  # the last reference: wgpu-native releases it
        # caches rebuilt by the next submit, holding the passes (and so their buffers) of a
        # renderer close() has dropped, for as long as the loop is held
        self._names = self._counters = None

    def drain(self) -> list:
        """Collect every frame still in flight."""
        return [self.collect() for _ in range(len(self.pending) + len(self.ready))]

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
