"""What the shadow structure's build costs per light (issue 15): a world-space structure (grid,
BVH) is built once a frame and traced for every light's VPLs; the light-space map once per light
view (a point light: six). The Cornell box with one spot (1 view), a second spot (2), the spot
replaced by a point light (6) and cornell4 (2 spots, a point, a sun: 9), for each structure.

    python benchmarks/structure_views.py [--size 128x96] [--shadows grid,lightmap]
        [--rounds 15] [--repeat 10] [--out benchmarks/results/structure-views.json]

Every (variant, structure) has its own renderer, warmed up with a frame (which prepares every
view's structure). Then, in rounds that visit every configuration in turn (interleaved, so a
drift of the machine's speed reaches them all alike), two measurements:

- wall: each build of the frame (one for a world-space structure, one per view for the light
  map), on its own: recorded `repeat` times into one command buffer, submitted and waited for,
  minus the same wait for an empty command buffer, divided by `repeat` (the median of each
  over the rounds; the frame's figure is their sum). The honest figure on lavapipe,
  whose per-pass timestamps misplace compute work: at 128×96 with hybrid IL they give the
  blocked IL ~10 ms of a 3.1 s frame (the frame's first-to-last span is right);
- timestamps: the build's GPU ms in a rendered frame (the timer sums a name that repeats: all
  the frame's builds), the figure to read on a real GPU, and the frame's span.

Medians over the rounds. Default settings otherwise (lavapipe: lightmap_size 128, the grid's
automatic N), except il="kernel" (`--il`): the build does not depend on the IL, and lavapipe
renders a kernel frame with the light map in 0.3 s against 3.1 s for the hybrid's at 128×96.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wgpu_il.bench.measure import median  # noqa: E402
from wgpu_il.bench.options import parse_sizes  # noqa: E402
from wgpu_il.bench.provenance import device_info, git_revision, host_info, write_json  # noqa: E402
from wgpu_il.gpu.resources import NoTimer  # noqa: E402
from wgpu_il.scene import PointLight  # noqa: E402
from wgpu_il.scenes.builtins import make_cornell, make_cornell4  # noqa: E402

#: the timed build pass of each structure (its `name`)
BUILD = {"grid": "grid_build", "lightmap": "lightmap_build", "lightmap-buckets": "lightmap_build",
         "bvh": "bvh_build", "occupancy": "occupancy_build"}


def variants() -> dict:
    """name → Scene: the same box and camera, 1, 2, 6 and 9 light views."""
    def with_lights(lights):
        scene = make_cornell()
        scene.lights = lights
        return scene

    spot = make_cornell().lights[0]
    four = make_cornell4()
    corner_spot = four.lights[1]
    point = PointLight(position=tuple(spot.position), color=(1.0, 1.0, 1.0),
                       intensity=spot.intensity / 4.0, name="ceiling_point")
    return {"spot": with_lights([spot]), "spot+spot": with_lights([spot, corner_spot]),
            "point": with_lights([point]), "cornell4": make_cornell4()}


def frame_builds(renderer) -> list:
    """The structure instances the last frame built: one per view for a light-space structure."""
    return renderer.frame_structures(renderer.frame_context)


def wall_ms(renderer, structure, repeat: int) -> float:
    """Wall ms of one build of `structure`, as the module docstring says."""
    import time

    device = renderer.device
    probe = structure.state  # a 16-byte buffer to read back: waits for the submission

    def submit_and_wait(builds: int) -> float:
        t0 = time.perf_counter()
        encoder = device.create_command_encoder(label="build timing")
        for _ in range(builds):
            structure.record(encoder, NoTimer())
        device.queue.submit([encoder.finish()])
        device.queue.read_buffer(probe)
        return time.perf_counter() - t0

    empty = submit_and_wait(0)
    return max(submit_and_wait(repeat) - empty, 0.0) * 1e3 / repeat


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="128x96")
    parser.add_argument("--shadows", default="grid,lightmap")
    parser.add_argument("--variants", default="spot,spot+spot,point,cornell4")
    parser.add_argument("--il", default="kernel")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--repeat", type=int, default=10, help="builds per timed submission")
    parser.add_argument("--frames", action=argparse.BooleanOptionalAction, default=True,
                        help="also render a frame per round for the timestamps")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" /
                                              "structure-views.json"))
    args = parser.parse_args(argv)
    from wgpu_il import Renderer

    (width, height), = parse_sizes(args.size)
    scenes = variants()
    configs = [(v, mode) for v in args.variants.split(",") for mode in args.shadows.split(",")]
    renderers = {c: Renderer(width, height, shadows=c[1], il=args.il) for c in configs}
    first = {c: r.render(scenes[c[0]], buffers=(), read_image=False) for c, r in renderers.items()}
    walls = {c: [] for c in configs}
    stamps = {c: [] for c in configs}
    for _ in range(args.rounds):
        for c, r in renderers.items():
            walls[c].append([wall_ms(r, each, args.repeat) for each in frame_builds(r)])
            if args.frames:
                stamps[c].append(r.render(scenes[c[0]], buffers=(), read_image=False).timings)
    rows = []
    for (variant, mode), r in renderers.items():
        views = first[(variant, mode)].stats["light_views"]
        builds = len(frame_builds(r))
        name = BUILD.get(mode, "")
        series = stamps[(variant, mode)]
        each = [median(per_build) for per_build in zip(*walls[(variant, mode)])]
        wall = sum(each)
        row = {"variant": variant, "shadows": mode, "light_views": views, "builds": builds,
               "build_wall_ms": wall, "build_wall_ms_per_build": wall / builds,
               "build_wall_ms_each": each,
               "build_timestamp_ms": median([t.get(name) for t in series]),
               "frame_timestamp_ms": median([t.get("frame") for t in series])}
        rows.append(row)
        stamp = row["build_timestamp_ms"]
        print(f"{variant:<10} {mode:<9} views {views}: builds {builds}, wall {wall:8.3f} ms "
              f"({row['build_wall_ms_per_build']:.3f} ms each: "
              + " ".join(f"{x:.2f}" for x in each) + ")"
              + (f", timestamps {stamp:8.3f} ms, frame {row['frame_timestamp_ms']:9.2f} ms"
                 if stamp is not None else ""), flush=True)
    from wgpu_il.gpu.device import get_gpu

    write_json({"benchmark": "structure_views", "argv": sys.argv[1:], **git_revision(),
                "host": host_info(), "device": device_info(get_gpu()), "size": [width, height],
                "rounds": args.rounds, "repeat": args.repeat, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
