"""Small helpers shared by the passes: pipelines, textures, dispatch sizes, read-back, timers."""

from __future__ import annotations

import os

import numpy as np
import wgpu

from ..core.messages import warn
from ..errors import DeviceLimitError
from . import shaders

#: WGPU_IL_PASS_LABELS=1 names the frame's compute and render passes (for GPU captures and
#: validation messages). Off by default: a labelled pass cost ~6 µs more to begin on lavapipe
#: with 13 passes in a command encoder (wgpu-native keeps the label per pass; more per pass the
#: more passes the encoder holds: +106 µs each at 200), a tenth of a frame's recording. The
#: timestamps name every pass either way (GpuTimer.names).
PASS_LABELS = os.environ.get("WGPU_IL_PASS_LABELS", "") not in ("", "0")


def pass_label(name: str) -> str:
    """The label a frame's pass is given: its name with WGPU_IL_PASS_LABELS=1, else none."""
    return name if PASS_LABELS else ""

TEXTURE_RW = (wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.STORAGE_BINDING
              | wgpu.TextureUsage.COPY_SRC | wgpu.TextureUsage.COPY_DST)
TARGET_RW = (wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.RENDER_ATTACHMENT
             | wgpu.TextureUsage.COPY_SRC | wgpu.TextureUsage.COPY_DST)

# Bytes per texel and numpy read-back layout of the formats we use.
FORMATS = {
    "rgba32float": (16, np.float32, 4),
    "rgba8unorm": (4, np.uint8, 4),
    "depth32float": (4, np.float32, 1),
    "r32uint": (4, np.uint32, 1),
    "rgba32uint": (16, np.uint32, 4),
    "rg32uint": (8, np.uint32, 2),  # the packed RSM's albedo (common/rsm_packing.wgsl)
    "r32float": (4, np.float32, 1),
}


def shader_module(device, name: str):
    return device.create_shader_module(label=name, code=shaders.load(name))


def workgroups(gpu, n: int, size: int) -> int:
    count = -(-n // size)
    top = gpu.limit("max-compute-workgroups-per-dimension")
    if count > top:
        raise DeviceLimitError(f"{count} workgroups exceed this GPU's {top} per dispatch dimension")
    return count


def uniform_buffer(device, struct, label: str):
    return device.create_buffer(label=label, size=struct.size,
                                usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)


def write_uniform(queue, buffer, data) -> None:
    """queue.write_buffer(buffer, 0, data), skipped when `data` is what was last written into
    `buffer` through here (the buffer keeps it; frames in flight see the writes in queue order).
    Most per-frame uniforms repeat from frame to frame, and each write is a native call with
    its own staging copy: only write uniform buffers that are written through here alone."""
    raw = data if isinstance(data, bytes) else np.asarray(data).tobytes()
    if getattr(buffer, "wgpu_il_written", None) == raw:
        return
    queue.write_buffer(buffer, 0, raw)
    buffer.wgpu_il_written = raw


def texture(device, name: str, size, fmt: str, usage=TEXTURE_RW):
    return device.create_texture(label=name, size=(size[0], size[1], 1), format=fmt, usage=usage)


def texture_row_bytes(tex) -> int:
    """Bytes per row of a texture's read-back copy (texture-to-buffer copies need 256-byte rows)."""
    return -(-tex.size[0] * FORMATS[tex.format][0] // 256) * 256


def copy_texture_to(encoder, tex, buf, offset: int = 0):
    """Record the copy of `tex` into the MAP_READ buffer `buf` at `offset` (texture_row_bytes
    rows; `offset` a multiple of 256 keeps every texture format's copy aligned)."""
    w, h = tex.size[0], tex.size[1]
    src = {"texture": tex, "mip_level": 0, "origin": (0, 0, 0)}
    if tex.format.startswith("depth"):
        src["aspect"] = "depth-only"
    encoder.copy_texture_to_buffer(src, {"buffer": buf, "offset": offset,
                                         "bytes_per_row": texture_row_bytes(tex),
                                         "rows_per_image": h}, (w, h, 1))


def texture_from_mapped(buf, tex, offset: int = 0) -> np.ndarray:
    """The H×W×C array that copy_texture_to put at `offset` of a mapped buffer (copied out)."""
    texel, dtype, channels = FORMATS[tex.format]
    w, h = tex.size[0], tex.size[1]
    row = texture_row_bytes(tex)
    raw = np.frombuffer(buf.read_mapped(offset, row * h, copy=False), np.uint8)
    # a view of the mapped rows without their padding (each row's texels are contiguous, so
    # it can be viewed as texels), then ONE copy out of the mapped memory: before, a padded
    # row (width × texel not a multiple of 256) was copied twice, 2 × 4 MiB a 512² float AOV
    texels = raw.reshape(h, row)[:, : w * texel].view(dtype).reshape(h, w, channels)
    if dtype == np.float16:
        return texels.astype(np.float32)  # buffers are float32 to their readers
    return np.array(texels, order="C")


def readback_buffer(device, tex, label="readback"):
    return device.create_buffer(label=label, size=texture_row_bytes(tex) * tex.size[1],
                                usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)


def read_textures(device, textures: dict) -> dict[str, np.ndarray]:
    """Copy every texture to a mapped buffer in one submission; returns H×W×C numpy arrays."""
    encoder = device.create_command_encoder(label="readback")
    staged = {}
    for name, tex in textures.items():
        buf = readback_buffer(device, tex)
        copy_texture_to(encoder, tex, buf)
        staged[name] = (buf, tex)
    device.queue.submit([encoder.finish()])
    out = {}
    for name, (buf, tex) in staged.items():
        buf.map_sync(wgpu.MapMode.READ)
        out[name] = texture_from_mapped(buf, tex)
        buf.unmap()
        buf.destroy()
    return out


def read_buffer(device, buffer, dtype=np.uint32) -> np.ndarray:
    return np.frombuffer(device.queue.read_buffer(buffer), dtype).copy()


class NoTimer:
    """A timer that times nothing (GpuTimer's `writes`, no query written): for passes recorded
    outside a frame's timing, such as a shadow structure built alone or timed by wall clock."""

    def writes(self, name: str):
        return None


class GpuTimer:
    """Per-pass GPU time from timestamp queries (beginning and end of each pass). A pass that
    begins right where the one before it ended, inside one shared compute pass with nothing
    between them (frame/encoder.py), begins at that pass's end query (`share`): one timestamp
    written instead of two, the same figures (the two were written back to back). Why: a
    timestamp write was ~1.7 µs of a replayed frame's native calls and its finish on lavapipe,
    and the default frame's 11 compute passes in a row wrote 22 of them."""

    #: passes timed per frame at first; a frame timing more grows the query set (`grow`)
    MAX_PASSES = 256
    #: the most: a WebGPU query set holds at most 4096 queries
    LIMIT_PASSES = 2048

    def __init__(self, gpu):
        self.enabled = gpu.has_timestamps
        self.device = gpu.device
        #: ns per timestamp tick (timestamp_period_ns): timings_ms scales the ticks by it
        self.period_ns = timestamp_period_ns(gpu.device) if self.enabled else 1.0
        self.names: list[str] = []
        #: (begin, end) query index of each pass in `names`, and the queries the frame uses
        self.queries: list[tuple[int, int]] = []
        self.query_count = 0
        self.max_passes = self.MAX_PASSES
        self._wanted = 0  # passes the frame asked to time (beyond max_passes: untimed)
        self._warned_untimed = False  # said once per timer: every frame past the limit repeats it
        if self.enabled:
            self._allocate()

    def _allocate(self):
        n = 2 * self.max_passes
        self.query_set = self.device.create_query_set(type=wgpu.QueryType.timestamp, count=n)
        self.resolved = self.device.create_buffer(
            size=8 * n, usage=wgpu.BufferUsage.QUERY_RESOLVE | wgpu.BufferUsage.COPY_SRC)

    def begin_frame(self):
        self.names = []
        self.queries = []
        self.query_count = 0
        self._wanted = 0

    def writes(self, name: str):
        """timestamp_writes for the next pass, or None without timestamp support (or beyond
        the query set: the frame is then recorded again after `grow`)."""
        if not self.enabled:
            return None
        self._wanted += 1
        i = len(self.names)
        if i >= self.max_passes:
            return None
        self.names.append(name)
        begin = self.query_count
        self.query_count += 2
        self.queries.append((begin, begin + 1))
        return {"query_set": self.query_set, "beginning_of_pass_write_index": begin,
                "end_of_pass_write_index": begin + 1}

    def share(self, writes: dict, previous_end: int) -> bool:
        """Let the pass of `writes` (the last one given) begin at query `previous_end`, the end
        of the pass right before it (nothing recorded between them): its end moves down to
        the query after that, and its begin is not written. False (nothing changed) unless
        `writes` is the last pair handed out and directly follows `previous_end`."""
        begin = writes["beginning_of_pass_write_index"]
        if (begin != self.query_count - 2 or previous_end != begin - 1
                or writes["query_set"] is not self.query_set):
            return False
        writes["beginning_of_pass_write_index"] = previous_end
        writes["end_of_pass_write_index"] = begin
        self.queries[-1] = (previous_end, begin)
        self.query_count -= 1
        return True

    def frame_state(self) -> tuple:
        """The passes the frame recorded so far asked to time: (names, how many asked, their
        queries, queries used), which a replayed frame sets again (frame/replay.py)."""
        return (tuple(self.names), self._wanted, tuple(self.queries), self.query_count)

    def restore_frame_state(self, state: tuple):
        self.names, self._wanted = list(state[0]), state[1]
        self.queries, self.query_count = list(state[2]), state[3]

    def layout(self) -> tuple:
        """(names, queries) of the frame recorded last: what timings_ms reads its ticks by."""
        return (list(self.names), list(self.queries))

    def grow(self) -> bool:
        """After recording a frame: True when it asked to time more passes than the query set
        holds (many light views: a point light's six faces record ~80 timed passes), after
        growing it to hold them; the caller records the frame again (its timestamps would
        miss passes). Beyond LIMIT_PASSES the rest stay untimed: said once (a warning), and
        counted in every such frame's stats ("untimed_passes")."""
        if self._wanted <= self.max_passes:
            return False
        if self.max_passes >= self.LIMIT_PASSES:
            if not self._warned_untimed:
                self._warned_untimed = True
                warn(
                    f"a frame records {self._wanted} timed passes and a timestamp query set "
                    f"holds {self.LIMIT_PASSES}: the last {self.untimed} are untimed, so its GPU "
                    "ms cover only the timed ones (Frame.stats['untimed_passes']); lower the "
                    "light budget (max_shadowed_lights, max_il_lights) or render fewer lights "
                    "(--lights N) to time them all: a view within a budget records several, "
                    "one beyond both budgets of a light kind added from outside two (its "
                    "direct light and its sum; the built-in kinds' are lit together)")
            return False
        while self.max_passes < min(self._wanted, self.LIMIT_PASSES):
            self.max_passes *= 2
        self.max_passes = min(self.max_passes, self.LIMIT_PASSES)
        self._allocate()  # the frames in flight keep the old set: their copies are recorded
        return True

    @property
    def untimed(self) -> int:
        """Passes of the frame recorded last that asked for timestamps and got none."""
        return max(self._wanted - len(self.names), 0) if self.enabled else 0

    def resolve(self, encoder):
        if self.enabled and self.names:
            encoder.resolve_query_set(self.query_set, 0, self.query_count, self.resolved, 0)

    def copy_to(self, encoder, buffer, offset: int = 0) -> int:
        """Record the copy of this frame's resolved timestamps into `buffer` at `offset` (a
        read-back ring slot: the frames in flight share the query set, since the queue runs
        their passes, resolves and copies in submission order); returns the bytes copied."""
        if not self.enabled or not self.names:
            return 0
        size = 8 * self.query_count
        encoder.copy_buffer_to_buffer(self.resolved, 0, buffer, offset, size)
        return size

    @property
    def bytes_per_frame(self) -> int:
        """Most bytes copy_to copies for one frame (of the query set now)."""
        return 16 * self.max_passes if self.enabled else 0

    def read(self) -> dict[str, float]:
        """Milliseconds per pass (summed when a name repeats) plus 'frame': first start to last end."""
        if not self.enabled or not self.names:
            return {}
        return timings_ms(self.names, self.device.queue.read_buffer(
            self.resolved, 0, 8 * self.query_count), self.period_ns, self.queries)


def timestamp_period_ns(device) -> float:
    """Nanoseconds per timestamp tick of `device`'s queue. WebGPU promises timestamps in ns, but
    wgpu-native resolves the GPU's raw ticks unless its instance asks for a normalising compute
    pass (WGPUInstanceFlag_AutomaticTimestampNormalization): 1.0 on NVIDIA's Vulkan driver and
    on lavapipe, 52.08 on Intel GPUs, for example. wgpu-py 0.32 has no public call for it, so
    this asks wgpu-native (wgpuQueueGetTimestampPeriod); 1.0 where that is not there."""
    try:
        from wgpu.backends.wgpu_native._api import libf

        period = float(libf.wgpuQueueGetTimestampPeriod(device.queue._internal))
    except Exception:  # noqa: BLE001 (another wgpu-py: no such function or handle)
        return 1.0
    return period if np.isfinite(period) and period > 0 else 1.0


def timings_ms(names: list[str], raw, period_ns: float = 1.0,
               queries=None) -> dict[str, float]:
    """Pass name → GPU ms (summed when a name repeats) plus 'frame' (first start to last end) from
    the resolved timestamps (raw bytes, 8 per query), `period_ns` ns a tick
    (GpuTimer.period_ns). `queries`: each pass's (begin, end) query index (GpuTimer.queries);
    None: 2i and 2i + 1 for pass i."""
    if not names:
        return {}
    if queries is None:
        queries = [(2 * i, 2 * i + 1) for i in range(len(names))]
    count = max(end for _, end in queries) + 1
    # as Python ints (int64 as before: a tick past 2^63 reads negative, as numpy's did): the
    # per-pass loop over numpy scalars took ~60 µs of every collected frame on lavapipe
    ticks = np.frombuffer(raw, np.uint64, count=count).astype(np.int64).tolist()
    to_ms = period_ns * 1e-6
    out: dict[str, float] = {}
    for name, (begin, end) in zip(names, queries):
        out[name] = out.get(name, 0.0) + max(ticks[end] - ticks[begin], 0) * to_ms
    out["frame"] = max(max(ticks[end] for _, end in queries)
                       - min(ticks[begin] for begin, _ in queries), 0) * to_ms
    return out
