"""What the light budget saves: GPU time per pass of the 4-light Cornell box (cornell4: 2 spots,
1 point light = 6 views, 1 directional; 9 light views) at each `max_shadowed_lights` and
`max_il_lights`.

    python benchmarks/light_budget.py [--size 1280x1024] [--frames 30] [--shadows grid]
        [--out benchmarks/results/light-budget-<device>.json]

Per configuration: the median over `--frames` frames (after 3 warm-up frames) of the frame's
GPU time and of the passes the budget skips (shadow_map: the depth raster, direct, blocked and
blocked_blur), from timestamp queries (`Frame.timings`, summed over the frame's light views).
An unshadowed light should cost its shadow map's raster and its blocked IL less: a point light
six maps. The render() wall time is what lavapipe (a CPU) is best measured by: its timestamps
are taken as its threads get to each pass, so its "frame" span is not a GPU time. Results
(device, revision, settings, numbers) go to a JSON file and a Markdown table beside it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

#: (max_shadowed_lights, max_il_lights) measured; None: every light
BUDGETS = [(None, None), (3, None), (2, None), (1, None), (1, 1)]
PASSES = ("shadow_map", "direct", "rsm", "indirect", "blocked", "blocked_blur")


def measure(size, frames: int, shadows: str) -> dict:
    from wgpu_il.renderer import Renderer
    from wgpu_il.scenes.load import load_scene

    scene = load_scene("cornell4")
    width, height = size
    renderer = Renderer(width, height, shadows=shadows)
    rows = []
    for shadowed, il in BUDGETS:
        renderer.configure(max_shadowed_lights=shadowed, max_il_lights=il)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the budget's own warning: expected here
            for _ in range(3):
                renderer.render(scene, buffers=(), read_image=False)
            timings, walls = [], []
            for _ in range(frames):
                t0 = time.perf_counter()
                timings.append(renderer.render(scene, buffers=(), read_image=False).timings)
                walls.append((time.perf_counter() - t0) * 1e3)
        if not timings[0]:
            raise SystemExit("this adapter has no timestamp queries: no GPU timings")
        row = {"max_shadowed_lights": shadowed, "max_il_lights": il,
               "frame_ms": float(np.median([t["frame"] for t in timings])),
               "wall_ms": float(np.median(walls))}
        for name in PASSES:
            row[f"{name}_ms"] = float(np.median([t.get(name, 0.0) for t in timings]))
        rows.append(row)
        print(json.dumps(row), flush=True)
    return {"device": renderer.gpu.name, "size": [width, height], "shadows": shadows,
            "frames": frames, "rows": rows}


def markdown(result: dict) -> str:
    head = ["max_shadowed_lights", "max_il_lights", "frame ms (GPU)", "render() wall ms",
            *(f"{p} ms" for p in PASSES)]
    lines = [f"# Light budget, cornell4 ({result['device']}, {result['size'][0]}×"
             f"{result['size'][1]}, shadows={result['shadows']}, revision "
             f"{result.get('revision', '?')})", "", "| " + " | ".join(head) + " |",
             "|" + "---:|" * len(head)]
    for r in result["rows"]:
        cells = [str(r["max_shadowed_lights"] or "all"), str(r["max_il_lights"] or "all"),
                 f"{r['frame_ms']:.3f}", f"{r['wall_ms']:.1f}",
                 *(f"{r[f'{p}_ms']:.3f}" for p in PASSES)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", default="1280x1024")
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--shadows", default="grid")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    result = measure(size, args.frames, args.shadows)
    try:
        result["revision"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                            capture_output=True, text=True).stdout.strip()
    except OSError:
        pass
    if args.out:
        out = Path(args.out)
        out.write_text(json.dumps(result, indent=1) + "\n")
        out.with_suffix(".md").write_text(markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    main()
