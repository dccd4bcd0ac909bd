"""What the second bounce (bounces=2, passes/bounce2.py) costs, pass by pass, next to the far
field's gather as a yardstick with known GPU timings.

    python benchmarks/bounce2_cost.py [--size 640x512] [--grid 16,32] [--repeats 5]
                                      [--out benchmarks/results/bounce2-cost-NAME.json]

Renders the Cornell box once with bounces=2 (hybrid gather, shadows off), then records each of
the second bounce's passes, and the far field's, alone from the frame's context
(`renderer.frame_context`, as compare-shadows does) `--repeats` times each, every record
submitted and waited for: the wall-clock median per pass. On lavapipe the timestamp queries say
nothing (they are written when the compute work is queued, not run), so this wall clock is the
lavapipe figure; on a GPU it includes ~0.05 ms of submit and wait per record, so prefer the
frame's timestamps there:

    python -m wgpu_il.bench cornell occluder --sizes 1280x1024 --shadows off,auto \\
        --set bounces=1,2 --set bounce2_grid=16,32 --frames 30 --out benchmarks/results/NAME.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--size", default="640x512")
    p.add_argument("--grid", default="16,32")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    args = p.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))

    from wgpu_il import Renderer
    from wgpu_il.passes.bounce2 import BOUNCE2_PASSES, bounce2_evaluations
    from wgpu_il.passes.far_field import FarFieldPass, far_vpl_evaluations
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    rows = []
    for grid in (int(g) for g in args.grid.split(",")):
        renderer = Renderer(width, height, bounces=2, bounce2_grid=grid, shadows="off")
        frame = renderer.render(scene, buffers=["bounce2.position"])
        vpls = int(np.count_nonzero(frame.buffers["bounce2.position"][..., 3]))
        ctx = renderer.frame_context
        device = renderer.device
        timed = [p for p in renderer.active_passes()
                 if isinstance(p, (*BOUNCE2_PASSES, FarFieldPass))]
        row = {"size": [width, height], "grid": grid, "secondary_vpls": vpls,
               "vpl_slots": bounce2_evaluations(renderer.settings),
               "far_field_evaluations": far_vpl_evaluations(renderer.settings),
               "adapter": renderer.gpu.info.get("device", ""), "ms": {}}
        for each in timed:
            times = []
            for _ in range(args.repeats + 1):  # the first: pipelines and bind groups warm
                encoder = device.create_command_encoder()
                renderer.uniforms.rewind(ctx.uniform_mark)
                # the upsampler reads what the first bounce left: re-run its inputs' pass too
                each.record(encoder, ctx.replace(timer=_NoTimer()))
                renderer.uniforms.flush(device.queue)
                t0 = time.perf_counter()
                device.queue.submit([encoder.finish()])
                device.queue.read_buffer(_fence(renderer))
                times.append((time.perf_counter() - t0) * 1e3)
            row["ms"][each.name] = round(statistics.median(times[1:]), 2)
        print(json.dumps(row))
        rows.append(row)
    if args.out:
        from wgpu_il.io import atomic_path

        with atomic_path(args.out) as tmp:
            tmp.write_text(json.dumps({"command": "benchmarks/bounce2_cost.py", "rows": rows},
                                      indent=1) + "\n")


class _NoTimer:
    def writes(self, name):
        return None


_FENCES: dict = {}


def _fence(renderer):
    import wgpu

    if id(renderer) not in _FENCES:
        _FENCES[id(renderer)] = renderer.device.create_buffer(size=4,
                                                              usage=wgpu.BufferUsage.COPY_SRC)
    return _FENCES[id(renderer)]


if __name__ == "__main__":
    main()
