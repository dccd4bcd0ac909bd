"""`wgpu-il animate` (its options: wgpu_il/cli/animate.py): render a sequence of frames to a video
(mp4, gif) or numbered images.

What moves, per frame i of N at animation time t (output/timeline.py: t = start + i / fps, the
last frame of an animation at or past its end, the end pose; with --loop and no --frames, one
seamless loop of length T at t = start + i·T/N, no frame repeated at the seam):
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
- `out.mp4`: H.264 by the ffmpeg of imageio-ffmpeg (pip install imageio-ffmpeg, or the
  package's `anim` extra); odd image sizes are padded by one pixel (yuv420p needs even sizes).
- `out.gif`: through imageio's pillow plugin (frames are kept in memory until the end; pillow
  merges consecutive identical frames into one longer frame).

Interrupting (Ctrl-C, SIGTERM, SIGHUP) never replaces an existing output: the frames finished
so far are kept under a distinct name (`out.partial.mp4`, `frames/0000.partial.png`, ...) and
the message says so; with no frame finished nothing is written. During the final encode (a
GIF's, or ffmpeg finishing the MP4) the encode runs to its end and every rendered frame is
kept so, under the partial name. Every output is staged in
hidden temporary files and renamed into place only when complete and checked (output/writers.py).
The command then exits with status 130 (128 + the signal's number for SIGTERM/SIGHUP).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..core.messages import warn
from ..errors import SettingsError
from ..frame.loop import FrameRequest
from . import files as io

# the frame count and times (DEFAULT_FRAMES stays importable from here)
from .timeline import DEFAULT_FRAMES, plan_timeline  # noqa: F401

# The writers (staged temporaries, verified, renamed into place; interrupted runs keep their
# frames under a distinct name) live in output/writers.py; open_output stays importable from here.
from .writers import DEFAULT_QUALITY, INSTALL_HINT, check_plan, open_output

#: frames recorded ahead of the one being written (each image's read-back is mapped while the
#: GPU renders the next ones)
FRAMES_IN_FLIGHT = 2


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


def check_light_sweep(light, scene_name: str = "the scene") -> None:
    """SettingsError unless `light` (the first light, the one --light-sweep swings) has a
    direction: a point light shines every way and a scene lit by its emitters alone has none."""
    if light is None:
        raise SettingsError(f"--light-sweep swings the first light's direction, and "
                            f"{scene_name} has no light (its emitters light it): add one "
                            "(--light spot:... or directional:...) or leave out --light-sweep")
    if not hasattr(light, "direction"):
        kind = type(light).__name__.replace("Light", "").lower()
        raise SettingsError(f"--light-sweep swings the first light's direction, and "
                            f"{getattr(light, 'name', '') or kind!r} is a {kind} light, which "
                            "shines every way: put a spot or directional light first (--light "
                            "spot:... or directional:...) or leave out --light-sweep")


def swept_light(light, angle: float, axis):
    """`light` with its direction turned by `angle` radians about `axis` (a spot keeps its
    position)."""
    return dataclasses.replace(light, direction=rotation_about(axis, angle) @ light.direction)


# ----------------------------------------------------------------------------- the sequence


@dataclass
class SequenceResult:
    frames: int  # frames written
    requested: int
    seconds: float  # wall time
    description: str  # what was written
    interrupted: bool = False
    fps: float | None = None  # the rate the file plays at (a GIF's: its 10 ms delay steps)


def _progress(total: int, enabled: bool | None):
    """A tqdm bar on stderr when it is a terminal (or when `enabled`), else None."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        warn(f"no progress bar: the tqdm package is missing ({INSTALL_HINT})")
        return None
    return tqdm(total=total, unit="frame", file=sys.stderr, dynamic_ncols=True, leave=True)


def render_sequence(scene, output: str, renderer, frames: int | None = None, fps: float = 24.0,
                    *, start: float = 0.0, animation=None, loop: bool = False,
                    orbit: bool = False, orbit_degrees: float = 360.0,
                    light_sweep: bool = False, sweep_degrees: float = 30.0,
                    linear: bool = False, quality: float = DEFAULT_QUALITY, progress: bool | None = None,
                    camera=None, light=None) -> SequenceResult:
    """Render `frames` frames of `scene` into `output` (see the module docstring).

    `frames` None: enough to play the animation(s) from `start` to their end at `fps`, the
    last frame showing the end pose; with `loop`, one loop of them, seamless (output/timeline.py);
    DEFAULT_FRAMES without animations or with animations of one key time, or from a `start` at
    or past their end while `orbit` or `light_sweep` moves something (with nothing moving
    that is a SettingsError).
    `camera` / `light` override the scene's (they still orbit and sweep); `camera` may name one
    of the scene's cameras (a name or an index), which follows its animated node. On KeyboardInterrupt
    the output is left as the module docstring says and a KeyboardInterrupt is raised again,
    its message saying what was kept."""
    from ..core.arguments import check_scene_argument
    from ..renderer import Renderer
    from ..scenes.animation import animation_option
    from ..scenes.cameras import camera_argument
    from ..scenes.load import require_camera_and_light

    # the Python caller's arguments, at the call: render_sequence("cornell", ...) ended in
    # "'str' object has no attribute 'animations'", fps="24" in a raw '>' TypeError and
    # frames=np.int64(2) in "--frames must be a positive integer, got np.int64(2)"
    check_scene_argument(scene, "render_sequence()")
    if not isinstance(renderer, Renderer):
        raise SettingsError(f"render_sequence() takes a wgpu_il.Renderer, got "
                            f"{type(renderer).__name__}")
    # render()'s reading of camera= (scenes/cameras.py), None kept: the scene's camera then. A
    # name or index is the scene's own camera object: an animated camera node poses it, so it
    # is followed
    camera = camera_argument(scene, camera)
    if not (isinstance(fps, numbers.Real) and not isinstance(fps, bool) and fps > 0
            and math.isfinite(fps)):
        raise SettingsError(f"fps must be a positive number, got {fps!r}")
    # a clear error for an unknown name or a scene without animations, before any work; a
    # whole number that is no animation's name is its index (as `wgpu-il view` reads it)
    animation = animation_option(scene, animation)
    animated = bool(scene.animations)
    if not (frames is None or isinstance(frames, numbers.Integral)
            and not isinstance(frames, bool) and frames >= 1):
        raise SettingsError(f"frames must be a positive integer (None: the animations' length), "
                            f"got {frames!r}")
    # how many frames and each one's animation time (output/timeline.py: the end pose last,
    # or one seamless loop)
    timeline = plan_timeline(scene, None if frames is None else int(frames), fps, start,
                             animation, loop, orbit or light_sweep)
    frames, start = timeline.frames, timeline.start
    writer = open_output(str(output), fps, linear, quality)
    if camera is None or light is None:
        require_camera_and_light(scene)
    if light_sweep:
        check_light_sweep(light or scene.light, repr(scene.name))

    s = renderer.settings
    check_plan(writer, frames, fps, (s.width, s.height))
    if animated:
        scene.evaluate(start, animation, loop)
    base_camera = camera or scene.camera
    centre = orbit_centre(base_camera, scene) if orbit else None
    bar = _progress(frames, progress)

    def frame_request(i: int) -> FrameRequest:
        def prepare(scene):  # at the frame's recording (and again if it must be re-rendered)
            if animated:
                scene.evaluate(timeline.time(i), animation, loop)
            cam, lit = camera or scene.camera, light or scene.light
            if orbit:
                cam = orbit_camera(cam, centre, math.radians(orbit_degrees) * i / frames)
            if light_sweep:
                u = i / (frames - 1) - 0.5 if frames > 1 else 0.0
                lit = swept_light(lit, math.radians(sweep_degrees) * u, sweep_axis(lit, cam))
            # the (swept) first light with the scene's others: every light is rendered
            others = scene.lights[1:] if light is None else []
            return cam, [lit, *others]
        return FrameRequest(prepare=prepare, tag=i)

    t0 = time.perf_counter()
    sequence = None
    try:
        # a signal interrupts between frames, never inside GPU or encoder calls (output/files.py)
        with io.deferred_interrupts():
            writer.open((s.width, s.height))
            # frames in flight: the next frames are recorded while this one's image is written
            # out; an overflowed frame is re-rendered before it is written (recover="rerender")
            sequence = renderer.frames(scene, (frame_request(i) for i in range(frames)),
                                       depth=FRAMES_IN_FLIGHT, buffers=(), recover="rerender")
            for frame in sequence:
                io.raise_pending_interrupt()
                writer.write(frame)
                if bar is not None:
                    bar.update(1)
                io.raise_pending_interrupt()
    except KeyboardInterrupt as e:
        if bar is not None:
            bar.close()
        if sequence is not None:
            sequence.close()  # the frames still in flight are dropped
        kept = writer.interrupted()
        interrupt = KeyboardInterrupt(f"interrupted after {writer.count} of {frames} frames: {kept}")
        interrupt.signum = getattr(e, "signum", None)  # SIGTERM/SIGHUP (io.Terminated)
        raise interrupt from None
    except BaseException:
        if bar is not None:
            bar.close()
        writer.abort()
        raise
    if bar is not None:
        bar.close()
    what = None
    try:
        # the final encode (a GIF's whole file, ffmpeg's last frames) with signals deferred: a
        # Ctrl-C there lets it finish, and the file is then kept as the partial output (it
        # ended in abort(): every rendered frame thrown away); one that lands inside all the
        # same (a second Ctrl-C) leaves the frames for interrupted() to encode again
        with io.deferred_interrupts():
            writer.encode()
            io.raise_pending_interrupt()
            what = writer.close()  # renamed into place
    except KeyboardInterrupt as e:
        if what is not None:  # it came while the finished output was renamed into place
            interrupt = KeyboardInterrupt(f"interrupted once every frame was written: {what}")
        else:
            kept = writer.interrupted()
            interrupt = KeyboardInterrupt(f"interrupted while encoding {output}, after all "
                                          f"{writer.count} frames were rendered: {kept}")
        interrupt.signum = getattr(e, "signum", None)
        raise interrupt from None
    except BaseException:
        writer.abort()
        raise
    return SequenceResult(writer.count, frames, time.perf_counter() - t0, what,
                          fps=getattr(writer, "played_fps", fps))
