"""One measurement of the BVH's box pass for the level / atomic A/B
(benchmarks/results/bvh-refit-lavapipe-*.md): the build and the refit of shadows="bvh", each
(1) as the frames time it (Frame.timings["bvh_build"], frames built every frame, bvh_refit off
for the build, on for the refit) and (2) recorded alone and submitted `repeat` times: the wall
and process CPU ms, less an empty submission's (lavapipe's worker threads are this process's:
its CPU time is the steadier figure on a shared machine). The box pass is whichever
WGPU_IL_ATOMIC_REFIT selects (passes/structures/bvh.py ATOMIC_REFIT); run it once per value,
interleaved. Prints one JSON line:

    WGPU_IL_ATOMIC_REFIT=0|1 PYTHONPATH=. python benchmarks/bvh_refit_ab.py SCENE
        [--size 128x96] [--frames 5] [--warmup 1] [--repeat 7] [--only build|refit]

(--only build: the full build alone, e.g. the radix sort's A/B, benchmarks/radix_sort_ab.py.)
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
    ap.add_argument("--size", default="128x96")
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--only", choices=("build", "refit"))
    a = ap.parse_args(argv)

    import numpy as np

    import wgpu_il
    from wgpu_il.bench.compare import _NoTimer
    from wgpu_il.bench.measure import renderer_for, timed_frames
    from wgpu_il.bench.options import resolve_scene_spec
    from wgpu_il.passes.structures import bvh as bvh_module
    from wgpu_il.scenes.load import load_scene

    w, h = (int(x) for x in a.size.split("x"))
    scene = load_scene(resolve_scene_spec(a.scene))

    def isolated(device, record, sync):
        return isolated_ms(device, record, sync, a.repeat)

    out = {"scene": a.scene, "size": a.size, "atomic_refit": bvh_module.ATOMIC_REFIT}
    for refit in {None: (False, True), "build": (False,), "refit": (True,)}[a.only]:
        settings = {"width": w, "height": h, "il": "kernel", "shadows": "bvh",
                    "direct_shadows": "map", "structure_builds": "every-frame",
                    "bvh_refit": refit}
        key = "refit" if refit else "build"
        with renderer_for(settings) as (renderer, _):
            series = timed_frames(renderer, scene, a.frames, a.warmup)
            s = series.last.stats
            assert s["bvh_update"] == key, s["bvh_update"]
            structure = renderer.structure_for("bvh")
            out[f"{key}_frame_ms"] = float(np.median([t.get("bvh_build", np.nan)
                                                      for t in series.timings]))
            wall, cpu = isolated(renderer.device, lambda e, s=structure: s.record(e, _NoTimer()),
                                 structure.state)
            assert structure.last_record == key
            out[f"{key}_wall_ms"], out[f"{key}_cpu_ms"] = wall, cpu
            out["leaves"], out["height"] = s["bvh_leaves"], s["bvh_max_walk"]
            if refit and not structure.atomic_refit:  # the level pass's dispatches, its tree
                out["levels_apart"], _ = structure._levels_to_record(full=False)
                out["level_counts"] = [len(x) for x in structure.read_levels()["levels"]
                                       if len(x)]
    root = os.path.dirname(os.path.dirname(os.path.abspath(wgpu_il.__file__)))
    out["revision"] = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"],
                                     capture_output=True, text=True).stdout.strip() or root
    out["load"] = os.getloadavg()[0]
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
