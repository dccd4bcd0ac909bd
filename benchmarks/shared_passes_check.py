"""Before the GPU run's steps (gpu_targets.sh): does a frame of shared compute passes
(frame/encoder.py) equal the frame of separate passes on this adapter, bit for bit, and what do
the two give as per-pass GPU ms? Exit status 1 if the frames differ or a mode fails, so that the
run falls back to WGPU_IL_SEPARATE_PASSES=1 and still measures everything else.

    python benchmarks/shared_passes_check.py [--size 320x256] [--frames 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="320x256")
    ap.add_argument("--frames", type=int, default=5)
    a = ap.parse_args(argv)
    width, height = map(int, a.size.split("x"))
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    same = True
    for shadows in ("off", "grid"):
        r = Renderer(width, height, shadows=shadows)
        frames, timings = {}, {}
        for merge in (False, True):
            r.shared_compute_passes = merge
            runs = [r.render(scene, buffers=["direct", "indirect"]) for _ in range(a.frames + 1)][1:]
            frames[merge] = runs[-1]
            timings[merge] = {k: statistics.median(f.timings[k] for f in runs)
                              for k in runs[-1].timings}
        equal = (np.array_equal(frames[True].color, frames[False].color)
                 and all(np.array_equal(frames[True].buffers[k], frames[False].buffers[k])
                         for k in ("direct", "indirect")))
        same &= equal and list(timings[True]) == list(timings[False])
        print(f"shadows={shadows}: shared and separate frames {'equal' if equal else 'DIFFER'}; "
              "GPU ms separate → shared: " + ", ".join(
                  f"{k} {timings[False][k]:.3f} → {timings[True].get(k, float('nan')):.3f}"
                  for k in timings[False]), flush=True)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
