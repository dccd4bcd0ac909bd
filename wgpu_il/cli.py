"""The `wgpu-il` command line: info, render, export-scene."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import WgpuIlError
from .settings import (
    DIRECT_SHADOW_MODES,
    IL_MODES,
    IL_SCALES,
    SHADOW_MODES,
    SHADOW_SCALES,
    TONEMAPS,
    RenderSettings,
)

DEFAULTS = RenderSettings()


def _add_render_options(p: argparse.ArgumentParser):
    p.add_argument("--width", type=int, default=DEFAULTS.width, help="image width in pixels (default %(default)s)")
    p.add_argument("--height", type=int, default=DEFAULTS.height, help="image height in pixels (default %(default)s)")
    p.add_argument("--exposure", type=float, default=DEFAULTS.exposure,
                   help="exposure in stops: the linear image is scaled by 2^EV before tonemapping (default %(default)s)")
    p.add_argument("--tonemap", choices=TONEMAPS, default=DEFAULTS.tonemap, help="display operator (default %(default)s)")
    p.add_argument("--il", choices=IL_MODES, default=DEFAULTS.il,
                   help="indirect light: nine-block smooth kernel, the naive four-kernel blend, every RSM texel, or none (default %(default)s)")
    p.add_argument("--kernel", type=int, default=DEFAULTS.kernel, help="kernel side K in RSM texels, odd (default %(default)s)")
    p.add_argument("--rsm-size", type=int, default=DEFAULTS.rsm_size, help="RSM resolution R (R×R texels, default %(default)s)")
    p.add_argument("--il-scale", type=float, choices=IL_SCALES, default=DEFAULTS.il_scale,
                   help="indirect-light resolution as a fraction of the image (default %(default)s)")
    p.add_argument("--d-min", type=float, default=DEFAULTS.d_min,
                   help="VPL distance clamp in metres (default %(default)s)")
    p.add_argument("--pcf", type=int, default=DEFAULTS.pcf_radius,
                   help="PCF radius r for direct shadows: (2r+1)² taps (default %(default)s)")
    p.add_argument("--shadows", choices=SHADOW_MODES, default=DEFAULTS.shadows,
                   help="indirect shadows: a 3D grid of triangle lists, a light-space 2D map of "
                        "triangle lists (plain or depth-bucketed), an occupancy-only grid "
                        "(approximate), a BVH built on the GPU every frame, auto (grid or BVH by "
                        "the blocker count), every triangle per segment (the reference), or none "
                        "(default %(default)s; docs/SHADOW_STRUCTURES.md compares them)")
    p.add_argument("--bvh-refit", action="store_true",
                   help="--shadows bvh: refit the boxes while only transforms change instead of "
                        "rebuilding the BVH every frame")
    p.add_argument("--direct-shadows", choices=DIRECT_SHADOW_MODES, default=DEFAULTS.direct_shadows,
                   help="direct-light shadows: the PCF shadow map, or one segment per pixel to "
                        "the light traced through the BVH (exact, hard) (default %(default)s)")
    p.add_argument("--grid", type=int, default=DEFAULTS.grid, metavar="N",
                   help="indirect-shadow grid cells per axis (default: automatic, 1.5·∛(blocker "
                        "triangles) within 8…128, 8…32 on lavapipe; occupancy: 64, 32 on lavapipe)")
    p.add_argument("--lightmap-size", type=int, default=DEFAULTS.lightmap_size, metavar="S",
                   help="light-map texels per side for --shadows lightmap[-buckets] (default: 256 "
                        "on a GPU, 128 on lavapipe)")
    p.add_argument("--lightmap-buckets", type=int, default=DEFAULTS.lightmap_buckets, metavar="B",
                   help="depth buckets per light-map texel for --shadows lightmap-buckets "
                        "(default %(default)s)")
    p.add_argument("--occupancy-skip", type=int, default=DEFAULTS.occupancy_skip, metavar="K",
                   help="--shadows occupancy: grid cells ignored at each end of a segment "
                        "(default %(default)s)")
    p.add_argument("--shadow-scale", type=float, choices=SHADOW_SCALES, default=DEFAULTS.shadow_scale,
                   help="blocked-IL resolution as a fraction of the image (default %(default)s)")
    p.add_argument("--shadow-blockers", metavar="MESH[,MESH...]",
                   help="only these meshes cast indirect shadows (default: all)")
    p.add_argument("--temporal", type=float, default=DEFAULTS.temporal, metavar="ALPHA",
                   help="weight of the reprojected history in the indirect light, 0 = off; "
                        "0.8 cuts the kernel's flicker under a moving light (default %(default)s)")
    p.add_argument("--camera", metavar="EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]",
                   help="camera at E looking at T (overrides the scene's)")
    p.add_argument("--light", metavar="SPEC",
                   help="spot:PX,PY,PZ:TX,TY,TZ:CANDELA[:OUTER_DEG[:INNER_DEG]] or "
                        "directional:DX,DY,DZ:LUX (overrides the scene's)")


def _settings(args) -> dict:
    return dict(exposure=args.exposure, tonemap=args.tonemap, il=args.il, kernel=args.kernel,
                rsm_size=args.rsm_size, il_scale=args.il_scale, d_min=args.d_min,
                pcf_radius=args.pcf, temporal=args.temporal, shadows=args.shadows, grid=args.grid,
                lightmap_size=args.lightmap_size, lightmap_buckets=args.lightmap_buckets,
                occupancy_skip=args.occupancy_skip, shadow_scale=args.shadow_scale,
                bvh_refit=args.bvh_refit, direct_shadows=args.direct_shadows,
                shadow_blockers=args.shadow_blockers.split(",") if args.shadow_blockers else None)


def _load(args):
    from .loaders import load_scene, parse_camera_spec, parse_light_spec, require_camera_and_light

    camera = parse_camera_spec(args.camera) if args.camera else None
    light = parse_light_spec(args.light) if args.light else None
    scene = load_scene(args.scene, camera=camera, light=light)
    require_camera_and_light(scene)
    return scene


def cmd_info(args):
    from .device import describe

    print(describe())


def _buffer_picture(name: str, data, exposure: float):
    """The PNG of a buffer: views.debug_view, except the shadow structures' list counts — the
    grid's N×N×N volume as the viewer's slice mosaic, the light map's S×S map as a log heat map
    (black: empty)."""
    import numpy as np

    from .viewer import picture
    from .views import heat, to_uint8

    if data.ndim == 2:
        top = float(data.max())
        return to_uint8(heat(np.log1p(data.astype(np.float64)) / np.log1p(top) if top > 0
                             else np.zeros(data.shape)))
    return picture(name, data, exposure)


def cmd_render(args):
    from . import io
    from .renderer import Renderer

    name = Path(args.scene).stem if Path(args.scene).suffix else args.scene
    out = io.check_output_path(args.output or f"{name}.png")
    scene = _load(args)
    t0 = time.perf_counter()
    renderer = Renderer(args.width, args.height, **_settings(args))
    t1 = time.perf_counter()
    frame = renderer.render(scene, buffers=[args.buffer] if args.buffer else ())
    t2 = time.perf_counter()
    if args.buffer:
        data = frame.buffers[args.buffer]
        io.save(out, _buffer_picture(args.buffer, data, args.exposure)
                if out.suffix.lower() == ".png" else data)
        what = f"buffer {args.buffer}"
    else:
        io.save(out, frame.image if out.suffix.lower() == ".png" else frame.color)
        what = "sRGB image" if out.suffix.lower() == ".png" else "linear radiance (float32)"
    gpu_ms = frame.timings.get("frame")
    gpu = f"{gpu_ms:.2f} ms GPU, " if gpu_ms is not None else ""
    print(f"wrote {out} ({what}, {args.width}×{args.height}, {scene.triangle_count} triangles) — "
          f"frame {gpu}{(t2 - t1) * 1e3:.0f} ms wall (+{(t1 - t0) * 1e3:.0f} ms setup) "
          f"on {renderer.gpu.name}")


def cmd_export(args):
    from .builtins import BUILTIN_SCENES
    from .gltf_export import export_gltf

    from .builtins import builtin_scene

    if args.name.split(":")[0] not in BUILTIN_SCENES:
        raise WgpuIlError(f"unknown built-in scene {args.name!r}; built-ins: {sorted(BUILTIN_SCENES)}")
    scene = builtin_scene(args.name)
    export_gltf(scene, args.output)
    print(f"wrote {args.output} ({scene.triangle_count} triangles, {len(scene.lights)} light(s), "
          f"{len(scene.cameras)} camera(s))")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wgpu-il", description="One-bounce indirect illumination from Reflective Shadow "
        "Maps with indirect shadows, on WebGPU. Set WGPU_IL_ADAPTER=<name> to pick a GPU.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print the GPU adapter, backend, features and limits")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("render", help="render a scene to an image or buffer file")
    p.add_argument("scene", nargs="?", default="cornell",
                   help="a .gltf/.glb/.obj file or a built-in scene: cornell, occluder (default %(default)s)")
    p.add_argument("-o", "--output", help="output file; .png (sRGB), .exr or .npy (linear float32). "
                   "Default: SCENE.png")
    p.add_argument("--buffer", metavar="NAME",
                   help="write an intermediate buffer instead, e.g. gbuffer.normal, rsm.flux, il.lowres, direct")
    _add_render_options(p)
    p.set_defaults(func=cmd_render)
    p = sub.add_parser("export-scene", help="write a built-in scene as standard glTF")
    p.add_argument("name", help="built-in scene: cornell, occluder")
    p.add_argument("output", help="output .gltf or .glb file")
    p.set_defaults(func=cmd_export)
    from . import bench
    from .animate import add_animate_parser
    from .compare import add_compare_parser
    from .viewer import add_view_parser

    bench.add_bench_parser(sub)
    add_compare_parser(sub)
    add_view_parser(sub)
    add_animate_parser(sub)
    return parser


def main(argv=None) -> int:
    return run_parsed(build_parser().parse_args(argv))


def run_parsed(args) -> int:
    """Run a parsed subcommand: our errors print one line and exit 1, Ctrl-C exits 130."""
    try:
        args.func(args)
    except WgpuIlError as e:
        print(f"wgpu-il: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("wgpu-il: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
