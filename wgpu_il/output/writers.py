"""Sequence writers for `wgpu-il animate`: numbered frames, MP4 and GIF, all written safely.

Every writer stages its output in hidden temporary files beside the target (registered with
`io` for removal on SIGTERM/SIGHUP/SIGINT), checks it, and renames it into place only when the
whole sequence is done:
- numbered frames are staged one hidden file per frame, renamed onto `frames/0000.png`, ... at
  the end (frames numbered on past the new last one, an earlier and longer sequence's, are
  named in a warning and left alone);
- an MP4 is encoded by ffmpeg into a hidden file; ffmpeg's messages go to a log (not our
  stderr), and the result is re-read (`count_frames_and_secs`) to check it holds every frame;
- a GIF is bounded by the memory budget first (pillow keeps every frame), then read back.

Interrupted (Ctrl-C, SIGTERM, SIGHUP): an existing output is never replaced. The finished
frames are kept under a distinct name, `out.partial.mp4` / `frames/0000.partial.png` (or
`.partial-2`, ... if that exists too), and the message says so. That holds during the final
encode too (`encode()`: a GIF's whole file, ffmpeg's last frames): an interrupt inside it
leaves the frames in hand (a GIF's in memory, ffmpeg running on), and `interrupted()` encodes
them again under the partial name (it threw them away with the temporary file). output/animate.py
defers the first signal there, so the encode runs once; a second one, raised inside it, starts
a GIF's encode over, and a third gives up (nothing written, the existing output untouched).
A failure (disk full, a broken encoder) removes the temporaries and leaves the existing output as it was.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from ..errors import SettingsError, WgpuIlError
from . import files as io
from .files import OutputError, os_error_text

VIDEO_SUFFIXES = (".mp4", ".gif")
FRAME_SUFFIXES = (".png", ".exr", ".npy")
LINEAR_SUFFIXES = (".exr", ".npy")
INSTALL_HINT = "pip install imageio-ffmpeg (or the package's extra: pip install 'wgpu_il[anim]')"
MAX_NAME_BYTES = 255  # one path component on Linux/macOS file systems
#: how far past a sequence's last frame older frames are counted (a warning names the range)
MAX_STALE_SCAN = 100_000


def _lazy_imageio_ffmpeg():
    try:
        import imageio_ffmpeg  # noqa: F401  (imageio's FFMPEG plugin runs on it)
    except ImportError:
        raise WgpuIlError(f"writing .mp4 needs the imageio-ffmpeg package: {INSTALL_HINT}; or "
                          "write numbered frames (-o frames/%04d.png) or a .gif") from None


def partial_path(path: Path, taken=lambda p: p.exists()) -> Path:
    """`out.partial.mp4`, or `out.partial-2.mp4`, ... : the first name not `taken`."""
    stem, suffix = path.name[: len(path.name) - len(path.suffix)], path.suffix
    for k in range(1, 10_000):
        tag = ".partial" if k == 1 else f".partial-{k}"
        candidate = path.with_name(f"{stem}{tag}{suffix}")
        if not taken(candidate):
            return candidate
    raise OutputError(f"no free name for the partial output beside {path}")


def _check_frame(frame):
    from ..core.messages import check_gpu_errors
    from ..core.numeric import check_image

    check_image(frame.color, "a rendered frame")
    check_gpu_errors()


class FrameSequence:
    """Numbered image files, staged and renamed into place when the sequence is complete."""

    def __init__(self, pattern: str, linear: bool):
        self.pattern = pattern
        suffix = Path(pattern).suffix.lower()
        if suffix not in FRAME_SUFFIXES:
            raise SettingsError(f"frame pattern {pattern}: unknown extension {suffix!r}; use one "
                                f"of {', '.join(FRAME_SUFFIXES)} (.png sRGB, .exr/.npy linear)")
        if linear and suffix not in LINEAR_SUFFIXES:
            raise SettingsError(f"--linear writes float radiance, which {suffix} cannot hold: "
                                f"name the frames .exr (e.g. {Path(pattern).with_suffix('.exr')})")
        fields = re.findall(r"%[-+ #0]*(\d*)(?:\.(\d+))?", pattern)  # (width, precision)
        widths = [int(number) for field in fields for number in field if number]
        if any(w > 32 for w in widths):  # "%0999999999d" would format a 1 GB name
            raise SettingsError(f"frame pattern {pattern[:60]!r}: field width {max(widths)} is "
                                "beyond 32; use e.g. %04d")
        try:
            first, second = pattern % 0, pattern % 1
            last = pattern % 99_999
        except (TypeError, ValueError, OverflowError, MemoryError) as e:
            raise SettingsError(f"frame pattern {pattern!r} must contain one printf-style integer "
                                f"field such as %04d: {type(e).__name__}: {e}"[:300]) from None
        if first == second:
            raise SettingsError(f"frame pattern {pattern!r} gives every frame the same name")
        for name in (first, last):
            base = Path(name).name
            if "\0" in name or len(base.encode("utf-8", "replace")) > MAX_NAME_BYTES - 40:
                raise SettingsError(f"frame pattern {pattern[:60]!r}: gives file names that are "
                                    f"too long or contain NUL; use e.g. frames/%04d.png")
        self.linear = suffix in LINEAR_SUFFIXES
        self.published = 0
        self.staged: list[tuple[Path, Path]] = []  # (hidden staged file, final name)

    def open(self, size):
        self.created = []  # folders we make, outermost first: removed if left empty
        self.encoded = False
        self._make_folder(Path(self.pattern % 0).parent)

    def _make_folder(self, folder: Path):
        """The frame's folder, made if missing: a pattern may number folders too
        (frames/%04d/beauty.png), and frame 1's folder was then missing after frame 0's had
        been rendered and written."""
        if folder.is_dir():
            return
        missing = [p for p in (folder, *folder.parents) if not p.exists()]
        self.created += missing[::-1]
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"cannot create the frames folder {folder}: "
                              f"{os_error_text(e)}") from None

    def write(self, frame):
        _check_frame(frame)
        final = Path(self.pattern % self.count)
        self._make_folder(final.parent)
        staged = io.make_temporary(final)
        try:
            # (no folder fsync: `staged` is a temporary; close() renames it and syncs)
            io.save(staged, frame.color if self.linear else frame.image, shown_as=final,
                    sync=False)
        except BaseException:  # an interrupt mid-save: this frame is not one of the finished
            io.discard_temporary(staged)
            raise
        # Only a whole frame joins the list (an interrupt just before this leaves a registered
        # temporary, which run_safely removes); `count` is read from the list, never apart.
        self.staged.append((staged, final))

    @property
    def count(self) -> int:
        """Frames written whole: those published plus those staged."""
        return self.published + len(self.staged)

    def encode(self):
        """Nothing to finish: every frame is a whole staged file already (the writers' final
        step, `_TempVideo.encode`)."""

    def close(self) -> str:
        # every name checked before any frame is renamed into place: a folder in the way of
        # frame 1 failed only once frame 0 had replaced the last sequence's (one new frame
        # among old ones)
        for _, final in self.staged:
            if io.written_path(final).is_dir():
                raise OutputError(f"cannot write {final}: it is a directory; the existing "
                                  f"frames of {self.pattern} are untouched")
        for staged, final in self.staged:
            io.publish(staged, final, sync=False)
        # each folder once for all its frames (an fsync of a folder was ~3 ms, io.publish)
        for folder in dict.fromkeys(io.written_path(final).parent for _, final in self.staged):
            io.sync_folder(folder)
        self.published, self.staged = self.count, []
        self._warn_of_older_frames()
        return f"{self.count} frames {self.pattern}"

    def _warn_of_older_frames(self):
        """Frames numbered on from this sequence's end are an earlier, longer sequence's: a
        player or `ffmpeg -i frames/%04d.png` takes them as this one's ending, without a word
        (they are the user's files: named, not removed)."""
        from ..core.messages import warn

        later = self.count
        while later < self.count + MAX_STALE_SCAN and os.path.lexists(self.pattern % later):
            later += 1
        if later > self.count:
            more = "" if later == self.count + 1 else f" to {Path(self.pattern % (later - 1)).name}"
            if later == self.count + MAX_STALE_SCAN:
                more += " and on"
            warn(f"{self.pattern % self.count}{more}: frames of an earlier, longer "
                 f"sequence follow this one's {self.count}; remove them before playing "
                 f"{self.pattern}")

    def _partial_pattern(self) -> str:
        """Rename the staged frames to `NAME.partial.EXT` (or `.partial-2`, ...: the first tag
        that none of them has yet); return the pattern they now follow."""
        def renamed(final: Path, tag: str) -> Path:
            return final.with_name(f"{final.stem}{tag}{final.suffix}")

        for k in range(1, 10_000):
            tag = ".partial" if k == 1 else f".partial-{k}"
            if not any(renamed(final, tag).exists() for _, final in self.staged):
                break
        for staged, final in self.staged:
            io.publish(staged, renamed(final, tag))
        self.published, self.staged = self.count, []
        return str(renamed(Path(self.pattern), tag))

    def interrupted(self) -> str:
        if self.count == 0:
            self.abort()
            return f"no frame was complete: nothing was written ({self.pattern} untouched)"
        try:
            partial = self._partial_pattern()
        except BaseException:
            self.abort()
            return f"the finished frames could not be kept; {self.pattern} is untouched"
        return (f"the {self.count} finished frames are kept as {partial} "
                f"({self.pattern} untouched)")

    def abort(self):
        for staged, _ in self.staged:
            io.discard_temporary(staged)
        self.staged = []
        for folder in reversed(getattr(self, "created", [])):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty
        self.created = []


class _TempVideo:
    """A video written to a hidden temporary file beside `path`, renamed over it when done."""

    def __init__(self, path: Path, fps: float):
        self.path = path
        self.fps = fps
        self.count = 0
        self.tmp: Path | None = None
        self.encoded = False  # the temporary holds every frame, checked (encode())
        if not path.parent.is_dir():
            raise OutputError(f"cannot write {path}: folder {path.parent} does not exist")
        if path.is_dir():
            raise OutputError(f"cannot write {path}: it is a directory")
        io.check_writable(path)  # before the frames: a read-only folder lost them all

    def _make_tmp(self):
        self.tmp = io.make_temporary(self.path)

    def _verify(self):
        if not self.tmp.exists() or self.tmp.stat().st_size == 0:
            raise OutputError(f"cannot write {self.path}: the encoder wrote nothing (disk "
                              "full?); the existing file is untouched")

    def encode(self):
        """Finish the file in its temporary (a GIF's whole encode, ffmpeg's last frames) and
        check it. An interrupt inside leaves what it needs to run again (the GIF's frames,
        ffmpeg's process): `interrupted()` then encodes the frames under the partial name."""
        if self.encoded:
            return
        self._close_writer()
        try:
            self._verify()
        except WgpuIlError:
            raise
        except Exception as e:
            raise OutputError(f"cannot write {self.path}: the encoded file does not read back "
                              f"({os_error_text(e)}); the existing file is untouched") from None
        self.encoded = True

    def _finish(self, target: Path):
        self.encode()
        io.publish(self.tmp, target)
        self.tmp = None

    def abort(self):
        self._close_writer(quietly=True)
        if self.tmp is not None:
            io.discard_temporary(self.tmp)
        self.tmp = None

    def close(self) -> str:
        try:
            self._finish(self.path)
        except BaseException:
            self.abort()
            raise
        return f"{self.path} ({self.count} frames)"

    def interrupted(self) -> str:
        """Finalise the frames so far under a distinct name (none: remove the temporary file)."""
        if self.count == 0:
            self.abort()
            return f"no frame was complete: {self.path} was not written"
        partial = partial_path(self.path)
        try:
            self._finish(partial)
        except BaseException:
            self.abort()
            return f"the frames so far could not be finalised: {self.path} was not written"
        return (f"{partial} holds the {self.count} frames rendered so far "
                f"({self.path} untouched)")


#: seconds to wait for ffmpeg to finish the file after its input ends, before it is killed (a
#: 1280×1024 clip of a few hundred frames takes well under a second on one core)
FFMPEG_FINISH_SECONDS = 60


#: an .mp4's quality on imageio-ffmpeg's 1..10 scale (`wgpu-il animate --quality`'s default)
DEFAULT_QUALITY = 8.0


def libx264_crf(quality: float) -> int:
    """imageio-ffmpeg's mapping of quality 1..10 to libx264's constant rate factor (51..0)."""
    return int((1 - quality / 10.0) * 51)


class Mp4Video(_TempVideo):
    """H.264 by the ffmpeg that imageio-ffmpeg ships, fed raw RGB frames through a pipe.

    Why ffmpeg is started here and not through imageio's writer: imageio-ffmpeg starts it with
    `preexec_fn=os.setpgrp` (so that Ctrl-C in the terminal does not reach it), and Python runs
    a preexec_fn in the forked child before exec, which can deadlock in a multi-threaded
    process — ours always is (wgpu's poll thread, lavapipe's workers). imageio-ffmpeg's own
    issue #58 describes that hang; it struck tests/test_hostile.py's SIGHUP video test under
    load: the forked child stuck on a lock, our process blocked until the signal, and the child
    then held the test's pipes open, so the test waited for an exit that never came.
    `start_new_session=True` gives ffmpeg its own session (no terminal signals either) from C,
    between fork and exec, with no Python code in the child. ffmpeg's messages go to a log file
    of our own (not our stderr), read for the error message when it fails."""

    def __init__(self, path: Path, fps: float, quality: float = DEFAULT_QUALITY):
        super().__init__(path, fps)
        _lazy_imageio_ffmpeg()
        if not (isinstance(quality, (int, float)) and 1 <= quality <= 10):
            raise SettingsError(f"--quality must be in 1..10 (libx264's scale), got {quality!r}")
        self.quality = quality
        self.process = None
        self.padded = None
        self.log: Path | None = None

    def open(self, size):
        self._make_tmp()
        w, h = size
        self.padded = (w + w % 2, h + h % 2)  # yuv420p needs even sizes

    def command(self) -> list[str]:
        """The ffmpeg command line: raw RGB frames on stdin to H.264 (yuv420p) in self.tmp."""
        import fractions

        import imageio_ffmpeg

        fps = fractions.Fraction(self.fps).limit_denominator()
        w, h = self.padded
        return [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo",
                "-s", f"{w}x{h}", "-pix_fmt", "rgb24", "-r", str(fps), "-i", "-", "-an",
                "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", str(libx264_crf(self.quality)),
                "-v", "error", str(self.tmp)]

    def _start(self):
        import subprocess

        fd, log = tempfile.mkstemp(prefix="wgpu-il-ffmpeg-", suffix=".log")
        self.log = io.register_temporary(log)
        try:
            self.process = subprocess.Popen(self.command(), stdin=subprocess.PIPE,
                                            stdout=subprocess.DEVNULL, stderr=fd,
                                            start_new_session=True)
        except OSError as e:
            raise OutputError(f"cannot write {self.path}: ffmpeg did not start "
                              f"({os_error_text(e)}); the existing file is untouched") from None
        finally:
            os.close(fd)

    def _ffmpeg_said(self) -> str:
        try:
            lines = [ln for ln in self.log.read_text(errors="replace").splitlines() if ln.strip()]
        except (OSError, AttributeError):
            return ""
        return f" (ffmpeg: {lines[-1].strip()[:200]})" if lines else ""

    def write(self, frame):
        _check_frame(frame)
        image = frame.image
        h, w = image.shape[:2]
        if (w, h) != self.padded:  # yuv420p needs even sizes: repeat the last row/column
            image = np.pad(image, ((0, self.padded[1] - h), (0, self.padded[0] - w), (0, 0)),
                           mode="edge")
        if self.process is None:
            self._start()
        try:
            self.process.stdin.write(np.ascontiguousarray(image[..., :3], np.uint8).tobytes())
        except OSError as e:  # ffmpeg died (disk full, ...): a broken pipe
            raise OutputError(f"cannot write {self.path}: the encoder stopped"
                              f"{self._ffmpeg_said() or ': ' + os_error_text(e).splitlines()[0]};"
                              " the existing file is untouched") from None
        self.count += 1

    def _verify(self):
        super()._verify()
        import imageio_ffmpeg

        try:
            frames, _ = imageio_ffmpeg.count_frames_and_secs(str(self.tmp))
        except Exception as e:
            raise OutputError(f"cannot write {self.path}: the encoded video does not read back"
                              f"{self._ffmpeg_said() or ' (' + os_error_text(e)[:120] + ')'}; "
                              "the existing file is untouched") from None
        if frames != self.count:
            raise OutputError(f"cannot write {self.path}: the encoded video holds {frames} of "
                              f"{self.count} frames{self._ffmpeg_said() or ' (disk full?)'}; "
                              "the existing file is untouched")

    def _close_writer(self, quietly=False):
        """End ffmpeg's input and wait for it to finish the file (killed after
        FFMPEG_FINISH_SECONDS, or at once when `quietly`: the file is discarded anyway)."""
        import subprocess

        process = self.process
        try:
            if process is None:
                return
            try:
                process.stdin.close()  # again after an interrupt in the wait: a no-op
            except OSError:
                pass  # ffmpeg already gone: its exit status says how it went
            if quietly:
                process.kill()
            try:
                code = process.wait(FFMPEG_FINISH_SECONDS)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
                code = None
            # only once it has ended: an interrupt in the wait left ffmpeg finishing a file of
            # every frame, which interrupted() waits for again and keeps (it was dropped)
            self.process = None
            if code != 0 and not quietly:
                why = "did not finish in time" if code is None else f"failed (exit status {code})"
                raise OutputError(f"cannot write {self.path}: the encoder {why}"
                                  f"{self._ffmpeg_said()}; the existing file is untouched")
        finally:
            if quietly:
                self._discard_log()

    def _discard_log(self):
        """Remove ffmpeg's stderr log: nothing reads it once the video is kept or dropped."""
        if self.log is not None:
            io.discard_temporary(self.log)

    def abort(self):
        super().abort()
        self._discard_log()

    def close(self) -> str:
        try:
            return super().close()
        finally:
            self._discard_log()

    def interrupted(self) -> str:
        try:
            return super().interrupted()
        finally:
            self._discard_log()


#: A GIF frame delay is a 16-bit count of 10 ms steps: at most 655.35 s per frame.
GIF_MIN_FPS = 1 / 655.35


class GifVideo(_TempVideo):
    def __init__(self, path: Path, fps: float):
        super().__init__(path, fps)
        if not fps >= GIF_MIN_FPS:
            raise SettingsError(f"{path.name}: a GIF frame lasts at most 655.35 s, so --fps must "
                                f"be at least {GIF_MIN_FPS:.4f} (got {fps:g}); or write an .mp4")
        # GIF delays are in 10 ms steps: 1000/fps rounded to the nearest step, so the file
        # plays at played_fps (24 fps is stored as 40 ms, which plays at 25 fps)
        self.delay_ms = max(10, int(round(100.0 / fps)) * 10)
        self.played_fps = 1000.0 / self.delay_ms
        self.frames: list[np.ndarray] = []
        self.stored = 0  # frames in the file: pillow keeps a run of identical frames as one

    def open(self, size):
        self._make_tmp()

    def write(self, frame):
        _check_frame(frame)
        self.frames.append(frame.image)
        self.count += 1

    def _verify(self):
        super()._verify()
        from PIL import Image

        # pillow merges identical consecutive frames into one, their delays summed, whatever
        # its disposal/optimize options (Pillow 13: the merge comes first): the file plays
        # the same, with fewer frames, and close() says so
        with Image.open(self.tmp) as im:
            n = getattr(im, "n_frames", 1)
            im.seek(n - 1)
            im.load()
        self.stored = n

    def close(self) -> str:
        written = super().close()
        notes = []
        if not math.isclose(self.played_fps, self.fps, rel_tol=1e-9):
            notes.append(f"{self.delay_ms} ms a frame: a GIF's delays are 10 ms steps, so it "
                         f"plays at {self.played_fps:.4g} fps, not {self.fps:g}")
        if 0 < self.stored < self.count:
            notes.append(f"stored as {self.stored}: a GIF keeps a run of identical frames as "
                         "one, with their delays summed")
        return written[:-1] + "".join(f"; {n}" for n in notes) + ")"

    def _close_writer(self, quietly=False):
        if quietly or not self.frames:  # abort: the file is discarded, nothing to encode
            self.frames = []
            return
        try:
            import imageio.v3 as iio

            iio.imwrite(self.tmp, np.stack(self.frames), extension=".gif", plugin="pillow",
                        duration=self.delay_ms, loop=0)
        except Exception as e:
            self.frames = []
            raise OutputError(f"cannot write {self.path}: {os_error_text(e)}; the existing "
                              "file is untouched") from None
        # dropped only once encoded: an interrupt inside the encode keeps them for
        # interrupted(), which writes them again as the partial GIF (they were lost)
        self.frames = []


def open_output(output: str, fps: float, linear: bool = False, quality: float = DEFAULT_QUALITY):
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


def check_plan(writer, frames: int, fps: float, size) -> None:
    """Before any work: the number of frames, and a GIF's frames in memory, within limits."""
    from ..core.limits import check_frame_plan, check_gif_memory

    check_frame_plan(frames, fps, "the sequence")
    if isinstance(writer, GifVideo):
        check_gif_memory(frames, *size)
