"""CPU ms to record and submit one frame of the pipelined loop (issue 14's "CPU ≤ 0.7 ms"): the
bench's pipelined `cpu_ms` (FrameLoop.submit: prepare, begin_frame, encode_frame, the ring's
copies, finish; not queue.submit), without the rest of the bench.

    python benchmarks/frame_cpu.py [--size 64x64] [--scenes cornell] [--shadows auto,off]
        [--il hybrid] [--frames 300] [--rounds 3] [--tree PATH] [--profile N] [--json OUT]
        [--clock wall|thread]

Each configuration is one Renderer at the defaults but the size (a tiny size keeps the GPU's
work small, so that on lavapipe the figure is Python and wgpu-native), warmed up, then `frames`
frames through FrameLoop (3 in flight, nothing read back but timestamps and counters, as the
bench's `--pipelined`); printed: the median Frame.cpu_ms of each round, and the wgpu native
calls a frame makes. `--tree` imports wgpu_il from another source tree (`git archive REV
wgpu_il wgsl | tar -x -C DIR`): run before and after alternately, on a noisy machine several
times. `--profile N`: cProfile of N frames of the first configuration, top entries.

`--clock thread`: Frame.cpu_ms in this thread's CPU time (time.thread_time in place of the
loop's perf_counter) instead of wall time: on a machine other jobs load (lavapipe's own frames
in flight among them), wall time counts the recording's preemption; thread time counts its
work (it still runs slower beside them: caches, a shared core).

On the H100 host, at the bench's size: `python benchmarks/frame_cpu.py --size 1280x1024
--scenes cornell,atrium@100k --shadows auto,off --frames 300`.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import statistics
import sys


def native_calls(run_frames) -> int:
    """wgpu-py calls into wgpu-native (its `proxy_func` wrapper) while `run_frames()` runs; a
    replayed frame's compute- and render-pass calls skip that wrapper (main() adds them)."""
    from wgpu.backends.wgpu_native import _helpers

    prof = cProfile.Profile()
    prof.enable()
    run_frames()
    prof.disable()
    return sum(v[0] for k, v in pstats.Stats(prof).stats.items()
               if k[0] == _helpers.__file__ and k[2] == "proxy_func")


def frame_loop_module():
    """wgpu_il.frame.loop, or wgpu_il.frameloop in a `--tree` from before the modules moved into
    folders."""
    try:
        from wgpu_il.frame import loop
    except ImportError:
        from wgpu_il import frameloop as loop
    return loop


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--tree", default=None)
    ap.add_argument("--size", default="64x64")
    ap.add_argument("--scenes", default="cornell")
    ap.add_argument("--shadows", default="auto,off")
    ap.add_argument("--il", default="hybrid")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--depth", type=int, default=3)
    ap.add_argument("--profile", type=int, default=0)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--json", default=None)
    ap.add_argument("--clock", choices=("wall", "thread"), default="wall")
    a = ap.parse_args(argv)
    if a.tree:
        sys.path.insert(0, a.tree)
    import wgpu_il
    if a.clock == "thread":
        import time
        import types

        frameloop = frame_loop_module()
        frameloop.time = types.SimpleNamespace(perf_counter=time.thread_time)
    from wgpu_il import Renderer
    from wgpu_il.bench.options import resolve_scene_spec
    from wgpu_il.scenes.load import load_scene

    FrameLoop = frame_loop_module().FrameLoop

    print(f"# wgpu_il from {wgpu_il.__file__}", flush=True)
    w, h = (int(v) for v in a.size.split("x"))
    results = []
    for scene_name in a.scenes.split(","):
        scene = load_scene(resolve_scene_spec(scene_name))
        for shadows in a.shadows.split(","):
            r = Renderer(w, h, il=a.il, shadows=shadows)
            for _ in range(5):
                r.render(scene, buffers=(), read_image=False)

            def frames(n, r=r, scene=scene):
                loop = FrameLoop(r, depth=a.depth, read_image=False, recover="flag")
                return [f.cpu_ms for f in loop.run(scene, [None] * n)]

            frames(2 * a.depth)  # the ring's buffers made
            replay = getattr(r, "replay", None)  # frame/replay.py (absent before it)
            replayed = replay.replayed if replay is not None else 0
            calls = native_calls(lambda: frames(10))
            if replay is not None and replay.last is not None:  # its calls skip wgpu-py's wrapper
                calls += (replay.replayed - replayed) * replay.last.raw_calls
            calls /= 10
            rounds = [statistics.median(frames(a.frames)) for _ in range(a.rounds)]
            chosen = r.frame_settings.shadows
            print(f"{scene_name} {a.size} il={a.il} shadows={shadows} ({chosen}), {a.clock} clock: "
                  "CPU ms per "
                  f"frame, median of {a.frames}, rounds: "
                  + " ".join(f"{m:.3f}" for m in rounds)
                  + f"; median {statistics.median(rounds):.3f}; {calls:.0f} native calls a frame",
                  flush=True)
            results.append({"scene": scene_name, "size": a.size, "il": a.il, "clock": a.clock,
                            "shadows": shadows, "structure": chosen, "rounds_ms": rounds,
                            "median_ms": statistics.median(rounds), "native_calls": calls})
            if a.profile and len(results) == 1:
                prof = cProfile.Profile()
                prof.enable()
                cpu = frames(a.profile)
                prof.disable()
                out = io.StringIO()
                st = pstats.Stats(prof, stream=out)
                st.sort_stats("tottime").print_stats(a.top)
                st.sort_stats("cumulative").print_stats("wgpu_il", a.top)
                print(f"## cProfile of {a.profile} frames (cpu_ms median "
                      f"{statistics.median(cpu):.3f}, profiled)\n{out.getvalue()}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
