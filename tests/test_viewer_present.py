"""The viewer's frame rate (issue 14): the window is uncapped unless asked (--max-fps,
--vsync), the GPU present path shows exactly the frame a read-back shows, and the present
benchmark runs headless (its numbers are benchmarks/results/, not asserted here)."""

import argparse
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rendercanvas", reason="the viewer needs the 'view' extra (rendercanvas)")

ROOT = Path(__file__).resolve().parent.parent
W, H = 64, 48
BASE = dict(rsm_size=32, shadow_map_size=64, kernel=3, il="kernel", il_scale=0.5, vpl_level=1,
            shadows="off")


def test_the_window_is_uncapped_unless_asked():
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.viewer.window import canvas_options

    assert canvas_options() == {"update_mode": "fastest", "vsync": False}
    assert canvas_options(max_fps=30) == {"update_mode": "continuous", "max_fps": 30.0,
                                          "vsync": False}
    assert canvas_options(vsync=True)["vsync"] is True
    with pytest.raises(WgpuIlError, match="--max-fps"):
        canvas_options(max_fps=0)


def test_view_parser_has_frame_rate_options():
    from wgpu_il.cli.view import add_parser

    parser = argparse.ArgumentParser(prog="wgpu-il")
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["view"])
    assert args.max_fps is None and args.vsync is False
    args = parser.parse_args(["view", "--max-fps", "60", "--vsync"])
    assert args.max_fps == 60.0 and args.vsync is True


@pytest.mark.gpu
def test_gpu_present_shows_the_frame_a_read_back_shows(tmp_path):
    """present="gpu" blits the display texture: on rendercanvas's offscreen canvas the picture
    equals render()'s image byte for byte, as the image path's does, and no image is read."""
    from rendercanvas.offscreen import OffscreenRenderCanvas

    from wgpu_il.renderer import Renderer
    from wgpu_il.scenes.builtins import make_cornell
    from wgpu_il.viewer import Viewer

    scene = make_cornell()
    renderer = Renderer(W, H, **BASE)
    expected = renderer.render(scene).image
    for present in ("gpu", "image"):
        canvas = OffscreenRenderCanvas(size=(W, H))
        viewer = Viewer(canvas, scene, renderer=renderer, hud="off", render_scale=1.0,
                        frames_in_flight=2, present=present)
        for _ in range(3):
            shown = np.asarray(canvas.draw())[..., :3]
        np.testing.assert_array_equal(shown, expected)
        if present == "gpu":
            assert viewer.last_display is None and viewer.last_frame.image is None  # nothing read
            # a screenshot still has its picture: the frame is read back for it
            import imageio.v3 as iio

            viewer.screenshot_dir = tmp_path
            viewer.request_screenshot()
            png, exr = viewer.screenshots
            np.testing.assert_array_equal(iio.imread(png)[..., :3], expected)
            assert exr.stat().st_size > 0
        else:
            assert viewer.last_display is not None
        viewer.close()


@pytest.mark.gpu
@pytest.mark.parametrize("frames_in_flight", [1, 2])
def test_a_gpu_present_screenshot_is_the_frame_on_screen(tmp_path, frames_in_flight):
    """present="gpu" took its screenshot by rendering a new frame from the camera and lights
    as they were at the request: a zoom between the draw and the key (events come between
    draws) was in it, the picture of the next draw, not of the one on screen. The screenshot
    is the texture blitted: the frame shown, byte for byte, and its own linear radiance."""
    import dataclasses

    import imageio.v3 as iio
    import OpenEXR
    from rendercanvas.offscreen import OffscreenRenderCanvas

    from wgpu_il.errors import WgpuIlError
    from wgpu_il.renderer import Renderer
    from wgpu_il.scenes.builtins import make_cornell
    from wgpu_il.viewer import Viewer

    scene = make_cornell()
    renderer = Renderer(W, H, **BASE)
    canvas = OffscreenRenderCanvas(size=(W, H))
    viewer = Viewer(canvas, scene, renderer=renderer, hud="off", render_scale=1.0,
                    frames_in_flight=frames_in_flight, present="gpu", screenshot_dir=tmp_path)
    for _ in range(3):
        shown = np.asarray(canvas.draw())[..., :3].copy()
    camera = dataclasses.replace(viewer.camera_ctl.camera())  # the one of the frame shown
    assert viewer.last_frame.image is None  # blitted, nothing read back
    viewer.handle_event({"event_type": "wheel", "dx": 0, "dy": -300, "x": W / 2, "y": H / 2,
                         "modifiers": ()})  # zoomed: the next draw's camera
    for event in ("key_down", "key_up"):
        viewer.handle_event({"event_type": event, "key": "p", "modifiers": ()})
    png, exr = viewer.screenshots
    np.testing.assert_array_equal(iio.imread(png)[..., :3], shown)
    with OpenEXR.File(str(exr)) as f:
        rgb = f.channels()["RGB"].pixels
    np.testing.assert_array_equal(rgb, renderer.render(scene, camera=camera).color)
    after = np.asarray(canvas.draw())[..., :3].copy()
    assert not np.array_equal(after, shown)  # the zoom, in the frames after the key
    # Viewer.screenshot(STEM), the API, of a blitted frame: save() refused its image, None
    api_png, _ = viewer.screenshot(tmp_path / "api")
    np.testing.assert_array_equal(iio.imread(api_png)[..., :3], after)
    canvas.draw()
    # another caller's frame in the textures shown, before the key (the same size: the same
    # textures): the next frame is saved, the one on screen then
    renderer.render(scene, camera=camera, buffers=())
    for event in ("key_down", "key_up"):
        viewer.handle_event({"event_type": event, "key": "p", "modifiers": ()})
    assert len(viewer.screenshots) == 4 and viewer._screenshot_pending
    with pytest.raises(WgpuIlError, match="^the frame shown is no longer on the GPU"):
        viewer.screenshot(tmp_path / "gone")
    later = np.asarray(canvas.draw())[..., :3]
    assert len(viewer.screenshots) == 6
    np.testing.assert_array_equal(iio.imread(viewer.screenshots[4])[..., :3], later)
    viewer.close()


def _load_benchmark():
    spec = importlib.util.spec_from_file_location("viewer_present",
                                                  ROOT / "benchmarks" / "viewer_present.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.gpu
def test_present_benchmark_runs_headless(tmp_path):
    """A tiny run of benchmarks/viewer_present.py: every target draws and the JSON has the
    device, the revision, the settings and a wall-clock FPS per target (values not judged)."""
    bench = _load_benchmark()
    out = tmp_path / "vp.json"
    assert bench.main(["--size", "48x40", "--frames", "3", "--warmup", "1", "--shadows", "off",
                       "--set", "rsm_size=32", "--set", "kernel=3", "--set", "il='kernel'",
                       "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["device"]["adapter"] and doc["git"]["revision"]
    assert doc["settings"]["size"] == [48, 40] and doc["settings"]["set"]["rsm_size"] == 32
    (result,) = doc["results"]
    for target in ("bench", *bench.TARGETS):
        assert result[target]["wall_fps"] > 0, target
