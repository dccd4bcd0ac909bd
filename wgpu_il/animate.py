"""`wgpu-il animate` (its options: wgpu_il/cli/animate.py): render a sequence of frames to a video
(mp4, gif) or numbered images.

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

Interrupting (Ctrl-C): numbered frames already written stay, and the one in progress leaves no
file. A video is written to a hidden temporary file beside the output and renamed only when
closed: on Ctrl-C the frames rendered so far are finalised into a complete, playable video under
the final name, and the message says how many of the N frames it holds; with no frame rendered
yet (or if finalising fails, e.g. a second Ctrl-C) the temporary file is removed and nothing is
written. The command then exits with status 130.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SettingsError, WgpuIlError
from .frameloop import FrameRequest

VIDEO_SUFFIXES = (".mp4", ".gif")
FRAME_SUFFIXES = (".png", ".exr", ".npy")
LINEAR_SUFFIXES = (".exr", ".npy")
DEFAULT_FRAMES = 48  # without an animation to set the length: 2 s at 24 fps
#: frames recorded ahead of the one being written (each image's read-back is mapped while the
#: GPU renders the next ones)
FRAMES_IN_FLIGHT = 2
INSTALL_HINT = "pip install imageio-ffmpeg (or the package's extra: pip install 'wgpu_il[anim]')"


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


def _lazy_imageio_ffmpeg():
    try:
        import imageio_ffmpeg  # noqa: F401  (imageio's FFMPEG plugin runs on it)
    except ImportError:
        raise WgpuIlError(f"writing .mp4 needs the imageio-ffmpeg package: {INSTALL_HINT}; or "
                          "write numbered frames (-o frames/%04d.png) or a .gif") from None


class FrameSequence:
    """Numbered image files; each is complete as soon as it is written."""

    def __init__(self, pattern: str, linear: bool):
        self.pattern = pattern
        suffix = Path(pattern).suffix.lower()
        if suffix not in FRAME_SUFFIXES:
            raise SettingsError(f"frame pattern {pattern}: unknown extension {suffix!r}; use one "
                                f"of {', '.join(FRAME_SUFFIXES)} (.png sRGB, .exr/.npy linear)")
        if linear and suffix not in LINEAR_SUFFIXES:
            raise SettingsError(f"--linear writes float radiance, which {suffix} cannot hold: "
                                f"name the frames .exr (e.g. {Path(pattern).with_suffix('.exr')})")
        try:
            first, second = pattern % 0, pattern % 1
        except (TypeError, ValueError) as e:
            raise SettingsError(f"frame pattern {pattern!r} must contain one printf-style integer "
                                f"field such as %04d: {e}") from None
        if first == second:
            raise SettingsError(f"frame pattern {pattern!r} gives every frame the same name")
        self.linear = suffix in LINEAR_SUFFIXES
        self.count = 0
        self.paths: list[Path] = []

    def open(self, size):
        folder = Path(self.pattern % 0).parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise WgpuIlError(f"cannot create the frames folder {folder}: {e.strerror}") from None

    def write(self, frame):
        from . import io

        path = Path(self.pattern % self.count)
        io.save(path, frame.color if self.linear else frame.image)
        self.paths.append(path)
        self.count += 1

    def close(self) -> str:
        return f"{self.count} frames {self.pattern}"

    def interrupted(self) -> str:
        return f"the {self.count} completed frames ({self.pattern}) are intact"

    def abort(self):
        pass


class _TempVideo:
    """A video written to a hidden temporary file beside `path`, renamed over it when done."""

    def __init__(self, path: Path, fps: float):
        self.path = path
        self.fps = fps
        self.count = 0
        self.tmp: Path | None = None
        if not path.parent.is_dir():
            raise WgpuIlError(f"cannot write {path}: folder {path.parent} does not exist")
        if path.is_dir():
            raise WgpuIlError(f"cannot write {path}: it is a directory")

    def _make_tmp(self):
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=self.path.suffix,
                                       dir=self.path.parent)
        except OSError as e:
            raise WgpuIlError(f"cannot write {self.path}: {e.strerror}") from None
        os.close(fd)
        self.tmp = Path(tmp)

    def _publish(self):
        umask = os.umask(0)  # mkstemp made the file 0600: give it the usual permissions
        os.umask(umask)
        os.chmod(self.tmp, 0o666 & ~umask)
        os.replace(self.tmp, self.path)
        self.tmp = None

    def abort(self):
        self._close_writer(quietly=True)
        if self.tmp is not None and self.tmp.exists():
            self.tmp.unlink()
        self.tmp = None

    def close(self) -> str:
        self._close_writer()
        self._publish()
        return f"{self.path} ({self.count} frames)"

    def interrupted(self) -> str:
        """Finalise the frames so far under the final name (none: remove the temporary file)."""
        if self.count == 0:
            self.abort()
            return f"no frame was complete: {self.path} was not written"
        try:
            self._close_writer()
            self._publish()
        except BaseException:
            self.abort()
            return f"{self.path} could not be finalised and was not written"
        return f"{self.path} holds the {self.count} frames rendered so far"


class Mp4Video(_TempVideo):
    def __init__(self, path: Path, fps: float, quality: float = 8.0):
        super().__init__(path, fps)
        _lazy_imageio_ffmpeg()
        self.quality = quality
        self.writer = None
        self.padded = None

    def open(self, size):
        import imageio.v2 as iio2

        self._make_tmp()
        w, h = size
        self.padded = (w + w % 2, h + h % 2)
        self.writer = iio2.get_writer(
            self.tmp, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
            quality=self.quality, pixelformat="yuv420p", macro_block_size=2,
            ffmpeg_log_level="error")

    def write(self, frame):
        image = frame.image
        h, w = image.shape[:2]
        if (w, h) != self.padded:  # yuv420p needs even sizes: repeat the last row/column
            image = np.pad(image, ((0, self.padded[1] - h), (0, self.padded[0] - w), (0, 0)),
                           mode="edge")
        self.writer.append_data(np.ascontiguousarray(image))
        self.count += 1

    def _close_writer(self, quietly=False):
        writer, self.writer = self.writer, None
        if writer is None:
            return
        try:
            writer.close()
        except Exception:
            if not quietly:
                raise


class GifVideo(_TempVideo):
    def __init__(self, path: Path, fps: float):
        super().__init__(path, fps)
        self.frames: list[np.ndarray] = []

    def open(self, size):
        self._make_tmp()

    def write(self, frame):
        self.frames.append(frame.image)
        self.count += 1

    def _close_writer(self, quietly=False):
        frames, self.frames = self.frames, []
        if not frames:
            return
        try:
            import imageio.v3 as iio

            # GIF delays are in 10 ms steps: round 1000/fps to the nearest step.
            duration = max(10, int(round(100.0 / self.fps)) * 10)
            iio.imwrite(self.tmp, np.stack(frames), extension=".gif", plugin="pillow",
                        duration=duration, loop=0)
        except Exception:
            if not quietly:
                raise


def open_output(output: str, fps: float, linear: bool = False, quality: float = 8.0):
    """The writer for `output`: a frame pattern (contains %), .mp4 or .gif."""
    if "%" in output:
        return FrameSequence(output, linear)
    path = Path(output)
    suffix = path.suffix.lower()
    if linear:
        raise SettingsError(f"--linear needs numbered float frames (e.g. frames/%04d.exr); "
                            f"{path.name} is a display video")
    if suffix == ".mp4":
        return Mp4Video(path, fps, quality)
    if suffix == ".gif":
        return GifVideo(path, fps)
    raise SettingsError(f"output {output}: expected a video (.mp4, .gif) or a numbered frame "
                        f"pattern such as frames/%04d.png (or .exr with --linear)")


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
    from .scenes.animation import duration as anim_duration
    from .scenes.animation import find_animation
    from .scenes.load import require_camera_and_light

    if not (fps > 0 and math.isfinite(fps)):
        raise SettingsError(f"fps must be a positive number, got {fps}")
    if animation is not None:
        find_animation(scene, animation)  # a clear error for an unknown name, before any work
    animated = bool(scene.animations)
    if frames is None:
        end = anim_duration(scene, animation) if animated else 0.0
        frames = (int(math.floor((end - start) * fps + 1e-9)) + 1 if end > start
                  else DEFAULT_FRAMES)
    if not isinstance(frames, int) or frames < 1:
        raise SettingsError(f"--frames must be a positive integer, got {frames!r}")
    writer = open_output(str(output), fps, linear, quality)
    if camera is None or light is None:
        require_camera_and_light(scene)

    s = renderer.settings
    if animated:
        scene.evaluate(start, animation, loop)
    base_camera = camera or scene.camera
    centre = orbit_centre(base_camera, scene) if orbit else None
    bar = _progress(frames, progress)

    def frame_request(i: int) -> FrameRequest:
        def prepare(scene):  # at the frame's recording (and again if it must be re-rendered)
            if animated:
                scene.evaluate(start + i / fps, animation, loop)
            cam, lit = camera or scene.camera, light or scene.light
            if orbit:
                cam = orbit_camera(cam, centre, math.radians(orbit_degrees) * i / frames)
            if light_sweep:
                u = i / (frames - 1) - 0.5 if frames > 1 else 0.0
                lit = swept_light(lit, math.radians(sweep_degrees) * u, sweep_axis(lit, cam))
            return cam, lit
        return FrameRequest(prepare=prepare, tag=i)

    t0 = time.perf_counter()
    try:
        writer.open((s.width, s.height))
        # frames in flight: the next frames are recorded while this one's image is written
        # out; an overflowed frame is re-rendered before it is written (recover="rerender")
        for frame in renderer.frames(scene, (frame_request(i) for i in range(frames)),
                                     depth=FRAMES_IN_FLIGHT, buffers=(), recover="rerender"):
            writer.write(frame)
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        kept = writer.interrupted()
        raise KeyboardInterrupt(f"interrupted after {writer.count} of {frames} frames: {kept}") from None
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
