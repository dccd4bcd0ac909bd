"""What emissive surfaces cost (issue 15), GPU time per pass from the renderer's timestamps:

1. Seen emitters: the G-buffer raster and the composite of the Cornell box (a) as it is,
   (b) with an emissive factor on the short box (no raster bytes: the packed texel's spare 16
   bits carry the material), (c) with an emissive texture too (one more r32uint target,
   4 bytes a pixel: 20 B instead of 16).
2. Emitters as a light: `cornell_lamp` at emissive_vpls 0, 64, 256, 1024, with shadows off and
   grid: the emissive view's passes (emissive_indirect, emissive_upsample, emissive_blocked,
   emissive_blocked_blur) and the frame.
3. The emissive trace's own resolution (issue 15): `cornell_lamp`, 256 VPLs, grid, at
   emissive_shadow_scale ¼ (the default: shadow_scale's), ½ and 1, which take its rel. RMSE
   against Mitsuba from 0.0425 to 0.0203 and 0.0088 (docs/FIDELITY.md): the cost of choosing
   a finer default.

    .venv/bin/python benchmarks/emissive_cost.py [--size 1280x1024] [--frames 30] [--warmup 5]

Prints one line per case: the median of each pass over the frames, in ms.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np


def median_timings(renderer, scene, frames: int, warmup: int) -> dict:
    for _ in range(warmup):
        renderer.render(scene, buffers=(), read_image=False)
    runs = [renderer.render(scene, buffers=(), read_image=False).timings for _ in range(frames)]
    names = sorted({k for t in runs for k in t})
    return {k: statistics.median(t.get(k, 0.0) for t in runs) for k in names}


def show(label: str, timings: dict, keys):
    cells = "  ".join(f"{k} {timings.get(k, 0.0):.3f}" for k in keys if k in timings)
    print(f"{label:<44} {cells}  frame {timings.get('frame', sum(timings.values())):.3f} ms")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="1280x1024")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=5)
    args = ap.parse_args()
    width, height = (int(x) for x in args.size.lower().split("x"))

    from wgpu_il import Material, Renderer
    from wgpu_il.scenes.builtins import make_cornell, make_cornell_lamp

    print(f"{width}×{height}, median of {args.frames} frames")
    plain = make_cornell()
    texture = np.random.default_rng(0).integers(0, 256, (64, 64, 4), dtype=np.uint8)
    factor, textured = make_cornell(), make_cornell()
    for scene, image in ((factor, None), (textured, texture)):
        scene.mesh("short_box").material = len(scene.materials)
        scene.materials.append(Material("glow", [0.7, 0.7, 0.7, 1.0], emissive=[1.0, 0.6, 0.2],
                                        emissive_strength=2.0, emissive_texture=image))
    for label, scene in (("no emission (16 B/px G-buffer)", plain),
                         ("emissive factor (16 B/px)", factor),
                         ("emissive texture (20 B/px)", textured)):
        renderer = Renderer(width, height, emissive_vpls=0)  # seen only: isolate the G-buffer
        show(label, median_timings(renderer, scene, args.frames, args.warmup),
             ("gbuffer", "gbuffer_unpack", "composite"))

    lamp = make_cornell_lamp()
    keys = ("emissive_indirect", "emissive_upsample", "emissive_blocked", "emissive_blocked_blur")
    for shadows in ("off", "grid"):
        for count in (0, 64, 256, 1024):
            renderer = Renderer(width, height, emissive_vpls=count, shadows=shadows)
            show(f"cornell_lamp, {count} VPLs, shadows {shadows}",
                 median_timings(renderer, lamp, args.frames, args.warmup), keys)
    for scale in (0.25, 0.5, 1.0):
        renderer = Renderer(width, height, shadows="grid", emissive_shadow_scale=scale)
        show(f"cornell_lamp, 256 VPLs, emissive trace at {scale}",
             median_timings(renderer, lamp, args.frames, args.warmup), keys)


if __name__ == "__main__":
    main()
