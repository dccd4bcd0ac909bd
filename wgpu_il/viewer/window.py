"""The viewer in a glfw window (`wgpu-il view`)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time

from ..errors import WgpuIlError
from ..output.files import DEFERRED_SIGNALS, interrupt_for
from .app import Viewer
from .cameras import startup_line
from .controls import as_scene

#: the signals that end the window as Ctrl-C does (exit status 130, 128 + SIGTERM/SIGHUP's)
WINDOW_SIGNALS = DEFERRED_SIGNALS  # as the batch and animate defer them (output.files.deferred_interrupts)


def _glfw_backend():
    try:
        from rendercanvas.glfw import RenderCanvas, loop
    except ImportError as e:
        raise WgpuIlError(f"the viewer window needs rendercanvas and glfw ({e}): "
                          "they are dependencies of wgpu_il: reinstall it (pip install wgpu_il)") from None
    return RenderCanvas, loop


def _check_display():
    """That glfw opens the display: with a DISPLAY that names no X server (an ssh session's
    left-over one, an Xvfb gone) glfw made no window, and the canvas's first call on it aborted
    the process (glfw's assertion `window != NULL`: exit status 134, no message of ours)."""
    import re
    import warnings

    import glfw

    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")  # glfw reports its errors as warnings
        opened = glfw.init()
    if not opened:
        why = "; ".join(re.sub(r"^\(\d+\) b?['\"](.*)['\"]$", r"\1", str(w.message)) for w in said)
        display = ", ".join(f"{k}={os.environ[k]}" for k in ("DISPLAY", "WAYLAND_DISPLAY") if os.environ.get(k))
        raise WgpuIlError(f"cannot open the display ({display or 'none set'}: {why or 'glfw.init() failed'}): "
                          "set DISPLAY to a running X server (ssh -X, or the desktop's), or run under Xvfb "
                          "(xvfb-run wgpu-il view); `wgpu-il render` works without one")


def canvas_options(max_fps: float | None = None, vsync: bool = False) -> dict:
    """rendercanvas scheduling for the viewer's window: as fast as the GPU goes (rendercanvas's
    "fastest" mode, vsync off where the surface offers an unsynchronised present mode) unless
    `max_fps` caps it ("continuous" at that rate) or `vsync` waits for the display's refresh.
    The cap used to be 60 FPS always, which hid the frame loop's real speed (issue 14)."""
    if max_fps is not None and not max_fps >= 1:
        raise WgpuIlError(f"--max-fps must be at least 1, got {max_fps}")
    if max_fps is None:
        return {"update_mode": "fastest", "vsync": bool(vsync)}
    return {"update_mode": "continuous", "max_fps": float(max_fps), "vsync": bool(vsync)}


class WindowSession:
    """What ends the window besides its own keys and close button, and how: a signal or an
    exception in a draw closes it between two draws, and `end()` raises that after the loop
    (the CLI makes it one line: ours as they are, a GPU error through core.limits.gpu_error).

    Why: rendercanvas logs an exception in a draw and draws again, so an error that every frame
    meets (a window beyond the GPU's texture limit) was a "Draw error" line forever, and
    `--frames N` never ended. And its loop hooks SIGINT to close the window wherever the main
    thread is: mid-draw, which then failed to present ("Draw error"), and the viewer exited 0
    after Ctrl-C; SIGTERM/SIGHUP (the CLI's output.files.Terminated) were raised inside one of its tasks:
    an asyncio "Task exception was never retrieved" line. Here a signal is only noted, and the
    window closes at the loop's next turn; a second one of the same kind acts at once (a GPU
    wait that never ends stays interruptible)."""

    def __init__(self, viewer, loop):
        self.viewer, self.loop = viewer, loop
        self.signals: list[int] = []
        self.error: Exception | None = None
        self.previous: dict = {}

    def _note(self, signum, frame):
        if signum in self.signals:
            raise interrupt_for(signum)
        self.signals.append(signum)
        self.loop.call_soon_threadsafe(self.check)

    def take_signals(self):
        """Install the handlers (after rendercanvas's loop has hooked SIGINT: call it from the
        running loop). The handlers in place before are `self.previous`, put back by end()."""
        for name in WINDOW_SIGNALS:
            sig = getattr(signal, name, None)
            if sig is not None:
                with contextlib.suppress(ValueError, OSError):  # not the main thread
                    signal.signal(sig, self._note)

    def save_handlers(self):
        for name in WINDOW_SIGNALS:
            sig = getattr(signal, name, None)
            if sig is not None:
                self.previous[sig] = signal.getsignal(sig)

    def fail(self, error: Exception):
        self.error = self.error or error
        self.check()

    def check(self):
        """Close the window if a signal or an error asked for it (between draws)."""
        if (self.signals or self.error is not None) and not self.viewer.closed:
            self.viewer.close()

    def end(self):
        """Back to the handlers from before (rendercanvas's loop puts back others: it saves
        SIGINT's handler where SIGTERM's belongs), then raise what ended the window."""
        for sig, handler in self.previous.items():
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        if self.signals:
            raise interrupt_for(self.signals[0])
        if self.error is not None:
            raise self.error


def frame_rate_summary(frames: int, elapsed: float, first: float | None) -> str:
    """'N frames in T s (R FPS after the first frame, F s)': the rate of the frames after the
    first, which waits for the window, the pipelines' compilation and the first uploads (2 s
    of a 4 s run on lavapipe: the whole run's average said 10 FPS where the HUD said 22)."""
    text = f"{frames} frame{'' if frames == 1 else 's'} in {elapsed:.1f} s"
    if first is None or frames < 2 or elapsed <= first:
        return text
    return f"{text} ({(frames - 1) / (elapsed - first):.1f} FPS after the first frame, {first:.1f} s)"


def run_window(scene="cornell", width: int = 640, height: int = 512, *, frames: int | None = None,
               screenshot: bool = False, max_fps: float | None = None, vsync: bool = False,
               **viewer_options) -> Viewer:
    """Open the viewer in a glfw window and run until it is closed (Escape, Q, the window's close
    button, SIGINT/SIGTERM/SIGHUP: raised as KeyboardInterrupt / output.files.Terminated once the window
    is closed) or, with `frames`, until that many frames are drawn: then the screenshot key (if
    `screenshot`) and Escape go through the canvas's event queue like real key presses. An
    exception in a draw closes the window and is raised. Uncapped by default (canvas_options);
    `max_fps` and `vsync` cap it."""
    options = canvas_options(max_fps, vsync)
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise WgpuIlError("no display (neither DISPLAY nor WAYLAND_DISPLAY is set): run the viewer "
                          "on a desktop, or under Xvfb (xvfb-run wgpu-il view); "
                          "`wgpu-il render` works without one")
    RenderCanvas, loop = _glfw_backend()
    _check_display()
    scene = as_scene(scene, viewer_options.get("camera"))  # checked before a default camera
    canvas = RenderCanvas(size=(width, height), title=f"wgpu-il view: {scene.name} ($fps FPS)",
                          **options)
    # frames in flight (app.WINDOW_FRAMES_IN_FLIGHT: 3 on a GPU, 2 on lavapipe): a draw submits
    # a frame and collects the oldest; the display texture holding the newest is blitted on the
    # GPU, nothing read back (Viewer present="gpu")
    viewer = Viewer(canvas, scene, **{"frames_in_flight": "auto", "present": "gpu",
                                      **viewer_options})
    if (line := startup_line(viewer)) is not None:  # which of several cameras, and the keys
        print(line, flush=True)
    if viewer.playback.active:  # said at the start: the HUD may be hidden or off
        print(f"wgpu-il view: {viewer.playback.describe()} (Space/Enter: play/pause, ; and ': "
              "step, Home: start)", flush=True)
    session = WindowSession(viewer, loop)
    start = time.perf_counter()
    first = None

    def draw():
        nonlocal first
        try:
            viewer.draw()
        except Exception as e:  # rendercanvas would log it and draw again, forever
            session.fail(e)
            return
        if first is None:
            first = time.perf_counter() - start
        if frames is not None and viewer.frames == frames:
            if screenshot:
                canvas.submit_event({"event_type": "key_down", "key": "p", "modifiers": ()})
            canvas.submit_event({"event_type": "key_down", "key": "Escape", "modifiers": ()})
        session.check()

    canvas.request_draw(draw)
    session.save_handlers()
    loop.call_soon(session.take_signals)
    try:
        loop.run()
    finally:
        session.end()
    elapsed = time.perf_counter() - start
    shots = "".join(f", saved {p}" for p in viewer.screenshots)
    print(f"wgpu-il view: {frame_rate_summary(viewer.frames, elapsed, first)} on "
          f"{viewer.gpu.name}{shots}")
    return viewer
