"""Temporal stability of the indirect light (and of indirect shadows) while the light turns slowly.

The camera and the geometry stay put; the spot light's direction turns by a small angle per
frame (`animate.swept_light`, the same motion as `wgpu-il animate --light-sweep`). For fixed
regions of the image (picked from the G-buffer, so they are the same surfaces every frame) we
record the indirect radiance and report, relative to the region's mean indirect radiance:

- `drift`: mean over frames of |ΔM| / M̄, M the region's mean (how much the region's light
  changes per frame: legitimate, the light does move);
- `pixel Δ`: mean over pixels and frames of |L_{i+1}(p) − L_i(p)| / M̄ (per-pixel change);
- `flicker`: the same for the second difference |L_{i+1} − 2 L_i + L_{i−1}| / M̄ — what is
  left after removing the smooth (linear) trend: smooth motion gives ≈ 0, frame-to-frame noise
  gives ≈ √3 × its first difference; `p99` is its 99th percentile over pixels × frames;
- `rough` = flicker / pixel Δ: ≈ 0 for smooth change, ≈ 1.7 for pure noise.

    PYTHONPATH=. .venv/bin/python examples/temporal_stability.py [--frames 24] [--step 0.25]
        [--write benchmarks/temporal_stability.md]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from wgpu_il.cli.options import output_path
from wgpu_il.cli.script import run_script, script_parser, whole


def region_masks(scene_name: str, position: np.ndarray) -> dict[str, np.ndarray]:
    """Pixel masks of static surfaces, from a G-buffer position image (H×W×4)."""
    from wgpu_il.scenes.builtins import CORNELL_SIZE, OCCLUDER_CLEAR_REGION, OCCLUDER_SHADOW_REGION

    p, covered = position[..., :3], position[..., 3] > 0
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    eps = 1e-3
    if scene_name == "cornell":
        h = CORNELL_SIZE / 2
        inner = (np.abs(x) < h - 0.02) & (np.abs(z) < h - 0.02)
        return {"back wall": covered & (np.abs(z + h) < eps) & (np.abs(x) < h - 0.02),
                "ceiling": covered & (np.abs(y - CORNELL_SIZE) < eps) & inner,
                "floor": covered & (np.abs(y) < eps) & inner,
                "red wall": covered & (np.abs(x + h) < eps),
                "green wall": covered & (np.abs(x - h) < eps)}

    def floor(region):
        x0, x1, z0, z1 = region
        return covered & (np.abs(y) < eps) & (x > x0) & (x < x1) & (z > z0) & (z < z1)

    return {"shadow region": floor(OCCLUDER_SHADOW_REGION),
            "clear region": floor(OCCLUDER_CLEAR_REGION)}


def stability(images: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """Statistics of a frames×H×W (scalar) sequence over the pixels of `mask`."""
    v = images[:, mask].astype(np.float64)  # frames × pixels
    mean = float(v.mean())
    if not mean > 0:
        return {"mean": mean, "drift": math.nan, "pixel": math.nan, "flicker": math.nan,
                "p99": math.nan, "rough": math.nan}
    m = v.mean(axis=1)
    d1, d2 = np.abs(np.diff(v, axis=0)), np.abs(np.diff(v, n=2, axis=0))
    return {"mean": mean, "drift": float(np.abs(np.diff(m)).mean() / mean),
            "pixel": float(d1.mean() / mean), "flicker": float(d2.mean() / mean),
            "p99": float(np.percentile(d2, 99) / mean),
            "rough": float(d2.mean() / max(d1.mean(), 1e-30))}


def measure(scene_name: str, settings: dict, frames: int = 24, step_degrees: float = 0.25,
            size=(128, 96), buffers=("indirect",)) -> dict[str, dict[str, dict[str, float]]]:
    """Render `frames` frames with the light turning `step_degrees` per frame; returns
    {buffer: {region: statistics}} for the red channel (the walls' and floors' bounce colour
    is red-dominated in both scenes; green/blue behave alike)."""
    from wgpu_il import load_scene
    from wgpu_il.output import animate
    from wgpu_il.renderer import Renderer

    scene = load_scene(scene_name)
    r = Renderer(*size, **settings)
    light, camera = scene.light, scene.camera
    axis = animate.sweep_axis(light, camera)
    wanted = ["gbuffer.position", *buffers]
    seq: dict[str, list[np.ndarray]] = {b: [] for b in buffers}
    masks = None
    for i in range(frames):
        lit = animate.swept_light(light, math.radians(step_degrees) * (i - frames / 2), axis)
        f = r.render(scene, light=lit, buffers=wanted)
        if masks is None:
            masks = region_masks(scene_name, f.buffers["gbuffer.position"])
        for b in buffers:
            seq[b].append(f.buffers[b][..., 0])
    return {b: {name: stability(np.stack(seq[b]), m) for name, m in masks.items() if m.sum()}
            for b in buffers}


def label(scene: str, settings: dict) -> str:
    """A case's row label, from the settings it renders with: the hand-written labels said
    "kernel K=15 L=2 R=256 (defaults)" after the default became the hybrid gather at L=1."""
    from wgpu_il.settings import RenderSettings

    s = RenderSettings(**settings)
    given = ", ".join(f"{k}={v}" for k, v in settings.items())
    return (f"{scene}, il={s.il} K={s.kernel} L={s.vpl_map_level} R={s.rsm_size} "
            f"({given or 'defaults'})")


def case(scene: str, settings: dict, buffers=("indirect",)) -> tuple:
    return (label(scene, settings), scene, settings, buffers)


CASES = [
    # (label, scene, settings, buffers)
    case("cornell", {}),
    case("cornell", {"temporal": 0.8}),
    case("cornell", {"temporal": 0.8, "shadows": "grid"}),
    case("cornell", {"vpl_level": 0}),
    case("cornell", {"il": "full", "rsm_size": 64}),
]


def shadow_cases():
    from wgpu_il.settings import SHADOW_MODES

    cases = []
    for mode in SHADOW_MODES:
        # il="full": the occluder's floor regions are outside the spot's view (no kernel reach)
        settings = {"il": "full", "rsm_size": 32, "shadows": mode}
        buffers = ("indirect",) if mode == "off" else ("indirect", "shadow.blocked")
        cases.append(case("occluder", settings, buffers))
    for mode in SHADOW_MODES:
        if mode != "off":  # the default gather with indirect shadows: the boxes' shadows
            cases.append(case("cornell", {"shadows": mode}, ("indirect", "shadow.blocked")))
    return cases


def main(argv=None):
    ap = script_parser(description=__doc__.split("\n")[0])
    # three at least: `flicker` is a second difference (--frames 0 failed after the rendering)
    ap.add_argument("--frames", type=whole(3), default=24)
    ap.add_argument("--step", type=float, default=0.25, help="light turn per frame, degrees")
    ap.add_argument("--write", type=output_path, help="also write the table (markdown) to this file")
    args = ap.parse_args(argv)

    from wgpu_il.gpu.device import get_gpu

    lines = [f"Light turning {args.step:g}° per frame, {args.frames} frames, 128×96, on "
             f"{get_gpu().name}. Relative to the region's mean indirect radiance (red channel).",
             "", "| case | buffer | region | mean | drift | pixel Δ | flicker | p99 | rough |",
             "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for label, scene, settings, buffers in CASES + shadow_cases():
        t0 = time.perf_counter()
        result = measure(scene, settings, args.frames, args.step, buffers=buffers)
        for buffer, regions in result.items():
            for region, s in regions.items():
                if not s["mean"] > 0:
                    continue  # nothing reaches this region in this configuration
                lines.append(f"| {label} | {buffer} | {region} | {s['mean']:.4g} | "
                             f"{100 * s['drift']:.2f}% | {100 * s['pixel']:.2f}% | "
                             f"{100 * s['flicker']:.2f}% | {100 * s['p99']:.1f}% | "
                             f"{s['rough']:.2f} |")
        print(f"{label}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        with open(args.write, "w") as f:
            f.write(text)


if __name__ == "__main__":
    run_script(main)  # bad input: one line, exit status 1
