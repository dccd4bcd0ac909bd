"""Python cost of the frame loop (issue 14): render() wall time per frame at small sizes, the
pipelined loop's wall time, and the cProfile top entries of the CPU side of a frame.

    python benchmarks/frameloop_profile.py [--tree PATH] [--sizes 160x128,320x256] [--frames 40]

`--tree` imports wgpu_il from another source tree (e.g. `git archive core | tar -x -C /tmp/x`)
so that before/after run the same script on the same machine. On lavapipe the GPU work is CPU
work too: compare trees interleaved on a quiet machine, medians of several frames.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--tree", default=None)
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--sizes", default="160x128,320x256")
    ap.add_argument("--shadows", default="off,grid")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--profile-frames", type=int, default=200)
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args(argv)
    if a.tree:
        sys.path.insert(0, a.tree)
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    print(f"# wgpu_il from {wgpu_il.__file__}")
    scene = make_cornell()
    for shadows in a.shadows.split(","):
        for size in a.sizes.split(","):
            w, h = (int(v) for v in size.split("x"))
            r = Renderer(w, h, shadows=shadows)
            for _ in range(5):
                r.render(scene, buffers=())
            walls, cpu = [], []
            for _ in range(a.frames):
                t = time.perf_counter()
                cpu.append(r.render(scene, buffers=()).cpu_ms)
                walls.append((time.perf_counter() - t) * 1e3)
            line = (f"render() {size} shadows={shadows}: median {statistics.median(walls):.2f} ms"
                    f" (p10 {sorted(walls)[len(walls) // 10]:.2f}), CPU {statistics.median(cpu):.3f}")
            if hasattr(r, "frames"):
                t = time.perf_counter()
                cpu = [f.cpu_ms for f in r.frames(scene, [None] * a.frames, buffers=())]
                line += (f"; frames(): {(time.perf_counter() - t) * 1e3 / len(cpu):.2f} ms/frame, "
                         f"CPU {statistics.median(cpu):.3f}")
            print(line, flush=True)
    # the CPU side of a frame: tiny images, so that the (lavapipe) GPU work is small
    r = Renderer(16, 16, rsm_size=16, kernel=3, shadows="grid")
    for _ in range(5):
        r.render(scene, buffers=(), read_image=False)
    prof = cProfile.Profile()
    t = time.perf_counter()
    prof.enable()
    if hasattr(r, "frames"):
        cpu = [f.cpu_ms for f in r.frames(scene, [None] * a.profile_frames, buffers=(),
                                          read_image=False)]
    else:
        cpu = [r.render(scene, buffers=(), read_image=False).cpu_ms
               for _ in range(a.profile_frames)]
    prof.disable()
    wall = (time.perf_counter() - t) * 1e3 / a.profile_frames
    out = io.StringIO()
    st = pstats.Stats(prof, stream=out)
    st.sort_stats("tottime").print_stats(a.top)
    st.sort_stats("cumulative").print_stats("wgpu_il", a.top)
    print(f"\n## cProfile, 16x16 grid shadows, {a.profile_frames} frames "
          f"({'frames()' if hasattr(r, 'frames') else 'render()'}), {wall:.2f} ms/frame wall, "
          f"Frame.cpu_ms median {statistics.median(cpu):.3f} (profiled)\n")
    print(out.getvalue())


if __name__ == "__main__":
    main()
