"""A frame's command encoder that runs consecutive compute passes inside one WebGPU compute pass.

Every Pass records as if it had a compute pass of its own (`begin_compute_pass(label=...,
timestamp_writes=...)`, its dispatches, `end()`). FrameEncoder turns a run of those into one
real compute pass: the first begins it, the others continue it, and anything else asked of the
encoder (a render pass, a copy, a resolve, finish) ends it first. Each pass keeps its own two
timestamps, written inside the shared pass at the same query indices (the device feature
`timestamp-query-inside-passes`), so Frame.timings names the same passes with the same meaning:
a timestamp after a pass's dispatches, before the next's.

Why: beginning and ending a compute pass that writes timestamps cost 41 µs of Python and
wgpu-native recording on lavapipe (this repository's CI host); a dispatch in an open pass with its
two timestamps 22 µs (10 one-workgroup dispatches, medians of 300 recordings). The default frame
records 14-17 compute passes and now begins 3-4: encode_frame + finish fell 1.12 → 0.97 ms
without shadows and 1.25 → 1.06 ms with grid shadows (cornell 16×16, interleaved medians;
issue 14's target for a frame's CPU: 0.7 ms). Since the raster passes come first
(frame.pass_list.FRAME_PASSES) and the blocked trace zeroes its counters by a dispatch, the
single-light frame begins one; with `timer`, consecutive passes in it share their boundary
timestamp (GpuTimer.share: 12 compute-pass timestamps instead of 22 in cornell's grid frame).
WebGPU orders the dispatches of one compute pass as it orders separate passes (each dispatch is
its own usage scope), so the frame is bit for bit the same (tests/test_frame_encoder.py).

While a frame.replay.FrameReplay records a frame, `FrameEncoder.log` is a list and every command
made through the encoder is logged too (LoggedPass, LoggedCommands), with the objects it binds,
so that the next frame of the same key can make the same calls without running the passes.

Without timestamps inside passes but with pass timestamps (an adapter lacking the feature), each
pass keeps a real compute pass of its own, as before. WGPU_IL_SEPARATE_PASSES=1 forces that too
(to compare, or to give a GPU capture one pass per Pass).
"""

from __future__ import annotations

import os

from wgpu.backends.wgpu_native.extras import write_timestamp

try:  # the wgpu-native functions wgpu-py 0.32's methods call (through libf: errors captured)
    from wgpu.backends.wgpu_native import _api as _native
    from wgpu.backends.wgpu_native._api import GPUComputePassEncoder as _NativeComputePass
    from wgpu.backends.wgpu_native._api import ffi as _ffi
    from wgpu.backends.wgpu_native._api import libf as _libf

    _NATIVE = all(hasattr(_libf, f"wgpu{name}") for name in (
        "ComputePassEncoderSetPipeline", "ComputePassEncoderSetBindGroup",
        "ComputePassEncoderDispatchWorkgroups", "ComputePassEncoderWriteTimestamp",
        "DeviceCreateCommandEncoder", "CommandEncoderBeginComputePass",
        "CommandEncoderFinish", "CommandEncoderCopyBufferToBuffer",
        "CommandEncoderResolveQuerySet")) and all(hasattr(_native, name) for name in (
        "new_struct_p", "to_c_string_view", "GPUDevice", "GPUCommandEncoder",
        "GPUCommandBuffer"))
except ImportError:  # pragma: no cover (another wgpu-py)
    _NATIVE = False

SEPARATE_PASSES = os.environ.get("WGPU_IL_SEPARATE_PASSES", "") not in ("", "0")


def merges_compute_passes(gpu, timer) -> bool:
    """Whether a frame's compute passes can share one pass with the per-pass timestamps kept."""
    if SEPARATE_PASSES:
        return False
    return not timer.enabled or "timestamp-query-inside-passes" in gpu.features


def encode(device, merge: bool, timer, record, label: str) -> FrameEncoder:
    """A FrameEncoder with `record(encoder)` done; recorded again when the frame timed more
    passes than the timer's query set held (GpuTimer.grow): an unfinished encoder is dropped."""
    frame = object()  # the same for every recording of this frame (FrameEncoder.frame)
    while True:
        encoder = FrameEncoder(create_command_encoder(device, label), merge, frame, timer)
        record(encoder)
        if not timer.grow():
            return encoder


class FrameEncoder:
    """`encoder` (a GPUCommandEncoder) with consecutive compute passes merged into one (`merge`).
    Every attribute but begin_compute_pass is the encoder's, after the shared pass is ended.
    With the frame's `timer` (gpu.resources.GpuTimer), a pass that begins in the shared pass right after
    another ended there begins at that one's end timestamp (GpuTimer.share)."""

    def __init__(self, encoder, merge: bool, frame=None, timer=None):
        self.encoder = encoder
        self.merge = merge
        self.timer = timer
        self._last = None  # the last Pass's share of the open shared pass (its timestamps)
        #: one token per frame, shared by its recordings: state a pass changes while recording
        #: (the BVH's "built" mark) is rolled back when a dropped recording is recorded again
        self.frame = frame if frame is not None else object()
        self._open = None  # the shared compute pass, while one is open
        self.compute_passes = 0  # real compute passes begun (tests, benchmarks)
        #: while a frame.replay.FrameReplay records: the list every command is logged to, in
        #: order, with the objects it binds (frame/replay.py replays it); None otherwise
        self.log = None

    def begin_compute_pass(self, label: str = "", timestamp_writes=None):
        log = self.log
        if not self.merge:
            self.compute_passes += 1
            if log is not None:
                log.append(UNREPLAYABLE)
            return self.encoder.begin_compute_pass(label=label, timestamp_writes=timestamp_writes)
        shared = False  # this pass begins at the end timestamp of the one before it
        if self._open is None:
            self.compute_passes += 1
            self._open = begin_compute_pass(self.encoder, "compute" if label else "")
            if log is not None:
                log.append(("cbegin", "compute" if label else ""))
        elif timestamp_writes and self.timer is not None:
            last = self._last
            # ended, with its end timestamp last in the shared pass: nothing came after it
            if last is not None and last._ended and last._timestamps:
                shared = self.timer.share(timestamp_writes,
                                          last._timestamps["end_of_pass_write_index"])
        cp = self._last = shared_pass_class(self._open)(self._open, label, timestamp_writes,
                                                        not shared)
        return cp if log is None else LoggedPass(cp, log, label, timestamp_writes, not shared)

    def begin_shared_pass(self, label: str):
        """Begin the shared compute pass for commands made directly (a replay:
        frame/replay.py); returns it (its wgpu-native handle is `._internal`)."""
        self.end_compute()
        self.compute_passes += 1
        self._open = begin_compute_pass(self.encoder, label)
        return self._open

    def end_compute(self):
        """End the shared compute pass, if one is open (before any other encoder command)."""
        if self._open is not None:
            self._open.end()
            self._open = self._last = None
            if self.log is not None:
                self.log.append(("cend",))

    def command_encoder(self):
        """The GPUCommandEncoder, the shared compute pass ended (to record into it directly)."""
        self.end_compute()
        if self.log is not None:
            self.log.append(UNREPLAYABLE)  # what is recorded into it directly is not logged
        return self.encoder

    def begin_render_pass_from(self, struct, label: str, key):
        """A render pass begun from a WGPURenderPassDescriptor built already (gpu/render_passes.py;
        `key`: what it was built from), the shared compute pass ended first."""
        self.end_compute()
        encoder = self.encoder
        raw = _libf.wgpuCommandEncoderBeginRenderPass(encoder._internal, struct)
        rp = _native.GPURenderPassEncoder(label, raw, encoder._device)
        if self.log is None:
            return rp
        self.log.append(("rbegin", label, key, struct))
        return LoggedCommands(rp, self.log, "r")

    def finish(self):
        """The command buffer (the shared compute pass ended first)."""
        self.end_compute()
        if not self._native():
            return self.encoder.finish()
        raw = _libf.wgpuCommandEncoderFinish(self.encoder._internal,
                                             _descriptor("WGPUCommandBufferDescriptor *", ""))
        return _native.GPUCommandBuffer("", raw, self.encoder._device)

    def copy_buffer_to_buffer(self, source, source_offset, destination, destination_offset,
                              size):
        """The encoder's copy_buffer_to_buffer; outside a logged recording straight to
        wgpu-native (the frame loop's copies of timestamps and counters into its ring)."""
        if self.log is not None or not self._native():
            return self.__getattr__("copy_buffer_to_buffer")(
                source, source_offset, destination, destination_offset, size)
        self.end_compute()
        _libf.wgpuCommandEncoderCopyBufferToBuffer(
            self.encoder._internal, source._internal, int(source_offset),
            destination._internal, int(destination_offset), int(size))

    def resolve_query_set(self, query_set, first_query, query_count, destination,
                          destination_offset):
        """The encoder's resolve_query_set; outside a logged recording straight to wgpu-native
        (the timer's resolve, once a frame)."""
        if self.log is not None or not self._native():
            return self.__getattr__("resolve_query_set")(
                query_set, first_query, query_count, destination, destination_offset)
        self.end_compute()
        _libf.wgpuCommandEncoderResolveQuerySet(
            self.encoder._internal, query_set._internal, int(first_query), int(query_count),
            destination._internal, int(destination_offset))

    def _native(self) -> bool:
        return NATIVE_CALLS and isinstance(self.encoder, _native.GPUCommandEncoder)

    def __getattr__(self, name):
        # only for names this class lacks: the encoder's own commands
        self.end_compute()
        attr = getattr(self.encoder, name)
        if self.log is None or not callable(attr):
            return attr
        return LoggedCommands(self.encoder, self.log, "enc").call(name, attr)


#: logged in place of a command that a replay cannot repeat (frame/replay.py records the frame
#: every time then)
UNREPLAYABLE = ("unreplayable",)


class LoggedCommands:
    """A GPUCommandEncoder's or GPURenderPassEncoder's commands, each logged (`tag`, name,
    args, kwargs) before it is made. A command that returns something (a pass begun through
    it) logs UNREPLAYABLE: what is recorded into the result is not logged."""

    __slots__ = ("_target", "_log", "_tag")

    def __init__(self, target, log, tag):
        self._target, self._log, self._tag = target, log, tag

    def call(self, name, method):
        def logged(*args, **kwargs):
            self._log.append((self._tag, name, args, kwargs))
            out = method(*args, **kwargs)
            if out is not None:
                self._log.append(UNREPLAYABLE)
            return out
        return logged

    def __getattr__(self, name):
        attr = getattr(self._target, name)
        return self.call(name, attr) if callable(attr) else attr


class LoggedPass:
    """A Pass's share of the shared compute pass (`inner`, which makes the commands), each
    command also logged: ("ts", query set, index), ("pipe", pipeline), ("bind", index, group,
    offsets), ("disp", x, y, z), ("dispi", buffer, offset), ("push", label), ("pop",)."""

    __slots__ = ("_inner", "_log", "_label", "_timestamps")

    def __init__(self, inner, log, label, timestamp_writes, write_begin=True):
        self._inner, self._log, self._label = inner, log, label
        self._timestamps = timestamp_writes
        if label:
            log.append(("push", label))
        if timestamp_writes and write_begin:
            log.append(("ts", timestamp_writes["query_set"],
                        timestamp_writes["beginning_of_pass_write_index"]))

    def set_pipeline(self, pipeline):
        self._log.append(("pipe", pipeline))
        self._inner.set_pipeline(pipeline)

    def set_bind_group(self, index, bind_group, offsets=()):
        self._log.append(("bind", index, bind_group, tuple(offsets)))
        self._inner.set_bind_group(index, bind_group, offsets)

    def dispatch_workgroups(self, x, y=1, z=1):
        self._log.append(("disp", x, y, z))
        self._inner.dispatch_workgroups(x, y, z)

    def dispatch_workgroups_indirect(self, buffer, offset):
        self._log.append(("dispi", buffer, offset))
        self._inner.dispatch_workgroups_indirect(buffer, offset)

    def end(self):
        if self._timestamps:
            self._log.append(("ts", self._timestamps["query_set"],
                              self._timestamps["end_of_pass_write_index"]))
        if self._label:
            self._log.append(("pop",))
        self._inner.end()


class PassInSharedCompute:
    """One Pass's share of the shared compute pass: its commands go to the shared pass, its
    timestamps are written around them (the beginning's not when `write_begin` is False: the
    pass before it ended there, GpuTimer.share), its label is a debug group."""

    __slots__ = ("_pass", "_label", "_timestamps", "_ended")

    def __init__(self, shared, label: str, timestamp_writes, write_begin=True):
        self._pass, self._label, self._timestamps = shared, label, timestamp_writes
        self._ended = False
        if label:
            shared.push_debug_group(label)
        if timestamp_writes and write_begin:
            write_timestamp(shared, timestamp_writes["query_set"],
                            timestamp_writes["beginning_of_pass_write_index"])

    def set_pipeline(self, pipeline):
        self._pass.set_pipeline(pipeline)

    def set_bind_group(self, index, bind_group, *offsets):
        self._pass.set_bind_group(index, bind_group, *offsets)

    def dispatch_workgroups(self, x, y=1, z=1):
        self._pass.dispatch_workgroups(x, y, z)

    def dispatch_workgroups_indirect(self, buffer, offset):
        self._pass.dispatch_workgroups_indirect(buffer, offset)

    def end(self):
        if self._timestamps:
            write_timestamp(self._pass, self._timestamps["query_set"],
                            self._timestamps["end_of_pass_write_index"])
        if self._label:
            self._pass.pop_debug_group()
        self._ended = True


#: dynamic offsets as the C array wgpu-native reads (during the call only): the same few
#: tuples every frame (the passes' uniform slots), so each is made once
_OFFSETS: dict[tuple, object] = {}


def c_offsets(offsets) -> object:
    offsets = tuple(offsets)
    c = _OFFSETS.get(offsets)
    if c is None:
        if len(_OFFSETS) > 4096:
            _OFFSETS.clear()
        c = _OFFSETS[offsets] = _ffi.new("uint32_t[]", offsets)
    return c


class NativePassInSharedCompute(PassInSharedCompute):
    """PassInSharedCompute calling the wgpu-native functions that wgpu-py's methods call
    (through the same error-capturing `libf`), without its per-call argument handling.

    Why: a frame records ~13 compute passes of ~5 such calls each, and wgpu-py's side of a
    call (list and cffi array of the offsets, keep-alive bookkeeping, extras.write_timestamp's
    checks) is about as long as the native call: set_bind_group 2.9 -> 1.7 us, write_timestamp
    2.1 -> 1.6 us on lavapipe. Nothing else differs: wgpu-py keeps nothing alive for a compute
    pass either (its `_maybe_keep_alive` does nothing there)."""

    __slots__ = ("_raw",)

    def __init__(self, shared, label: str, timestamp_writes, write_begin=True):
        self._pass, self._label, self._timestamps = shared, label, timestamp_writes
        self._raw = shared._internal
        self._ended = False
        if label:
            shared.push_debug_group(label)
        if timestamp_writes and write_begin:
            _libf.wgpuComputePassEncoderWriteTimestamp(
                self._raw, timestamp_writes["query_set"]._internal,
                timestamp_writes["beginning_of_pass_write_index"])

    def set_pipeline(self, pipeline):
        _libf.wgpuComputePassEncoderSetPipeline(self._raw, pipeline._internal)

    def set_bind_group(self, index, bind_group, offsets=()):
        _libf.wgpuComputePassEncoderSetBindGroup(self._raw, index, bind_group._internal,
                                                 len(offsets), c_offsets(offsets))

    def dispatch_workgroups(self, x, y=1, z=1):
        _libf.wgpuComputePassEncoderDispatchWorkgroups(self._raw, x, y, z)

    def end(self):
        if self._timestamps:
            _libf.wgpuComputePassEncoderWriteTimestamp(
                self._raw, self._timestamps["query_set"]._internal,
                self._timestamps["end_of_pass_write_index"])
        if self._label:
            self._pass.pop_debug_group()
        self._ended = True


#: WGPU_IL_PLAIN_CALLS=1: every call through wgpu-py's methods (to compare)
NATIVE_CALLS = _NATIVE and os.environ.get("WGPU_IL_PLAIN_CALLS", "") in ("", "0")
#: what frame/replay.py calls: wgpu-native's functions with wgpu-py's error capture (`libf`)
#: and without (`lib`), cffi, wgpu-py's command encoder class, the dynamic offsets' C arrays
LIBF = _libf if _NATIVE else None
LIB = _native.lib if _NATIVE else None
FFI = _ffi if _NATIVE else None
NATIVE_ENCODER = _native.GPUCommandEncoder if _NATIVE else None


def shared_pass_class(shared) -> type:
    """What a Pass gets of the shared compute pass `shared`: direct native calls on wgpu-py's
    own compute pass, its methods on anything else (tests' stand-ins)."""
    if NATIVE_CALLS and isinstance(shared, _NativeComputePass):
        return NativePassInSharedCompute
    return PassInSharedCompute


#: (C type, label) → a descriptor of nothing but its label: wgpu-py builds one in Python for
#: every command encoder, compute pass and command buffer (~4-8 µs each); wgpu-native reads it
#: during the call only, so one of each serves every frame
_LABELLED: dict[tuple, object] = {}


def _descriptor(ctype: str, label: str):
    struct = _LABELLED.get((ctype, label))
    if struct is None:
        struct = _LABELLED[ctype, label] = _native.new_struct_p(
            ctype, label=_native.to_c_string_view(label))
    return struct


def create_command_encoder(device, label: str):
    """device.create_command_encoder(label=label), from a descriptor made once: 13 -> 5 µs on
    lavapipe (one a frame)."""
    if not (NATIVE_CALLS and isinstance(device, _native.GPUDevice)):
        return device.create_command_encoder(label=label)
    raw = _libf.wgpuDeviceCreateCommandEncoder(
        device._internal, _descriptor("WGPUCommandEncoderDescriptor *", label))
    return _native.GPUCommandEncoder(label, raw, device)


def begin_compute_pass(encoder, label: str):
    """encoder.begin_compute_pass(label=label) without timestamps (the shared pass writes them
    inside), from a descriptor made once: begin + end 10 -> 6 µs on lavapipe (2-4 a frame)."""
    if not (NATIVE_CALLS and isinstance(encoder, _native.GPUCommandEncoder)):
        return encoder.begin_compute_pass(label=label)
    raw = _libf.wgpuCommandEncoderBeginComputePass(
        encoder._internal, _descriptor("WGPUComputePassDescriptor *", label))
    return _NativeComputePass(label, raw, encoder._device)
