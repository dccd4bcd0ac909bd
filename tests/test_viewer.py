"""The interactive viewer (issue 7): synthetic input on rendercanvas's offscreen canvas changes
the picture the way the events say; the glfw window opens on lavapipe under Xvfb, renders,
takes a screenshot and closes cleanly; the examples run."""

import argparse
import dataclasses
import importlib.util
import math
import os
import select
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rendercanvas", reason="the viewer needs the 'view' extra (rendercanvas)")

from rendercanvas.offscreen import OffscreenRenderCanvas  # noqa: E402

from wgpu_il import settings as settings_module  # noqa: E402
from wgpu_il.output.views import debug_view, occupancy_mosaic  # noqa: E402
from wgpu_il.viewer.state import GRID_SETTING, UNSHOWN_SETTINGS, grid_value, setting_choices  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
W, H = 64, 48
#: small and fast: a 64² RSM, 16² VPL map, 5×5 kernel
BASE = dict(rsm_size=64, kernel=5, il="kernel", il_scale=0.5, vpl_level=2, shadows="off",
            exposure=0.0, tonemap="aces")


@pytest.fixture(scope="module")
def renderer():
    from wgpu_il.renderer import Renderer

    return Renderer(W, H, **BASE)


@pytest.fixture
def make_viewer(renderer, tmp_path):
    """Viewer on a fresh offscreen canvas, sharing one Renderer (pipelines compile once) that is
    put back to BASE first."""
    from wgpu_il.settings import RenderSettings
    from wgpu_il.viewer import Viewer

    home = dataclasses.asdict(RenderSettings(width=W, height=H, **BASE))

    def make(scene="cornell", size=(W, H), hud="off", **options):
        renderer.configure(**home)
        canvas = OffscreenRenderCanvas(size=size)
        options.setdefault("render_scale", 1.0)
        viewer = Viewer(canvas, scene, renderer=renderer, hud=hud, screenshot_dir=tmp_path, **options)
        return viewer, canvas

    return make


def shot(canvas) -> np.ndarray:
    return np.asarray(canvas.draw())[..., :3].copy()


def key(viewer, name, *modifiers):
    viewer.handle_event({"event_type": "key_down", "key": name, "modifiers": modifiers})
    viewer.handle_event({"event_type": "key_up", "key": name, "modifiers": modifiers})


def drag(viewer, start, end, button=1, modifiers=(), steps=4):
    (x0, y0), (x1, y1) = start, end
    ev = {"button": button, "buttons": (button,), "modifiers": modifiers}
    viewer.handle_event({"event_type": "pointer_down", "x": x0, "y": y0, **ev})
    for k in range(1, steps + 1):
        t = k / steps
        viewer.handle_event({"event_type": "pointer_move", "x": x0 + t * (x1 - x0),
                             "y": y0 + t * (y1 - y0), **ev, "button": 0})
    viewer.handle_event({"event_type": "pointer_up", "x": x1, "y": y1, "button": button,
                         "buttons": (), "modifiers": modifiers})


def changed_fraction(a, b) -> float:
    return float(np.mean(np.any(a != b, axis=-1)))


# ----------------------------------------------------------------------------- camera


def test_first_frame_is_the_scene_camera_image(make_viewer, renderer):
    viewer, canvas = make_viewer()
    image = shot(canvas)
    assert image.shape == (H, W, 3)
    reference = renderer.render(viewer.scene, buffers=()).image
    np.testing.assert_array_equal(image, reference)  # the blit copies the bytes exactly
    np.testing.assert_array_equal(image, viewer.last_image)


def test_drag_orbits_on_a_sphere_around_the_target(make_viewer):
    viewer, canvas = make_viewer()
    before = shot(canvas)
    cam = viewer.camera_ctl
    target, eye = cam.target.copy(), cam.eye.copy()
    radius = np.linalg.norm(eye - target)
    drag(viewer, (20, 24), (44, 16))
    after = shot(canvas)
    np.testing.assert_allclose(cam.target, target, atol=1e-12)  # the target stays
    assert np.linalg.norm(cam.eye - target) == pytest.approx(radius, rel=1e-9)  # on the sphere
    assert np.linalg.norm(cam.eye - eye) > 0.1 * radius
    # dragging right swings the eye to the left of where it was (the scene turns right)
    assert np.dot(cam.eye - eye, viewer.scene.camera.world_from_camera[:3, 0]) < 0
    # the renderer got that camera, looking at the target
    used = cam.camera()
    np.testing.assert_allclose(used.position, cam.eye, atol=1e-9)
    np.testing.assert_allclose(used.forward, (target - cam.eye) / radius, atol=1e-9)
    assert changed_fraction(before, after) > 0.3
    key(viewer, "r")  # reset: exactly the scene's camera again
    assert viewer.camera_ctl.camera() is viewer.scene.camera
    np.testing.assert_array_equal(shot(canvas), before)


def test_pan_and_wheel_zoom(make_viewer):
    viewer, canvas = make_viewer()
    before = shot(canvas)
    cam = viewer.camera_ctl
    forward, target, distance = cam.forward.copy(), cam.target.copy(), cam.distance
    drag(viewer, (32, 24), (40, 24), button=2)  # right-drag pans
    np.testing.assert_allclose(cam.forward, forward, atol=1e-9)  # no rotation
    moved = cam.target - target
    # dragging right moves the camera left, by the target-depth size of 8 pixels
    expected = 8 * cam.metres_per_pixel(H)
    assert np.dot(moved, cam.right) == pytest.approx(-expected, rel=1e-6)
    assert changed_fraction(before, shot(canvas)) > 0.1
    drag(viewer, (40, 24), (40, 32), modifiers=("Shift",))  # Shift-drag pans too (up)
    assert np.dot(cam.target - target, cam.up) == pytest.approx(expected, rel=1e-6)
    viewer.handle_event({"event_type": "wheel", "dx": 0, "dy": -100, "x": 32, "y": 24,
                         "buttons": (), "modifiers": ()})  # one notch away from the user: closer
    assert cam.distance == pytest.approx(distance / 1.15)


def test_fly_mode_moves_with_wasd_and_looks_with_the_mouse(make_viewer):
    viewer, canvas = make_viewer()
    shot(canvas)
    cam = viewer.camera_ctl
    key(viewer, "f")
    assert cam.fly
    eye, forward = cam.eye.copy(), cam.forward.copy()
    viewer.handle_event({"event_type": "key_down", "key": "w", "modifiers": ()})
    viewer.update(0.05)
    viewer.handle_event({"event_type": "key_up", "key": "w", "modifiers": ()})
    viewer.update(0.05)  # released: no more motion
    np.testing.assert_allclose(cam.eye - eye, forward * cam.fly_speed * 0.05, atol=1e-9)
    eye = cam.eye.copy()
    drag(viewer, (32, 24), (40, 24))  # looks around: the eye stays
    np.testing.assert_allclose(cam.eye, eye, atol=1e-9)
    assert np.dot(cam.forward, forward) < 0.9999
    shot(canvas)
    key(viewer, "f")
    assert not cam.fly


# ----------------------------------------------------------------------------- light


def test_light_follows_drag_and_keys(make_viewer):
    viewer, canvas = make_viewer()
    before = shot(canvas)
    home = viewer.scene.light
    drag(viewer, (32, 24), (44, 24), modifiers=("Control",))  # Ctrl-drag aims
    light = viewer.light_ctl.light()
    np.testing.assert_allclose(light.position, home.position)
    # the spot swings toward screen right: the direction gains the camera's right
    right = viewer.camera_ctl.right
    assert np.dot(light.direction, right) > 0.02
    assert changed_fraction(before, shot(canvas)) > 0.05

    key(viewer, "R", "Shift")  # reset the light
    assert viewer.light_ctl.light() is home
    key(viewer, "ArrowRight")  # one arrow press: 5 degrees
    d = viewer.light_ctl.light().direction
    assert math.degrees(math.acos(np.clip(np.dot(d, home.direction), -1, 1))) == pytest.approx(5, abs=1e-6)
    key(viewer, "R", "Shift")

    drag(viewer, (32, 24), (36, 24), modifiers=("Alt",))  # Alt-drag moves it, same direction
    light = viewer.light_ctl.light()
    np.testing.assert_allclose(light.direction, home.direction, atol=1e-12)
    assert np.dot(light.position - home.position, right) > 0
    key(viewer, "PageUp")
    assert viewer.light_ctl.light().position[1] > light.position[1]
    key(viewer, "R", "Shift")

    key(viewer, "]")  # wider cone
    assert viewer.light_ctl.light().outer_cone_angle == pytest.approx(home.outer_cone_angle + math.radians(2.5))
    key(viewer, "[")
    assert viewer.light_ctl.light().outer_cone_angle == pytest.approx(home.outer_cone_angle)

    shot(canvas)
    dim = viewer.last_frame.color
    key(viewer, ".")  # a quarter stop brighter: the linear image scales by 2^(1/4)
    shot(canvas)
    bright = viewer.last_frame.color
    lit = dim > 1e-3
    assert lit.mean() > 0.3
    np.testing.assert_allclose(bright[lit] / dim[lit], 2 ** 0.25, rtol=1e-4)


# ----------------------------------------------------------------------------- settings


def test_key_toggles_indirect_light(make_viewer, renderer):
    viewer, canvas = make_viewer()
    with_il = shot(canvas)
    color_il = viewer.last_frame.color
    key(viewer, "i")
    assert renderer.settings.il == "off"
    without = shot(canvas)
    color_direct = viewer.last_frame.color
    assert changed_fraction(with_il, without) > 0.2
    # without IL the image is the direct light; with it, the direct light plus a non-negative bounce
    direct = renderer.render(viewer.scene, camera=viewer.camera_ctl.camera(),
                             light=viewer.light_ctl.light(), buffers=["direct"]).buffers["direct"]
    np.testing.assert_allclose(color_direct, direct[..., :3], rtol=1e-6, atol=1e-7)
    assert np.all(color_il >= color_direct - 1e-6)
    assert np.mean(np.any(color_il > color_direct + 1e-4, axis=-1)) > 0.3
    key(viewer, "i")  # back on, in the mode it had
    assert renderer.settings.il == "kernel"
    np.testing.assert_array_equal(shot(canvas), with_il)


def test_il_key_from_il_off_switches_on_the_default_gather(renderer, tmp_path):
    """A viewer started with --il off: i switches IL on in the default mode (the hybrid, the
    full gather's energy), not the kernel alone, which misses most of a Cornell box's bounce."""
    from wgpu_il.settings import RenderSettings
    from wgpu_il.viewer import Viewer

    renderer.configure(**dataclasses.asdict(RenderSettings(width=W, height=H, **{**BASE, "il": "off"})))
    viewer = Viewer(OffscreenRenderCanvas(size=(W, H)), "cornell", renderer=renderer, hud="off",
                    screenshot_dir=tmp_path, render_scale=1.0)
    key(viewer, "i")
    assert renderer.settings.il == RenderSettings().il == "hybrid"


def test_settings_keys_change_the_renderer(make_viewer, renderer):
    viewer, canvas = make_viewer()
    shot(canvas)
    key(viewer, "k")
    assert renderer.settings.kernel == 7
    key(viewer, "K", "Shift")
    assert renderer.settings.kernel == 5
    for _ in range(8):  # the 16² VPL map stops the kernel at 15: refused, said, unchanged
        key(viewer, "k")
    assert renderer.settings.kernel == 15 and "exceeds" in viewer.status
    key(viewer, "l")
    assert renderer.settings.il_scale == 0.25
    key(viewer, "m")
    assert renderer.settings.il == "naive4"
    key(viewer, "=")
    key(viewer, "=")
    assert renderer.settings.exposure == 1.0
    key(viewer, "t")
    assert renderer.settings.tonemap == "reinhard"
    image = shot(canvas)
    assert image.shape == (H, W, 3) and viewer.last_frame.stats["il_pixels"] == (W // 4) * (H // 4)
    if settings_module.SHADOW_MODES == ("off",):
        key(viewer, "x")
        assert renderer.settings.shadows == "off" and "no indirect-shadow structure" in viewer.status
    else:
        n = grid_value(renderer)
        key(viewer, "g")
        assert grid_value(renderer) == 2 * n
        key(viewer, "G", "Shift")
        assert grid_value(renderer) == n


def test_indirect_shadows_toggle_changes_only_the_shadowed_pixels(make_viewer, renderer):
    structures = [m for m in settings_module.SHADOW_MODES if m != "off"]
    if not structures:
        pytest.skip("no indirect-shadow structure in wgpu_il.settings.SHADOW_MODES yet")
    # every VPL of a 32² RSM ("full"): the blocker's indirect shadow on the floor is strong
    viewer, canvas = make_viewer("occluder", il="full", rsm_size=32, vpl_level=0)
    unshadowed_image = shot(canvas)
    unshadowed = viewer.last_frame.color
    key(viewer, "x")
    assert renderer.settings.shadows == structures[0]
    shadowed_image = shot(canvas)
    shadowed = viewer.last_frame.color
    changed = np.any(unshadowed_image != shadowed_image, axis=-1)
    assert 0.02 < changed.mean() < 0.9, changed.mean()  # some pixels lose bounce light, not all
    assert np.all(shadowed <= unshadowed + 1e-5)  # blocking light never adds any
    # exactly the pixels with blocked indirect light changed
    blocked = renderer.render(viewer.scene, buffers=["shadow.blocked"]).buffers["shadow.blocked"]
    assert np.all(np.any(blocked[..., :3] > 0, axis=-1)[changed])
    assert "segments" in " ".join(viewer.hud_lines())
    views = viewer.available_views()
    assert "shadow.blocked" in views
    if structures[0] == "grid":
        assert "grid.occupancy" in views
        viewer.set_view("grid.occupancy")
        image = shot(canvas)
        counts = viewer.last_frame.buffers["grid.occupancy"]
        assert counts.ndim == 3 and counts.max() > 0
        np.testing.assert_array_equal(viewer.last_image, occupancy_mosaic(counts))
        assert image.std() > 5
    if len(structures) > 1:
        key(viewer, "n")
        assert renderer.settings.shadows == structures[1]
    key(viewer, "x")
    assert renderer.settings.shadows == "off"
    np.testing.assert_array_equal(shot(canvas), viewer.last_frame.image)


# ----------------------------------------------------------------------------- debug views


def test_view_key_cycles_through_the_buffers(make_viewer, renderer):
    viewer, canvas = make_viewer()
    shot(canvas)
    views = viewer.available_views()
    for name in ("gbuffer.position", "gbuffer.normal", "gbuffer.albedo", "rsm.position",
                 "rsm.normal", "rsm.flux", "direct", "il.lowres", "il.upsampled"):
        assert name in views
    exposure = renderer.settings.exposure
    for expected in views[1:]:
        key(viewer, "v")
        assert viewer.view == expected
        image = shot(canvas)
        buffer = viewer.last_frame.buffers[expected]
        picture = debug_view(expected, buffer, exposure)
        np.testing.assert_array_equal(viewer.last_image, picture)
        assert set(viewer.last_frame.buffers) == {expected}  # only the shown buffer is read back
        if picture.shape[:2] == (H, W):
            np.testing.assert_array_equal(image, picture)
        elif expected == "il.lowres":  # half resolution, shown nearest-upscaled over the canvas
            np.testing.assert_array_equal(image[::2, ::2], picture)
        elif expected.startswith("rsm."):  # square: letterboxed, centred, grey bars
            bar = (W - H) // 2
            assert np.all(image[:, : bar - 1] == image[0, 0]) and np.all(image[:, W - bar + 1:] == image[0, 0])
            np.testing.assert_array_equal(image[::6, bar:W - bar:6], picture[::8, ::8])
    key(viewer, "v")
    assert viewer.view == "final"
    key(viewer, "V", "Shift")
    assert viewer.view == views[-1]
    # a view the settings do not produce falls back to the final image, and says so
    viewer.set_view("il.lowres")
    key(viewer, "i")
    np.testing.assert_array_equal(shot(canvas), viewer.last_frame.image)
    assert viewer.last_view == "final" and "not produced" in " ".join(viewer.hud_lines())


def test_screenshot_key_writes_png_and_exr(make_viewer, tmp_path):
    import imageio.v3 as iio
    import OpenEXR

    viewer, canvas = make_viewer()
    shot(canvas)
    key(viewer, "p")
    png, exr = tmp_path / "cornell-final-000.png", tmp_path / "cornell-final-000.exr"
    assert png.is_file() and exr.is_file()
    picture = iio.imread(png)
    np.testing.assert_array_equal(picture, viewer.last_image)
    assert picture.std() > 10 and len(np.unique(picture.reshape(-1, 3), axis=0)) > 50  # not blank
    with OpenEXR.File(str(exr)) as f:
        rgb = f.channels()["RGB"].pixels
    np.testing.assert_array_equal(rgb, viewer.last_frame.color)
    key(viewer, "v")
    key(viewer, "v")  # gbuffer.normal: its EXR holds the raw normals
    shot(canvas)
    key(viewer, "F12")
    with OpenEXR.File(str(tmp_path / "cornell-gbuffer-normal-000.exr")) as f:
        normals = f.channels()["RGBA"].pixels
    np.testing.assert_array_equal(normals, viewer.last_frame.buffers["gbuffer.normal"])
    key(viewer, "p")  # never overwrites
    assert (tmp_path / "cornell-gbuffer-normal-001.png").is_file()


# ----------------------------------------------------------------------------- window, HUD


def test_resize_and_render_scale(make_viewer, renderer):
    viewer, canvas = make_viewer()
    shot(canvas)
    canvas.set_physical_size(80, 60)
    image = shot(canvas)
    assert image.shape == (60, 80, 3) and (renderer.settings.width, renderer.settings.height) == (80, 60)
    viewer.render_scale = 0.5
    image = shot(canvas)
    assert (renderer.settings.width, renderer.settings.height) == (40, 30)
    np.testing.assert_array_equal(image[::2, ::2], viewer.last_image)


def test_text_hud_and_escape(make_viewer):
    viewer, canvas = make_viewer(size=(160, 120), hud="text")
    image = shot(canvas)
    assert viewer.hud == "text"
    top_left, bottom_right = (slice(0, 40), slice(0, 40)), (slice(110, 120), slice(140, 160))
    assert np.any(image[top_left] != viewer.last_image[top_left])  # text over the picture
    np.testing.assert_array_equal(image[bottom_right], viewer.last_image[bottom_right])
    assert any("FPS" in line for line in viewer.hud_lines())
    key(viewer, "h")
    np.testing.assert_array_equal(shot(canvas), viewer.last_image)
    key(viewer, "h")
    viewer.render_scale = 0.5  # the text goes on at the canvas's resolution, over the upscaled image
    image = shot(canvas)
    assert viewer.last_image.shape == (60, 80, 3) and image.shape == (120, 160, 3)
    np.testing.assert_array_equal(image[bottom_right], np.repeat(np.repeat(
        viewer.last_image, 2, 0), 2, 1)[bottom_right])
    key(viewer, "Escape")
    assert viewer.closed and canvas.get_closed()


def test_imgui_panel(make_viewer):
    pytest.importorskip("imgui_bundle", reason="the imgui HUD needs imgui-bundle")
    viewer, canvas = make_viewer(size=(240, 180), hud="imgui")
    shot(canvas)  # imgui lays a new window out on its first frame and draws it from the second
    image = shot(canvas)
    panel, outside = (slice(10, 60), slice(10, 120)), (slice(170, 180), slice(200, 240))
    assert np.mean(image[panel] != viewer.last_image[panel]) > 0.2
    np.testing.assert_array_equal(image[outside], viewer.last_image[outside])
    key(viewer, "h")
    np.testing.assert_array_equal(shot(canvas), viewer.last_image)
    key(viewer, "q")
    assert canvas.get_closed()


def test_scene_without_camera_or_light_gets_defaults():
    from wgpu_il import Scene
    from wgpu_il.viewer import Viewer

    from conftest import box_mesh, plane_mesh

    scene = Scene([plane_mesh(half=1.0), box_mesh((-0.2, 0, -0.2), (0.2, 0.4, 0.2))], name="bare")
    viewer = Viewer(None, scene, size=(W, H), render_scale=1.0, **BASE)  # headless
    image = viewer.draw()
    assert image.shape == (H, W, 3) and image.std() > 5 and viewer.hud == "off"


def test_a_camera_aspect_is_said_once_by_a_viewer_not_at_every_window_size():
    """Review 13: a scene camera's aspect that the window lacks was said by the renderer again
    at every new size as a window was resized, with the API's hint (Renderer.resize). The
    viewer frames by the window: said once, at the caller's line, and the camera drawn as one
    without an aspect."""
    import warnings

    from wgpu_il.frame.view_uniforms import CameraAspectWarning
    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.viewer import Viewer

    scene = builtin_scene("cornell")
    scene.cameras[0] = dataclasses.replace(scene.camera, aspect=2.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viewer = Viewer(None, scene, size=(W, H), render_scale=1.0, **BASE)  # headless
        for size in ((W, H), (2 * W, H), (W, 2 * H)):
            viewer.size = size
            assert viewer.draw().shape == (size[1], size[0], 3)
    said = [w for w in caught if w.category is CameraAspectWarning]
    assert [str(w.message) for w in said] == [
        "the camera's aspect 2 is not used by the viewer: a window frames by its own size and "
        "the camera's vertical field of view (size the window to that aspect to see what the "
        "camera frames)"], [str(w.message) for w in said]
    assert said[0].filename == __file__
    assert viewer.camera_ctl.camera().aspect is None
    # a window of the camera's own aspect frames it as the camera does: nothing to say
    scene.cameras[0] = dataclasses.replace(scene.camera, aspect=W / H)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CameraAspectWarning)
        Viewer(None, scene, size=(W, H), render_scale=1.0, **BASE).draw()


@pytest.fixture(scope="module")
def x_display():
    """An X display: $DISPLAY, or an Xvfb started here."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no DISPLAY and no Xvfb on PATH: install xvfb (apt-get install xvfb) to run the window test")
    read_end, write_end = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_end), "-screen", "0", "320x240x24",
                             "-nolisten", "tcp"], pass_fds=(write_end,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_end)
    try:
        ready, _, _ = select.select([read_end], [], [], 20)
        number = os.read(read_end, 64).decode().strip() if ready else ""
        if not number:
            pytest.fail("Xvfb did not report a display number within 20 s")
        yield f":{number}"
    finally:
        os.close(read_end)
        proc.terminate()
        proc.wait(10)


def test_window_under_xvfb(x_display, tmp_path):
    """`wgpu-il view`'s window: glfw on lavapipe, 12 frames with the imgui HUD, then the
    screenshot key and Escape arrive through the canvas's event queue; a clean exit."""
    pytest.importorskip("glfw", reason="the window test needs glfw")
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=x_display, PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]))
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    hud = "imgui" if importlib.util.find_spec("imgui_bundle") else "text"
    proc = subprocess.run(
        [sys.executable, "-m", "wgpu_il.viewer", "cornell", "--width", "96", "--height", "72",
         "--rsm-size", "64", "--kernel", "5", "--scale", "1", "--hud", hud, "--frames", "12",
         "--screenshot", "--screenshot-dir", str(tmp_path)],
        env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # rendercanvas logs (and survives) exceptions in event handlers and draws: there must be none
    for sign in ("Traceback", "Draw error", "Present init error", "Present finish error",
                 "Error during handling"):
        assert sign not in proc.stderr, proc.stderr
    assert "12 frames" in proc.stdout, proc.stdout
    import imageio.v3 as iio

    picture = iio.imread(tmp_path / "cornell-final-000.png")
    assert picture.shape == (72, 96, 3)
    assert picture.std() > 10 and len(np.unique(picture.reshape(-1, 3), axis=0)) > 50  # not blank
    assert (tmp_path / "cornell-final-000.exr").stat().st_size > 0
    assert not list(tmp_path.glob("imgui.ini"))  # the panel keeps no settings file


# ----------------------------------------------------------------------------- CLI, examples


def test_view_hud_imgui_without_imgui_bundle_is_refused_before_the_window(monkeypatch, capsys):
    """`--hud imgui` without imgui-bundle was found only by the Viewer, once its window had
    appeared (the window flashed up, then the error): now one line naming the install, exit 1,
    and no window."""
    from wgpu_il.cli.view import main
    from wgpu_il.viewer import window

    monkeypatch.setitem(sys.modules, "imgui_bundle", None)  # its import raises ImportError
    opened = []
    monkeypatch.setattr(window, "run_window", lambda *a, **k: opened.append(a))
    code = main(["cornell", "--hud", "imgui", "--width", "32", "--height", "24"])
    err = capsys.readouterr().err
    assert code == 1 and not opened, err
    assert err.count("\n") == 1 and "pip install 'wgpu_il[view]'" in err and "--hud text" in err
    assert main(["cornell", "--hud", "auto", "--width", "32", "--height", "24"]) == 0
    assert opened  # "auto" falls back to the text HUD: the window opens


def test_view_subcommand_parser(capsys):
    from wgpu_il.cli.view import add_parser as add_view_parser
    from wgpu_il.cli.view import run as cmd_view

    parser = argparse.ArgumentParser(prog="wgpu-il")
    add_view_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["view", "occluder", "--frames", "3", "--hud", "text", "--il", "full"])
    assert args.func is cmd_view and args.scene == "occluder" and args.frames == 3 and args.il == "full"
    assert parser.parse_args(["view"]).scene == "cornell"
    with pytest.raises(SystemExit):
        parser.parse_args(["view", "--help"])
    text = capsys.readouterr().out
    for word in ("orbit", "screenshot", "debug view", "indirect shadows", "--frames"):
        assert word in text


def _load_example(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_offscreen(tmp_path):
    import imageio.v3 as iio

    example = _load_example("offscreen")
    frame = example.main(tmp_path / "cornell.png", 48, 40)
    picture = iio.imread(tmp_path / "cornell.png")
    assert picture.shape == (40, 48, 3)
    np.testing.assert_array_equal(picture, frame.image)
    assert frame.color.dtype == np.float32 and frame.color.max() > 0.1


def test_example_viewer_setup(renderer):
    example = _load_example("viewer")
    canvas = OffscreenRenderCanvas(size=(W, H))
    viewer = example.setup(canvas, "cornell", renderer=renderer, hud="off", render_scale=1.0, **BASE)
    first = shot(canvas)
    np.testing.assert_array_equal(first, viewer.last_image)
    drag(viewer, (10, 10), (30, 20))
    assert changed_fraction(first, shot(canvas)) > 0.2
    key(viewer, "v")
    np.testing.assert_array_equal(shot(canvas), debug_view("gbuffer.position",
                                                           viewer.last_frame.buffers["gbuffer.position"]))


def test_view_without_a_display_says_what_to_do(monkeypatch, capsys):
    from wgpu_il.cli.view import main

    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["cornell", "--frames", "1"]) == 1
    err = capsys.readouterr().err
    assert "no display" in err and "Xvfb" in err and "Traceback" not in err


def test_every_listed_buffer_renders_as_a_picture():
    """Renderer.buffer_names() is what the viewer cycles through: each must read back and map
    to an H×W×3 picture, for every shadow structure (2D and 3D debug views included)."""
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.output.views import picture
    from wgpu_il.settings import SHADOW_MODES

    scene = wgpu_il.load_scene("cornell")
    for mode in SHADOW_MODES:
        r = Renderer(24, 16, rsm_size=32, kernel=3, vpl_level=0, shadows=mode, grid=8, temporal=0.5)
        names = r.buffer_names()
        frame = r.render(scene, buffers=names)
        for name in names:
            img = picture(name, frame.buffers[name])
            assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8, (mode, name, img.shape)


def test_viewer_names_real_settings():
    """The viewer reads setting names and choices from RenderSettings' fields, not guesses: every
    name it uses is a field, and the choices it cycles are the fields' metadata."""
    fields = {f.name: f for f in settings_module.fields()}
    assert GRID_SETTING in fields and fields[GRID_SETTING].metadata["flag"] == "--grid"
    assert set(UNSHOWN_SETTINGS) <= set(fields)
    assert setting_choices("shadows") == settings_module.SHADOW_MODES
    assert setting_choices("shadow_scale") == settings_module.SHADOW_SCALES
    assert setting_choices("kernel") is None


def test_frames_in_flight_show_the_previous_draws_frame(make_viewer):
    """With two frames in flight a draw presents the frame submitted by the draw before it (the
    first draw its own): after an orbit, the next draw still shows the old view, the one after
    that the new one, bit for bit what a viewer without frames in flight shows. The HUD's real
    FPS counts presented frames per wall second."""
    sync, sync_canvas = make_viewer()
    before = sync.draw()
    drag(sync, (32, 24), (44, 24))
    after = sync.draw()
    assert not np.array_equal(before, after)

    piped, _ = make_viewer(frames_in_flight=2)
    np.testing.assert_array_equal(piped.draw(), before)  # the first draw waits for its frame
    np.testing.assert_array_equal(piped.draw(), before)  # submitted, nothing new collected
    drag(piped, (32, 24), (44, 24))
    np.testing.assert_array_equal(piped.draw(), before)  # the frame of the draw before
    np.testing.assert_array_equal(piped.draw(), after)
    assert len(piped._loop.pending) == 1 and piped.real_fps() > 0
    assert "FPS" in piped.hud_lines()[0]


def test_the_hud_names_the_view_of_the_frame_it_shows(make_viewer):
    """With frames in flight the draw after a view switch shows a frame rendered before it: the
    HUD's view line named the new view over the old view's picture (and the screenshot key then
    saved the old view, as shown). It names the shown view, and the next one."""
    viewer, _ = make_viewer(frames_in_flight=2)
    viewer.draw()
    viewer.draw()
    key(viewer, "v")
    viewer.draw()
    assert viewer.last_view == "final"
    assert viewer.hud_lines()[3] == "view: final (next: gbuffer.position)"
    viewer.draw()
    assert viewer.last_view == "gbuffer.position"
    assert viewer.hud_lines()[3] == "view: gbuffer.position"


def test_three_frames_in_flight_collect_the_oldest(make_viewer, monkeypatch):
    """frames_in_flight="auto" (the window's) keeps 3 in flight on a GPU, 2 on lavapipe
    (app.WINDOW_FRAMES_IN_FLIGHT: the poll thread resolves read-backs a submission late, so 2
    drained the H100 every frame). With 3, a draw collects the frame two draws old: an orbit
    shows on the third draw after it, bit for bit the synchronous viewer's image."""
    from wgpu_il.viewer import app

    auto, _ = make_viewer(frames_in_flight="auto")
    cpu = auto.gpu.info.get("adapter_type") == "CPU"
    assert auto.frames_in_flight == app.WINDOW_FRAMES_IN_FLIGHT["CPU" if cpu else "GPU"]
    assert app.WINDOW_FRAMES_IN_FLIGHT == {"GPU": 3, "CPU": 2}

    sync, _ = make_viewer()
    before = sync.draw()
    drag(sync, (32, 24), (44, 24))
    after = sync.draw()
    piped, _ = make_viewer(frames_in_flight=3)
    np.testing.assert_array_equal(piped.draw(), before)  # the first draw waits for its frame
    for _ in range(2):  # two more submitted, the first collected once three are in flight
        np.testing.assert_array_equal(piped.draw(), before)
    drag(piped, (32, 24), (44, 24))
    shown = [piped.draw() for _ in range(3)]
    for image in shown[:2]:
        np.testing.assert_array_equal(image, before)  # frames of the draws before the orbit
    np.testing.assert_array_equal(shown[2], after)
    assert len(piped._loop.pending) == 2



def test_a_new_renderer_frees_the_old_loops_frames_in_flight_at_the_swap(make_viewer):
    """`viewer.renderer = other` made the next draw start a FrameLoop of its own; the old one's
    frames in flight (their pending maps holding its read-back buffers) and its ring stayed
    until the old renderer was closed. Freed at the swap now (FrameLoop.release)."""
    from wgpu_il.renderer import Renderer

    viewer, _ = make_viewer(frames_in_flight=2)
    viewer.draw()
    viewer.draw()
    old = viewer._loop
    assert len(old.pending) == 1 and all(s.buffer is not None for s in old.slots)
    with Renderer(W, H, **BASE) as other:
        viewer.renderer = other
        viewer.draw()
        assert viewer._loop is not old and viewer._loop.renderer is other
        assert len(old.pending) == 0 and [s.buffer for s in old.slots] == [None, None]
        viewer.draw()  # the new loop's first frame collected
        assert viewer.last_frame is not None and len(viewer._loop.pending) == 1

# --- in a notebook (notebook.py): jupyter_rfb is not a test dependency (23 packages with
# IPython and ipywidgets), so the canvas class is swapped for the offscreen one where it is missing


def test_show_in_notebook_draws_on_the_given_canvas(renderer, tmp_path):
    from wgpu_il.viewer import Viewer

    try:
        import jupyter_rfb  # noqa: F401
        from rendercanvas.jupyter import RenderCanvas as canvas_class
    except ImportError:
        canvas_class = OffscreenRenderCanvas
    viewer = Viewer.show_in_notebook("cornell", W, H, canvas_class=canvas_class, renderer=renderer,
                                     hud="off", render_scale=1.0, screenshot_dir=tmp_path)
    assert isinstance(viewer.canvas, canvas_class)
    assert tuple(viewer.canvas.get_logical_size()) == (W, H)
    if canvas_class is OffscreenRenderCanvas:
        image = shot(viewer.canvas)
        assert viewer.frames == 1 and image.shape == (H, W, 3)
        assert np.array_equal(image, viewer.last_image)  # what the widget shows is the view
        assert image.std() > 10  # a lit Cornell box, not a cleared canvas
    else:  # a real Jupyter canvas: drawing happens when the browser asks for a frame
        viewer.canvas.get_frame()
        assert viewer.frames == 1


def test_notebook_viewer_without_jupyter_rfb_is_one_line(monkeypatch):
    import sys

    from wgpu_il.errors import WgpuIlError
    from wgpu_il.viewer.notebook import jupyter_canvas_class

    monkeypatch.setitem(sys.modules, "jupyter_rfb", None)
    monkeypatch.delitem(sys.modules, "rendercanvas.jupyter", raising=False)
    with pytest.raises(WgpuIlError, match=r"jupyter_rfb.*wgpu_il\[notebook\]") as info:
        jupyter_canvas_class()
    assert "\n" not in str(info.value)


def test_settings_panel_shows_a_default_of_none_as_the_default():
    """emissive_shadow_scale's default None (shadow_scale's resolution) has choices 1, ½, ¼: the
    panel's combo shows it as the default, and picking a scale sets it (the review of
    2026-12-17 found the combo showing "1", the resolution of 16× the segments, for None).
    A stand-in imgui records what the panel shows."""
    from types import SimpleNamespace

    from wgpu_il.settings import RenderSettings
    from wgpu_il.viewer.hud import _panel_settings

    class Imgui:
        def __init__(self, pick=None):
            self.shown, self.pick = {}, pick

        def combo(self, name, i, labels):
            self.shown[name] = labels[i]
            if name == "emissive_shadow_scale" and self.pick is not None:
                return True, labels.index(self.pick)
            return False, i

        def __getattr__(self, widget):  # every other widget: left as it is
            return lambda name, value=None, *rest: (False, value)

    def panel(settings, pick=None):
        chosen = {}
        viewer = SimpleNamespace(renderer=SimpleNamespace(settings=settings, grid_size=lambda: 32),
                                 set_setting=lambda name, value: chosen.update({name: value}))
        imgui = Imgui(pick)
        _panel_settings(viewer, imgui)
        return imgui.shown["emissive_shadow_scale"], chosen

    shown, chosen = panel(RenderSettings())
    assert shown.startswith("default") and chosen == {}
    assert panel(RenderSettings(), pick="0.5")[1] == {"emissive_shadow_scale": 0.5}
    assert panel(RenderSettings(emissive_shadow_scale=1.0)) == ("1", {})
    assert panel(RenderSettings(emissive_shadow_scale=1.0), pick=shown)[1] == {
        "emissive_shadow_scale": None}


# ----------------------------------------------------------------------------- review: state bugs


def test_screenshots_of_a_scene_named_like_its_file_keep_their_names(make_viewer, tmp_path):
    """A scene loaded from a file is named after it ("cornell.glb"): its screenshot stem
    "cornell.glb-final-000" went through Path.with_suffix, which took ".glb-final-000" for a
    suffix, so the first screenshot was written as cornell.png / cornell.exr and the second
    never finished (every numbered stem mapped onto that same existing cornell.png)."""
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    scene.name = "cornell.glb"
    viewer, canvas = make_viewer(scene)
    shot(canvas)
    key(viewer, "p")
    first = sorted(p.name for p in tmp_path.iterdir())
    assert first == ["cornell.glb-final-000.exr", "cornell.glb-final-000.png"], first
    key(viewer, "p")  # never overwrites, and ends
    assert (tmp_path / "cornell.glb-final-001.png").is_file()
    assert (tmp_path / "cornell.glb-final-001.exr").is_file()


class FakeClock:
    def __init__(self, start=100.0):
        self.now = start

    def perf_counter(self):
        return self.now


def test_hud_frame_rate_of_frames_slower_than_a_second(make_viewer, monkeypatch):
    """The HUD's FPS counts the frames presented over the last second: with frames 2 s apart
    (a large scene on lavapipe) only the newest one was left in that window, and the HUD said
    0.0 FPS for a viewer presenting 0.5 frames a second."""
    import wgpu_il.viewer.app as app

    viewer, canvas = make_viewer()
    clock = FakeClock()
    monkeypatch.setattr(app, "time", clock)
    for _ in range(3):
        viewer.draw()
        clock.now += 2.0
    assert viewer.real_fps() == pytest.approx(0.5)
    assert viewer.hud_lines()[0].lstrip().startswith("0.5 FPS"), viewer.hud_lines()[0]
    for _ in range(9):  # then 10 frames a second: the last second's frames only
        viewer.draw()
        clock.now += 0.1
    assert viewer.real_fps() == pytest.approx(10.0)


def test_a_failed_screenshot_is_the_status_line_not_an_exception(make_viewer, tmp_path, capsys):
    """The screenshot key into a folder that is not there raised WgpuIlError out of the key
    handler (and out of draw() for a screenshot taken at the next frame): in the window,
    rendercanvas logged it as a traceback. Now the HUD's status line says why; `wgpu-il view
    --screenshot-dir` names a missing folder before the window opens."""
    from wgpu_il.cli import main

    missing = tmp_path / "missing"
    viewer, canvas = make_viewer()
    viewer.screenshot_dir = missing
    key(viewer, "p")  # nothing drawn yet: taken after the next frame, in draw()
    shot(canvas)
    assert "screenshot failed" in viewer.status and "does not exist" in viewer.status
    viewer.status = ""
    key(viewer, "p")
    assert "screenshot failed" in viewer.status and viewer.screenshots == []
    assert not missing.exists()
    capsys.readouterr()
    assert main(["view", "--screenshot-dir", str(missing), "--frames", "1"]) == 1
    err = capsys.readouterr().err
    assert "--screenshot-dir" in err and "no such folder" in err and len(err.splitlines()) == 1


def test_a_scene_its_emitters_light_looks_as_render_shows_it(make_viewer, renderer):
    """The Cornell lamp has no punctual light: `as_scene` gave the viewer a spot light so that
    it always has one to control, and that spot lit the box too, so the viewer's picture was
    not the scene's (a pixel 99 of 255 brighter than `render`'s at 32×32). The added light now starts off
    (the o key turns it on); with every light off the frame is the emitters' alone."""
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell_lamp")
    expected = renderer.render(scene).image[..., :3]
    viewer, canvas = make_viewer(scene)
    image = shot(canvas)
    assert viewer.lights.enabled == [False] and "off" in viewer.lights.describe()
    np.testing.assert_array_equal(image, expected)
    key(viewer, "o")  # the spot on: brighter
    assert float(shot(canvas).astype(float).mean()) > float(expected.astype(float).mean()) + 1
    key(viewer, "o")  # and off again: the emitters' light alone, not a black frame
    assert "the emitters alone" in viewer.status
    np.testing.assert_array_equal(shot(canvas), expected)


def test_the_il_mode_key_cycles_what_its_help_says(make_viewer, renderer):
    """The m key's help (HUD, `wgpu-il view --help`) said "IL mode (kernel, naive4, full)",
    leaving out hybrid, the default it cycles through too."""
    from wgpu_il.viewer.controls import key_help

    (what,) = [what for keys, what in key_help() if keys == "m"]
    named = set(what[what.index("(") + 1:what.index(")")].split(", "))
    viewer, _ = make_viewer()
    seen = set()
    for _ in range(8):
        key(viewer, "m")
        seen.add(renderer.settings.il)
    assert seen == named, (seen, what)


def test_orbiting_over_the_top_keeps_turning_with_the_drag(make_viewer):
    """Orbit the Cornell box's camera up to the ±89° pitch limit and drag sideways: the camera
    came from Camera.look_at with +Y up, which within 2.6° of vertical swaps in another up, so
    the view snapped to one heading there and stopped turning (its right stayed (1, 0.017, 0)
    whatever the drag). Now the camera's axes are the controller's at every pitch."""
    viewer, _ = make_viewer()
    drag(viewer, (20, 10), (20, 1000))  # far past the limit
    cam = viewer.camera_ctl
    assert abs(math.degrees(cam.pitch)) == pytest.approx(89.0)
    for dx in (0, 60, 60, 200):
        drag(viewer, (10, 10), (10 + dx, 10))
        m = cam.camera().world_from_camera
        np.testing.assert_allclose(m[:3, 0], cam.right, atol=1e-9)
        np.testing.assert_allclose(-m[:3, 2], cam.forward, atol=1e-9)
        np.testing.assert_allclose(m[:3, 3], cam.eye, atol=1e-9)
        np.testing.assert_allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-9)


@pytest.mark.parametrize("up", [(0, 0, -1), (1, 0, 0)])
def test_a_plan_view_camera_pans_the_way_it_looks(up):
    """A home camera looking straight down (a plan view): the controller took its yaw from
    atan2 of two zeros, so its right pointed against the camera's (a pan moved the scene the
    wrong way) and the first move turned the view by up to 180°; its pitch, −90°, was beyond
    the orbit's ±89°. Now the controller's right is the camera's, and a small pan keeps the
    view's axes within the 1° the pitch limit leaves."""
    from wgpu_il.scene import Camera
    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.viewer.controls import PITCH_LIMIT, OrbitCamera

    home = Camera.look_at((0.0, 3.0, 0.0), (0.0, 0.0, 0.0), up=up)
    controller = OrbitCamera(home, builtin_scene("cornell").bounds())
    np.testing.assert_allclose(controller.right, home.world_from_camera[:3, 0], atol=1e-9)
    assert abs(controller.pitch) <= PITCH_LIMIT
    controller.pan(10, 0, 100)
    moved = controller.camera().world_from_camera
    for axis in range(3):  # right, up, back: at most 1° (plus rounding) off the home camera's
        cosine = float(np.dot(moved[:3, axis], home.world_from_camera[:3, axis]))
        assert cosine > math.cos(math.radians(1.01)), (axis, moved[:3, :3])
    shift = moved[:3, 3] - home.world_from_camera[:3, 3]
    assert float(np.dot(shift, home.world_from_camera[:3, 0])) < 0  # the eye moves left


def test_the_structure_debug_view_with_frames_in_flight(make_viewer, renderer):
    """With two frames in flight (the window's), the view key reaches the indirect-shadow
    structure's own debug buffer (grid.occupancy), which is read from the structure after its
    frame: the frame loop raised SceneError ("use render(), not the pipelined frames()") at
    every draw. That view now renders one frame at a time, and shows what render() reads."""
    viewer, canvas = make_viewer(frames_in_flight=2)
    renderer.configure(shadows="grid", il="kernel")
    shot(canvas)
    shot(canvas)  # frames in flight before the switch
    assert "grid.occupancy" in viewer.available_views()
    viewer.set_view("grid.occupancy")
    shot(canvas)
    assert viewer.last_view == "grid.occupancy"
    expected = renderer.render(viewer.scene, camera=viewer.camera_ctl.camera(),
                               buffers=["grid.occupancy"]).buffers["grid.occupancy"]
    np.testing.assert_array_equal(viewer.last_frame.buffers["grid.occupancy"], expected)
    assert expected.any()
    viewer.set_view("final")  # and back to frames in flight
    shot(canvas)
    shot(canvas)
    assert viewer.last_view == "final" and viewer.last_image.std() > 5


def test_keys_typed_into_the_imgui_panel_are_not_the_viewers(make_viewer, renderer):
    """While a panel field has the keyboard (a value being typed), wgpu's ImguiRenderer stops
    the events of letters, digits and named keys only: "-", ".", ",", "=", "[" and "]" still
    reached the viewer, so typing "-0.5" into a field also lowered the exposure and "1.5"
    raised the light's intensity."""
    pytest.importorskip("imgui_bundle", reason="the imgui HUD needs imgui-bundle")
    viewer, canvas = make_viewer(size=(240, 180), hud="imgui")
    shot(canvas)
    io = viewer._imgui.backend.io
    light = viewer.light_ctl
    intensity, exposure, cone = light.intensity, renderer.settings.exposure, light.outer
    io.want_capture_keyboard = True  # what imgui sets while a field is being edited
    for name in ("-", ".", "[", "q"):  # each one way: exposure, intensity, cone, quit
        canvas.submit_event({"event_type": "key_down", "key": name, "modifiers": ()})
        canvas.submit_event({"event_type": "key_up", "key": name, "modifiers": ()})
    canvas._process_events()
    assert renderer.settings.exposure == exposure and light.intensity == intensity
    assert light.outer == cone and not canvas.get_closed()
    io.want_capture_keyboard = False
    key(viewer, "-")
    assert renderer.settings.exposure == exposure - 0.5


@pytest.mark.parametrize("shadows, note", [("grid", False), ("occupancy", False),
                                           ("lightmap", True), ("bvh", True), ("off", True)])
def test_the_grid_key_says_when_the_grid_changes_nothing(make_viewer, renderer, shadows, note):
    """g / G with the light map's (or the BVH's, or no) indirect shadows set a grid size no
    structure in use reads, and said "grid = 16" as if it did: the status line says so."""
    viewer, _ = make_viewer()
    renderer.configure(shadows=shadows)
    key(viewer, "g")
    assert viewer.status.startswith("grid = "), viewer.status
    said = f"(no effect with shadows {shadows}: the grid and occupancy structures use it)"
    assert viewer.status.endswith(said) == note, viewer.status
