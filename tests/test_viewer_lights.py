"""The viewer's lights (issue 15): a light is selected for the light controls, each one turns
on and off, and a key cycles debug views of every light's RSM (flux, normal, depth) and shadow
map, a point light's six cube faces side by side. Offscreen on lavapipe, no window: the views
are compared with the renderer's own textures read back (numpy), the toggles with renders of
the lights that are left."""

import math

import numpy as np
import pytest

from wgpu_il.output.views import debug_view

W, H = 48, 40
#: small and fast; a 64² shadow map (not the 1024² default) keeps the read-backs cheap
BASE = dict(rsm_size=32, shadow_map_size=64, kernel=3, il="kernel", il_scale=0.5, vpl_level=1,
            shadows="off", exposure=0.0, tonemap="aces")
CHANNELS = ("rsm.flux", "rsm.normal", "rsm.depth", "shadow_map.depth")


@pytest.fixture(scope="module")
def scene():
    """The Cornell box with its spot, a point light and a sun: one light of every kind."""
    from wgpu_il.scene import DirectionalLight, PointLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    scene.lights.append(PointLight(position=(0.1, 0.35, 0.1), intensity=0.15,
                                   color=(1.0, 0.8, 0.6), name="bulb"))
    scene.lights.append(DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.4,
                                         name="sun"))
    return scene


@pytest.fixture(scope="module")
def renderer():
    from wgpu_il.renderer import Renderer

    return Renderer(W, H, **BASE)


@pytest.fixture
def make_viewer(renderer, scene):
    import dataclasses

    from wgpu_il.settings import RenderSettings
    from wgpu_il.viewer import Viewer

    home = dataclasses.asdict(RenderSettings(width=W, height=H, **BASE))
    made = []

    def make(**settings):
        renderer.configure(**{**home, **settings})
        viewer = Viewer(None, scene, size=(W, H), renderer=renderer, hud="off", render_scale=1.0)
        made.append(viewer)
        return viewer

    yield make
    for viewer in made:
        viewer.close()  # detaches its capture hook from the shared renderer


def key(viewer, name, *modifiers):
    viewer.handle_event({"event_type": "key_down", "key": name, "modifiers": modifiers})
    viewer.handle_event({"event_type": "key_up", "key": name, "modifiers": modifiers})


def shown_data(viewer, view):
    viewer.set_view(view)
    viewer.draw()
    assert viewer.last_view == view, (viewer.last_view, viewer.status)
    return viewer.last_frame.buffers[view], viewer.last_image


@pytest.mark.gpu
def test_light_debug_views_are_the_textures_read_back(make_viewer, renderer, scene):
    """Each spot/directional light's RSM channels and shadow map as shown equal the textures
    of a frame of that light alone, read back, bit for bit, and the picture is their
    debug_view; a point light's six faces are one atlas whose last face is that texture."""
    viewer = make_viewer()
    spot, point, sun = scene.lights
    for index, light in ((0, spot), (2, sun)):
        alone = renderer.render(scene, lights=[light], buffers=list(CHANNELS)).buffers
        for channel in CHANNELS:
            data, image = shown_data(viewer, f"light{index}/{channel}")
            expected = alone[channel]
            assert data.shape == expected.shape and np.array_equal(data, expected), channel
            # the test can fail: the channel has content (covered texels, a depth range)
            assert np.ptp(expected) > 0, channel
            np.testing.assert_array_equal(image, debug_view(channel, expected)[..., :3])
    # the lights' shadow maps differ (not the last view's texture shown for every light)
    spot_map, _ = shown_data(viewer, "light0/shadow_map.depth")
    sun_map, _ = shown_data(viewer, "light2/shadow_map.depth")
    assert not np.array_equal(spot_map, sun_map)

    # the point light: 3 columns (X, Y, Z) × 2 rows (+, −) of its cube faces; a face's shadow
    # map is the top left 1/shadow_map_divisor of the texture (lights.kinds.POINT), shown cropped
    from wgpu_il.lights.kinds import POINT

    alone = renderer.render(scene, lights=[point], buffers=list(CHANNELS)).buffers
    for channel in CHANNELS:
        atlas, image = shown_data(viewer, f"light1/{channel}")
        if channel == "shadow_map.depth":
            drawn = alone[channel].shape[0] // POINT.shadow_map_divisor
            alone[channel] = alone[channel][:drawn, :drawn]
        side = alone[channel].shape[0]
        assert atlas.shape[:2] == (2 * side, 3 * side), channel
        faces = [atlas[r * side:(r + 1) * side, c * side:(c + 1) * side]
                 for c in range(3) for r in range(2)]  # CUBE_FACES order: +X −X +Y −Y +Z −Z
        # the renderer's texture holds the last face (−Z) after the frame
        assert np.array_equal(faces[5], alone[channel]), channel
        distinct = {faces[i].tobytes() for i in range(6)}
        assert len(distinct) == 6, channel  # six different faces, not one repeated
        np.testing.assert_array_equal(image, debug_view(channel, atlas)[..., :3])


@pytest.mark.gpu
def test_a_light_captured_among_others_is_the_light_alone(make_viewer, renderer, scene):
    """The capture happens right after the chosen light's views: the point light's six faces
    shown in the three-light frame equal those of a frame of the point light alone."""
    viewer = make_viewer()
    together, _ = shown_data(viewer, "light1/shadow_map.depth")
    key(viewer, "1")
    key(viewer, "o")  # spot off
    key(viewer, "3")
    key(viewer, "o")  # sun off: the point light alone
    assert viewer.lights.enabled == [False, True, False]
    alone, _ = shown_data(viewer, "light1/shadow_map.depth")
    assert np.array_equal(together, alone)


@pytest.mark.gpu
def test_toggling_a_light_off_equals_rendering_without_it(make_viewer, renderer, scene):
    viewer = make_viewer()
    spot, point, sun = scene.lights
    all_three = viewer.draw().copy()
    np.testing.assert_array_equal(all_three, renderer.render(scene, lights=[spot, point, sun]).image)
    key(viewer, "2")
    assert viewer.lights.selected == 1
    key(viewer, "o")
    assert viewer.lights.enabled == [True, False, True]
    without_point = viewer.draw().copy()
    np.testing.assert_array_equal(without_point, renderer.render(scene, lights=[spot, sun]).image)
    assert not np.array_equal(without_point, all_three)  # the point light did light the box
    assert "off" in viewer.status and "bulb" in viewer.status
    # its debug views are not offered while it is off
    assert not [v for v in viewer.available_light_views() if v.startswith("light1/")]
    key(viewer, "o")
    np.testing.assert_array_equal(viewer.draw(), all_three)
    # every light off: a black frame, not an error
    for number in "123":
        key(viewer, number)
        key(viewer, "o")
    assert not any(viewer.lights.enabled)
    assert viewer.draw().max() == 0


@pytest.mark.gpu
def test_cycling_covers_every_light_and_names_it(make_viewer, renderer, scene):
    viewer = make_viewer()
    seen = []
    for _ in range(40):
        key(viewer, "b")
        if viewer.view == "final":
            break
        seen.append(viewer.view)
        index = int(viewer.view[len("light"):].split("/")[0])
        assert viewer.lights.selected == index  # the shown light is the selected one
    assert viewer.view == "final"
    assert seen == [f"light{i}/{c}" for i in range(3) for c in CHANNELS]
    # backwards from final: the last light's shadow map; the HUD names light and view
    key(viewer, "B", "Shift")
    assert viewer.view == "light2/shadow_map.depth"
    viewer.draw()
    lines = viewer.hud_lines(timings=False)
    assert any(ln.startswith('view: light 3 directional "sun": shadow_map.depth') for ln in lines), lines
    assert any(ln.startswith('light 3 directional "sun" of 3, on') for ln in lines), lines
    viewer.set_view("light1/rsm.flux")
    viewer.draw()
    assert any("faces +X +Y +Z over -X -Y -Z" in ln for ln in viewer.hud_lines(False))

    # a light beyond the IL budget has no RSM (it casts no indirect light): only its shadow map
    viewer.set_view("final")
    renderer.configure(max_il_lights=1)
    views = viewer.available_light_views()
    assert views == ["final", *[f"light0/{c}" for c in CHANNELS], "light1/shadow_map.depth",
                     "light2/shadow_map.depth"]
    renderer.configure(max_il_lights=None)
    # a light beyond the shadow budget draws no shadow map: no view of one (it would show
    # another light's)
    renderer.configure(max_shadowed_lights=2)
    assert viewer.available_light_views() == [
        "final", *[f"light{i}/{c}" for i in range(2) for c in CHANNELS],
        *[f"light2/{c}" for c in CHANNELS if c != "shadow_map.depth"]]
    renderer.configure(max_shadowed_lights=None)
    # a light switched off is skipped
    key(viewer, "1")
    key(viewer, "o")
    assert not [v for v in viewer.available_light_views() if v.startswith("light0/")]


def test_the_light_keys_move_the_selected_light_only(scene):
    """No GPU: the controllers. A point light moves but has no direction or cone; a sun only
    aims; the other lights stay as they were."""
    from wgpu_il.viewer.light_views import LightSet

    lights = LightSet(scene.lights, extent=2.0)
    spot, point, sun = scene.lights
    lights.select(1)
    ctl = lights.current
    ctl.move((0.0, 0.1, 0.0))
    ctl.aim(0.2, 0.0, (1, 0, 0), (0, 1, 0))  # nothing to aim
    ctl.step_cone(0.1)                        # no cone
    moved = ctl.light()
    assert moved.position[1] == pytest.approx(point.position[1] + 0.1)
    assert type(moved).__name__ == "PointLight" and ctl.unit == "cd"
    rendered, indices = lights.frame_lights()
    assert rendered[0] is spot and rendered[2] is sun and rendered[1] is not point
    lights.step(1)
    ctl = lights.current
    ctl.move((1.0, 0.0, 0.0))  # a directional light has no position
    assert ctl.light() is sun
    ctl.aim(math.radians(10), 0.0, (1, 0, 0), (0, 1, 0))
    assert not np.allclose(ctl.light().direction, sun.direction) and ctl.unit == "lx"
    lights.step(1)
    assert lights.selected == 0 and lights.current.light() is spot
    lights.reset()
    assert lights.frame_lights()[0] == [spot, point, sun]


class _FakeImgui:
    """Stands in for imgui_bundle.imgui in the panel's code: every widget unchanged, except
    the combo named `pick` (label, index), which returns that index as the user's choice."""

    def __init__(self, pick):
        self.pick = pick

    def __getattr__(self, name):
        def widget(*args, **kwargs):
            if name == "combo" and args and args[0] == self.pick[0]:
                return True, self.pick[1]
            if name in ("combo", "checkbox", "slider_float", "slider_angle", "slider_int",
                        "input_int", "drag_float"):
                return False, args[1]
            if name in ("button", "collapsing_header"):
                return False
            return None

        class Flags:  # imgui.TreeNodeFlags_.default_open and the like
            def __getattr__(self, _):
                return 0

        return Flags() if name.endswith("_") else widget


def test_the_panels_light_view_list_selects_the_light_it_shows(make_viewer):
    """Picking "light2/rsm.flux" in the imgui panel's light-view list showed light 2's RSM
    while the light keys and drags went on moving light 0: the b key selects the light whose
    view it shows, the panel did not."""
    from wgpu_il.viewer.hud import _panel_body

    viewer = make_viewer()
    views = viewer.available_light_views()
    target = views.index("light2/rsm.flux")
    assert viewer.lights.selected == 0
    _panel_body(viewer, _FakeImgui(("light view", target)))
    assert viewer.view == "light2/rsm.flux" and viewer.lights.selected == 2


def test_b_starts_at_the_selected_light_and_says_so(make_viewer):
    """After 3 (or j) had selected the sun, b showed light 1's RSM and selected light 1 again,
    while the status line still said the sun was selected. From the final image b now shows
    the selected light's first view and B the view before it; the status names what is shown."""
    viewer = make_viewer()
    key(viewer, "3")
    key(viewer, "b")
    assert viewer.view == "light2/rsm.flux" and viewer.lights.selected == 2
    assert viewer.status == 'selected light 3 directional "sun" of 3, on: its rsm.flux'
    key(viewer, "V", "Shift")  # back to the final image (from a light view: the buffers' cycle)
    viewer.set_view("final")
    key(viewer, "2")
    key(viewer, "B", "Shift")  # the view before light 2's first: light 1's shadow map
    assert viewer.view == "light0/shadow_map.depth" and viewer.lights.selected == 0
    assert "its shadow_map.depth" in viewer.status
    for _ in range(9):  # round the cycle: after the last view, final, then light 1 again
        key(viewer, "b")
    assert viewer.view == "final" and viewer.status.startswith("view: final")
    key(viewer, "b")
    assert viewer.view == "light0/rsm.flux"
    for n in "123":  # every light off: nothing to show, and b says why
        key(viewer, n)
        key(viewer, "o")
    viewer.set_view("final")
    key(viewer, "b")
    assert viewer.view == "final" and "no light has a debug view" in viewer.status


@pytest.mark.parametrize("number, keys, message", [
    ("2", [("ArrowLeft",), ("ArrowUp",)], 'light 2 point "bulb" shines every way: nothing to aim'),
    ("3", [("ArrowLeft", "Shift"), ("PageUp",), ("PageDown",)],
     'light 3 directional "sun" lights from a direction, from no place: nothing to move'),
    ("2", [("[",), ("]",)], 'light 2 point "bulb" has no cone'),
    ("3", [("[",)], 'light 3 directional "sun" has no cone'),
])
def test_a_light_key_the_light_has_nothing_for_says_so(make_viewer, number, keys, message):
    """A point light's arrows (aim), a sun's Shift-arrows and PgUp/PgDn (move) and either one's
    [ ] (cone) changed nothing and said nothing: keys that seemed broken. The events alone."""
    viewer = make_viewer()
    key(viewer, number)
    before = viewer.light_ctl.light()
    for name, *mods in keys:
        viewer.status = ""
        key(viewer, name, *mods)
        assert viewer.status.startswith(message), (name, viewer.status)
        assert viewer.light_ctl.light() is before  # nothing changed
    # the wheel and the drags say the same
    viewer.status = ""
    viewer.handle_event({"event_type": "wheel", "dy": 100, "modifiers": ("Control",)})
    assert viewer.status.endswith("has no cone: [ ] and Ctrl-wheel set a spot light's")
    drag_mode = ("Alt",) if "move" in message else ("Control",)
    viewer.status = ""
    for event in ({"event_type": "pointer_down", "x": 5, "y": 5, "button": 1},
                  {"event_type": "pointer_move", "x": 25, "y": 9, "buttons": (1,)}):
        viewer.handle_event({**event, "modifiers": drag_mode})
    if "cone" not in message:
        assert viewer.status.startswith(message), viewer.status
    # what the light has still works, silently
    viewer.status = ""
    key(viewer, "." if "cone" in message else ("PageUp" if "aim" in message else "ArrowLeft"))
    assert viewer.light_ctl.light() is not before and viewer.status == ""


def test_a_light_key_for_a_light_that_is_off_says_it_is_off(make_viewer):
    """The selected light switched off (cornell_lamp's added spot starts so): the arrows, the
    cone and intensity keys changed it with nothing to see and nothing said. The change is kept
    and the status line says the light is off."""
    viewer = make_viewer()
    key(viewer, "o")
    for name, *mods in [("ArrowLeft",), ("PageUp",), ("[",), (".",)]:
        viewer.status = ""
        before = viewer.light_ctl.light()
        key(viewer, name, *mods)
        assert viewer.status.startswith("light 1 spot"), (name, viewer.status)
        assert viewer.status.endswith("is off (o switches it on): the change is kept"), name
        assert viewer.light_ctl.light() is not before  # kept
    key(viewer, "o")
    viewer.status = ""
    key(viewer, ".")
    assert viewer.status == ""  # on: the change shows, nothing to say
