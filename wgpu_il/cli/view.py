"""`wgpu-il view [SCENE]`: the interactive viewer (wgpu_il/viewer/)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import WgpuIlError
from .common import light_specs, load_scene_with_camera, run_alone, warn_of_camera_aspect
from .options import add_render_options, builtin_scene_names, settings_from_args


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add `view [SCENE]` to the `wgpu-il` command line (subparsers of cli.build_parser)."""
    from ..viewer.controls import key_help

    keys = "\n".join(f"  {k:<24} {what}" for k, what in key_help())
    p = subparsers.add_parser(
        "view", help="explore a scene in a window: camera, light, settings, debug views, GPU timings",
        description="Open the interactive viewer (rendercanvas + glfw; on Linux without a screen "
                    "run it under Xvfb). A scene with glTF animations plays them.", epilog="keys and mouse:\n" + keys,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", nargs="?", default="cornell",
                   help=f"a .gltf/.glb/.obj file or a built-in scene: {builtin_scene_names()} "
                        "(default %(default)s)")
    add_render_options(p)  # --width/--height are the window's size here
    p.add_argument("--scale", type=float, default=None,
                   help="render resolution as a fraction of the window "
                        "(default: 0.5 on a CPU adapter such as lavapipe, else 1)")
    p.add_argument("--hud", choices=("auto", "imgui", "text", "off"), default="auto",
                   help="HUD: an imgui panel with controls, text drawn into the image, or none "
                        "(default: imgui when imgui-bundle is installed)")
    p.add_argument("--screenshot-dir", default=".", help="where screenshots go (default: .)")
    p.add_argument("--max-fps", type=float, default=None, metavar="FPS",
                   help="cap the frame rate (default: none, as fast as the GPU renders)")
    p.add_argument("--vsync", action="store_true",
                   help="wait for the display's refresh (default: off where the display allows)")
    # the animation options as `animate` names them (the viewer loops by default: --no-loop)
    p.add_argument("--animation", metavar="NAME|INDEX",
                   help="play only this glTF animation (default: all of them at once; a scene "
                        "with animations plays from the start, Space/Enter pauses)")
    p.add_argument("--start", type=float, default=0.0,
                   help="animation time to start at, seconds (default %(default)s)")
    p.add_argument("--loop", action=argparse.BooleanOptionalAction, default=True,
                   help="wrap animation time at the end of the animation (default: on; "
                        "--no-loop stops at the last pose)")
    p.add_argument("--no-play", dest="play", action="store_false",
                   help="open with the animation paused at --start")
    p.add_argument("--frames", type=int, default=None, help="close after N frames (tests, CI)")
    p.add_argument("--screenshot", action="store_true",
                   help="with --frames: take a screenshot before closing")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..core.numeric import check_render_options, finite_option
    from ..scenes.animation import animation_option
    from ..scenes.load import choose_lights, parse_light_spec
    from ..settings import RenderSettings
    from ..viewer.options import check_imgui_hud, check_window_size
    from ..viewer.window import run_window

    # every setting before the window opens (else a window flashed up, then the error)
    check_imgui_hud(args.hud)
    check_render_options(args)
    finite_option(args.start, "--start", -1e9, 1e9)
    RenderSettings(width=args.width, height=args.height, **settings_from_args(args))
    if args.frames is not None and args.frames < 1:
        raise WgpuIlError(f"--frames must be at least 1, got {args.frames}")
    if args.max_fps is not None and not args.max_fps >= 1:
        raise WgpuIlError(f"--max-fps must be at least 1, got {args.max_fps}")
    if not Path(args.screenshot_dir).is_dir():  # found at the first screenshot, too late
        raise WgpuIlError(f"--screenshot-dir {args.screenshot_dir}: no such folder; create it "
                          "or name an existing one")
    if args.screenshot and args.frames is None:  # else silently no screenshot
        raise WgpuIlError("--screenshot is taken when --frames N have been drawn: give --frames "
                          "too (in a window opened without it, press p)")
    # as `render` reads them: an empty --camera or --light is an error, not left out
    lights = [parse_light_spec(spec) for spec in light_specs(args)]
    # a scene camera by NAME or INDEX stays where it is among the others: e / E cycle them
    # from it, and the HUD gives its own index
    scene, camera = load_scene_with_camera(args, lights, reorder=False)
    scene = choose_lights(scene, getattr(args, "lights", None), len(lights))
    # a file camera's aspectRatio that the window does not have: said once, with the options
    # that frame it, as `render` says it (the renderer said it with "Renderer.resize", of the
    # frame at --scale, and again at every new size while the window was being resized)
    warn_of_camera_aspect(scene.cameras[camera] if camera is not None else scene.camera,
                          args.width, args.height)
    # an unknown --animation (the scene's names listed), or one of a scene without any: one
    # line before the window opens (the Viewer reads it the same way)
    animation_option(scene, args.animation)
    # the window's size and its frame's against the GPU and the memory budget, before it opens
    check_window_size(args.width, args.height, args.scale, args.rsm_size,
                      getattr(args, "shadow_map_size", None))
    run_window(scene, args.width, args.height, frames=args.frames, screenshot=args.screenshot,
               max_fps=args.max_fps, vsync=args.vsync,
               hud=args.hud, render_scale=args.scale, screenshot_dir=args.screenshot_dir,
               animation=args.animation, start=args.start, loop=args.loop, play=args.play,
               camera=camera,
               **settings_from_args(args))


def main(argv=None) -> int:
    """`python -m wgpu_il.viewer [SCENE] [OPTIONS]`: the same as `wgpu-il view`."""
    return run_alone(add_parser, "view", argv)
