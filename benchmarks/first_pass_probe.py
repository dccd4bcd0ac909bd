"""Why does the first pass of a frame look slow on a real GPU?

On the H100 the G-buffer pass of the Cornell box (34 triangles) read ~2.3 ms at 1280×1024,
while the RSM pass, which does the same work at 256², read 0.11 ms. This probe renders the same
frames twice: as usual, and with a cheap pass recorded first (the tonemap, timed separately as
"lead-in"). If the lead-in absorbs the time and the G-buffer drops to its real cost, the
extra is a per-submission start cost (GPU waking from idle between frames), not G-buffer work.

    python benchmarks/first_pass_probe.py [--width 1280 --height 1024 --frames 30]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=1024)
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--scene", default="cornell")
    args = p.parse_args(argv)

    import wgpu_il
    from wgpu_il import Renderer

    scene = wgpu_il.load_scene(args.scene)
    renderer = Renderer(args.width, args.height)
    plain_record = renderer._record_frame

    def with_lead_in(encoder, *a, **k):
        # Record the frame, but start it with one cheap full-screen pass timed as "lead-in".
        renderer.timer.begin_frame()
        name = renderer.tonemap.name
        renderer.tonemap.name = "lead-in"
        s = renderer.settings
        renderer.tonemap.record(encoder, renderer.timer, renderer.textures, (s.width, s.height),
                                s.exposure, s.tonemap)
        renderer.tonemap.name = name
        begin = renderer.timer.begin_frame
        renderer.timer.begin_frame = lambda: None  # keep the lead-in's queries
        try:
            plain_record(encoder, *a, **k)
        finally:
            renderer.timer.begin_frame = begin

    result = {"device": renderer.gpu.name, "size": [args.width, args.height], "scene": args.scene}
    for label, record in (("plain", plain_record), ("lead_in", with_lead_in)):
        renderer._record_frame = record
        for _ in range(5):
            renderer.render(scene, buffers=())
        runs = [renderer.render(scene, buffers=()).timings for _ in range(args.frames)]
        result[label] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    renderer._record_frame = plain_record
    json.dump(result, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
