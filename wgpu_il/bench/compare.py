"""`wgpu-il compare-shadows`: the indirect-shadow structures side by side (issue 6), as one
markdown table (+ JSON) — docs/SHADOW_STRUCTURES.md holds the figures and what they recommend.

    wgpu-il compare-shadows [SCENE...] [--size 1280x1024] [--structures grid,lightmap,...]
                            [--kernel 15] [--rsm-size 256] [--il kernel]
                            [--scene-set SCENE:NAME=VALUE ...] [--set NAME=VALUE ...]
                            [--frames 5] [--warmup 2] [--repeat 5]
                            [--out results/shadow_structures.json] [--markdown PATH.md]

SCENE defaults to cornell, occluder and atrium:5 (119,916 triangles; see bench/run.py for the
spellings, e.g. atrium@100k). The occluder gathers with il="full" from a 64² RSM by default
(SCENE_SETTINGS): its floor lies outside the spot's view, which the kernel gather cannot reach,
and a full gather of a 256² RSM would trace 65,536 segments per pixel.

Per scene, every structure (and "off", the baseline) gets a fresh Renderer: `warmup` frames
(pipelines, uploads, pool growth, VPL-chunk splits; at least measure.WARMUP_MIN_S), then
`frames` timed frames (buffers=(), read_image=False: see measure.py; the loop is bench's),
then one frame with the image for the image error.
Measured per structure:

- build ms, trace ms (GPU): median over the timed frames of the timestamp queries of the build
  pass (grid_build / lightmap_build / occupancy_build) and of the blocked-IL pass ("blocked").
  CPU drivers (lavapipe) run work asynchronously to their timestamps; those figures are then
  unreliable and the wall-clock ones below are the ones to read;
- build ms, trace ms (wall): the build pass alone and the blocked-IL pass alone, each recorded
  into its own command buffer after the timed frames (the frame's textures in place), submitted
  and waited for `repeat` times; median, less the median of an empty submission's round trip;
- frame Δ ms (wall): median wall time of a whole render() minus that of shadows="off";
- segments/s: segments traced per frame / trace time (GPU timestamps on a GPU, the isolated wall
  time on a CPU adapter; the table says which);
- structure MiB: the bytes of the GPU buffers the structure pass owns (lists/bits, node pool,
  state, queues, packed vertices, parameters); brute force owns none;
- rel. RMSE: ‖c − c_ref‖ / ‖c_ref‖ over the final linear HDR frame (all pixels, RGB), c_ref the
  "brute" frame. Where brute force cannot run (a CPU driver's 65,535-iteration loop limit with
  more blocker triangles than that) the reference is "grid" — exact up to grazing segments, as
  its tests show — and the table says so.

The JSON (schema "wgpu_il.compare-shadows/1") holds every figure, the host and device, and the
settings of each run; both files are written atomically after every scene.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import time
from pathlib import Path

import numpy as np

from ..errors import DeviceLimitError, SettingsError, WgpuIlError
from ..frame.gathers import GATHERS
from ..gpu.resources import NoTimer
from ..passes.structures import structure_names
from ..settings import RenderSettings
from .measure import median, renderer_for, timed_frames
from .options import resolve_scene_spec
from .provenance import device_info, git_revision, host_info, jsonable, write_json

SCHEMA = "wgpu_il.compare-shadows/1"
SCENES = ("cornell", "occluder", "atrium:5")
STRUCTURES = structure_names()  # the registry's (passes/structures)
#: per-scene settings applied after --il/--rsm-size/--set and before --scene-set: the occluder's
#: floor lies outside the spot's view, so only the full gather lights it (and shows its indirect
#: shadow); 64² VPLs keep that gather (every VPL for every pixel) affordable
SCENE_SETTINGS = {"occluder": {"il": "full", "rsm_size": 64}}
BUILD_PASSES = ("grid_build", "lightmap_build", "occupancy_build")
TRACE_PASS = "blocked"
#: a brute-force segment loops over every blocker triangle: past this many, a driver that stops
#: an invocation's loops after 65,535 iterations (lavapipe) cannot run it
CPU_LOOP_LIMIT = 65535


def structure_bytes(renderer) -> int:
    """Bytes of the GPU buffers owned by the renderer's current shadow structure (0: none)."""
    import wgpu

    structure = renderer.shadow_structure()
    if structure is None:
        return 0
    if hasattr(structure, "memory_bytes"):
        return int(structure.memory_bytes())
    return sum(int(b.size) for b in vars(structure).values() if isinstance(b, wgpu.GPUBuffer))


def relative_rmse(color: np.ndarray, reference: np.ndarray) -> float:
    c, r = np.asarray(color, np.float64), np.asarray(reference, np.float64)
    denom = math.sqrt(float(np.mean(r * r)))
    return math.sqrt(float(np.mean((c - r) ** 2))) / denom if denom > 0 else float("nan")


def _round_trip(device, buffer) -> float:
    """Wall ms of an empty submission followed by a read-back of `buffer` (the sync used)."""
    t = time.perf_counter()
    device.queue.submit([device.create_command_encoder().finish()])
    device.queue.read_buffer(buffer, 0, 4)
    return (time.perf_counter() - t) * 1e3


def _isolated(device, record, sync_buffer, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        encoder = device.create_command_encoder()
        record(encoder)
        t = time.perf_counter()
        device.queue.submit([encoder.finish()])
        device.queue.read_buffer(sync_buffer, 0, 4)
        times.append((time.perf_counter() - t) * 1e3)
    return float(np.median(times))


def measure_structure(scene, mode: str, settings: dict, frames: int, warmup: int,
                      repeat: int) -> dict:
    """Render `scene` with shadows=`mode` and measure it (see the module docstring). Every
    structure renders the same direct light (the shadow map: direct_shadows "auto" would trace
    it through the BVH alone) and builds every frame (its build is a column of the table)."""
    pinned = {"direct_shadows": "map", "structure_builds": "every-frame", **settings}
    with renderer_for({**pinned, "shadows": mode}) as (renderer, _):
        series = timed_frames(renderer, scene, frames, warmup)
        timings, frame = series.timings, series.last
        color = renderer.render(scene, buffers=()).color  # the image error's frame
        out = {"structure": mode, "wall_ms": median(series.wall_ms),
               "frame_gpu_ms": median(t.get("frame") for t in timings),
               "stats": jsonable(dict(frame.stats)), "color": color,
               "settings": dataclasses.asdict(renderer.settings)}
        if mode == "off":
            return out
        d = renderer.device
        structure = renderer.shadow_structure()
        blocked = renderer.passes["blocked"]
        build_name = structure.name if structure is not None else None
        out["build_gpu_ms"] = median(t.get(build_name) for t in timings) if build_name else 0.0
        out["trace_gpu_ms"] = median(t.get(TRACE_PASS) for t in timings)
        overhead = float(np.median([_round_trip(d, blocked.stats) for _ in range(repeat)]))
        if structure is not None:
            raw = _isolated(d, lambda e: structure.record(e, NoTimer()), structure.state, repeat)
            out["build_wall_ms"] = max(raw - overhead, 0.0)
        else:
            out["build_wall_ms"] = 0.0
        untimed = renderer.frame_context.replace(timer=NoTimer())

        def record_trace(encoder):
            blocked.record(encoder, untimed)

        raw = _isolated(d, record_trace, blocked.stats, repeat)
        out["trace_wall_ms"] = max(raw - overhead, 0.0)
        out["round_trip_ms"] = overhead
        out["segments"] = int(frame.stats.get("segments_traced", 0))
        out["memory_bytes"] = structure_bytes(renderer)
        return out


def brute_feasible(gpu, triangles: int) -> tuple[bool, str]:
    if gpu.info.get("adapter_type") == "CPU" and triangles > CPU_LOOP_LIMIT - 4096:
        return False, (f"brute force tests each segment against all {triangles:,} blocker "
                       f"triangles, beyond this CPU driver's {CPU_LOOP_LIMIT:,} loop iterations "
                       "per shader invocation")
    return True, ""


def compare_scene(spec: str, settings: dict, structures, frames, warmup, repeat, log=print) -> dict:
    """Every structure on one scene: the rows of the table for it."""
    from ..gpu.device import get_gpu
    from ..scenes.load import load_scene

    gpu = get_gpu()
    scene = load_scene(resolve_scene_spec(spec))
    names = [m.name for m in scene.meshes]
    unknown = [b for b in settings.get("shadow_blockers") or () if b not in names]
    if unknown:  # else every structure "failed" with it, and the run wrote a table of none
        raise SettingsError(f"{spec}: shadow_blockers {unknown} are not meshes of scene "
                            f"{scene.name!r}; its meshes: {names}")
    log(f"{spec}: {scene.triangle_count:,} triangles, settings {settings}")
    off = measure_structure(scene, "off", settings, frames, warmup, repeat)
    log(f"  off: frame {off['wall_ms']:.1f} ms wall")
    results, skipped = {}, {}
    for mode in structures:
        if mode == "brute":
            ok, why = brute_feasible(gpu, scene.triangle_count)
            if not ok:
                skipped[mode] = why
                log(f"  brute: skipped ({why})")
                continue
        t0 = time.perf_counter()
        try:
            r = measure_structure(scene, mode, settings, frames, warmup, repeat)
        except (WgpuIlError, DeviceLimitError) as e:
            skipped[mode] = str(e)
            log(f"  {mode}: failed ({e})")
            continue
        r["frame_delta_ms"] = r["wall_ms"] - off["wall_ms"]
        results[mode] = r
        log(f"  {mode}: build {r['build_wall_ms']:.2f} ms, trace {r['trace_wall_ms']:.2f} ms wall, "
            f"frame Δ {r['frame_delta_ms']:.1f} ms, {r['segments']:,} segments "
            f"({time.perf_counter() - t0:.1f} s)")
    reference = "brute" if "brute" in results else ("grid" if "grid" in results else None)
    rows = []
    timestamps = bool(gpu.has_timestamps) and gpu.info.get("adapter_type") != "CPU"
    for mode in structures:
        if mode not in results:
            rows.append({"structure": mode, "skipped": skipped.get(mode, "not run")})
            continue
        r = results[mode]
        trace_ms = r["trace_gpu_ms"] if timestamps and r["trace_gpu_ms"] else r["trace_wall_ms"]
        row = {k: v for k, v in r.items() if k != "color"}
        row["rel_rmse"] = (relative_rmse(r["color"], results[reference]["color"])
                           if reference else None)
        row["segments_per_s"] = r["segments"] / (trace_ms * 1e-3) if trace_ms else None
        row["segments_per_s_from"] = "gpu" if timestamps and r["trace_gpu_ms"] else "wall"
        rows.append(row)
    return {"scene_spec": spec, "scene": scene.name, "triangles": int(scene.triangle_count),
            "settings": {k: v for k, v in off["settings"].items() if k != "shadows"},
            "off": {k: v for k, v in off.items() if k not in ("color", "settings")},
            "reference": reference, "reference_note": skipped.get("brute", ""), "rows": rows}


def _fmt(v, digits=2, scale=1.0):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v * scale:.{digits}f}"


def _fmt_rmse(v) -> str:
    if v is None or not math.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    return f"{v:.1e}" if v < 1e-4 else f"{v:.4f}"


def markdown_table(doc: dict) -> list[str]:
    dev = doc["device"]
    cpu = dev.get("adapter_type") == "CPU"
    lines = [f"Device: {dev.get('adapter')} ({dev.get('backend')}, {dev.get('adapter_type')}); "
             f"{doc['options']['width']}×{doc['options']['height']}, {doc['options']['frames']} "
             f"timed frames after {doc['options']['warmup']} warm-up, isolated passes "
             f"×{doc['options']['repeat']}; command: `{' '.join(doc['command'])}`.", ""]
    lines += ["| scene | structure | build ms GPU | trace ms GPU | build ms wall | trace ms wall "
              "| frame Δ ms wall | segments | Msegments/s | structure MiB | rel. RMSE |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for sc in doc["scenes"]:
        name = f"{sc['scene_spec']} ({sc['triangles']:,} tris, il={sc['settings']['il']})"
        for row in sc["rows"]:
            if "skipped" in row:
                lines.append(f"| {name} | {row['structure']} | – | – | – | – | – | – | – | – | "
                             f"skipped¹ |")
                continue
            ref = "" if sc["reference"] == "brute" else f" (vs {sc['reference']})"
            rmse = "ref." if row["structure"] == sc["reference"] else _fmt_rmse(row["rel_rmse"]) + ref
            lines.append(
                f"| {name} | {row['structure']} | {_fmt(row['build_gpu_ms'])} | "
                f"{_fmt(row['trace_gpu_ms'])} | {_fmt(row['build_wall_ms'])} | "
                f"{_fmt(row['trace_wall_ms'])} | {_fmt(row['frame_delta_ms'], 1)} | "
                f"{row['segments']:,} | {_fmt(row['segments_per_s'], 2, 1e-6)}"
                f"{'' if row['segments_per_s_from'] == 'gpu' else '²'} | "
                f"{_fmt(row['memory_bytes'], 3, 1 / 2 ** 20)} | {rmse} |")
    lines.append("")
    skipped = [(sc["scene_spec"], r["structure"], r["skipped"]) for sc in doc["scenes"]
               for r in sc["rows"] if "skipped" in r]
    for spec, mode, why in skipped:
        lines.append(f"¹ {spec}, {mode}: {why}" + (
            "; rel. RMSE there is against `grid`." if mode == "brute" else "."))
    if any(r.get("segments_per_s_from") == "wall" for sc in doc["scenes"] for r in sc["rows"]):
        lines.append("² segments/s from the isolated wall-clock trace time"
                     + (" (a CPU driver: its per-pass timestamps are unreliable)." if cpu else "."))
    else:
        lines.append("segments/s from the trace pass's GPU timestamps.")
    lines.append("")
    lines.append("Baseline (shadows off), frame wall ms: " + ", ".join(
        f"{sc['scene_spec']} {sc['off']['wall_ms']:.1f}" for sc in doc["scenes"]) + ".")
    return lines


def run_compare(scenes, width, height, structures, settings, scene_settings, frames, warmup,
                repeat, out, markdown, command, log=print) -> dict:
    from ..gpu.device import get_gpu
    from ..output.files import atomic_path

    gpu = get_gpu()
    for spec in scenes:  # validate every configuration before the first frame
        s = RenderSettings(width=width, height=height, **{**settings, **scene_settings.get(spec, {}),
                                                          "shadows": "grid"})
        if not s.gather.gathers:  # no indirect light, no indirect shadows: an internal KeyError
            gathering = [m for m, g in GATHERS.items() if g.gathers]  # after the baseline's frames
            raise SettingsError(f"{spec}: il={s.il!r} has no indirect light, so no indirect "
                                f"shadows to compare: give --il {', '.join(gathering[:-1])} or "
                                f"{gathering[-1]}")
    doc = {"schema": SCHEMA,
           "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
           "command": list(command), "git": git_revision(), "host": host_info(),
           "device": device_info(gpu),
           "options": {"scenes": list(scenes), "width": width, "height": height,
                       "structures": list(structures), "settings": settings,
                       "scene_settings": scene_settings, "frames": frames, "warmup": warmup,
                       "repeat": repeat},
           "scenes": []}
    for spec in scenes:
        kw = {"width": width, "height": height, **settings, **scene_settings.get(spec, {})}
        doc["scenes"].append(compare_scene(spec, kw, structures, frames, warmup, repeat, log))
        doc["host"]["load_average_end"] = host_info().get("load_average")
        write_json(doc, out)
        if markdown:
            Path(markdown).parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(Path(markdown)) as tmp:
                tmp.write_text("\n".join(["# Indirect-shadow structures compared", ""]
                                         + markdown_table(doc)) + "\n", encoding="utf-8")
    return doc
