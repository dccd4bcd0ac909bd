"""`wgpu-il animate`: a frame sequence or video of a scene's glTF animations, a camera orbit and
a light sweep (wgpu_il/output/animate.py renders and writes it)."""

from __future__ import annotations

import argparse

from ..core.limits import check_render_memory, check_scene_for_gpu
from ..core.messages import note, report
from ..core.numeric import check_animate_options, check_render_options
from ..errors import SettingsError
from ..output.timeline import DEFAULT_FRAMES
from ..output.writers import DEFAULT_QUALITY
from .common import load_scene_from_args, run_alone
from .options import add_render_options, builtin_scene_names, output_path, settings_from_args


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `animate` command to the `wgpu-il` sub-command parsers."""
    p = subparsers.add_parser(
        "animate", help="render a frame sequence or video: glTF animations, camera orbit, "
        "light sweep", description="Render a sequence of frames of SCENE: its glTF animations "
        "(if any), optionally orbiting the camera and sweeping the light. Ctrl-C keeps the "
        "completed frames; a video is finalised with the frames rendered so far.")
    p.add_argument("scene", nargs="?", default="cornell",
                   help=f"a .gltf/.glb/.obj file or a built-in scene: {builtin_scene_names()} "
                        "(default %(default)s)")
    p.add_argument("-o", "--output", required=True, type=output_path,
                   help="out.mp4 (needs imageio-ffmpeg), out.gif, or numbered frames such as "
                        "frames/%%04d.png (sRGB) or frames/%%04d.exr (linear radiance)")
    p.add_argument("--frames", type=int,
                   help=f"number of frames (default: the animation from --start to its end "
                        f"at --fps, the last frame its end pose; with --loop one loop of it, "
                        f"round(length × fps) frames that loop seamlessly; or {DEFAULT_FRAMES} "
                        "without animations, with ones of one key time, or with --orbit or "
                        "--light-sweep from a --start past its end)")
    p.add_argument("--fps", type=float, default=24.0,
                   help="frames per second: of the video, and the animation time step 1/FPS "
                        "(with --loop and no --frames: the loop's length over its whole number "
                        "of frames; default %(default)s; a GIF's delays are 10 ms steps, so it "
                        "plays at the nearest such rate: 24 as 25)")
    p.add_argument("--start", type=float, default=0.0,
                   help="animation time of the first frame, seconds (default %(default)s; with "
                        "--loop, the first key time where it is later)")
    p.add_argument("--loop", action="store_true",
                   help="wrap animation time over the animation's length instead of holding the "
                        "last pose; without --frames, write one loop: N frames at t = start + "
                        "i × length/N, i = 0..N-1, so the first pose is not repeated at the seam")
    p.add_argument("--animation", metavar="NAME|INDEX",
                   help="play only this glTF animation, by name or index (default: all of them "
                        "at once)")
    p.add_argument("--orbit", action="store_true",
                   help="circle the camera about the vertical axis through what it looks at")
    p.add_argument("--orbit-degrees", type=float, default=360.0,
                   help="orbit angle over the whole sequence (default %(default)s: a loop)")
    p.add_argument("--light-sweep", action="store_true",
                   help="swing the first light's direction across the view during the "
                        "sequence (a spot or directional light: a point light has none)")
    p.add_argument("--sweep-degrees", type=float, default=30.0,
                   help="total swing of --light-sweep, centred on the light's own direction "
                        "(default %(default)s)")
    p.add_argument("--linear", action="store_true",
                   help="write linear float radiance frames (needs an .exr or .npy frame pattern)")
    # default None: a --quality given for a GIF or frames (which have no such setting) was
    # ignored without a word; run() refuses it there and takes DEFAULT_QUALITY for an .mp4
    p.add_argument("--quality", type=float, default=None,
                   help=f"mp4 quality, 1 (smallest) to 10 (best) (default {DEFAULT_QUALITY:g})")
    add_render_options(p)
    p.set_defaults(func=run)
    return p


def run(args):
    from ..output.animate import check_light_sweep, open_output, render_sequence
    from ..renderer import Renderer

    if args.frames is not None and args.frames < 1:
        raise SettingsError(f"--frames must be at least 1, got {args.frames}")
    video = "%" not in args.output and args.output.lower().endswith(".mp4")
    if args.quality is not None and not video:
        raise SettingsError(f"--quality sets an .mp4's compression; {args.output} is "
                            f"{'a frame sequence' if '%' in args.output else 'not an .mp4'}, "
                            "which has none: leave out --quality, or write an .mp4")
    if args.quality is None:
        args.quality = DEFAULT_QUALITY
    check_animate_options(args)
    open_output(args.output, args.fps, args.linear, args.quality)  # fail fast: name, ffmpeg
    check_render_options(args)
    check_render_memory(args.width, args.height, args.rsm_size, args.shadow_map_size)  # before anything is allocated
    scene = load_scene_from_args(args)
    if args.light_sweep:  # before the renderer is made: a point light has no direction
        check_light_sweep(scene.light, repr(scene.name))
    renderer = Renderer(args.width, args.height, **settings_from_args(args))
    check_scene_for_gpu(scene, renderer.gpu)
    animation = args.animation
    try:
        result = render_sequence(
            scene, args.output, renderer, args.frames, args.fps, start=args.start,
            animation=animation, loop=args.loop, orbit=args.orbit,
            orbit_degrees=args.orbit_degrees, light_sweep=args.light_sweep,
            sweep_degrees=args.sweep_degrees, linear=args.linear, quality=args.quality)
    except KeyboardInterrupt as e:
        if str(e):
            note(str(e))
            e.reported = True  # run_parsed adds no second line
        raise
    ms = result.seconds * 1e3 / max(result.frames, 1)
    report(f"wrote {result.description}, {args.width}×{args.height} at {result.fps:g} fps, "
           f"{scene.triangle_count} triangles — {result.seconds:.1f} s ({ms:.0f} ms/frame) on "
           f"{renderer.gpu.name}")


def main(argv=None) -> int:
    """`wgpu-il animate ARGS` on its own."""
    return run_alone(add_parser, "animate", argv)
