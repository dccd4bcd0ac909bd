"""The hybrid far field's passes (far_vpl_map, far_field, blocked) of two source trees on the same
warm GPU, interleaved A, B, A, B (issue #13: the far field was 0.53 ms of the default frame's
0.81 ms IL + upsampling on an H100).

    python3 benchmarks/far_field_ab.py OUT.json before=DIR_A after=DIR_B [--rounds 3]

As benchmarks/before_after.py (a fresh process per tree and round, the tree first on
PYTHONPATH, a warm-up of ≥ 1 s, then 100 frames with no read-back), but with il="hybrid" at
1280×1024: far_vpls 16 (records in a uniform array) and 32 (in storage), without shadows and with
the grid. Prints and writes the median GPU ms of each pass per tree and configuration; the GPU
clock moves a figure by ±12 % from minute to minute, so compare the rounds, not one pair.
FAR_AB_SMOKE=1: a lavapipe smoke run (320×256, 5 frames, one configuration). A tree given as
NAME=DIR#storage reads the records from storage at every C (passes/far_field.py
UNIFORM_RECORDS_BYTES = 0; on lavapipe that is the map's textures), to compare the two bindings
of C = 16 on the same GPU:

    python3 benchmarks/far_field_ab.py OUT.json before=MAIN uniform=DIR storage=DIR#storage
"""

from __future__ import annotations

import json
import os
import sys

from tree_runner import run_in_tree  # benchmarks/, this script's own folder

CONFIGS = [("cornell", "off", 16), ("cornell", "off", 32), ("cornell", "grid", 16),
           ("occluder", "off", 16)]
PASSES = ("far_vpl_map", "far_field", "blocked", "frame")
SMOKE = os.environ.get("FAR_AB_SMOKE") == "1"
SIZE = (320, 256) if SMOKE else (1280, 1024)
FRAMES = 5 if SMOKE else 100
WARMUP_S = 0.0 if SMOKE else 1.0
if SMOKE:
    CONFIGS = CONFIGS[:1]

CHILD = r"""
import json, sys, time
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
import numpy as np
import wgpu_il
from wgpu_il import Renderer, load_scene
configs, (w, h), frames, warmup_s, names, storage = json.loads(sys.argv[1])
if storage:
    from wgpu_il.passes import far_field
    far_field.UNIFORM_RECORDS_BYTES = 0
for spec, shadows, far in configs:
    scene = load_scene(spec)
    r = Renderer(w, h, il="hybrid", shadows=shadows, far_vpls=far)
    r.render(scene, buffers=(), read_image=False)
    t_end = time.perf_counter() + warmup_s
    while time.perf_counter() < t_end:
        r.render(scene, buffers=(), read_image=False)
    passes = {}
    for _ in range(frames):
        f = r.render(scene, buffers=(), read_image=False)
        for k, v in f.timings.items():
            passes.setdefault(k, []).append(v)
    print(json.dumps(dict(scene=spec, shadows=shadows, far_vpls=far, source=wgpu_il.__file__,
                          device=r.gpu.info.get("device", ""),
                          ms={k: float(np.median(passes[k])) for k in names if k in passes})),
          flush=True)
    del r
"""


def run_tree(name: str, folder: str) -> list[dict]:
    folder, _, variant = folder.partition("#")
    return run_in_tree(name, folder, CHILD,
                       [CONFIGS, SIZE, FRAMES, WARMUP_S, PASSES, variant == "storage"], 300)


def main(argv: list[str]) -> int:
    if not argv or "=" in argv[0]:
        raise SystemExit(__doc__)
    out_path, trees = argv[0], [a.split("=", 1) for a in argv[1:] if "=" in a]
    rounds = int(argv[argv.index("--rounds") + 1]) if "--rounds" in argv else 3
    rows = []
    for r in range(rounds):
        for name, folder in trees:
            for row in run_tree(name, folder):
                row["round"] = r
                rows.append(row)
                ms = "  ".join(f"{k} {row['ms'].get(k, float('nan')):7.3f}" for k in PASSES)
                print(f"round {r} {name:>8} {row['scene']:>8} shadows={row['shadows']:<4} "
                      f"C={row['far_vpls']:<3} {ms}", flush=True)
    with open(out_path, "w") as f:
        json.dump({"size": SIZE, "frames": FRAMES, "rows": rows}, f, indent=1)
    print(f"wrote {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
