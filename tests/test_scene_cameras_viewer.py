"""The viewer and a multi-camera glTF: Viewer(camera=NAME|INDEX) starts there, e / E cycle the
scene's cameras (the view at home becomes the chosen one, an animated one followed), the HUD
and the window's startup line name it, and `view --camera` checks it before any window."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rendercanvas", reason="the viewer needs the 'view' extra (rendercanvas)")

from test_scene_cameras import COLON_NAME, multi_camera_gltf  # noqa: E402
from test_viewer import key, x_display  # noqa: E402, F401  (the fixture)

from wgpu_il.cli import main  # noqa: E402
from wgpu_il.errors import SettingsError  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = dict(rsm_size=32, kernel=3, il="off", shadows="off")


def viewer_of(path, **options):
    from wgpu_il.viewer import Viewer

    return Viewer(None, str(path), size=(32, 24), hud="off", **SETTINGS, **options)


def test_the_viewer_starts_at_the_chosen_camera_and_e_cycles_them(tmp_path):
    from wgpu_il.viewer.cameras import startup_line

    viewer = viewer_of(multi_camera_gltf(tmp_path), camera="Top")
    top = viewer.scene.cameras[1]
    np.testing.assert_array_equal(viewer.camera_ctl.camera().world_from_camera,
                                  top.world_from_camera)
    assert "camera 'Top' (1 of 4): orbit" in viewer.hud_lines(timings=False)
    assert startup_line(viewer).startswith("wgpu-il view: camera 'Top' (1 of 4) (e / E: next")
    viewer.draw()
    viewer.camera_ctl.orbit(60, 0)  # moved by hand: e still goes to the next camera, exactly
    key(viewer, "e")
    assert viewer.status == "camera 'Lens' (2 of 4)" and viewer.camera_ctl.at_home
    np.testing.assert_array_equal(viewer.camera_ctl.camera().world_from_camera,
                                  viewer.scene.cameras[2].world_from_camera)
    key(viewer, "e")
    key(viewer, "e")  # past the last: back to the first
    assert viewer.camera_index == 0 and viewer.status == "camera 'Front' (0 of 4)"
    key(viewer, "E", "Shift")
    assert viewer.camera_index == 3 and viewer.scene_camera.name == COLON_NAME
    viewer.camera_ctl.zoom(2)
    key(viewer, "r")  # reset: to the chosen camera, not the scene's first
    np.testing.assert_array_equal(viewer.camera_ctl.camera().world_from_camera,
                                  viewer.scene.cameras[3].world_from_camera)
    assert viewer_of(multi_camera_gltf(tmp_path), camera=2).scene_camera.name == "Lens"


def test_a_single_camera_scene_says_there_is_nothing_to_cycle(tmp_path):
    from wgpu_il.viewer.cameras import startup_line

    viewer = viewer_of("cornell")
    key(viewer, "e")
    assert viewer.status == "the scene has one camera: nothing to cycle"
    assert startup_line(viewer) is None and "camera: orbit" in viewer.hud_lines(timings=False)


def test_an_animated_chosen_camera_is_followed(tmp_path):
    viewer = viewer_of(multi_camera_gltf(tmp_path, animated=True), camera="Top", play=False)
    viewer.set_time(0.5)  # (1.0 s is the looping clock's 0 again)
    viewer.draw()
    np.testing.assert_allclose(viewer.camera_ctl.camera().position, (0.4, 3, 0), atol=1e-6)


def test_an_unknown_viewer_camera_is_an_error_listing_the_scenes(tmp_path):
    with pytest.raises(SettingsError, match=r"camera='Topp': .* 0 'Front', 1 'Top'.*did you "
                                            r"mean 'Top'\?"):
        viewer_of(multi_camera_gltf(tmp_path), camera="Topp")
    with pytest.raises(SettingsError, match=r"none is named 'Top': 0 \(no name\); or pass a Camera"):
        viewer_of("cornell", camera="Top")  # cornell's one camera has no name
    from wgpu_il import load_scene
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene("cornell")
    scene.cameras = []
    bare = export_gltf(scene, tmp_path / "bare.gltf")
    with pytest.raises(SettingsError, match="has no camera of its own"):
        viewer_of(bare, camera=0)
    from rendercanvas.offscreen import OffscreenRenderCanvas

    from wgpu_il.viewer import Viewer

    # the notebook's viewer completes the scene first: the camera is checked before that
    with pytest.raises(SettingsError, match="has no camera of its own"):
        Viewer.show_in_notebook(str(bare), 32, 24, canvas_class=OffscreenRenderCanvas,
                                camera="Top", hud="off")


def test_view_checks_the_camera_before_any_window(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")  # never reached: the error comes first
    code = main(["view", str(multi_camera_gltf(tmp_path)), "--camera", "9", "--width", "32",
                 "--height", "24"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert "--camera 9: scene 'multi.glb' has 4 cameras (indices 0 to 3)" in err, err


def test_the_window_names_its_camera_at_the_start(x_display, tmp_path):  # noqa: F811
    """`view --camera Top`: a real window (Xvfb) opens at that camera and its first line says
    which of the scene's cameras it is and the keys that cycle them."""
    pytest.importorskip("glfw", reason="the window test needs glfw")
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=x_display, PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]))
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    proc = subprocess.run(
        [sys.executable, "-m", "wgpu_il.viewer", str(multi_camera_gltf(tmp_path)), "--width",
         "48", "--height", "36", "--rsm-size", "32", "--kernel", "3", "--hud", "off",
         "--frames", "2", "--camera", "Top"], env=env, capture_output=True, text=True,
        timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.splitlines()[0] == (
        "wgpu-il view: camera 'Top' (1 of 4) (e / E: next / previous camera, --camera "
        "NAME|INDEX starts at another)"), proc.stdout
    assert "Traceback" not in proc.stderr


def test_a_viewer_camera_that_is_not_a_name_or_index_says_what_is(tmp_path):
    """The viewer's camera= picks one of the scene's cameras: a Camera (or 2.5) was refused
    with "takes a Camera, ..., got Camera", which contradicts itself."""
    from wgpu_il.scene import Camera

    with pytest.raises(SettingsError, match=r"^camera= picks one of the scene's cameras by name "
                                            r"\(str\) or index \(int\), got Camera \(a Camera of "
                                            r"your own: put it in scene.cameras"):
        viewer_of("cornell", camera=Camera.look_at((0, 1, 3), (0, 0, 0)))
    with pytest.raises(SettingsError, match=r"by name \(str\) or index \(int\), got float$"):
        viewer_of("cornell", camera=2.5)
