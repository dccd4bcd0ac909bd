"""GPU frame time of two source trees of wgpu_il on the same warm GPU, interleaved A, B, A, B.

    python3 benchmarks/before_after.py OUT.json NAME_A=DIR_A NAME_B=DIR_B [--rounds 2]

Each round runs every tree once, in a fresh process whose PYTHONPATH puts that tree first. A
process renders each configuration (scene × shadows, 1280×1024, il="kernel", K = 15: the
settings both trees share) for a warm-up of ≥ 1 s, then times 150 frames with no image
read-back, so only timestamps and counters come back and the GPU never idles long enough to
drop its clocks. Interleaving the trees matters: the GPU clock alone moves a figure by ±12 %
from one minute to the next, so a single A-then-B pair can show a difference that is not
there. Only the public API is used (Renderer, load_scene), so any revision can be measured.
"""

from __future__ import annotations

import json
import os
import sys
import time

from tree_runner import run_in_tree  # benchmarks/, this script's own folder

CONFIGS = [("cornell", "off"), ("cornell", "grid"), ("atrium:4", "off"), ("atrium:4", "grid")]
#: a smoke run on lavapipe: BEFORE_AFTER_SMOKE=1 (160×128, 3 frames, cornell only)
SMOKE = os.environ.get("BEFORE_AFTER_SMOKE") == "1"
SIZE = (160, 128) if SMOKE else (1280, 1024)
FRAMES = 3 if SMOKE else 150
WARMUP_S = 0.0 if SMOKE else 1.0
if SMOKE:
    CONFIGS = CONFIGS[:2]

CHILD = r"""
import json, sys, time
# an editable install's finder would shadow the tree on PYTHONPATH: drop it
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
import numpy as np
import wgpu_il
from wgpu_il import Renderer, load_scene
configs, (w, h), frames, warmup_s = json.loads(sys.argv[1])
scenes = {}
for spec, shadows in configs:
    scene = scenes.setdefault(spec, load_scene(spec))
    r = Renderer(w, h, il="kernel", kernel=15, shadows=shadows)
    t_end = time.perf_counter() + warmup_s
    while time.perf_counter() < t_end:
        r.render(scene, buffers=(), read_image=False)
    gpu, cpu, wall, passes = [], [], [], {}
    for _ in range(frames):
        t0 = time.perf_counter()
        f = r.render(scene, buffers=(), read_image=False)
        wall.append((time.perf_counter() - t0) * 1e3)
        gpu.append(f.timings.get("frame", float("nan")))
        cpu.append(f.cpu_ms)
        for k, v in f.timings.items():
            passes.setdefault(k, []).append(v)
    print(json.dumps(dict(scene=spec, shadows=shadows, source=wgpu_il.__file__, frame_ms=float(np.median(gpu)),
                          cpu_ms=float(np.median(cpu)), wall_ms=float(np.median(wall)),
                          passes={k: float(np.median(v)) for k, v in passes.items()})), flush=True)
    del r
"""


def run_tree(name: str, folder: str) -> list[dict]:
    return run_in_tree(name, folder, CHILD, [CONFIGS, SIZE, FRAMES, WARMUP_S], 240)


def main(argv: list[str]) -> int:
    out_path, trees = argv[0], [a.split("=", 1) for a in argv[1:] if "=" in a]
    rounds = int(argv[argv.index("--rounds") + 1]) if "--rounds" in argv else 2
    results = []
    for round_index in range(rounds):
        for name, folder in trees:
            t0 = time.perf_counter()
            rows = run_tree(name, folder)
            for row in rows:
                row["round"] = round_index
                print(f"{name} round {round_index}: {row['scene']} shadows={row['shadows']}: "
                      f"GPU {row['frame_ms']:.3f} ms, CPU {row['cpu_ms']:.2f} ms, "
                      f"wall {row['wall_ms']:.2f} ms", flush=True)
            results += rows
            print(f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    with open(out_path, "w") as f:
        json.dump({"size": SIZE, "frames": FRAMES, "il": "kernel", "kernel": 15,
                   "trees": dict(trees), "rows": results}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
