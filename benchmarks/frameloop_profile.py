"""Python cost of the frame loop (issue 14): render() wall time per frame at small sizes, the
pipelined loop's wall time, and the cProfile top entries of the CPU side of a frame.

    python benchmarks/frameloop_profile.py [--tree PATH] [--sizes 160x128,320x256] [--frames 40]
    python benchmarks/frameloop_profile.py --stages-only [--tree PATH]   # the CPU stages alone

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


def stage_split(Renderer, scene, frames: int = 100):
    """Median ms per frame of each CPU stage (16×16, so that lavapipe's own work is small):
    begin_frame (upload, uniforms, structure), encode_frame (recording), finish, submit; and
    the wgpu calls per frame."""
    from wgpu.backends.wgpu_native import _helpers

    for shadows in ("off", "grid"):
        r = Renderer(16, 16, rsm_size=16, kernel=3, shadows=shadows)
        for _ in range(5):
            r.render(scene, buffers=(), read_image=False)
        stages = {k: [] for k in ("begin_frame", "encode_frame", "finish", "submit", "total")}
        for _ in range(frames):
            t0 = time.perf_counter()
            ctx, _ = r.begin_frame(scene)
            t1 = time.perf_counter()
            encoder = r.encode_frame(ctx)
            t2 = time.perf_counter()
            command_buffer = encoder.finish()
            t3 = time.perf_counter()
            r.device.queue.submit([command_buffer])
            t4 = time.perf_counter()
            r.device.queue.read_buffer(r.timer.resolved, 0, 16)  # wait, outside the stages
            for k, v in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0)):
                stages[k].append(v * 1e3)
        prof = cProfile.Profile()
        prof.enable()
        ctx, _ = r.begin_frame(scene)
        r.device.queue.submit([r.encode_frame(ctx).finish()])
        prof.disable()
        calls = sum(v[0] for k, v in pstats.Stats(prof).stats.items()
                    if k[0] == _helpers.__file__ and k[2] == "proxy_func")
        print(f"CPU stages, 16x16 shadows={shadows}: "
              + ", ".join(f"{k} {statistics.median(v):.3f}" for k, v in stages.items())
              + f" ms; {calls} wgpu native calls per frame", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--tree", default=None)
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--sizes", default="160x128,320x256")
    ap.add_argument("--shadows", default="off,grid")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--profile-frames", type=int, default=200)
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--stages-only", action="store_true",
                    help="only the CPU stages at 16x16 (stage_split): for interleaved before/after")
    ap.add_argument("--stage-frames", type=int, default=100)
    a = ap.parse_args(argv)
    if a.tree:
        sys.path.insert(0, a.tree)
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    print(f"# wgpu_il from {wgpu_il.__file__}")
    scene = make_cornell()
    if a.stages_only:
        stage_split(Renderer, scene, a.stage_frames)
        return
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
    if hasattr(Renderer, "begin_frame"):
        stage_split(Renderer, scene, a.stage_frames)
    if a.profile_frames <= 0:
        return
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
