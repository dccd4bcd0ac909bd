"""The viewer in a glfw window (`wgpu-il view`)."""

from __future__ import annotations

import os
import sys
import time

from ..errors import WgpuIlError
from .app import Viewer
from .controls import as_scene


def _glfw_backend():
    try:
        from rendercanvas.glfw import RenderCanvas, loop
    except ImportError as e:
        raise WgpuIlError(f"the viewer window needs rendercanvas and glfw ({e}): "
                          "they are dependencies of wgpu_il: reinstall it (pip install wgpu_il)") from None
    return RenderCanvas, loop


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


def run_window(scene="cornell", width: int = 640, height: int = 512, *, frames: int | None = None,
               screenshot: bool = False, max_fps: float | None = None, vsync: bool = False,
               **viewer_options) -> Viewer:
    """Open the viewer in a glfw window and run until it is closed (Escape, Q, the window's close
    button) or, with `frames`, until that many frames are drawn: then the screenshot key (if
    `screenshot`) and Escape go through the canvas's event queue like real key presses.
    Uncapped by default (canvas_options); `max_fps` and `vsync` cap it."""
    options = canvas_options(max_fps, vsync)
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise WgpuIlError("no display (neither DISPLAY nor WAYLAND_DISPLAY is set): run the viewer "
                          "on a desktop, or under Xvfb (xvfb-run wgpu-il view); "
                          "`wgpu-il render` works without one")
    RenderCanvas, loop = _glfw_backend()
    scene = as_scene(scene)
    canvas = RenderCanvas(size=(width, height), title=f"wgpu-il view: {scene.name} ($fps FPS)",
                          **options)
    # frames in flight (app.WINDOW_FRAMES_IN_FLIGHT: 3 on a GPU, 2 on lavapipe): a draw submits
    # a frame and collects the oldest; the display texture holding the newest is blitted on the
    # GPU, nothing read back (Viewer present="gpu")
    viewer = Viewer(canvas, scene, **{"frames_in_flight": "auto", "present": "gpu",
                                      **viewer_options})
    if frames is not None:
        def draw_counted():
            viewer.draw()
            if viewer.frames == frames:
                if screenshot:
                    canvas.submit_event({"event_type": "key_down", "key": "p", "modifiers": ()})
                canvas.submit_event({"event_type": "key_down", "key": "Escape", "modifiers": ()})

        canvas.request_draw(draw_counted)
    start = time.perf_counter()
    loop.run()
    elapsed = time.perf_counter() - start
    shots = "".join(f", saved {p}" for p in viewer.screenshots)
    print(f"wgpu-il view: {viewer.frames} frames in {elapsed:.1f} s "
          f"({viewer.frames / max(elapsed, 1e-9):.1f} FPS) on {viewer.gpu.name}{shots}")
    return viewer
