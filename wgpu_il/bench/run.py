"""`wgpu-il bench`: the benchmark harness behind every performance figure of this project, and
`wgpu-il bench --report` (report.py), which turns its result files into a markdown table and
plots. Options: options.py; the frame loop: measure.py; memory: memory.py; provenance (git,
host, device) and the JSON writer: provenance.py; the command line: wgpu_il/cli/bench.py.

Running
-------
    wgpu-il bench [SCENE...] [--sizes 640x512,1280x1024,1920x1080] [--kernel 5,9,15,21]
                  [--shadows off,all] [--rsm-size 256] [--il kernel] [--il-scale 0.5]
                  [--set NAME=V1,V2 ...] [--frames 20] [--warmup 3] [--out results/NAME.json]
                  [--report-dir DIR]
    wgpu-il bench --report RESULTS.json... [--report-dir DIR]

SCENE: a built-in (`cornell`, `occluder`, `atrium`, `atrium:N` = the atrium at detail N,
`atrium@100k` = the atrium detail closest to 100 000 triangles; k/M suffixes allowed) or a
.gltf/.glb/.obj file. Every option taking a list sweeps it: the configurations are the Cartesian
product scene × size × kernel × shadows × rsm size × il × il scale × each `--set` setting.
`--shadows` takes the `shadows` setting's choices (settings.SHADOW_MODES), `all` (every
mode, off included) or `on` (every mode but off). `--set` sweeps any other RenderSettings field.
All configurations are validated before the first frame; an invalid one raises SettingsError.

Each configuration gets a fresh Renderer, warm-up frames and timed frames that read nothing
back but the timestamps: the loop is measure.py's (shared with `compare-shadows`), which says
why.

Measured per configuration
--------------------------
- GPU time per pass and for the whole frame (timestamp queries; `Frame.timings`, ms): median,
  p10, p90, min, max, mean over the timed frames; FPS = 1000 / median frame GPU ms.
- CPU ms per frame: `Frame.cpu_ms`, the Python side of recording and submitting the frame.
- wall ms per frame: the whole `render(read_image=False)` call, including the wait for the GPU
  (wall FPS = 1000 / median wall ms).
- VPL evaluations/s of the IL passes: stats["vpl_evaluations"] / (median "indirect" GPU s, plus
  "far_field" for il="hybrid").
- traced segments/s of the indirect-shadow pass, when the frame's stats have "segments_traced":
  segments / (median GPU s of the trace pass: the first of SHADOW_TRACE_PASSES present, else the
  first pass whose name contains "trace" or "block" and none of "blur", "build", "upsample").
- peak GPU memory allocated by the renderer: after every timed frame, every wgpu buffer and
  texture reachable from the Renderer object (its texture registry, passes, uniform buffers,
  timer, the uploaded scene, pools of later passes) is summed: buffers by their size, textures
  by width × height × layers × bytes per texel × samples over all mip levels. The maximum over
  the frames is `gpu_memory.peak_bytes`. Transient staging buffers of the read-back are not
  counted. As a cross-check, `gpu_memory.wgpu_resource_mem_bytes` is the peak of wgpu-py's own
  process-wide count (`wgpu.diagnostics.object_counts`, "resource_mem": every live buffer and
  texture of the process, not only the renderer's).

JSON schema ("wgpu_il.bench/1")
-------------------------------
    {
      "schema": "wgpu_il.bench/1",
      "created": "2026-12-14T10:00:00+00:00",       # UTC, ISO 8601
      "command": ["wgpu-il", "bench", ...],
      "git": {"revision": "<sha>[-dirty]", "dirty": bool},   # revision "unknown" outside git
      "host": {"python": "3.11.2", "wgpu": "0.32.0", "wgpu_native": "...", "numpy": "...",
               "wgpu_il": "0.1.0", "platform": "...", "cpu_count": int,
               "load_average": [1, 5, 15 min], "load_average_end": [...]},  # shared machines
      "device": {"adapter": "NVIDIA H100 ...", "backend": "Vulkan", "driver": "...",
                 "vendor": "...", "adapter_type": "DiscreteGPU", "timestamps": bool},
      "options": {"scenes": [...], "sizes": [[w, h], ...], "kernels": [...], "shadows": [...],
                  "rsm_sizes": [...], "il": [...], "il_scales": [...], "set": {name: [...]},
                  "frames": int, "warmup": int},
      "results": [{
          "scene": "atrium",                 # Scene.name
          "scene_spec": "atrium@100k",       # as given on the command line
          "triangles": int,
          "width": int, "height": int,
          "settings": {...},                 # every RenderSettings field
          "frames": int, "warmup": int,
          "setup_ms": float,                 # Renderer() construction, wall
          "passes": {"gbuffer": STATS, ...}, # GPU ms per pass, in frame order
          "frame_ms": STATS,                 # whole-frame GPU ms (first pass start → last end)
          "passes_sum_ms": STATS,            # per frame, the sum of the passes (≤ frame_ms;
                                             # much less: idle gaps or unreliable timestamps)
          "fps": float | null,               # 1000 / frame_ms.median
          "cpu_ms": STATS, "wall_ms": STATS, "wall_fps": float,
          "stats": {...},                    # Frame.stats of the last frame
          "vpl_evaluations_per_s": float | null,
          "segments_traced_per_s": float | null,
          "segments_pass": str | null,       # the pass segments/s was computed from
          "gpu_memory": {"peak_bytes": int, "textures_bytes": int, "buffers_bytes": int,
                         "wgpu_resource_mem_bytes": int | null, "method": str},
          "error": str                       # only when the configuration failed
      }, ...]
    }
    STATS = {"median": ms, "p10": ms, "p90": ms, "min": ms, "max": ms, "mean": ms, "n": int}

GPU timings are null (and FPS null) on adapters without timestamp queries. Results are written
atomically after every configuration, so an interrupted sweep keeps what it measured: into
--out, or beside an existing --out as NAME.partial.json until the sweep is done (an
interrupted rerun leaves the earlier results file as it was; the message names the partial).

Reporting
---------
`--report` reads one or more result files and writes DIR/REPORT.md (a table per result: median
ms per pass, frame ms, FPS, CPU ms, VPL evaluations/s, segments/s, GPU memory; the talk's
figures side by side) and PNG plots (time per pass vs resolution, vs kernel size, vs triangle
count: each only where the data has two or more values of that axis with everything else fixed).

matplotlib (plots) and tqdm (progress bar) are optional: `pip install 'wgpu_il[bench]'`.
"""

from __future__ import annotations

import dataclasses
import datetime
import sys

from ..errors import WgpuIlError
from .measure import pipelined_frames, renderer_for, summarize, timed_frames
from .memory import MEMORY_METHOD, renderer_gpu_memory, wgpu_resource_mem
from .options import DEFAULT_DEPTH, DEFAULT_PIPELINED, BenchOptions, resolve_scene_spec
from .provenance import device_info, git_revision, host_info, jsonable, load_average, write_json
from .report import SCHEMA, fmt_rate

#: candidate names of the indirect-shadow trace pass, in order of preference
SHADOW_TRACE_PASSES = ("blocked", "blocked_il", "shadow_trace", "trace", "shadow.trace",
                       "indirect_shadow", "shadow")


def trace_pass(names) -> str | None:
    for n in SHADOW_TRACE_PASSES:
        if n in names:
            return n
    for n in names:
        low = n.lower()
        if ("trace" in low or "block" in low) and not any(w in low for w in ("blur", "build", "upsample")):
            return n
    return None


def measure(scene, scene_spec: str, kw: dict, frames: int, warmup: int, tick=lambda: None,
            pipelined: int = DEFAULT_PIPELINED, depth: int = DEFAULT_DEPTH) -> dict:
    """Warm up, render `frames` timed frames of `scene` with settings `kw`, then (unless
    `pipelined` is 0) that many frames with `depth` in flight; return one result."""
    def memory(renderer):
        return renderer_gpu_memory(renderer), wgpu_resource_mem()

    with renderer_for(kw) as (renderer, setup_ms):
        series = timed_frames(renderer, scene, frames, warmup, tick, sample=memory)
        piped = pipelined_frames(renderer, scene, pipelined, depth).result() if pipelined else None
        settings = dataclasses.asdict(renderer.settings)
    timings = series.timings
    names = series.pass_names()
    passes = {n: summarize(t.get(n) for t in timings) for n in names}
    frame_ms = summarize(t.get("frame") for t in timings)
    passes_sum = summarize(sum(v for n, v in t.items() if n != "frame") if t else None
                           for t in timings)
    stats = jsonable(dict(series.last.stats))
    vpl_rate = None
    # il="hybrid" counts the far field's evaluations too: divide by both gathers' time (a far
    # field evaluated inside the blocked-IL trace has no pass of its own: left out of both)
    gather_ms = sum(passes[n]["median"] for n in ("indirect", "far_field") if passes.get(n))
    if "vpl_evaluations" in stats and passes.get("indirect") and gather_ms > 0:
        evaluations = stats["vpl_evaluations"] - stats.get("far_vpl_evaluations_in_trace", 0)
        vpl_rate = evaluations / (gather_ms * 1e-3)
    seg_pass = seg_rate = None
    if "segments_traced" in stats:
        seg_pass = trace_pass(names)
        if seg_pass and passes[seg_pass] and passes[seg_pass]["median"] > 0:
            seg_rate = stats["segments_traced"] / (passes[seg_pass]["median"] * 1e-3)
    peak = max((m for m, _ in series.samples), key=lambda m: m["total_bytes"])
    diag_values = [d for _, d in series.samples if d is not None]
    wall_summary = summarize(series.wall_ms)
    return {
        "scene": scene.name, "scene_spec": scene_spec, "triangles": int(scene.triangle_count),
        "width": kw["width"], "height": kw["height"], "settings": settings,
        "frames": frames, "warmup": warmup, "setup_ms": setup_ms,
        "passes": passes, "frame_ms": frame_ms, "passes_sum_ms": passes_sum,
        "fps": 1e3 / frame_ms["median"] if frame_ms and frame_ms["median"] > 0 else None,
        "cpu_ms": summarize(series.cpu_ms), "wall_ms": wall_summary,
        "wall_fps": 1e3 / wall_summary["median"] if wall_summary["median"] > 0 else None,
        # frames in flight: frames presented per wall second (the "real FPS") and its ratio to
        # the GPU-time FPS of the same frames
        "pipelined": piped,
        "real_fps": piped["wall_fps"] if piped else None,
        "stats": stats,
        "vpl_evaluations_per_s": vpl_rate,
        "segments_traced_per_s": seg_rate, "segments_pass": seg_pass,
        "gpu_memory": {"peak_bytes": peak["total_bytes"], "textures_bytes": peak["textures_bytes"],
                       "buffers_bytes": peak["buffers_bytes"],
                       "wgpu_resource_mem_bytes": max(diag_values) if diag_values else None,
                       "method": MEMORY_METHOD,
                       **({"unknown_formats": peak["unknown_formats"]}
                          if "unknown_formats" in peak else {})},
    }


class _SimpleBar:
    """A one-line progress bar on stderr (when tqdm is not installed)."""

    def __init__(self, total: int):
        self.total, self.n, self.desc = total, 0, ""

    def set_description(self, desc: str):
        self.desc = desc
        self._draw()

    def update(self, n: int = 1):
        self.n += n
        self._draw()

    def _draw(self):
        width = 30
        done = int(width * self.n / max(self.total, 1))
        sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {self.n}/{self.total} {self.desc[:40]:40s}")
        sys.stderr.flush()

    def close(self):
        sys.stderr.write("\n")


def _progress(total: int):
    if not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return _SimpleBar(total)
    return tqdm(total=total, unit="frame", file=sys.stderr, leave=False)


def _label(spec: str, kw: dict) -> str:
    extra = " ".join(f"{k}={v}" for k, v in kw.items()
                     if k not in ("width", "height", "kernel", "shadows", "rsm_size", "il", "il_scale"))
    return (f"{spec} {kw['width']}x{kw['height']} K={kw['kernel']} shadows={kw['shadows']} "
            f"rsm={kw['rsm_size']} il={kw['il']}@{kw['il_scale']} {extra}").rstrip()


def run_bench(options: BenchOptions, out=None, command=None, log=print) -> dict:
    """Run every configuration of `options`; returns the results document (and writes it to
    `out` after every configuration when given). Failed configurations carry "error"."""
    from ..gpu.device import get_gpu
    from ..scenes.load import load_scene, require_camera_and_light

    configs = options.configurations()
    gpu = get_gpu()
    for _, kw in configs:  # device limits, before any frame
        gpu.check_texture_size(kw["width"], kw["height"], "image size")
        gpu.check_texture_size(kw["rsm_size"], kw["rsm_size"], "RSM size")
    scenes = {}
    for spec in dict.fromkeys(s for s, _ in configs):
        scenes[spec] = load_scene(resolve_scene_spec(spec))
        # a camera and a light, or emitters that light it (as `render` asks): "needs a camera
        # and a light" refused the Cornell lamp, which has a camera and is lit by its lamp
        require_camera_and_light(scenes[spec])
    doc = {
        "schema": SCHEMA,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": list(command) if command is not None else ["wgpu-il", "bench"],
        "git": git_revision(), "host": host_info(), "device": device_info(gpu),
        "options": {"scenes": options.scenes, "sizes": [list(s) for s in options.sizes],
                    "kernels": options.kernels, "shadows": options.shadows,
                    "rsm_sizes": options.rsm_sizes, "il": options.il,
                    "il_scales": options.il_scales, "set": options.extra,
                    "frames": options.frames, "warmup": options.warmup},
        "results": [],
    }
    if not gpu.has_timestamps:
        log(f"bench: {gpu.name} has no timestamp queries: GPU timings will be null")
    bar = _progress(len(configs) * (options.frames + options.warmup))

    def say(line):
        if bar is None:
            log(line)
        elif hasattr(bar, "write"):  # tqdm: print above the bar
            bar.write(line)
        else:
            sys.stderr.write("\r\033[K")
            log(line)

    try:
        for spec, kw in configs:
            label = _label(spec, kw)
            if bar is not None:
                bar.set_description(label)
            try:
                result = measure(scenes[spec], spec, kw, options.frames, options.warmup,
                                 tick=(bar.update if bar is not None else lambda: None),
                                 pipelined=options.pipelined, depth=options.depth)
            except WgpuIlError as e:
                result = {"scene": scenes[spec].name, "scene_spec": spec,
                          "triangles": int(scenes[spec].triangle_count),
                          "width": kw["width"], "height": kw["height"], "settings": kw,
                          "frames": options.frames, "warmup": options.warmup, "error": str(e)}
            doc["results"].append(result)
            if out is not None:
                write_json(doc, out)
            say(_summary_line(label, result))
    finally:
        if bar is not None:
            bar.close()
    doc["host"]["load_average_end"] = load_average()
    if out is not None:
        write_json(doc, out)
    return doc


def _summary_line(label: str, r: dict) -> str:
    if "error" in r:
        return f"{label}: FAILED: {r['error']}"
    parts = []
    if r["frame_ms"]:
        parts.append(f"frame {r['frame_ms']['median']:.3f} ms GPU ({r['fps']:.1f} FPS)")
    parts.append(f"CPU {r['cpu_ms']['median']:.2f} ms, wall {r['wall_ms']['median']:.1f} ms")
    piped = r.get("pipelined")
    if piped and piped.get("wall_fps"):
        ratio = piped.get("wall_over_gpu_fps")
        parts.append(f"pipelined ×{piped['depth']}: {piped['wall_fps']:.1f} real FPS"
                     + (f" ({ratio:.2f} of GPU FPS)" if ratio else "")
                     + f", CPU {piped['cpu_ms']['median']:.2f} ms")
    if r.get("vpl_evaluations_per_s"):
        parts.append(f"IL {fmt_rate(r['vpl_evaluations_per_s'])} VPL/s")
    if r.get("segments_traced_per_s"):
        parts.append(f"shadows {fmt_rate(r['segments_traced_per_s'])} segments/s")
    parts.append(f"{r['gpu_memory']['peak_bytes'] / 2**20:.1f} MiB")
    return f"{label}: " + ", ".join(parts)
