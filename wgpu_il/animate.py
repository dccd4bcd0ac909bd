"""`wgpu-il animate`: render a sequence of frames to a video (mp4, gif) or numbered images.

What moves, per frame i of N at time t = start + i / fps:
- glTF animations (`Scene.animations`, all at once or `--animation NAME`), sampled at t;
- `--orbit`: the camera circles the vertical axis through the point it looks at (nearest the
  scene's centre along its view ray), `--orbit-degrees` over the N frames (360: a seamless loop);
- `--light-sweep`: the light's direction swings across the view, from −S/2 to +S/2 degrees
  (`--sweep-degrees S`) about the axis perpendicular to the light direction and the camera's
  right: the lit spot travels left to right in the image.

Outputs, by the name given to -o:
- `frames/%04d.png`: numbered sRGB PNGs (`%04d` is replaced by the frame number, printf style);
  `frames/%04d.exr` (or .npy): linear float32 radiance (`--linear` insists on that).
  The folder is created if needed; every frame is written whole (temp file + rename).
- `out.mp4`: H.264 through imageio's ffmpeg plugin (pip install imageio-ffmpeg, or the
  package's `anim` extra); odd image sizes are padded by one pixel (yuv420p needs even sizes).
- `out.gif`: through imageio's pillow plugin (frames are kept in memory until the end; pillow
  merges consecutive identical frames into one longer frame).

Interrupting (Ctrl-C, SIGTERM, SIGHUP) never replaces an existing output: the frames finished
so far are kept under a distinct name (`out.partial.mp4`, `frames/0000.partial.png`, ...) and
the message says so; with no frame finished nothing is written. Every output is staged in
hidden temporary files and renamed into place only when complete and checked (writers.py).
The command then exits with status 130 (128 + the signal's number for SIGTERM/SIGHUP).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import SettingsError

DEFAULT_FRAMES = 48  # without an animation to set the length: 2 s at 24 fps


# ----------------------------------------------------------------------------- camera and light motion


def rotation_about(axis, angle: float) -> np.ndarray:
    """3×3 rotation by `angle` radians about the unit `axis` (Rodrigues)."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def orbit_centre(camera, scene) -> np.ndarray:
    """The point on the camera's view ray nearest the scene's bounding-box centre."""
    lo, hi = scene.bounds()
    centre = (lo + hi) / 2
    eye, forward = camera.position, camera.forward
    return eye + max(float(np.dot(centre - eye, forward)), 0.0) * forward


def orbit_camera(camera, centre, angle: float):
    """`camera` turned by `angle` radians about the vertical (+Y) axis through `centre`."""
    m = np.eye(4)
    m[:3, :3] = rotation_about((0.0, 1.0, 0.0), angle)
    m[:3, 3] = centre - m[:3, :3] @ np.asarray(centre, np.float64)
    return dataclasses.replace(camera, world_from_camera=m @ camera.world_from_camera)


def sweep_axis(light, camera) -> np.ndarray:
    """Axis the light swings about: perpendicular to its direction and the camera's right, so
    that the lit spot moves sideways in the image (+Y when the two are parallel)."""
    right = camera.world_from_camera[:3, 0]
    axis = np.cross(light.direction, right)
    n = np.linalg.norm(axis)
    return axis / n if n > 1e-6 else np.array([0.0, 1.0, 0.0])


def swept_light(light, angle: float, axis):
    """`light` with its direction turned by `angle` radians about `axis` (a spot keeps its
    position)."""
    return dataclasses.replace(light, direction=rotation_about(axis, angle) @ light.direction)


# ----------------------------------------------------------------------------- writers

# The writers (staged temporaries, verified, renamed into place; interrupted runs keep their
# frames under a distinct name) live in writers.py.
from .writers import (FRAME_SUFFIXES, INSTALL_HINT, LINEAR_SUFFIXES, VIDEO_SUFFIXES,  # noqa: E402,F401
                      FrameSequence, GifVideo, Mp4Video, check_plan, open_output)


# ----------------------------------------------------------------------------- the sequence


@dataclass
class SequenceResult:
    frames: int  # frames written
    requested: int
    seconds: float  # wall time
    description: str  # what was written
    interrupted: bool = False


def _progress(total: int, enabled: bool | None):
    """A tqdm bar on stderr when it is a terminal (or when `enabled`), else None."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        warnings.warn(f"no progress bar: the tqdm package is missing ({INSTALL_HINT})")
        return None
    return tqdm(total=total, unit="frame", file=sys.stderr, dynamic_ncols=True, leave=True)


def render_sequence(scene, output: str, renderer, frames: int | None = None, fps: float = 24.0,
                    *, start: float = 0.0, animation=None, loop: bool = False,
                    orbit: bool = False, orbit_degrees: float = 360.0,
                    light_sweep: bool = False, sweep_degrees: float = 30.0,
                    linear: bool = False, quality: float = 8.0, progress: bool | None = None,
                    camera=None, light=None) -> SequenceResult:
    """Render `frames` frames of `scene` into `output` (see the module docstring).

    `frames` None: enough to play the animation(s) from `start` to their end at `fps` (or
    DEFAULT_FRAMES without animations). `camera` / `light` override the scene's (they still
    orbit and sweep). On KeyboardInterrupt the output is left as the module docstring says and
    a KeyboardInterrupt is raised again, its message saying what was kept."""
    from .animation import duration as anim_duration, find_animation
    from .limits import MAX_FRAMES, check_frame_plan
    from .loaders import require_camera_and_light

    if not (fps > 0 and math.isfinite(fps)):
        raise SettingsError(f"fps must be a positive number, got {fps}")
    if animation is not None:
        find_animation(scene, animation)  # a clear error for an unknown name, before any work
    animated = bool(scene.animations)
    if frames is None:
        end = anim_duration(scene, animation) if animated else 0.0
        span = (end - start) * fps
        if end > start and span > MAX_FRAMES:
            check_frame_plan(math.ceil(min(span, 1e300)), fps, f"the animation ({end - start:.3g} s)")
        frames = (int(math.floor(span + 1e-9)) + 1 if end > start else DEFAULT_FRAMES)
    if not isinstance(frames, int) or frames < 1:
        raise SettingsError(f"--frames must be a positive integer, got {frames!r}")
    writer = open_output(str(output), fps, linear, quality)
    if camera is None or light is None:
        require_camera_and_light(scene)

    s = renderer.settings
    check_plan(writer, frames, fps, (s.width, s.height))
    if animated:
        scene.evaluate(start, animation, loop)
    base_camera = camera or scene.camera
    centre = orbit_centre(base_camera, scene) if orbit else None
    bar = _progress(frames, progress)
    t0 = time.perf_counter()
    try:
        writer.open((s.width, s.height))
        for i in range(frames):
            if animated:
                scene.evaluate(start + i / fps, animation, loop)
            cam, lit = camera or scene.camera, light or scene.light
            if orbit:
                cam = orbit_camera(cam, centre, math.radians(orbit_degrees) * i / frames)
            if light_sweep:
                u = i / (frames - 1) - 0.5 if frames > 1 else 0.0
                lit = swept_light(lit, math.radians(sweep_degrees) * u, sweep_axis(lit, cam))
            frame = renderer.render(scene, camera=cam, light=lit, buffers=())
            writer.write(frame)
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt as e:
        if bar is not None:
            bar.close()
        kept = writer.interrupted()
        interrupt = KeyboardInterrupt(f"interrupted after {writer.count} of {frames} frames: {kept}")
        interrupt.signum = getattr(e, "signum", None)  # SIGTERM/SIGHUP (io.Terminated)
        raise interrupt from None
    except BaseException:
        if bar is not None:
            bar.close()
        writer.abort()
        raise
    try:
        what = writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        if bar is not None:
            bar.close()
    return SequenceResult(writer.count, frames, time.perf_counter() - t0, what)


# ----------------------------------------------------------------------------- CLI


def add_animate_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `animate` command to the `wgpu-il` sub-command parsers."""
    from .cli import _add_render_options

    p = subparsers.add_parser(
        "animate", help="render a frame sequence or video: glTF animations, camera orbit, "
        "light sweep", description="Render a sequence of frames of SCENE: its glTF animations "
        "(if any), optionally orbiting the camera and sweeping the light. Ctrl-C keeps the "
        "completed frames; a video is finalised with the frames rendered so far.")
    p.add_argument("scene", nargs="?", default="cornell",
                   help="a .gltf/.glb/.obj file or a built-in scene (default %(default)s)")
    p.add_argument("-o", "--output", required=True,
                   help="out.mp4 (needs imageio-ffmpeg), out.gif, or numbered frames such as "
                        "frames/%%04d.png (sRGB) or frames/%%04d.exr (linear radiance)")
    p.add_argument("--frames", type=int,
                   help=f"number of frames (default: the animation's length at --fps, or "
                        f"{DEFAULT_FRAMES} without animations)")
    p.add_argument("--fps", type=float, default=24.0,
                   help="frames per second: of the video, and the animation time step 1/FPS "
                        "(default %(default)s)")
    p.add_argument("--start", type=float, default=0.0,
                   help="animation time of the first frame, seconds (default %(default)s)")
    p.add_argument("--loop", action="store_true",
                   help="wrap animation time over the animation's length instead of holding the "
                        "last pose")
    p.add_argument("--animation", metavar="NAME",
                   help="play only this glTF animation (default: all of them at once)")
    p.add_argument("--orbit", action="store_true",
                   help="circle the camera about the vertical axis through what it looks at")
    p.add_argument("--orbit-degrees", type=float, default=360.0,
                   help="orbit angle over the whole sequence (default %(default)s: a loop)")
    p.add_argument("--light-sweep", action="store_true",
                   help="swing the light's direction across the view during the sequence")
    p.add_argument("--sweep-degrees", type=float, default=30.0,
                   help="total swing of --light-sweep, centred on the light's own direction "
                        "(default %(default)s)")
    p.add_argument("--linear", action="store_true",
                   help="write linear float radiance frames (needs an .exr or .npy frame pattern)")
    p.add_argument("--quality", type=float, default=8.0,
                   help="mp4 quality, 1 (smallest) to 10 (best) (default %(default)s)")
    _add_render_options(p)
    p.set_defaults(func=cmd_animate)
    return p


def cmd_animate(args):
    from .cli import _load, _settings
    from .renderer import Renderer

    if args.frames is not None and args.frames < 1:
        raise SettingsError(f"--frames must be at least 1, got {args.frames}")
    from .numeric import check_animate_options

    check_animate_options(args)
    open_output(args.output, args.fps, args.linear, args.quality)  # fail fast: name, ffmpeg
    from .limits import check_render_memory, check_scene_for_gpu
    from .numeric import check_render_options

    check_render_options(args)
    check_render_memory(args.width, args.height, args.rsm_size)
    scene = _load(args)
    renderer = Renderer(args.width, args.height, **_settings(args))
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
            from .messages import note

            note(str(e))
            e.reported = True  # run_parsed adds no second line
        raise
    ms = result.seconds * 1e3 / max(result.frames, 1)
    from .messages import report

    report(f"wrote {result.description}, {args.width}×{args.height} at {args.fps:g} fps, "
          f"{scene.triangle_count} triangles — {result.seconds:.1f} s ({ms:.0f} ms/frame) on "
          f"{renderer.gpu.name}")


def main(argv=None) -> int:
    """`wgpu-il animate ...` on its own (also `python -m wgpu_il.animate animate ...`)."""
    parser = argparse.ArgumentParser(prog="wgpu-il")
    sub = parser.add_subparsers(dest="command", required=True)
    add_animate_parser(sub)
    args = parser.parse_args(argv)
    from .cli import run_parsed

    return run_parsed(args)


if __name__ == "__main__":
    sys.exit(main())
