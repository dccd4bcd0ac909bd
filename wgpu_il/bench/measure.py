"""The one measurement loop of `wgpu-il bench` and `wgpu-il compare-shadows`: a fresh Renderer
per configuration, warm-up, then timed frames that read nothing back but the timestamps.

Each configuration gets a fresh Renderer; it renders `warmup` frames (pipelines, uploads,
caches, pool growth) and goes on warming up until WARMUP_MIN_S have passed, then renders
`frames` timed frames with `buffers=()` and `read_image=False`. Reading back a 1280×1024 float
image takes longer than the frame on a fast GPU, and a GPU idle that long between frames drops
its clocks: on an H200 the same passes then read up to 3.3× slower, at random, from one
configuration to the next.
"""

from __future__ import annotations

import contextlib
import gc
import time
from dataclasses import dataclass, field

from .options import DEFAULT_DEPTH, DEFAULT_PIPELINED

#: warm-up goes on (past `warmup` frames) until this long has passed, so that a GPU has
#: raised its clocks before the timed frames
WARMUP_MIN_S = 0.5


def summarize(values) -> dict | None:
    """median / p10 / p90 / min / max / mean / n of a list of numbers (None if empty)."""
    import numpy as np

    v = np.asarray([x for x in values if x is not None], np.float64)
    if v.size == 0:
        return None
    p10, med, p90 = np.percentile(v, [10, 50, 90])
    return {"median": float(med), "p10": float(p10), "p90": float(p90), "min": float(v.min()),
            "max": float(v.max()), "mean": float(v.mean()), "n": int(v.size)}


def median(values) -> float | None:
    """The median of the values that are not None (None if there are none)."""
    stats = summarize(values)
    return stats["median"] if stats else None


@contextlib.contextmanager
def renderer_for(settings: dict):
    """A fresh Renderer for `settings` (RenderSettings keywords, width and height included) and
    its construction wall time in ms; its textures are destroyed on leaving, so that the next
    configuration starts with the memory free."""
    from ..renderer import Renderer

    kw = dict(settings)
    width, height = kw.pop("width"), kw.pop("height")
    t0 = time.perf_counter()
    renderer = Renderer(width, height, **kw)
    setup_ms = (time.perf_counter() - t0) * 1e3
    try:
        yield renderer, setup_ms
    finally:
        for tex in list(renderer.textures.textures.values()):
            tex.destroy()
        del renderer
        gc.collect()


@dataclass
class FrameSeries:
    """What the timed frames gave: per frame, the GPU timings (`Frame.timings`), CPU ms, wall
    ms of the whole render() call, and (when asked for) memory samples; the last Frame."""

    timings: list[dict] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    wall_ms: list[float] = field(default_factory=list)
    samples: list = field(default_factory=list)
    last: object = None

    def pass_names(self) -> list[str]:
        """Every timed pass, in frame order ("frame", the whole frame, left out)."""
        return list(dict.fromkeys(n for t in self.timings for n in t if n != "frame"))


def timed_frames(renderer, scene, frames: int, warmup: int, tick=lambda: None,
                 sample=None) -> FrameSeries:
    """Warm up, then render `frames` timed frames of `scene` (see the module docstring).
    `tick()` runs after every warm-up and timed frame (a progress bar); `sample(renderer)`, when
    given, after every timed frame, its results in `samples` (memory counts)."""
    t_warm = time.perf_counter()
    for _ in range(warmup):
        renderer.render(scene, buffers=(), read_image=False)
        tick()
    while warmup > 0 and time.perf_counter() - t_warm < WARMUP_MIN_S:
        renderer.render(scene, buffers=(), read_image=False)
    series = FrameSeries()
    for _ in range(frames):
        t = time.perf_counter()
        frame = renderer.render(scene, buffers=(), read_image=False)
        series.wall_ms.append((time.perf_counter() - t) * 1e3)
        series.timings.append(dict(frame.timings))
        series.cpu_ms.append(frame.cpu_ms)
        if sample is not None:
            series.samples.append(sample(renderer))
        series.last = frame
        tick()
    return series


@dataclass
class PipelinedSeries:
    """The pipelined frames (Renderer.frames with `depth` in flight): wall seconds from the
    first submit to the last frame done, and per frame the CPU ms (Python: upload and
    recording), the submit's ms (the driver) and the GPU frame ms."""

    frames: int
    depth: int
    wall_s: float
    cpu_ms: list[float] = field(default_factory=list)
    submit_ms: list[float] = field(default_factory=list)
    gpu_ms: list[float] = field(default_factory=list)
    overflowed: int = 0

    def result(self) -> dict:
        """The bench result's "pipelined" entry: wall FPS, GPU-time FPS of the same frames and
        their ratio (1.0: the loop keeps up with the GPU), CPU ms per frame."""
        wall_fps = self.frames / self.wall_s if self.wall_s > 0 else None
        gpu = median(self.gpu_ms)
        gpu_fps = 1e3 / gpu if gpu else None
        return {"frames": self.frames, "depth": self.depth, "wall_s": self.wall_s,
                "wall_fps": wall_fps, "wall_ms_per_frame": 1e3 * self.wall_s / self.frames,
                "gpu_fps": gpu_fps, "gpu_frame_ms": summarize(self.gpu_ms),
                "wall_over_gpu_fps": wall_fps / gpu_fps if wall_fps and gpu_fps else None,
                "cpu_ms": summarize(self.cpu_ms), "submit_ms": summarize(self.submit_ms),
                "overflowed": self.overflowed}


def pipelined_frames(renderer, scene, frames: int = DEFAULT_PIPELINED,
                     depth: int = DEFAULT_DEPTH) -> PipelinedSeries:
    """`frames` frames of `scene` through the pipelined loop (nothing read back but timestamps
    and counters), after 2·depth frames that fill the ring; the renderer is warm already."""
    from ..frame.loop import FrameLoop

    for _ in FrameLoop(renderer, depth=depth, read_image=False, recover="flag").run(
            scene, [None] * (2 * depth)):
        pass
    loop = FrameLoop(renderer, depth=depth, read_image=False, recover="flag")
    series = PipelinedSeries(frames, depth, 0.0)
    for frame in loop.run(scene, [None] * frames):
        series.cpu_ms.append(frame.cpu_ms)
        series.submit_ms.append(frame.stats.get("submit_ms", 0.0))
        if "frame" in frame.timings:
            series.gpu_ms.append(frame.timings["frame"])
        series.overflowed += bool(frame.stats.get("overflowed"))
    series.wall_s = loop.last_done - loop.first_submit
    return series
