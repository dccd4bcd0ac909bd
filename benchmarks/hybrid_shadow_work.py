"""The work of the hybrid gather's indirect shadows (issue 13), counted rather than timed: traced
segments, DDA steps and triangle tests per frame (the blocked pass's own counters), with the
GPU time of the blocked pass and of the whole frame from the timestamps, for the kernel + grid
frame (the speed target's baseline) and the hybrid + grid frame at several far_shadow_stride
values. Configurations are interleaved over `--rounds` so that a busy machine slows all alike.

    .venv/bin/python benchmarks/hybrid_shadow_work.py [--size 160x128] [--rounds 3]
        [--scenes cornell,occluder] [--strides 1,4,8] [--json out.json]

On lavapipe only the whole frame's timestamps mean something (its per-pass ones do not), and
time follows the DDA steps and triangle tests more than the segment count (a far segment walks
7–8 grid cells, a kernel segment 3–4). On a GPU measure the frame with `python -m wgpu_il.bench`
(benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import json
import statistics

import wgpu_il
from wgpu_il import Renderer


def configs(strides):
    yield "kernel", dict(il="kernel", shadows="off")
    yield "hybrid", dict(il="hybrid", shadows="off")
    yield "kernel+grid", dict(il="kernel", shadows="grid")
    for s in strides:
        yield f"hybrid+grid S={s}", dict(il="hybrid", shadows="grid", far_shadow_stride=s)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="160x128")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenes", default="cornell,occluder")
    ap.add_argument("--strides", default="1,4,8")
    ap.add_argument("--json")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    strides = [int(s) for s in a.strides.split(",")]
    rows = []
    for name in a.scenes.split(","):
        scene = wgpu_il.load_scene(name)
        renderer = Renderer(w, h)
        samples = {label: [] for label, _ in configs(strides)}
        counts = {}
        for _ in range(a.rounds + 1):  # the first round warms the pipelines up
            for label, settings in configs(strides):
                renderer.configure(**settings)
                frame = renderer.render(scene, buffers=(), read_image=False)
                st, t = frame.stats, frame.timings
                segments = st.get("segments_traced", 0)
                counts[label] = {"segments": segments,
                                 "dda_steps": round(st.get("mean_dda_steps", 0) * segments),
                                 "triangle_tests": round(st.get("mean_triangle_tests", 0) * segments)}
                samples[label].append((t.get("blocked", float("nan")), t.get("frame", float("nan"))))
        for label, _ in configs(strides):
            timed = samples[label][1:]
            row = {"scene": name, "config": label, "size": [w, h], **counts[label],
                   "blocked_ms": statistics.median(b for b, _ in timed),
                   "frame_ms": statistics.median(f for _, f in timed)}
            rows.append(row)
            print(f"{name:9s} {label:18s} segments {row['segments']:>9,}  steps {row['dda_steps']:>10,}  "
                  f"tests {row['triangle_tests']:>10,}  blocked {row['blocked_ms']:8.1f} ms  "
                  f"frame {row['frame_ms']:8.1f} ms", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
