"""How the CPU side of a frame, and of loading a scene, scales with its number of lights: N
punctual lights (a deterministic mix of spots, point lights and directional lights) in a tiny
built-in scene, at each N the first frame's wall time, the steady CPU ms per frame of the
pipelined loop (Frame.cpu_ms, as benchmarks/frame_cpu.py) and of render() (perf_counter around
it), and the load time of a glTF file of the same scene and lights (KHR_lights_punctual,
written by the exporter into a temp dir).

    python benchmarks/many_lights.py [--counts 1,10,100,1000] [--size 32x24] [--scene cornell]
        [--max-il-lights 4] [--max-shadowed-lights 4] [--frames 20] [--renders 5]
        [--clock thread|wall] [--profile N [--profile-moving]] [--tree PATH] [--json OUT]

Many lights are rendered with a light budget (the defaults: 4 lights cast IL and 4 are
shadowed; the others are direct-only and unshadowed), as a scene of hundreds of lights would
be: each IL light costs about a single-light frame. The frame CPU ms are Frame.cpu_ms in this
thread's CPU time (`--clock thread`, the default; `wall` as the loop takes it): on lavapipe the
frames in flight run on the same cores, and on a shared host other jobs, and wall time counts
their preemption of the recording. Pipelined: frames through FrameLoop; isolated: nothing
submitted (as benchmarks/frame_cpu_parts.py --isolated), the frame's own CPU work; "one light
moving": the same with scene.lights[-2] (a spot) moved before every frame; "camera moving":
with the scene's camera moved before every frame (its world_from_camera in place). The first
frame and render() are wall time, with this thread's CPU time in brackets (lavapipe's threads,
the GPU's work, not counted). `--profile N`: a cProfile of the isolated frames at N lights,
top entries by own and cumulative time (`--profile-moving`: of frames with one light moving,
the last column). `--tree` imports wgpu_il from another source tree (`git archive REV wgpu_il
wgsl | tar -x -C DIR`): run before and after alternately (A B A B) on a shared machine.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import pstats
import statistics
import sys
import tempfile
import time
import warnings


def make_lights(n: int, bounds=((-0.25, 0.05, -0.25), (0.25, 0.5, 0.25))):
    """`n` lights, the same for every run: 8 in 10 spots, 1 in 10 point lights (six views
    each), 1 in 10 directional lights, of small power each (their sum stays about one light's),
    inside the cornell box's volume."""
    import numpy as np

    from wgpu_il import DirectionalLight, PointLight, SpotLight

    rng = np.random.default_rng(1234)
    lo, hi = (np.asarray(b, float) for b in bounds)
    power = 1.0 / max(1, n) ** 0.5
    lights = []
    for i in range(n):
        position = lo + (hi - lo) * rng.random(3)
        color = 0.5 + 0.5 * rng.random(3)
        kind = i % 10
        if kind == 5:
            lights.append(PointLight(position=position, color=color, intensity=0.05 * power,
                                     range=float(1 + rng.random()), name=f"point{i}"))
        elif kind == 9:
            d = rng.normal(size=3)
            d[1] = -abs(d[1]) - 0.5
            lights.append(DirectionalLight(direction=d / np.linalg.norm(d), color=color,
                                           intensity=0.3 * power, name=f"sun{i}"))
        else:
            target = rng.random(3) * 0.5 - 0.25
            target[1] = 0.0
            outer = math.radians(25 + 30 * rng.random())
            lights.append(SpotLight(position=position, direction=target - position,
                                    color=color, intensity=0.5 * power,
                                    outer_cone_angle=outer, inner_cone_angle=0.6 * outer,
                                    name=f"spot{i}"))
    return lights


def scene_with(base, lights):
    import copy

    scene = copy.copy(base)
    scene.lights = list(lights)
    return scene


def measure(scene_name, n, size, settings, frames, renders, tmp):
    from wgpu_il import Renderer
    from wgpu_il.scenes.export import export_gltf
    from wgpu_il.scenes.load import load_scene

    try:
        from wgpu_il.frame.loop import FrameLoop
    except ImportError:  # a tree from before the folders
        from wgpu_il.frameloop import FrameLoop

    base = load_scene(scene_name)
    scene = scene_with(base, make_lights(n))
    path = os.path.join(tmp, f"lights{n}.gltf")
    export_gltf(scene, path)
    loads = []
    for _ in range(3):
        t0 = time.perf_counter()
        loaded = load_scene(path)
        loads.append((time.perf_counter() - t0) * 1e3)
    assert len(loaded.lights) == n, (len(loaded.lights), n)
    w, h = size
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the budget's one warning: expected
        t0, c0 = time.perf_counter(), time.thread_time()
        r = Renderer(w, h, **settings)
        first = r.render(scene, buffers=(), read_image=False)
        first_ms = (time.perf_counter() - t0) * 1e3
        first_thread_ms = (time.thread_time() - c0) * 1e3
        views = first.stats["light_views"]
        walls, threads = [], []
        for _ in range(renders):
            t0, c0 = time.perf_counter(), time.thread_time()
            r.render(scene, buffers=(), read_image=False)
            walls.append((time.perf_counter() - t0) * 1e3)
            threads.append((time.thread_time() - c0) * 1e3)
        loop = FrameLoop(r, depth=3, read_image=False, recover="flag")
        cpu = [f.cpu_ms for f in loop.run(scene, [None] * frames)]
        isolated = isolated_cpu(r, scene, frames)
        # one light moving every frame, the rest still (an animated lamp among many)
        moving = isolated_cpu(r, scene, frames, moving=scene.lights[-2]) if n > 1 else [math.nan]
        # the camera moving, every light still (a fly-through of a scene of many lights)
        camera = isolated_cpu(r, scene, frames, moving=scene.camera)
    return {"lights": n, "light_views": views, "load_ms": min(loads),
            "first_frame_ms": first_ms, "first_frame_thread_ms": first_thread_ms,
            "render_ms": statistics.median(walls), "render_thread_ms": statistics.median(threads),
            "frame_cpu_ms": statistics.median(cpu[3:] or cpu),
            "isolated_cpu_ms": statistics.median(isolated),
            "moving_cpu_ms": statistics.median(moving),
            "camera_moving_cpu_ms": statistics.median(camera)}


def isolated_cpu(r, scene, frames, profiler=None, moving=None):
    """Frame.cpu_ms of `frames` frames of the pipelined loop with nothing submitted or mapped
    (as benchmarks/frame_cpu_parts.py --isolated): no frame runs on lavapipe, on the same two
    cores, while the next is recorded, so this is the frame's own CPU work. The frames it
    records are never run: the last measurement of a renderer. `moving`: a light of the scene
    (one with a position) moved by 0.01 mm further before every frame, or the scene's camera (its
    world_from_camera's translation, in place)."""
    try:
        from wgpu_il.frame import loop as frameloop
    except ImportError:
        from wgpu_il import frameloop
    loop = frameloop.FrameLoop(r, depth=3, read_image=False, recover="flag")
    queue, mapping = r.device.queue, frameloop.map_for_reading
    queue.submit = lambda command_buffers: None  # the device is every renderer's: put back
    frameloop.map_for_reading = lambda buffer: None
    out = []
    try:
        for i in range(frames + 2):
            if profiler is not None and i == 2:
                profiler.enable()
            if moving is not None:
                # on and on, never back to a frame's values (a renderer may keep packed values
                # of a light's last positions: one going back and forth would find them)
                step = 1e-5
                if hasattr(moving, "world_from_camera"):  # (a camera's position is computed)
                    moving.world_from_camera[0, 3] += step
                else:
                    moving.position[0] += step
            out.append(loop.submit(scene).cpu_ms)
            loop.pending.clear()
    finally:
        if profiler is not None:
            profiler.disable()
        del queue.submit  # the class's again
        frameloop.map_for_reading = mapping
    return out[2:]


def profile(scene_name, n, size, settings, frames, top, moving=False):
    from wgpu_il import Renderer
    from wgpu_il.scenes.load import load_scene

    scene = scene_with(load_scene(scene_name), make_lights(n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = Renderer(*size, **settings)
        r.render(scene, buffers=(), read_image=False)
        prof = cProfile.Profile()
        isolated_cpu(r, scene, frames, prof, moving=scene.lights[-2] if moving else None)
    out = io.StringIO()
    st = pstats.Stats(prof, stream=out)
    st.sort_stats("tottime").print_stats(top)
    st.sort_stats("cumulative").print_stats("wgpu_il", top)
    return out.getvalue()


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", default="1,10,100,1000")
    ap.add_argument("--size", default="32x24")
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--max-il-lights", type=int, default=4)
    ap.add_argument("--max-shadowed-lights", type=int, default=4)
    ap.add_argument("--shadows", default="grid")
    ap.add_argument("--rsm-size", type=int, default=64)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--renders", type=int, default=5)
    ap.add_argument("--profile", type=int, default=0, help="cProfile at this many lights")
    ap.add_argument("--profile-frames", type=int, default=5)
    ap.add_argument("--profile-moving", action="store_true",
                    help="profile frames with one light moving (as the last column)")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--tree", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--clock", choices=("wall", "thread"), default="thread")
    a = ap.parse_args(argv)
    if a.tree:
        sys.path.insert(0, os.path.abspath(a.tree))
    import wgpu_il
    if a.clock == "thread":  # Frame.cpu_ms in this thread's CPU time (benchmarks/frame_cpu.py)
        import types

        try:
            from wgpu_il.frame import loop as frameloop
        except ImportError:
            from wgpu_il import frameloop
        frameloop.time = types.SimpleNamespace(perf_counter=time.thread_time)

    size = tuple(int(v) for v in a.size.split("x"))
    settings = dict(max_il_lights=a.max_il_lights, max_shadowed_lights=a.max_shadowed_lights,
                    shadows=a.shadows, rsm_size=a.rsm_size)
    print(f"# wgpu_il from {wgpu_il.__file__}; {a.scene} {a.size} {settings}; frame CPU in "
          f"{a.clock} time", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if a.profile:
            print(profile(a.scene, a.profile, size, settings, a.profile_frames, a.top,
                          a.profile_moving), flush=True)
            return
        print("| lights | views | glTF load ms | first frame ms (thread) | render() ms (thread) "
              "| frame CPU ms, pipelined | frame CPU ms, isolated | isolated, one light moving "
              "| isolated, camera moving |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|", flush=True)
        for n in (int(v) for v in a.counts.split(",")):
            row = measure(a.scene, n, size, settings, a.frames, a.renders, tmp)
            rows.append(row)
            print(f"| {n} | {row['light_views']} | {row['load_ms']:.1f} | "
                  f"{row['first_frame_ms']:.0f} ({row['first_frame_thread_ms']:.0f}) | "
                  f"{row['render_ms']:.1f} ({row['render_thread_ms']:.1f}) | "
                  f"{row['frame_cpu_ms']:.2f} | {row['isolated_cpu_ms']:.2f} | "
                  f"{row['moving_cpu_ms']:.2f} | {row['camera_moving_cpu_ms']:.2f} |",
                  flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"settings": settings, "size": a.size, "scene": a.scene,
                       "clock": a.clock, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
