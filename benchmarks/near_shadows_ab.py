"""Interleaved A/B/C of the blocked pass's GPU ms for `near_shadows` options: each option its
own renderer, frames rendered round-robin (one frame of each option in turn), medians.

    PYTHONPATH=$PWD python benchmarks/near_shadows_ab.py SCENE SIZE SHADOW_SCALE ROUNDS OPT,OPT,...
    e.g. benchmarks/near_shadows_ab.py cornell 256 1.0 6 all,merge2-split50,merge2
"""

from __future__ import annotations

import statistics
import sys
import time

from wgpu_il import Renderer
from wgpu_il.scenes.load import load_scene


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    name, size, scale, rounds = argv[0], int(argv[1]), float(argv[2]), int(argv[3])
    options = argv[4].split(",")
    scene = load_scene(name)
    renderers = {o: Renderer(size, size, shadows="grid", shadow_scale=scale, near_shadows=o)
                 for o in options}
    segments = {o: r.render(scene).stats["segments_traced"] for o, r in renderers.items()}
    blocked = {o: [] for o in options}
    frame = {o: [] for o in options}
    loads = []
    for _ in range(rounds):
        loads.append(open("/proc/loadavg").read().split()[0])
        for o, r in renderers.items():
            f = r.render(scene)
            blocked[o].append(f.timings["blocked"])
            frame[o].append(f.timings["frame"])
    print(name, size, "shadow_scale", scale, "rounds", rounds, "load", loads,
          time.strftime("%H:%M:%S"))
    for o in options:
        print(f"  {o:15s} segments {segments[o]:8d} blocked ms median "
              f"{statistics.median(blocked[o]):7.2f} (min {min(blocked[o]):.2f}) frame ms median "
              f"{statistics.median(frame[o]):7.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
