"""What each light costs (issue 15's targets): the Cornell box with one spot, with a second spot,
with the spot replaced by a point light (six cube faces) at the same place, with a directional
light only, and with all four lights of `cornell4`.

    python benchmarks/light_cost.py [--size 1280x1024] [--shadows off,grid] [--frames 20]
        [--out benchmarks/results/light-cost.json]

Per configuration: the median GPU frame ms (timestamps), the G-buffer's share (gbuffer +
gbuffer_unpack, paid once whatever the lights) and the rest ("above the G-buffer", what the
lights cost), plus the wall-clock FPS of a pipelined loop. The derived figures are the issue's:
the cost of an extra spot relative to the single-spot frame above the G-buffer (target ≤ 0.6),
a point light relative to a spot (target ≤ 2.5), and cornell4's GPU-time FPS (target ≥ 200).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wgpu_il.bench.measure import median, pipelined_frames, renderer_for, timed_frames  # noqa: E402
from wgpu_il.bench.options import parse_sizes  # noqa: E402
from wgpu_il.bench.provenance import device_info, git_revision, host_info, write_json  # noqa: E402
from wgpu_il.scene import DirectionalLight, PointLight  # noqa: E402
from wgpu_il.scenes.builtins import make_cornell, make_cornell4  # noqa: E402

#: passes paid once per frame whatever the lights are
GBUFFER_PASSES = ("gbuffer", "gbuffer_unpack")


def light_variants() -> dict:
    """name → Scene: the same box and camera, different lights."""
    def with_lights(lights):
        scene = make_cornell()
        scene.lights = lights
        return scene

    base = make_cornell()
    spot = base.lights[0]
    four = make_cornell4()
    corner_spot = four.lights[1]
    corner_spot.intensity = spot.intensity  # as bright as the ceiling spot: the same work
    point = PointLight(position=tuple(spot.position), color=(1.0, 1.0, 1.0),
                       intensity=spot.intensity / 4.0, name="ceiling_point")
    sun = DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.5, name="sun")
    return {"spot": with_lights([spot]), "spot+spot": with_lights([spot, corner_spot]),
            "point": with_lights([point]), "directional": with_lights([sun]),
            "cornell4": make_cornell4()}


def measure(name, scene, settings, frames, warmup, pipelined):
    with renderer_for(settings) as (renderer, _setup_ms):
        series = timed_frames(renderer, scene, frames, warmup)
        frame_ms = median([t["frame"] for t in series.timings if "frame" in t])
        gbuffer_ms = sum(median([t.get(p, 0.0) for t in series.timings]) for p in GBUFFER_PASSES)
        per_pass = {p: median([t.get(p, 0.0) for t in series.timings])
                    for p in series.pass_names()}
        loop = pipelined_frames(renderer, scene, pipelined).result() if pipelined else None
    row = {"variant": name, "lights": len(scene.lights), "frame_ms": frame_ms,
           "gpu_fps": 1e3 / frame_ms if frame_ms else None, "gbuffer_ms": gbuffer_ms,
           "above_gbuffer_ms": frame_ms - gbuffer_ms if frame_ms else None,
           "passes_ms": per_pass, "pipelined": loop, "stats": series.last.stats}
    wall = f", wall {loop['wall_fps']:.0f} FPS" if loop and loop.get("wall_fps") else ""
    print(f"{settings['shadows']:>5} {settings.get('trace_budget', 'shared'):>9} {name:<12} "
          f"frame {frame_ms:.3f} ms ({row['gpu_fps']:.0f} FPS), above G-buffer "
          f"{row['above_gbuffer_ms']:.3f} ms{wall}", flush=True)
    return row


def derived(rows: list[dict]) -> dict:
    by = {r["variant"]: r for r in rows}
    out = {}
    spot = by.get("spot", {}).get("above_gbuffer_ms")
    if spot:
        if "spot+spot" in by:
            out["extra_spot_over_single"] = (by["spot+spot"]["above_gbuffer_ms"] - spot) / spot
        if "point" in by:
            out["point_over_spot"] = by["point"]["above_gbuffer_ms"] / spot
        if "directional" in by:
            out["directional_over_spot"] = by["directional"]["above_gbuffer_ms"] / spot
    if "cornell4" in by:
        out["cornell4_gpu_fps"] = by["cornell4"]["gpu_fps"]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="1280x1024")
    parser.add_argument("--shadows", default="off,grid")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--pipelined", type=int, default=200)
    parser.add_argument("--variants", default="spot,spot+spot,point,directional,cornell4")
    parser.add_argument("--trace-budget", default="shared",
                        help="comma list of trace_budget settings (wgpu_il/lights/trace_budget.py); "
                             "results other than shared's are keyed SHADOWS+BUDGET")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "light-cost.json"))
    args = parser.parse_args(argv)
    (width, height), = parse_sizes(args.size)
    variants = light_variants()
    doc = {"benchmark": "light_cost", "argv": sys.argv[1:], **git_revision(), "host": host_info(),
           "size": [width, height], "results": {}}
    for shadows in args.shadows.split(","):
        for budget in args.trace_budget.split(","):
            settings = {"width": width, "height": height, "shadows": shadows,
                        "trace_budget": budget}
            rows = [measure(name, variants[name], settings, args.frames, args.warmup,
                            args.pipelined) for name in args.variants.split(",")]
            key = shadows if budget == "shared" else f"{shadows}+{budget}"
            doc["results"][key] = {"rows": rows, "derived": derived(rows)}
            print(f"{key:>5} derived: " + ", ".join(
                f"{k} {v:.3f}" for k, v in doc["results"][key]["derived"].items()
                if v is not None and math.isfinite(v)), flush=True)
    from wgpu_il.gpu.device import get_gpu

    doc["device"] = device_info(get_gpu())
    write_json(doc, args.out)


if __name__ == "__main__":
    main()
