"""Compute dispatches a frame of N lights records (benchmarks/many_lights.py's lights, scene and
budgets): every ComputePass.dispatch of one recorded frame (the replay off), to compare trees.

    PYTHONPATH=TREE python benchmarks/dispatch_count.py [--counts 100,1000] [--size 32x24]
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

os.environ["WGPU_IL_FRAME_REPLAY"] = "0"  # each frame recorded: its dispatches counted


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", default="100,1000")
    ap.add_argument("--size", default="32x24")
    ap.add_argument("--max-il-lights", type=int, default=4)
    ap.add_argument("--max-shadowed-lights", type=int, default=4)
    args = ap.parse_args()
    sys.path.insert(0, os.path.dirname(__file__))
    from many_lights import make_lights

    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.passes.base import ComputePass
    from wgpu_il.scenes.builtins import make_cornell

    calls = [0]
    dispatch = ComputePass.dispatch

    def counted(self, *a, **k):
        calls[0] += 1
        return dispatch(self, *a, **k)

    ComputePass.dispatch = counted
    width, height = map(int, args.size.split("x"))
    print(f"# {wgpu_il.__file__}")
    for n in map(int, args.counts.split(",")):
        r = Renderer(width, height, rsm_size=64, shadows="grid", max_il_lights=args.max_il_lights,
                     max_shadowed_lights=args.max_shadowed_lights)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lights = make_lights(n)
            r.render(make_cornell(), lights=lights)
            calls[0] = 0
            frame = r.render(make_cornell(), lights=lights)
        print(f"{n} lights, {frame.stats['light_views']} views: {calls[0]} compute dispatches")


if __name__ == "__main__":
    main()
