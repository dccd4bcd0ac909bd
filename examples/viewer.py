"""Interactive viewer: explore a scene in a window, move the light, switch IL modes, shadow
structures and debug views, and read the per-pass GPU timings.

    python examples/viewer.py [SCENE]        # SCENE: cornell (default), occluder, or a .gltf/.glb/.obj

Keys and mouse: drag orbits, right/middle/Shift-drag pans, the wheel zooms, F flies (WASD), Ctrl-drag
aims the light, Alt-drag moves it, [ ] cone, , . intensity, V cycles debug views, I toggles
indirect light, X indirect shadows, P screenshot, H HUD, Esc quits (the HUD lists them all).

How it is tested: tests/test_viewer.py imports `setup()` and drives it on rendercanvas's
offscreen canvas with synthetic events (test_example_viewer_setup); the window loop under
`__main__` is the one `wgpu-il view` runs, tested under Xvfb with the glfw backend
(test_window_under_xvfb).
"""

from wgpu_il.viewer import Viewer


def setup(canvas, scene_name="cornell", **settings):
    """Attach a viewer of `scene_name` to `canvas`; returns the Viewer (its `draw` is the draw
    function, already registered with the canvas). `settings`: render settings (il=, kernel=,
    exposure=, ...) and viewer options (hud=, render_scale=, screenshot_dir=)."""
    return Viewer(canvas, scene_name, **settings)


if __name__ == "__main__":
    import sys

    from rendercanvas.glfw import RenderCanvas, loop

    canvas = RenderCanvas(size=(800, 600), title="wgpu_il viewer", update_mode="continuous",
                          max_fps=60, vsync=False)
    setup(canvas, sys.argv[1] if len(sys.argv) > 1 else "cornell")
    loop.run()
