"""One measurement of shadows="bvh" for the 4-wide node A/B (benchmarks/results/bvh-wide-lavapipe-*.md):
steps (node fetches) and triangle tests per segment from Frame.stats, and the wall and process
CPU ms of the blocked-IL pass (the trace) and of the build pass, each recorded alone and
repeated, as bench/compare.py measure_structure does (wall figures: lavapipe's timestamps
misplace compute work). Prints one JSON line. The tree measured is whichever wgpu_il PYTHONPATH imports,
so the same script measures main and the branch:

    PYTHONPATH=TREE python benchmarks/bvh_wide_ab.py SCENE [--size 320x256] [--kernel 15]
        [--il kernel] [--frames 3] [--warmup 1] [--repeat 5] [--set NAME=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from isolated_timing import isolated_ms  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--size", default="320x256")
    ap.add_argument("--kernel", type=int, default=15)
    ap.add_argument("--il", default="kernel")
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args(argv)


    import numpy as np

    import wgpu_il
    from wgpu_il.bench.compare import _NoTimer
    from wgpu_il.bench.measure import renderer_for, timed_frames
    from wgpu_il.bench.options import resolve_scene_spec
    from wgpu_il.scenes.load import load_scene

    w, h = (int(x) for x in a.size.split("x"))
    settings = {"width": w, "height": h, "kernel": a.kernel, "il": a.il, "shadows": "bvh",
                "direct_shadows": "map", "structure_builds": "every-frame"}
    for item in a.set:
        name, value = item.split("=", 1)
        settings[name] = json.loads(value) if value[:1] in "0123456789[-tf" else value
    scene = load_scene(resolve_scene_spec(a.scene))

    def isolated(device, record, sync):
        return isolated_ms(device, record, sync, a.repeat)

    with renderer_for(settings) as (renderer, _):
        series = timed_frames(renderer, scene, a.frames, a.warmup)
        s = series.last.stats
        d = renderer.device
        blocked = renderer.passes["blocked"]
        structure = renderer.shadow_structure()
        untimed = renderer.frame_context.replace(timer=_NoTimer())
        trace_wall, trace_cpu = isolated(d, lambda e: blocked.record(e, untimed), blocked.stats)
        build_wall, build_cpu = isolated(d, lambda e: structure.record(e, _NoTimer()),
                                         structure.state)
    root = os.path.dirname(os.path.dirname(os.path.abspath(wgpu_il.__file__)))
    rev = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip() or root
    print(json.dumps({"tree": root, "revision": rev, "scene": a.scene, "size": a.size,
                      "segments": s["segments_traced"], "steps": s["mean_dda_steps"],
                      "tests": s["mean_triangle_tests"], "trace_wall_ms": trace_wall,
                      "trace_cpu_ms": trace_cpu, "build_wall_ms": build_wall,
                      "build_cpu_ms": build_cpu, "frame_wall_ms": float(np.median(series.wall_ms)),
                      "leaves": s.get("bvh_leaves"), "load": os.getloadavg()[0]}))

if __name__ == "__main__":
    sys.exit(main())
