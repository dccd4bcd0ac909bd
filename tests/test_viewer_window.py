"""`wgpu-il view`'s window as a session ends (audit 13): Ctrl-C, SIGTERM and SIGHUP exit with
their documented status and one line, an exception in a draw ends the window in one line (it
was logged and drawn again forever), a window beyond the GPU's limits is refused before it
opens, and the closing line's frame rate is the frames' after the first. glfw on lavapipe under
Xvfb, in a subprocess as a user runs it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_viewer import x_display  # noqa: F401  (the fixture)

pytest.importorskip("rendercanvas", reason="the viewer needs rendercanvas")

ROOT = Path(__file__).resolve().parent.parent
SMALL = ["--width", "48", "--height", "32", "--rsm-size", "32", "--kernel", "5"]
#: signs of rendercanvas logging an exception and carrying on, or of a library's raw report
LEAKS = ("Traceback", "Draw error", "Present", "Task exception", "asyncio")

#: runs `wgpu-il view ARGS` as the CLI does, printing "drawn" once the first frame is drawn;
#: with FAIL_AT=N, the Nth draw's render raises what a frame over the GPU's limits raises
LAUNCHER = """
import os, sys
from wgpu_il.errors import DeviceLimitError
from wgpu_il.viewer import app
draw, render_view, fail_at = app.Viewer.draw, app.Viewer.render_view, int(os.environ.get("FAIL_AT", 0))
def drawn(self):
    out = draw(self)
    if self.frames == 1:
        print("drawn", flush=True)
    return out
def failing(self):
    if fail_at and self.frames + 1 >= fail_at:
        raise DeviceLimitError("image size 17232×17232 exceeds this GPU's texture limit")
    return render_view(self)
app.Viewer.draw, app.Viewer.render_view = drawn, failing
from wgpu_il.cli.view import main
sys.exit(main(sys.argv[1:]))
"""


def _env(display):
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=display, PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]))
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    return env


def _start(display, *args, **env):
    pytest.importorskip("glfw", reason="the window test needs glfw")
    return subprocess.Popen([sys.executable, "-c", LAUNCHER, "cornell", *SMALL, "--hud", "text",
                             *args], env={**_env(display), **env}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            # Ctrl-C's default action, whatever the test runner's is
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143),
                                            (signal.SIGHUP, 129)])
def test_a_signal_closes_the_window_with_its_status(x_display, signum, status):  # noqa: F811
    """Ctrl-C exited 0 with a "Draw error" line (rendercanvas's own SIGINT hook closed the
    window in the middle of a draw, which then could not present); SIGTERM and SIGHUP exited
    with their status but printed asyncio's "Task exception was never retrieved" line (the CLI
    raised them inside one of rendercanvas's tasks). README: "130 after Ctrl-C, 143 after
    SIGTERM, 129 after SIGHUP"."""
    proc = _start(x_display)
    try:
        assert proc.stdout.readline().strip() == "drawn", proc.stderr.read()
        time.sleep(0.3)  # drawing on
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == status, err
    assert err.strip() == "wgpu-il: interrupted", err
    assert "frames in" not in out  # no closing line: it was interrupted


def test_an_error_in_a_draw_ends_the_window_in_one_line(x_display):  # noqa: F811
    """rendercanvas logs an exception raised in a draw and draws again: a frame every draw
    fails (a window resized beyond the GPU's texture limit) was a "Draw error" line again and
    again, and `--frames 20` never came. Now the window closes and the error is one line."""
    proc = _start(x_display, "--frames", "20", FAIL_AT="3")
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    lines = err.strip().splitlines()
    assert lines == ["wgpu-il: error: image size 17232×17232 exceeds this GPU's texture limit"], err
    assert not any(leak in err for leak in LEAKS), err


@pytest.mark.parametrize("args, words", [
    (["--width", "100000", "--height", "100"], ("window size 100000×100", "texture limit",
                                                 "--width/--height")),
    (["--width", "5000", "--height", "5000", "--scale", "4"], ("20000×20000", "texture limit",
                                                                "--scale")),
    (["--scale", "nan"], ("--scale must be in (0, 4]",)),
])
def test_a_window_beyond_the_gpu_is_refused_before_it_opens(monkeypatch, capsys, args, words):
    """A window over the GPU's texture limit opened, and every draw failed (forever: see
    above); --scale nan was an "internal error" line. Refused first, with no display at all."""
    from wgpu_il.cli.view import main

    monkeypatch.delenv("DISPLAY", raising=False)  # the check comes before the display's
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["cornell", *args, "--frames", "1"]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("wgpu-il: error: "), err
    assert "no display" not in err and "internal" not in err, err
    for word in words:
        assert word in err, err


def test_the_closing_line_rates_the_frames_after_the_first():
    """The closing line divided every frame by the whole run, the first frame's wait for the
    window and the pipelines included: 40 frames in 3.8 s said 10.4 FPS while the HUD said
    22.7 (1.9 s of it was the first frame)."""
    from wgpu_il.viewer.window import frame_rate_summary

    assert frame_rate_summary(40, 3.8, 1.9) == "40 frames in 3.8 s (20.5 FPS after the first " \
                                               "frame, 1.9 s)"
    assert frame_rate_summary(1, 2.0, 2.0) == "1 frame in 2.0 s"
    assert frame_rate_summary(5, 2.0, None) == "5 frames in 2.0 s"


def test_a_file_cameras_aspect_is_said_once_with_the_windows_options(monkeypatch, capsys,
                                                                     tmp_path):
    """Review 13: `wgpu-il view` of a file whose camera's aspectRatio the window lacks said it
    through the renderer: of the frame at --scale (32×24 for a 64×48 window on lavapipe), with
    "Renderer.resize" for the fix, and again at each new size while the window was resized.
    Said once now, as `render` says it, naming --width/--height."""
    from test_loader import GltfBuilder

    from wgpu_il.cli.view import main
    from wgpu_il.renderer import Renderer
    from wgpu_il.viewer import window

    b = GltfBuilder()
    nodes = [b.add("nodes", {"mesh": b.mesh()})]
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01,
                                                             "aspectRatio": 2.0}})
    nodes.append(b.add("nodes", {"camera": 0, "translation": [0.3, 0.3, 2]}))
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 5}]}}
    nodes.append(b.add("nodes", {"extensions": {"KHR_lights_punctual": {"light": 0}},
                                 "translation": [0, 1, 1]}))
    b.add("scenes", {"nodes": nodes})
    b.doc["scene"] = 0
    path = b.write(tmp_path, "wide")

    def frames_at_sizes(scene, width, height, **options):  # the window's draws, resized twice
        renderer = Renderer(width // 2, height // 2, rsm_size=32, kernel=3)
        for w, h in ((width // 2, height // 2), (40, 24), (44, 26)):
            renderer.resize(w, h)
            renderer.render(scene, buffers=())

    monkeypatch.setattr(window, "run_window", frames_at_sizes)
    assert main([str(path), "--width", "64", "--height", "48", "--rsm-size", "32",
                 "--kernel", "3", "--frames", "1"]) == 0
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "wgpu-il: warning: the camera's aspect ratio 2 (the file's aspectRatio) is not the "
        "image's 64×48 (1.333): the image keeps the camera's vertical field of view and shows "
        "less at the sides than the file frames; --width 96 --height 48 frames it as the file "
        "does"], err
