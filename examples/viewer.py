"""Interactive viewer: explore a scene in a window, move the light, switch IL modes, shadow
structures and debug views, and read the per-pass GPU timings.

    python examples/viewer.py [SCENE]        # SCENE: a built-in (cornell, the default) or a .gltf/.glb/.obj

Keys and mouse: drag orbits, right/middle/Shift-drag pans, the wheel zooms, F flies (WASD), Ctrl-drag
aims the light, Alt-drag moves it, [ ] cone, , . intensity, V cycles debug views, I toggles
indirect light, X indirect shadows, P screenshot, H HUD, Esc quits (the HUD lists them all).
A scene with glTF animations plays them: Space/Enter play/pause, ; and ' step, Home rewinds
(`Viewer(canvas, scene, animation=NAME, play=False, loop=False, start=S)` picks and starts).

How it is tested: tests/test_viewer.py imports `setup()` and drives it on rendercanvas's
offscreen canvas with synthetic events (test_example_viewer_setup); `__main__` opens the window
`wgpu-il view` opens (wgpu_il/viewer/window.py `run_window`: glfw, uncapped frame rate), tested
under Xvfb (test_window_under_xvfb).
"""

from wgpu_il.viewer import Viewer


def setup(canvas, scene_name="cornell", **settings):
    """Attach a viewer of `scene_name` to `canvas`; returns the Viewer (its `draw` is the draw
    function, already registered with the canvas). `settings`: render settings (il=, kernel=,
    exposure=, ...) and viewer options (hud=, render_scale=, screenshot_dir=)."""
    return Viewer(canvas, scene_name, **settings)


if __name__ == "__main__":
    from wgpu_il.cli.script import run_with_arguments
    from wgpu_il.viewer.window import run_window

    def main(scene="cornell"):
        # `wgpu-il view`'s own window: a rendercanvas glfw canvas with a Viewer on it, as
        # setup() attaches one; it closes on Escape or q
        run_window(scene, 800, 600)

    run_with_arguments(main, str)  # bad input (no display, no such scene): one line, exit 1
