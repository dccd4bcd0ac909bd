"""The viewer plays a scene's glTF animation (viewer/playback.py): it plays by default, the frame
shown after the clock advanced is what Renderer.render gives of the same pose (blockers moved,
world-space shadow structures rebuilt or refitted), keys play, pause, step and scrub, the HUD
and the window's first line say what plays, and wrong `--animation` values are one line each.
On rendercanvas's offscreen canvas, and the window under Xvfb."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rendercanvas", reason="the viewer needs the 'view' extra (rendercanvas)")

from rendercanvas.offscreen import OffscreenRenderCanvas  # noqa: E402
from test_viewer import x_display  # noqa: E402, F401  (the fixture)

from wgpu_il.errors import SceneError  # noqa: E402
from wgpu_il.scenes.load import load_scene  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
W, H = 48, 36
SETTINGS = dict(rsm_size=32, kernel=3, il="kernel", vpl_level=2, exposure=0.0)


def animated_occluder(path: Path) -> Path:
    """The occluder as a .glb whose blocker hangs on a node with two animations: 'slide'
    (translation, 0.8 m along −X over 2 s) and 'tilt' (rotation, 40° about +Y over 1 s)."""
    from wgpu_il.scenes.animation import Animation, Channel, Node, Sampler
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene("occluder")
    scene.nodes = [Node(m.name, matrix=m.transform.copy(), meshes=[m]) for m in scene.meshes]
    b = [m.name for m in scene.meshes].index("blocker")
    home = scene.meshes[b].transform[:3, 3]
    s20 = np.sin(np.radians(20))
    scene.animations = [
        Animation("slide", [Channel(b, "translation",
                                    Sampler([0.0, 2.0], [home, home + (-0.8, 0.0, 0.0)]))]),
        Animation("tilt", [Channel(b, "rotation", Sampler([0.0, 1.0], [[0, 0, 0, 1],
                                                                        [0, s20, 0, np.cos(np.radians(20))]]))]),
    ]
    return export_gltf(scene, path)


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    return animated_occluder(tmp_path_factory.mktemp("anim") / "anim.glb")


class FakeClock:
    def __init__(self, start=100.0):
        self.now = start

    def perf_counter(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    import wgpu_il.viewer.app as app

    fake = FakeClock()
    monkeypatch.setattr(app, "time", fake)
    return fake


def make_viewer(scene, **options):
    from wgpu_il.viewer import Viewer

    canvas = OffscreenRenderCanvas(size=(W, H))
    viewer = Viewer(canvas, scene, hud=options.pop("hud", "off"), render_scale=1.0,
                    **{**SETTINGS, **options})
    return viewer, canvas


def shot(canvas) -> np.ndarray:
    return np.asarray(canvas.draw())[..., :3].copy()


def key(viewer, name, *modifiers):
    viewer.handle_event({"event_type": "key_down", "key": name, "modifiers": modifiers})
    viewer.handle_event({"event_type": "key_up", "key": name, "modifiers": modifiers})


@pytest.mark.parametrize("structure", [dict(shadows="grid"), dict(shadows="bvh", bvh_refit=True)],
                         ids=["grid", "bvh-refit"])
def test_the_frame_shown_after_time_advances_is_the_render_of_that_pose(scene_path, clock,
                                                                        structure):
    """`wgpu-il view` of an animated file showed its rest pose only. Now it plays from t = 0:
    after two draws 0.2 s apart the canvas shows what Renderer.render gives of the scene posed
    at the viewer's time by Scene.evaluate (animate's sampler), with the indirect-shadow
    structure rebuilt (grid) or refitted (BVH) around the moved blocker."""
    from wgpu_il.renderer import Renderer

    viewer, canvas = make_viewer(str(scene_path), **structure)
    assert viewer.playback.playing and viewer.playback.time == 0.0
    rest = shot(canvas)
    clock.now += 0.2
    shot(canvas)
    clock.now += 0.2
    shown = shot(canvas)
    assert viewer.playback.time == pytest.approx(0.4)
    np.testing.assert_allclose(viewer.scene.mesh("blocker").transform[0, 3], -0.16, atol=1e-6)

    posed = load_scene(scene_path)
    posed.evaluate(viewer.playback.time)
    reference = Renderer(W, H, **SETTINGS, **structure).render(posed)
    np.testing.assert_array_equal(shown, reference.image[..., :3])
    assert not np.array_equal(shown, rest)  # the blocker and its shadows moved


def test_keys_play_pause_step_scrub_and_rewind(scene_path, clock):
    viewer, _ = make_viewer(str(scene_path), hud="text", animation="slide")
    pb = viewer.playback
    assert pb.playing and pb.label == "animation 'slide'" and (pb.begin, pb.end) == (0.0, 2.0)
    assert "animation 'slide': 0.00 / 2.00 s, playing, loops" in viewer.hud_lines()
    key(viewer, " ")
    assert not pb.playing and "paused" in viewer.hud_lines()[-1]
    viewer.draw()
    clock.now += 0.2
    viewer.draw()
    assert pb.time == 0.0  # paused: the clock stands
    key(viewer, "Enter")
    assert pb.playing
    key(viewer, "'")  # a step pauses, one frame on
    assert not pb.playing and pb.time == pytest.approx(1 / 24)
    key(viewer, "'", "Shift")  # a second on
    assert pb.time == pytest.approx(1 + 1 / 24)
    key(viewer, ";")
    key(viewer, ";")
    assert pb.time == pytest.approx(1 - 1 / 24)
    key(viewer, "Home")
    assert pb.time == 0.0
    key(viewer, ";")  # before the start: wrapped, the animation loops
    assert pb.time == pytest.approx(2 - 1 / 24)
    # held, the step key scrubs after the hold delay (one second of animation a second)
    viewer.handle_event({"event_type": "key_down", "key": "'", "modifiers": ()})
    clock.now += 0.5
    before = pb.time
    viewer.update(0.1)
    viewer.handle_event({"event_type": "key_up", "key": "'", "modifiers": ()})
    assert pb.time == pytest.approx((before + 0.1) % 2.0)
    # in fly mode Space flies up: Enter still plays
    key(viewer, "f")
    key(viewer, " ")
    assert not pb.playing
    key(viewer, "Enter")
    assert pb.playing


def test_the_viewer_api_options_as_the_cli_names_them(scene_path, clock):
    from wgpu_il.viewer import Viewer

    paused = Viewer(None, str(scene_path), size=(W, H), animation=1, play=False, start=0.5,
                    hud="off", **SETTINGS)
    pb = paused.playback
    assert not pb.playing and pb.label == "animation 'tilt'" and pb.time == 0.5
    assert "tilt" in paused.scene.animations[1].name
    once = Viewer(None, str(scene_path), size=(W, H), loop=False, hud="off", **SETTINGS)
    pb = once.playback
    assert pb.label == "2 animations at once" and pb.end == 2.0
    pb.seek(1.9)
    pb.advance(0.2)  # past the end without loop: the last pose, stopped
    assert pb.time == 2.0 and not pb.playing
    once.toggle_play()  # plays again from the start
    assert pb.playing and pb.time == 0.0
    # --start at or past the end without --loop: paused at the last pose, not "playing"
    # (it never moved), and play starts it over
    late = Viewer(None, str(scene_path), size=(W, H), loop=False, start=5.0, hud="off",
                  **SETTINGS)
    pb = late.playback
    assert pb.time == 2.0 and not pb.playing
    assert pb.describe() == "2 animations at once: 2.00 / 2.00 s, paused"
    late.toggle_play()
    assert pb.playing and pb.time == 0.0
    with pytest.raises(SceneError, match=r"no animation named 'dance'; it has \['slide', 'tilt'\]"):
        Viewer(None, str(scene_path), size=(W, H), animation="dance", hud="off", **SETTINGS)


def test_a_scene_without_animation_gets_no_playback(clock):
    from wgpu_il.viewer import Viewer

    viewer = Viewer(None, "cornell", size=(W, H), hud="text", **SETTINGS)
    assert not viewer.playback.active and not viewer.playback.playing
    viewer.draw()
    key(viewer, " ")
    assert viewer.status == "the scene has no animation to play"
    assert not any("animation" in line for line in viewer.hud_lines()[:-1])
    with pytest.raises(SceneError, match=r"^scene 'cornell' has no animations: there is no "
                                         r"animation 'x' to play \(leave out --animation\)$"):
        Viewer(None, "cornell", size=(W, H), animation="x", hud="off", **SETTINGS)


def test_set_time_refuses_a_time_that_is_not_finite_at_the_call(scene_path, clock):
    """Viewer.set_time (and Playback.seek) of NaN, ±inf or a non-number: one SceneError at the
    call, the clock as it was. It was taken: the next draw's Scene.evaluate raised instead,
    inside the canvas's draw (a traceback per frame) and the playback stuck at NaN."""
    viewer, canvas = make_viewer(str(scene_path), play=False, start=0.5)
    for bad in (float("nan"), float("inf"), "1", None):
        with pytest.raises(SceneError, match=r"^the animation time must be a finite number of "
                                             r"seconds, got "):
            viewer.set_time(bad)
        assert viewer.playback.time == 0.5
    viewer.set_time(1.25)
    shot(canvas)
    assert viewer.playback.time == 1.25


@pytest.mark.parametrize("loop", [True, False])
def test_an_animation_keyed_after_zero_opens_at_its_first_key(loop):
    """Keys over [1/24 s, 2 s] (an exporter's frame 1), the default start 0: the clock opens at
    the first key, looping or not. Looping, it wrapped 0 onto the span and opened a frame
    before the end (1.958 s): the first draw showed the animation's last pose."""
    from wgpu_il.scenes.animation import Animation, Channel, Sampler
    from wgpu_il.viewer.playback import Playback

    scene = load_scene("cornell")
    scene.animations = [Animation("late", [Channel(0, "translation", Sampler(
        [1 / 24, 2.0], [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]))])]
    pb = Playback(scene, loop=loop)
    assert pb.time == pytest.approx(1 / 24) and pb.playing
    assert Playback(scene, loop=loop, start=1.5).time == 1.5
    pb.step(-0.5)  # stepping back from the start still wraps (or holds, without loop)
    assert pb.time == pytest.approx(2.0 - 0.5 if loop else 1 / 24)


def test_view_animation_options_are_checked_before_the_window(scene_path, monkeypatch, capsys):
    """An unknown --animation: one line listing the scene's, exit 1, no window; on a scene
    without animations, one line saying it has none; a valid one (name or index) and
    --start/--no-loop/--no-play reach the window's Viewer."""
    from wgpu_il.cli.view import main
    from wgpu_il.viewer import window

    opened = []
    monkeypatch.setattr(window, "run_window", lambda *a, **k: opened.append(k))
    small = ["--width", "32", "--height", "24"]
    assert main([str(scene_path), "--animation", "dance", *small]) == 1
    err = capsys.readouterr().err
    assert err == ("wgpu-il: error: scene 'anim.glb' has no animation named 'dance'; it has "
                   "['slide', 'tilt'] (or give an index, 0 to 1)\n")
    assert main([str(scene_path), "--animation", "slid", *small]) == 1  # a near name is named
    assert capsys.readouterr().err == ("wgpu-il: error: scene 'anim.glb' has no animation named "
                                       "'slid' (did you mean 'slide'?); it has ['slide', 'tilt'] "
                                       "(or give an index, 0 to 1)\n")
    assert main([str(scene_path), "--animation", "7", *small]) == 1
    assert "there is no animation 7" in capsys.readouterr().err
    assert main(["cornell", "--animation", "slide", *small]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scene 'cornell' has no animations" in err
    assert main([str(scene_path), "--start", "inf", *small]) == 1
    assert "--start must be a finite number" in capsys.readouterr().err
    assert not opened
    assert main([str(scene_path), "--animation", "1", "--start", "0.25", "--no-loop",
                 "--no-play", *small]) == 0
    (options,) = opened
    assert (options["animation"], options["start"], options["loop"], options["play"]) == \
        ("1", 0.25, False, False)


def test_the_window_says_what_plays(x_display, scene_path, tmp_path):  # noqa: F811
    """The window's first line names the animation and the keys (the HUD may be off)."""
    pytest.importorskip("glfw", reason="the window test needs glfw")
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=x_display, PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]))
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    proc = subprocess.run(
        [sys.executable, "-m", "wgpu_il.viewer", str(scene_path), "--width", "48", "--height",
         "36", "--rsm-size", "32", "--kernel", "3", "--hud", "off", "--frames", "4",
         "--animation", "slide"], env=env, capture_output=True, text=True, timeout=120,
        cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    first = proc.stdout.splitlines()[0]
    assert first == ("wgpu-il view: animation 'slide': 0.00 / 2.00 s, playing, loops "
                     "(Space/Enter: play/pause, ; and ': step, Home: start)"), proc.stdout
    assert "4 frames" in proc.stdout and "Traceback" not in proc.stderr


def test_lights_and_the_view_at_home_follow_the_animation_until_moved_by_hand(tmp_path, clock):
    """test_dynamic's file hangs the camera under 'mover' and the spot light under 'spinner':
    the view at home and the untouched light follow their nodes (their controllers too, so a
    hand edit starts from where they are); an orbit makes the view the user's, and r follows
    the animation again; an aimed light holds where it was put until reset."""
    from test_dynamic import _write_animated_gltf

    from wgpu_il.viewer import Viewer

    viewer = Viewer(None, str(_write_animated_gltf(tmp_path / "anim.gltf")), size=(W, H),
                    play=False, hud="off", **SETTINGS)
    viewer.set_time(1.5)  # 'move': mover at (2, 2, 0), spinner turned 67.5° about +Y
    viewer.draw()
    np.testing.assert_allclose(viewer.camera_ctl.camera().position, (2, 3, 5), atol=1e-6)
    np.testing.assert_allclose(viewer.light_ctl.position, (3, 2, 0), atol=1e-6)
    np.testing.assert_allclose(viewer.lights.frame_lights()[0][0].position, (3, 2, 0), atol=1e-6)
    np.testing.assert_allclose(viewer.camera_ctl.eye, (2, 3, 5), atol=1e-6)  # orbits from there
    viewer.camera_ctl.orbit(40, 0)
    viewer.light_ctl.move(np.array([0.0, 0.5, 0.0]))
    mine = viewer.camera_ctl.camera().position.copy()
    viewer.set_time(0.5)
    viewer.draw()
    np.testing.assert_allclose(viewer.camera_ctl.camera().position, mine)
    np.testing.assert_allclose(viewer.lights.frame_lights()[0][0].position, (3, 2.5, 0), atol=1e-6)
    key(viewer, "r")
    key(viewer, "R", "Shift")
    np.testing.assert_allclose(viewer.camera_ctl.camera().position, (1, 1, 5), atol=1e-6)
    np.testing.assert_allclose(viewer.lights.frame_lights()[0][0].position, (2, 0, 0), atol=1e-6)


def test_the_panel_plays_pauses_and_scrubs(scene_path, clock):
    """The imgui panel's animation section: its play box and time slider act on the playback
    (imgui stood in for: every other widget unchanged)."""
    from test_viewer_lights import _FakeImgui

    from wgpu_il.viewer import Viewer
    from wgpu_il.viewer.hud import _panel_body

    class Panel(_FakeImgui):
        def __getattr__(self, name):
            if name == "slider_float":
                return lambda label, value, *a: (True, 1.25) if label == "time (s)" else (False, value)
            if name == "checkbox":
                return lambda label, value: (True, not value) if label == "play" else (False, value)
            return super().__getattr__(name)

    viewer = Viewer(None, str(scene_path), size=(W, H), hud="off", **SETTINGS)
    assert viewer.playback.playing
    _panel_body(viewer, Panel(("", 0)))
    # the play box paused it, then the slider (dragged) held the pose at 1.25 s
    assert not viewer.playback.playing and viewer.playback.time == 1.25


@pytest.mark.parametrize("animation", ["slide", None])
def test_the_slider_at_the_end_of_a_loop_shows_the_last_pose(scene_path, clock, animation):
    """Looping (the default), the panel's time slider dragged to its end (the animation's
    end, 2.00 s) showed the first pose, and the slider jumped back to 0.00: the clock wrapped
    the end itself, and Scene.evaluate's loop wraps it too. The end is the loop's last pose
    now (all at once: 'tilt', 1 s, at its own end in its second repeat), the slider stays
    there, and playing on wraps to the start."""
    from test_viewer_lights import _FakeImgui

    from wgpu_il.viewer import Viewer
    from wgpu_il.viewer.hud import _panel_body

    given = []

    class Panel(_FakeImgui):
        def __getattr__(self, name):
            if name == "slider_float":
                def slider(label, value, *a):
                    if label != "time (s)":
                        return False, value
                    given.append(value)
                    return (True, 2.0) if len(given) == 1 else (False, value)
                return slider
            return super().__getattr__(name)

    viewer = Viewer(None, str(scene_path), size=(W, H), hud="off", animation=animation,
                    **SETTINGS)
    assert viewer.playback.loop and viewer.playback.end == 2.0
    _panel_body(viewer, Panel(("", 0)))
    viewer._pose_scene()
    _panel_body(viewer, Panel(("", 0)))
    assert given == [0.0, 2.0] and viewer.playback.time == 2.0
    last = load_scene(scene_path)
    last.evaluate(2.0, animation, loop=False)  # every animation at its last key
    np.testing.assert_array_equal(viewer.scene.mesh("blocker").transform,
                                  last.mesh("blocker").transform)
    assert "2.00 / 2.00 s, paused, loops" in viewer.playback.describe()
    viewer.playback.toggle()
    viewer.playback.advance(0.25)
    assert viewer.playback.time == pytest.approx(0.25)


def test_with_frames_in_flight_the_slider_gives_the_shown_frames_time(scene_path, clock):
    """Read back with 2 frames in flight, the picture is posed a draw before the clock: at the
    end of a loop the clock had wrapped to the start, and the panel's slider (the clock's)
    stood there while the picture still showed the end. The slider gives the shown frame's
    time, as the HUD line does."""
    from test_viewer_lights import _FakeImgui

    from wgpu_il.viewer.hud import _panel_body

    given = []

    class Panel(_FakeImgui):
        def __getattr__(self, name):
            if name == "slider_float":
                def slider(label, value, *a):
                    if label == "time (s)":
                        given.append(value)
                    return False, value
                return slider
            return super().__getattr__(name)

    viewer, canvas = make_viewer(str(scene_path), frames_in_flight=2, present="image")
    for step in (0.95, 0.95, 0.2):  # the clock: 0.95, 1.9, then past the end: 0.1
        shot(canvas)
        clock.now += step
    shot(canvas)
    assert viewer.playback.time == pytest.approx(0.1)
    assert viewer.last_frame.stats["animation_time"] == pytest.approx(1.9)  # on screen
    _panel_body(viewer, Panel(("", 0)))
    assert given == [pytest.approx(1.9)]
    assert any("2 animations at once: 1.90 / 2.00 s" in line for line in viewer.hud_lines())


@pytest.mark.parametrize("present, shown_time", [("image", 0.2), ("gpu", 0.4)])
def test_with_frames_in_flight_the_hud_gives_the_shown_frames_time(scene_path, clock, present,
                                                                   shown_time):
    """The window keeps 2 frames in flight on lavapipe. Read back (present="image"), the frame
    on screen is the one collected, posed a draw before the clock's time; blitted from the
    display texture (present="gpu", the window's), it is the newest submission, posed at the
    clock's time (the HUD gave the collected frame's time there, a draw behind the picture).
    The HUD says the time of the frame shown, and that frame is the render of its pose."""
    from wgpu_il.renderer import Renderer

    viewer, canvas = make_viewer(str(scene_path), frames_in_flight=2, present=present)
    for _ in range(2):
        shot(canvas)
        clock.now += 0.2
    shown = shot(canvas)
    assert viewer.playback.time == pytest.approx(0.4)
    assert viewer.last_frame.stats["animation_time"] == pytest.approx(0.2)  # the one collected
    assert f"2 animations at once: {shown_time:.2f} / 2.00 s, playing, loops" in viewer.hud_lines()
    posed = load_scene(scene_path)
    posed.evaluate(shown_time)
    np.testing.assert_array_equal(shown, Renderer(W, H, **SETTINGS).render(posed).image[..., :3])


def test_slow_frames_play_in_real_time_and_a_stall_is_no_jump(scene_path, clock):
    """On lavapipe a frame takes 0.1-0.7 s: the clock follows the wall clock through such frames
    (a cap of 0.25 s played the animation slower than real time), and a stall (a compile) moves
    it by at most playback.MAX_PLAY_DT."""
    from wgpu_il.viewer.playback import MAX_PLAY_DT

    viewer, canvas = make_viewer(str(scene_path), animation="slide", loop=False)
    viewer.draw()
    clock.now += 0.6
    viewer.draw()
    assert viewer.playback.time == pytest.approx(0.6)
    clock.now += 30.0
    viewer.draw()
    assert viewer.playback.time == pytest.approx(0.6 + MAX_PLAY_DT) and MAX_PLAY_DT <= 1.0


def test_playback_loops_and_toggles_over_a_thousand_frames_make_nothing_new(scene_path, clock):
    """~1,000 frames of the window's set-up (2 frames in flight, blitted from the display
    texture) while the animation loops (2 s at 0.1 s a frame: 47 loops), keys toggle IL,
    shadows, views, light views, the tonemap and the HUD, and the window is resized (a 1×1
    one among the sizes): over six rounds of that cycle the GPU objects
    (texture, bind group, buffer, ...), GPU memory and Python objects do not climb."""
    import gc

    import wgpu

    viewer, canvas = make_viewer(str(scene_path), frames_in_flight=2, present="gpu",
                                 shadows="grid", grid=4)
    cycle = [("i",), ("i",), ("x",), ("x",), ("v",), ("V", "Shift"), ("t",), ("t",), ("t",),
             ("b",), ("B", "Shift"), ("h",), ("h",)]
    sizes = [(W, H), (30, 20), (1, 1), (W, H)]

    def frames(n):
        for i in range(n):
            clock.now += 0.1
            if i % 3 == 0:
                key(viewer, *cycle[(i // 3) % len(cycle)])
            canvas.set_logical_size(*sizes[(i // 3) % len(sizes)])
            canvas.draw()

    def counts():
        gc.collect()
        d = wgpu.diagnostics.object_counts.get_dict()
        gpu = {k: v["count"] for k, v in d.items() if k != "total"}
        return gpu, d["total"].get("resource_mem"), len(gc.get_objects())

    period = 3 * len(cycle) * len(sizes)  # every key at every size
    rounds = []
    for _ in range(6):
        frames(period)
        rounds.append(counts())
    assert viewer.frames == 6 * period == 936
    # the counts swing with the phase of the 2 s loop against the cycle (textures 34-140 here:
    # wgpu-native releases replaced ones late) but do not climb: the last three rounds stay
    # within what the first three reached
    for k in rounds[0][0]:
        first, last = max(r[0][k] for r in rounds[:3]), max(r[0][k] for r in rounds[3:])
        assert last <= first * 1.25 + 8, (k, [r[0][k] for r in rounds])
    assert max(r[1] for r in rounds[3:]) <= 1.25 * max(r[1] for r in rounds[:3])
    grown = rounds[-1][2] - rounds[2][2]
    assert grown < 200, grown  # Python objects: none per frame over the last 468
