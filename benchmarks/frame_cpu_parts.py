"""Where a pipelined frame's CPU goes: perf_counter around each part of FrameLoop.submit (the
part of it Frame.cpu_ms counts: prepare, begin_frame and its steps, the recording or replay,
the ring's copies, finish), medians over frames, in µs.

    python benchmarks/frame_cpu_parts.py [--size 64x64] [--scene cornell] [--shadows grid]
        [--il hybrid] [--frames 300] [--clock wall|thread] [--isolated] [--profile N]
        [--tree PATH]

Each part is a function wrapped by a timer (inclusive: a part's time holds the parts it
calls, which are indented under it); the wrappers themselves cost ~0.5 µs a call, so the sum
runs over Frame.cpu_ms by about that times the calls listed. Parts a tree lacks are left out,
so `--tree` compares another source tree's parts (before/after a change). `--clock thread`
times the parts in this thread's CPU time (time.thread_time: a syscall, ~0.5 µs more a call)
instead of wall time: on lavapipe the frames in flight run on the same cores and preempt the
recording, which wall time counts (Frame.cpu_ms is wall time). `--isolated`: nothing is
submitted or mapped (each frame's command buffer is dropped), so no frame runs on lavapipe
while the next is recorded: the CPU work of a frame alone, as on a machine whose GPU is not
its CPU. `--profile N`: then a cProfile of N more frames (isolated with --isolated, the only
way its top entries are the frame's own: in the loop, queue.submit's wait for lavapipe leads),
by own time."""

from __future__ import annotations

import argparse
import statistics
import sys
import time

#: (module, qualified name, depth): the parts, in the order a frame runs them
PARTS = (
    ("wgpu_il.frame.loop", "FrameLoop.submit", 0),
    ("wgpu_il.frame.loop", "prepared", 1),
    ("wgpu_il.renderer", "Renderer.begin_frame", 1),
    ("wgpu_il.renderer", "requested_lights", 2),
    ("wgpu_il.frame.plan", "LightPlans.__call__", 2),
    ("wgpu_il.frame.plan", "LightPlan.of", 3),
    ("wgpu_il.renderer", "Renderer.upload", 2),
    ("wgpu_il.gpu.scene", "GpuScene.sync", 3),
    ("wgpu_il.renderer", "check_synced", 3),
    ("wgpu_il.renderer", "material_key", 3),
    ("wgpu_il.frame.view_uniforms", "ViewUniforms.light_views", 2),
    ("wgpu_il.frame.plan", "BudgetWarning.__call__", 2),
    ("wgpu_il.renderer", "Renderer.active_passes", 2),
    ("wgpu_il.renderer", "Renderer._sizes", 2),
    ("wgpu_il.frame.view_uniforms", "ViewUniforms.camera", 2),
    ("wgpu_il.gpu.uniforms", "FrameUniforms.begin", 2),
    ("wgpu_il.renderer", "Renderer._view_groups", 2),
    ("wgpu_il.renderer", "Renderer._frame_bind_group", 2),
    ("wgpu_il.passes.base", "FrameContext.__init__", 2),
    ("wgpu_il.frame.plan", "LightPlan.view_contexts", 2),
    ("wgpu_il.lights.view_structures", "ViewStructures.prepare", 2),
    ("wgpu_il.frame.plan", "LightPlan.light_stats", 2),
    ("wgpu_il.passes.structures.grid", "GridPass.prepare_frame", 2),
    ("wgpu_il.renderer", "Renderer._prepare_history", 2),
    ("wgpu_il.frame.loop", "FrameLoop._texture_names", 1),
    ("wgpu_il.renderer", "Renderer.encode_frame", 1),
    ("wgpu_il.frame.encoder", "create_command_encoder", 2),
    ("wgpu_il.gpu.uniforms", "FrameUniforms.rewind", 2),
    ("wgpu_il.frame.replay", "FrameReplay.key", 2),
    ("wgpu_il.frame.replay", "FrameReplay._replay", 2),
    ("wgpu_il.frame.replay", "FrameReplay._record", 2),
    ("wgpu_il.gpu.resources", "GpuTimer.resolve", 2),
    ("wgpu_il.gpu.uniforms", "FrameUniforms.flush", 2),
    ("wgpu_il.frame.loop", "CounterLayout.__init__", 1),
    ("wgpu_il.frame.loop", "frame_counters", 1),
    ("wgpu_il.frame.loop", "_Slot.layout", 1),
    ("wgpu_il.gpu.resources", "GpuTimer.copy_to", 1),
    ("wgpu_il.frame.counters", "CounterLayout.copy", 1),
    ("wgpu_il.frame.encoder", "FrameEncoder.finish", 1),
)


def _wrap(fn, times, clock):
    def timed(*args, **kwargs):
        t0 = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            times.append(clock() - t0)
    timed.__wrapped__ = fn
    return timed


#: where the parts' modules were before they moved into folders (wgpu_il/frame/, gpu/, lights/):
#: `--tree` compares against trees from before the move too
BEFORE_FOLDERS = {"wgpu_il.frame.loop": "wgpu_il.frameloop", "wgpu_il.frame.plan": "wgpu_il.frame_plan",
                  "wgpu_il.gpu.scene": "wgpu_il.gpu_scene", "wgpu_il.frame.view_uniforms": "wgpu_il.view_uniforms",
                  "wgpu_il.gpu.uniforms": "wgpu_il.uniforms", "wgpu_il.lights.view_structures":
                  "wgpu_il.view_structures", "wgpu_il.frame.encoder": "wgpu_il.frame_encoder",
                  "wgpu_il.frame.replay": "wgpu_il.frame_replay", "wgpu_il.gpu.resources": "wgpu_il.gpu",
                  "wgpu_il.frame.counters": "wgpu_il.frame_counters"}


def import_part_module(module: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        if module not in BEFORE_FOLDERS:
            raise
        return importlib.import_module(BEFORE_FOLDERS[module])


def instrument(parts=PARTS, clock=time.perf_counter) -> dict:
    """Wrap every part that exists: (module, name) → list of its call times (seconds)."""
    found = {}
    for module, name, _ in parts:
        mod = import_part_module(module)
        owner, attr = mod, name
        if "." in name:
            cls_name, attr = name.split(".")
            owner = getattr(mod, cls_name, None)
            if owner is None:
                continue
        raw = owner.__dict__.get(attr) if isinstance(owner, type) else getattr(owner, attr, None)
        if raw is None:
            continue
        times = found[module, name] = []
        if isinstance(raw, classmethod):
            setattr(owner, attr, classmethod(_wrap(raw.__func__, times, clock)))
        else:
            setattr(owner, attr, _wrap(raw, times, clock))
    return found


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--tree", default=None)
    ap.add_argument("--size", default="64x64")
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--shadows", default="grid")
    ap.add_argument("--il", default="hybrid")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--depth", type=int, default=3)
    ap.add_argument("--clock", choices=("wall", "thread"), default="wall")
    ap.add_argument("--isolated", action="store_true")
    ap.add_argument("--profile", type=int, default=0)
    ap.add_argument("--top", type=int, default=25)
    a = ap.parse_args(argv)
    if a.tree:
        sys.path.insert(0, a.tree)
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.bench.options import resolve_scene_spec
    from wgpu_il.frame.loop import FrameLoop
    from wgpu_il.scenes.load import load_scene

    print(f"# wgpu_il from {wgpu_il.__file__}", flush=True)
    w, h = (int(v) for v in a.size.split("x"))
    scene = load_scene(resolve_scene_spec(a.scene))
    r = Renderer(w, h, il=a.il, shadows=a.shadows)
    for _ in range(5):
        r.render(scene, buffers=(), read_image=False)
    loop = FrameLoop(r, depth=a.depth, read_image=False, recover="flag")
    list(loop.run(scene, [None] * (2 * a.depth)))
    found = instrument(clock=time.thread_time if a.clock == "thread" else time.perf_counter)
    for times in found.values():
        times.clear()
    loop = FrameLoop(r, depth=a.depth, read_image=False, recover="flag")
    if a.isolated:
        from wgpu_il.frame import loop as frameloop

        r.device.queue.submit = lambda command_buffers: None
        frameloop.map_for_reading = lambda buffer: None
        cpu = []
        for _ in range(a.frames):
            cpu.append(loop.submit(scene).cpu_ms)
            loop.pending.clear()
    else:
        cpu = [f.cpu_ms for f in loop.run(scene, [None] * a.frames)]
    mode = ", isolated" if a.isolated else ""
    print(f"{a.scene} {a.size} il={a.il} shadows={a.shadows}, {a.clock} clock{mode}: Frame.cpu_ms median "
          f"{statistics.median(cpu) * 1e3:.0f} µs of {a.frames} frames (instrumented)")
    n = len(cpu)
    for module, name, depth in PARTS:
        times = found.get((module, name))
        if not times:
            continue
        per_frame = len(times) / n
        # a part called k times a frame: the median of its per-frame sums
        k = max(round(per_frame), 1)
        sums = [sum(times[i:i + k]) for i in range(0, len(times) - k + 1, k)]
        print(f"{'  ' * depth}{name:<{40 - 2 * depth}} {statistics.median(sums) * 1e6:7.1f} µs"
              f"  ({per_frame:.0f}×)")
    if a.profile:
        import cProfile
        import io
        import pstats

        for module, name in found:  # the wrappers off again
            owner = importlib_module(module)
            if "." in name:
                cls_name, attr = name.split(".")
                owner = getattr(owner, cls_name)
            else:
                attr = name
            raw = owner.__dict__[attr] if isinstance(owner, type) else getattr(owner, attr)
            if isinstance(raw, classmethod):
                setattr(owner, attr, classmethod(raw.__func__.__wrapped__))
            else:
                setattr(owner, attr, raw.__wrapped__)
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(a.profile):
            loop.submit(scene)
            if a.isolated:
                loop.pending.clear()
            else:
                loop.collect()
        prof.disable()
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(a.top)
        print(f"## cProfile of {a.profile} frames' FrameLoop.submit{mode}, by own time")
        print("\n".join(line for line in out.getvalue().splitlines() if line.strip()))


def importlib_module(name):
    import importlib

    return importlib.import_module(name)


if __name__ == "__main__":
    main()
