"""The Python API's call arguments of the wrong type get one line naming the fix at the call
(audit 11, E): render("cornell") ended in "'str' object has no attribute 'camera'",
camera="front" in vars() of frame/view_uniforms.py, lights=<one light> in "'SpotLight' object is
not iterable", buffers="rsm.flux" was read as the buffers 'r', 's', 'm', ..., and a frames()
request of the wrong shape in "not enough values to unpack"."""

from __future__ import annotations

import numpy as np
import pytest

from wgpu_il.errors import SceneError, SettingsError
from wgpu_il.frame.loop import FrameRequest
from wgpu_il.scenes.builtins import builtin_scene
from wgpu_il.scenes.load import load_scene


@pytest.fixture(scope="module")
def renderer(gpu):
    from wgpu_il import Renderer

    return Renderer(32, 24, il="kernel", shadows="off", rsm_size=32, kernel=3)


@pytest.fixture(scope="module")
def cornell():
    return builtin_scene("cornell")


def _with_lights(scene, lights):
    scene = builtin_scene(scene.name)
    scene.lights[:] = lights
    return scene


@pytest.mark.parametrize("call, error, match", [
    (lambda r, s: r.render("cornell"), SceneError,
     r"^render\(\) takes a wgpu_il\.Scene, got str: load it first, scene = "
     r"wgpu_il\.load_scene\('cornell'\)$"),
    (lambda r, s: r.render(None), SceneError, r"^render\(\) takes a wgpu_il\.Scene, got NoneType$"),
    (lambda r, s: r.buffer_names("cornell"), SceneError, r"^buffer_names\(\) takes a wgpu_il\.Scene"),
    (lambda r, s: r.frames("cornell", [None]), SceneError, r"^frames\(\) takes a wgpu_il\.Scene"),
    # a str is one of the scene's cameras by name (scenes/cameras.py): cornell's has none
    (lambda r, s: r.render(s, camera="front"), SettingsError,
     r"^camera='front': scene 'cornell' has 1 camera and none is named 'front': 0 \(no name\); "
     r"or pass a Camera \(Camera\.look_at\(eye, target\)\)$"),
    (lambda r, s: r.render(s, camera=2.5), SceneError,
     r"^camera= must be a wgpu_il\.Camera \(Camera\.look_at\(eye, target\)\) or a scene "
     r"camera's name or index, got float$"),
    (lambda r, s: r.render(s, lights=s.lights[0]), SceneError,
     r"^lights= takes a list of lights, got one SpotLight: pass light=\.\.\. for one light"),
    (lambda r, s: r.render(s, buffers=None), SettingsError,
     r"^buffers must be 'all', a buffer name or a list of names"),
    (lambda r, s: r.render(s, buffers=[1]), SettingsError, r"^buffers must be 'all'"),
    (lambda r, s: r.frames(s, None), SettingsError, r"^frames\(\) takes an iterable of requests"),
    (lambda r, s: r.frames(s, [None], depth=2.5), SettingsError,
     r"^frames in flight \(depth\) must be an integer in 1\.\.8 \(2 or 3 keep a GPU fed\), got 2\.5$"),
    (lambda r, s: r.frames(s, [None], depth="3"), SettingsError, r"must be an integer in 1..8 "
                                                                 r"\(2 or 3 keep a GPU fed\), got '3'"),
    (lambda r, s: r.frames(s, [None], depth=0), SettingsError, r"must be an integer in 1..8 .*, got 0"),
    # review19: depth=10**6 of an endless stream grew without bound, never yielding a frame
    (lambda r, s: r.frames(s, [None], depth=10 ** 6), SettingsError, r"in 1..8 .*, got 1000000$"),
    (lambda r, s: list(r.frames(s, [{}])), SettingsError,
     r"^each frames\(\) request must be a FrameRequest, a \(camera, light\) pair or None"),
    (lambda r, s: list(r.frames(s, [s.lights[0]])), SettingsError, r"^each frames\(\) request"),
    (lambda r, s: load_scene("cornell", lights=s.lights[0]), SceneError,
     r"^lights= takes a list of lights, got one SpotLight"),
    (lambda r, s: r.render(s, read_image="no"), SettingsError,  # read the image back
     r"^read_image must be True or False, got 'no'$"),
    (lambda r, s: r.frames(s, [None], read_image=None), SettingsError, r"^read_image must be"),
    # None among the lights was dropped: the frame rendered short of a light, without a word
    (lambda r, s: r.render(s, lights=[s.light, None]), SceneError,
     r"^lights= holds None at index 1: pass lights, or leave light= and lights= out"),
    (lambda r, s: r.render(s, light=[None]), SceneError, r"^lights= holds None at index 0"),
    # API audit 13: "scene 'cornell' has no light", of a scene with a light
    (lambda r, s: r.render(s, lights=[], buffers=()), SceneError,
     r"^lights=\[\] is empty and scene 'cornell' has no emitting meshes to light it: pass "
     r"lights=\[SpotLight\(\.\.\.\), \.\.\.\], or leave lights= out for the scene's own$"),
    (lambda r, s: list(r.frames(s, [FrameRequest(lights=())])), SceneError, r"^lights=\[\] is empty"),
    (lambda r, s: r.render(_with_lights(s, [None]), buffers=()),
     SceneError, r"^scene 'cornell''s lights holds None at index 0"),
    (lambda r, s: s.set_node_transform("floor", np.eye(4)), SceneError,  # "it has []"
     r"^scene 'cornell' has no node hierarchy \(only glTF files have one\); move its mesh with "
     r"scene\.mesh\('floor'\)\.transform$"),
])
def test_a_wrong_argument_is_one_line_at_the_call(renderer, cornell, call, error, match):
    with pytest.raises(error, match=match):
        call(renderer, cornell)


@pytest.mark.parametrize("what, value", [("lights", "light"), ("lights", None),
                                         ("meshes", "mesh"), ("materials", None),
                                         ("cameras", "camera")])
def test_a_scene_list_assigned_one_object_is_named(renderer, what, value):
    """scene.lights = light (or None, or the same of meshes, materials, cameras), assigned after
    the Scene was made, was a raw TypeError at the frame ("'SpotLight' object is not
    iterable", "'Camera' object is not subscriptable")."""
    scene = builtin_scene("cornell")
    one = {"light": scene.lights[0], "mesh": scene.meshes[0], "camera": scene.cameras[0]}
    setattr(scene, what, one.get(value))
    kind = type(one.get(value)).__name__
    with pytest.raises(SceneError, match=rf"^scene 'cornell': scene\.{what} must be a list "
                                         rf"\(scene\.{what} = \[.*, \.\.\.\]\), got {kind}$"):
        renderer.render(scene, buffers=())


def test_a_scene_holding_a_wrong_object_is_named(renderer):
    """The light plan reads the materials before the upload checks them."""
    scene = builtin_scene("cornell")
    scene.materials.append("x")
    with pytest.raises(SceneError, match=r"^scene 'cornell': materials\[3\] must be a "
                                         r"wgpu_il\.Material, got str$"):
        renderer.render(scene, buffers=())
    scene = builtin_scene("cornell")
    scene.cameras[0] = "x"
    with pytest.raises(SceneError, match=r"^the camera of scene 'cornell' must be a wgpu_il\.Camera"):
        renderer.render(scene, buffers=())


def test_a_frame_requests_prepare_must_return_a_pair(renderer, cornell):
    from wgpu_il.frame.loop import FrameRequest

    with pytest.raises(SettingsError, match=r"^a FrameRequest's prepare\(scene\) must return None "
                                            r"or a \(camera, light\) pair, got 'x'$"):
        list(renderer.frames(cornell, [FrameRequest(prepare=lambda s: "x")]))
    with pytest.raises(SceneError, match=r"^lights= takes a list of lights"):
        list(renderer.frames(cornell, [FrameRequest(lights=cornell.lights[0])]))


def test_one_buffer_name_as_a_string_is_that_buffer(renderer, cornell):
    """As the CLI's --buffer NAME: render(scene, buffers="rsm.flux")."""
    one = renderer.render(cornell, buffers="rsm.flux")
    assert sorted(one.buffers) == ["rsm.flux"]
    listed = renderer.render(cornell, buffers=["rsm.flux"])
    np.testing.assert_array_equal(one.buffers["rsm.flux"], listed.buffers["rsm.flux"])
    frame, = renderer.frames(cornell, [None], buffers="rsm.flux")
    np.testing.assert_array_equal(frame.buffers["rsm.flux"], listed.buffers["rsm.flux"])


def test_a_numpy_array_of_buffer_names_is_a_list_of_names(renderer, cornell):
    """buffers=np.array(names) (names picked with numpy, a pandas column) met `== "all"`
    elementwise: a raw "The truth value of an array ... is ambiguous" ValueError, from render()
    and frames() alike; the names are the frame's plain str keys."""
    names = np.array(["rsm.flux", "direct"])
    frame = renderer.render(cornell, buffers=names)
    assert sorted(frame.buffers) == ["direct", "rsm.flux"]
    assert {type(k) for k in frame.buffers} == {str}
    piped, = renderer.frames(cornell, [None], buffers=names)
    assert sorted(piped.buffers) == ["direct", "rsm.flux"]
    assert renderer.render(cornell, buffers=np.array([], dtype=str)).buffers == {}


def test_requests_of_every_documented_form_and_a_numpy_depth_render(renderer, cornell):
    frames = list(renderer.frames(cornell, [None, (None, None), (cornell.camera, cornell.lights)],
                                  depth=np.int64(2)))
    assert len(frames) == 3
    for f in frames[1:]:
        np.testing.assert_array_equal(f.color, frames[0].color)


@pytest.mark.parametrize("value", [None, 42, ""])
def test_load_scene_of_no_path_or_name_is_one_line(value):
    """pathlib's "expected str, bytes or os.PathLike object, not NoneType"; "" was the current
    folder: "scene file '.' is not a regular file"."""
    with pytest.raises(SceneError, match=r"^load_scene\(\) takes a scene file's path or a built-in "
                                         r"scene's name \(atrium, cornell, .*\), got "):
        load_scene(value)


@pytest.mark.parametrize("options, match", [
    ({"frames_in_flight": 0}, r"^frames_in_flight must be 'auto' or an integer in 1\.\.8, got 0$"),  # was 1
    ({"frames_in_flight": "x"}, r"^frames_in_flight must be 'auto' or an integer in 1\.\.8, got 'x'$"),
    ({"frames_in_flight": 9}, r"^frames_in_flight must be 'auto' or an integer in 1\.\.8, got 9$"),
    ({"renderer": "x"}, r"^renderer must be a wgpu_il\.Renderer \(or None: a new one\), got str$"),
    ({"size": (32,)}, r"^size must be \(width, height\) in whole pixels ≥ 1, got \(32,\)$"),
    ({"size": "ab"}, r"^size must be \(width, height\) in whole pixels ≥ 1, got 'ab'$"),
    ({"screenshot_dir": 123}, r"^screenshot_dir must be a folder's path, got 123$"),
])
def test_viewer_options_of_the_wrong_type_are_one_line(gpu, options, match):
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.viewer import Viewer

    with pytest.raises(WgpuIlError, match=match):
        Viewer(None, "cornell", **{"size": (32, 24), **options}, rsm_size=32, kernel=3)


def test_a_scene_given_for_the_viewers_canvas_is_one_line(gpu, cornell):
    """Viewer(scene, camera="Top") (the README's own example) took the scene for the canvas:
    "'Scene' object has no attribute 'get_wgpu_context'" (an AttributeError, from inside);
    width= and height= (render settings, as Renderer takes them) met the size the viewer
    gives Renderer(): "Renderer.__init__() got multiple values for argument 'width'"."""
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.viewer import Viewer

    first = r"^Viewer's first argument is the canvas \(a rendercanvas canvas, or None to run " \
            r"headless\), got {}: pass the scene after it, Viewer\(canvas, scene, \.\.\.\), or as scene=$"
    for canvas, what in ((cornell, "a Scene"), ("cornell", "'cornell'"), (3, "int")):
        with pytest.raises(WgpuIlError, match=first.format(what)):
            Viewer(canvas, camera=0, size=(32, 24), rsm_size=32, kernel=3)
    with pytest.raises(WgpuIlError, match=r"^Viewer takes its size as size=\(width, height\) "
                                          r"\(headless; a canvas has its own\), not width= or height=$"):
        Viewer(None, cornell, width=32, height=24)
    viewer = Viewer(None, scene=cornell, camera=0, size=(32, 24), rsm_size=32, kernel=3,
                    hud="off", render_scale=1)  # as the README says: the scene after the canvas
    assert viewer.draw().shape == (24, 32, 3)


def test_export_gltf_arguments_are_one_line(tmp_path, cornell):
    """export_gltf("cornell", ...) was "'str' object has no attribute 'name'", a path of None
    a TypeError from pathlib."""
    from wgpu_il.scenes.export import export_gltf

    with pytest.raises(SceneError, match=r"^export_gltf\(\) takes a wgpu_il\.Scene, got str: "
                                         r"load it first"):
        export_gltf("cornell", tmp_path / "x.glb")
    with pytest.raises(SceneError, match=r"^export_gltf\(\) writes to a path \(a str or "
                                         r"Path\), got NoneType$"):
        export_gltf(cornell, None)
    assert list(tmp_path.iterdir()) == []


def test_no_lights_in_a_scene_of_emitters_is_the_emitters_frame(renderer):
    """lights=[] where the scene's emitters light it stays a frame of those alone, as a scene
    without lights renders (the error above is for a scene that nothing would light)."""
    lamp = builtin_scene("cornell_lamp")
    without = builtin_scene("cornell_lamp")
    without.lights.clear()
    np.testing.assert_array_equal(renderer.render(lamp, lights=[], buffers=()).color,
                                  renderer.render(without, buffers=()).color)


def test_a_frame_and_a_mesh_show_as_one_line(renderer, cornell):
    """Their dataclass reprs printed every array: a 64×48 frame with its buffers was 71 KB in
    1,686 lines, cornell's Scene 9 KB (API audit 13: a list of frames in a notebook drowned)."""
    frame = renderer.render(cornell, buffers=["direct", "rsm.flux"])
    text = repr(frame)
    assert "\n" not in text and text.startswith("Frame(32×24, buffers=[direct, rsm.flux]")
    assert "\n" not in repr(renderer.render(cornell)) and len(repr(renderer.render(cornell))) < 300
    assert repr(renderer.render(cornell, buffers=(), read_image=False)).startswith(
        "Frame(no image, buffers=[]")
    assert repr(cornell.meshes[0]) == "Mesh('floor', 4 vertices, 2 triangles, material=0)"
    assert len(repr(cornell)) < 3000


def test_a_renderer_too_large_for_the_memory_budget_is_refused_as_the_cli_refuses_it(
        gpu, monkeypatch):
    """The command line checks the frame against the memory budget before allocating; the
    Python API did not, so Renderer(16384, 16384) on lavapipe (GPU memory: the host's) ended in
    the OOM killer (API audit 13)."""
    from wgpu_il import Renderer
    from wgpu_il.core.limits import ResourceLimitError

    monkeypatch.setenv("WGPU_IL_MEMORY_BUDGET_MB", "64")
    with pytest.raises(ResourceLimitError, match=r"^a 4000×4000 frame with a 32² RSM needs "
                                                 r"2,929\.8 MiB, beyond the memory budget of 64\.0 "
                                                 r"MiB .*; lower the width and height, rsm_size or "
                                                 r"shadow_map_size$"):
        Renderer(4000, 4000, rsm_size=32, kernel=3)
    small = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    with pytest.raises(ResourceLimitError, match="beyond the memory budget"):
        small.resize(4000, 4000)
    assert (small.settings.width, small.settings.height) == (32, 24)  # unchanged, still renders
    assert small.render(builtin_scene("cornell"), buffers=()).color.shape == (24, 32, 3)


@pytest.fixture
def memory(monkeypatch):
    """The memory probes set by the test (bytes), not this machine's: set(total=, available=)."""
    from wgpu_il.core import limits

    monkeypatch.delenv(limits.BUDGET_ENV, raising=False)

    def set_memory(total, available):
        monkeypatch.setattr(limits, "_total_memory", lambda: total)
        monkeypatch.setattr(limits, "_available_memory", lambda: available)

    return set_memory


def test_settings_beyond_the_memory_free_now_are_a_warning_at_the_callers_line(gpu, memory):
    """configure()/resize() compared the frame's estimate with the memory *available now*: a
    settings change was refused under a moment's memory pressure, one that would fit once it
    passed (API audit 14). Now: beyond what is free, a warning (at the caller's line), and
    the settings change."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.core.limits import MemoryPressureWarning

    memory(total=64 << 30, available=300 << 10)
    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")  # 0.26 MiB: nothing said
    for change in (lambda: renderer.resize(64, 48), lambda: renderer.configure(rsm_size=128),
                   lambda: Renderer(64, 48, rsm_size=32, kernel=3, shadows="off")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            change()
        assert [(w.category, w.filename) for w in caught] == [(MemoryPressureWarning, __file__)]
        assert str(caught[0].message).endswith(
            " MiB of memory available now: it may swap or be ended by the OOM killer (free memory "
            "first, or render a smaller frame or RSM)")
    assert (renderer.settings.width, renderer.settings.rsm_size) == (64, 128)
    renderer.settings = renderer.settings.replace(width=32, height=24, rsm_size=32)
    with warnings.catch_warnings(record=True) as caught:  # assigned: the same rule
        warnings.simplefilter("always")
        renderer.settings = renderer.settings.replace(width=64, height=48)
    assert [(w.category, w.filename) for w in caught] == [(MemoryPressureWarning, __file__)]


def test_settings_beyond_the_machines_memory_are_refused(gpu, memory):
    from wgpu_il import Renderer
    from wgpu_il.core.limits import ResourceLimitError

    memory(total=100 << 20, available=100 << 20)  # a budget of half: 50 MiB
    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    with pytest.raises(ResourceLimitError, match=r"^a 4000×4000 frame with a 32² RSM needs "
                                                 r"2,929\.8 MiB, beyond the memory budget of "
                                                 r"50\.0 MiB"):
        renderer.resize(4000, 4000)
    assert (renderer.settings.width, renderer.settings.height) == (32, 24)


def test_the_command_line_holds_the_frame_to_the_same_rule(gpu, memory, tmp_path, capsys):
    """The CLI checks its options with the same check_render_memory: a warning under memory
    pressure (and the image written), an error beyond the machine's memory."""
    from wgpu_il.cli import main

    out = tmp_path / "c.png"
    args = ["render", "cornell", "-o", str(out), "--width", "32", "--height", "24",
            "--rsm-size", "32", "--kernel", "3", "--shadows", "off"]
    memory(total=64 << 30, available=64 << 10)
    assert main(args) == 0 and out.exists()
    err = capsys.readouterr().err
    assert err.startswith("wgpu-il: warning: a 32×24 frame with a 32² RSM needs up to 0.3 MiB, "
                          "more than the 0.1 MiB of memory available now") and err.count("\n") == 1
    out.unlink()
    memory(total=256 << 10, available=256 << 10)
    assert main(args) == 1 and not out.exists()
    err = capsys.readouterr().err
    assert err.startswith("wgpu-il: error: a 32×24 frame with a 32² RSM needs 0.3 MiB, beyond the "
                          "memory budget of 0.1 MiB") and err.count("\n") == 1


def test_the_command_line_says_memory_pressure_once_as_memory_falls(gpu, memory, tmp_path,
                                                                     capsys, monkeypatch):
    """The CLI checks its options, loads the scene, then Renderer() checks its settings: the
    memory available had fallen between the two (the scene loaded), so the warning's text
    differed ("2.0 MiB available", then "1.8 MiB") and cli_session's once-each printed both."""
    import itertools

    from wgpu_il.cli import main
    from wgpu_il.core import limits

    memory(total=64 << 30, available=None)
    falling = itertools.count()
    monkeypatch.setattr(limits, "_available_memory", lambda: max(250 - 100 * next(falling), 50) << 10)
    out = tmp_path / "c.png"
    assert main(["render", "cornell", "-o", str(out), "--width", "32", "--height", "24",
                 "--rsm-size", "32", "--kernel", "3", "--shadows", "off"]) == 0
    err = capsys.readouterr().err
    assert next(falling) > 2  # checked more than once, each time with less free
    assert err.startswith("wgpu-il: warning: a 32×24 frame with a 32² RSM needs up to 0.3 MiB, "
                          "more than the 0.2 MiB") and err.count("\n") == 1, err


def test_a_scene_on_the_gpu_is_held_to_the_same_rule(gpu, memory):
    """The scene's GPU copy was checked against half the memory available now (a render
    refused under a moment's pressure): now refused beyond the machine, a warning beyond what
    is free, as a frame's settings are."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.core.limits import MemoryPressureWarning, ResourceLimitError

    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")  # this machine's memory
    memory(total=64 << 30, available=1 << 10)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert renderer.render(builtin_scene("cornell"), buffers=()).color.shape == (24, 32, 3)
    assert [(w.category, w.filename) for w in caught] == [(MemoryPressureWarning, __file__)]
    assert str(caught[0].message).startswith("scene 'cornell' (34 triangles) on the GPU needs up "
                                             "to ")
    memory(total=8 << 10, available=8 << 10)
    with pytest.raises(ResourceLimitError, match=r"^scene 'cornell' \(34 triangles\) on the GPU "
                                                 r"needs .*, beyond the memory budget of 0\.0 MiB"):
        renderer.render(builtin_scene("cornell"), buffers=())


def test_a_budget_set_is_the_rule_whatever_is_free(gpu, memory, monkeypatch):
    import warnings

    from wgpu_il import Renderer

    memory(total=64 << 30, available=1 << 10)
    monkeypatch.setenv("WGPU_IL_MEMORY_BUDGET_MB", "64")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Renderer(32, 24, rsm_size=32, kernel=3, shadows="off").resize(64, 48)


def test_settings_assigned_are_checked_as_configure_checks_them(gpu, monkeypatch):
    """`renderer.settings = dataclasses.replace(renderer.settings, ...)` skipped the GPU's limits
    and the memory budget that configure() and resize() check (a 4000² frame allocated), and
    `renderer.settings = None` failed deep inside the next frame (API audit 14)."""
    import dataclasses

    from wgpu_il import Renderer
    from wgpu_il.core.limits import ResourceLimitError

    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    before = renderer.settings
    with pytest.raises(SettingsError, match=r"^settings must be a RenderSettings, got NoneType: "
                                            r"change them with renderer\.configure\(name=value"):
        renderer.settings = None
    monkeypatch.setenv("WGPU_IL_MEMORY_BUDGET_MB", "64")
    with pytest.raises(ResourceLimitError, match="a 4000×4000 frame .* beyond the memory budget"):
        renderer.settings = dataclasses.replace(before, width=4000, height=4000)
    assert renderer.settings is before
    renderer.settings = dataclasses.replace(before, width=16, height=12)
    assert renderer.render(builtin_scene("cornell"), buffers=()).color.shape == (12, 16, 3)


def test_the_lazy_names_are_listed_for_completion():
    """Renderer, Frame and RenderSettings are imported on first use (the GPU side lazily), and
    dir(wgpu_il), which a notebook's completion reads, did not list them (API audit 13)."""
    import wgpu_il

    assert {"Renderer", "Frame", "RenderSettings", "load_scene", "Mesh"} <= set(dir(wgpu_il))
    assert all(hasattr(wgpu_il, name) for name in wgpu_il.__all__)


def test_load_scene_takes_a_list_for_light_as_render_does(cornell):
    """render(light=[A, B]) renders both; load_scene("cornell", light=[A, B]) refused the list
    as a light of type list (API audit 13)."""
    from wgpu_il import PointLight

    a, b = cornell.light, PointLight((0.1, 0.3, 0.0), intensity=0.1)
    scene = load_scene("cornell", light=[a, b])
    assert scene.lights[:2] == [a, b] and len(scene.lights) == 3
    assert load_scene("cornell", light=(b,)).lights[0] is b


def test_frame_buffers_are_as_frames_docstring_says(renderer, cornell):
    """Frame.buffers had no word on their dtypes and shapes (API audit 14): the docstring now
    says them, and this holds every buffer of a frame to it."""
    from wgpu_il import Frame, Renderer

    assert "uint8 RGBA" in Frame.__doc__ and "float32 with C = 4" in Frame.__doc__
    grid = Renderer(32, 24, il="kernel", shadows="grid", rsm_size=32, kernel=3, grid=8)
    for frame in (renderer.render(cornell), grid.render(cornell)):
        for name, array in frame.buffers.items():
            assert array.ndim == 3 and array.flags.writeable, name
            if name == "display":
                assert array.dtype == np.uint8 and array.shape == (24, 32, 4)
                assert (array[..., 3] == 255).all() and (array[..., :3] == frame.image).all()
            elif name == "grid.occupancy":
                assert array.dtype == np.uint32 and array.shape == (8, 8, 8)
            else:
                assert array.dtype == np.float32, name
                assert array.shape[2] == (1 if name.endswith(".depth") else 4), name
        assert np.array_equal(frame.buffers["hdr"][..., :3], frame.color)
        assert frame.buffers["rsm.flux"].shape == (32, 32, 4)


def test_a_frame_and_a_scene_pickle_and_the_scene_renders_again(renderer, cornell):
    """What the README says travels to another process (a dataset's worker): a Frame whole, a
    Scene that renders as the original (its meshes own read-only arrays: core.arrays.own_array)."""
    import pickle

    frame = renderer.render(cornell, buffers=["rsm.flux"])
    back = pickle.loads(pickle.dumps(frame))
    assert np.array_equal(back.color, frame.color) and back.stats == frame.stats
    assert np.array_equal(back.buffers["rsm.flux"], frame.buffers["rsm.flux"])
    scene = pickle.loads(pickle.dumps(cornell))
    assert np.array_equal(renderer.render(scene, buffers=()).color, frame.color)


def test_frames_compare_by_identity_so_lists_of_them_work(renderer, cornell):
    """`frame in frames` and `frames.index(frame)` raised numpy's "truth value of an array ...
    is ambiguous" (the dataclass == compared their images), and a Frame could be no set member
    (API audit 14): compared by identity now, as the scene's objects are."""
    frames = list(renderer.frames(cornell, [None, None], buffers=()))
    assert frames.index(frames[1]) == 1 and frames[0] != frames[1] and frames[0] == frames[0]
    assert len({frames[0], frames[1]}) == 2
    assert np.array_equal(frames[0].color, frames[1].color)  # what comparing their images is


def _fake_cgroups(tmp_path, monkeypatch, cgroup_lines, files, meminfo):
    """A /proc/self/cgroup, a cgroup tree and a /proc/meminfo of the test's (limits' paths)."""
    from wgpu_il.core import limits

    (tmp_path / "cgroup").write_text("\n".join(cgroup_lines) + "\n")
    for rel, value in files.items():
        path = tmp_path / "fs" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"{value}\n")
    monkeypatch.setattr(limits, "PROC_CGROUP", str(tmp_path / "cgroup"))
    monkeypatch.setattr(limits, "CGROUP_ROOT", str(tmp_path / "fs"))
    monkeypatch.setattr(limits, "_meminfo", lambda key: meminfo[key])
    monkeypatch.delenv(limits.BUDGET_ENV, raising=False)


GIB = 1 << 30


@pytest.mark.parametrize("version", ["v2", "v1"])
def test_a_containers_memory_limit_is_its_machines_memory(tmp_path, monkeypatch, version):
    """In a container of 2 GiB on a 64 GiB host, /proc/meminfo shows the host: frames up to
    32 GiB passed the settings' check, for the OOM killer to end. The tightest limit over the
    process's cgroup and its parents is the total, and limit − usage caps what is free."""
    from wgpu_il.core import limits

    if version == "v2":
        lines = ["0::/ci/job"]
        files = {"memory.max": "max", "ci/memory.max": 2 * GIB, "ci/job/memory.max": "max",
                 "ci/job/memory.current": GIB // 2, "ci/memory.current": GIB // 2 + 1}
    else:
        lines = ["5:cpu,cpuacct:/", "4:memory:/ci/job", "0::/"]
        files = {"memory/ci/job/memory.limit_in_bytes": 2 * GIB,
                 "memory/ci/job/memory.usage_in_bytes": GIB // 2,
                 "memory/memory.limit_in_bytes": 9223372036854771712}  # v1's "no limit"
    _fake_cgroups(tmp_path, monkeypatch, lines, files,
                  {"MemTotal": 64 * GIB, "MemAvailable": 60 * GIB})
    assert limits._total_memory() == 2 * GIB
    assert limits.settings_memory_budget() <= GIB  # half of the container, not of the host
    assert limits._available_memory() in (GIB + GIB // 2, GIB + GIB // 2 - 1)
    assert limits.memory_budget() <= (GIB + GIB // 2) // 2


def test_no_cgroup_limit_leaves_the_machines_memory(tmp_path, monkeypatch):
    from wgpu_il.core import limits

    _fake_cgroups(tmp_path, monkeypatch, ["4:memory:/a", "0::/a"],
                  {"memory/a/memory.limit_in_bytes": 9223372036854771712, "a/memory.max": "max",
                   "a/memory.current": 5 * GIB},
                  {"MemTotal": 8 * GIB, "MemAvailable": 3 * GIB})
    assert limits._total_memory() == 8 * GIB and limits._available_memory() == 3 * GIB
    monkeypatch.setattr(limits, "PROC_CGROUP", str(tmp_path / "missing"))  # no cgroups at all
    assert limits._total_memory() == 8 * GIB and limits._available_memory() == 3 * GIB


def test_one_camera_or_light_as_a_request_is_one_line_naming_the_pair(renderer, cornell):
    """A Camera given for a frames() request (a (camera, light) pair) was "got Camera(world_from
    _camera=array([[ 1., 0., ..." over several lines (its matrix's repr), naming no fix; a light
    the same. Each is one line saying how to give it; anything else still shows what it was."""
    from wgpu_il import Camera

    camera = Camera.look_at((0, 1, 3), (0, 1, 0))
    for item, fix in ((camera, r"one Camera: give it as \(camera, None\), or "
                               r"FrameRequest\(camera=camera\)$"),
                      (cornell.lights[0], r"one SpotLight: give it as \(None, light\), or "
                                          r"FrameRequest\(light=light\)$"),
                      ((camera,), r"\(Camera\(world_from_camera=array\(\[\[")):
        with pytest.raises(SettingsError, match=r"^each frames\(\) request must be a "
                                                r"FrameRequest, .* got " + fix) as info:
            list(renderer.frames(cornell, [item]))
        assert "\n" not in str(info.value)
        with pytest.raises(SettingsError, match=r"^a FrameRequest's prepare\(scene\) .* got "
                                                + fix) as info:
            list(renderer.frames(cornell, [FrameRequest(prepare=lambda s, item=item: item)]))
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("camera", [1, "Top"])
def test_load_scene_camera_by_name_or_index_names_render(camera):
    """render(scene, camera=1) and camera="Top" pick a camera of the scene; load_scene(...,
    camera=1) said "camera must be a Camera, got int" without a word of where an index goes."""
    with pytest.raises(SettingsError, match=r"^load_scene\(\)'s camera= adds a camera and must be "
                                            r"a Camera \(Camera\.look_at\(eye, target\)\), got "
                                            rf"{type(camera).__name__}; to render the scene's "
                                            rf"camera {camera!r}, pass it to render\(scene, "
                                            rf"camera={camera!r}\)"):
        load_scene("cornell", camera=camera)
    with pytest.raises(SettingsError, match=r"got float$"):
        load_scene("cornell", camera=1.5)


def test_frames_gives_the_frames_before_a_bad_request_then_its_error(renderer, cornell):
    """With frames in flight, a bad third request raised before the two good frames before it
    were given: rendered, then lost. Now they come first, each as render() gives it."""
    got = []
    with pytest.raises(SettingsError, match=r"^each frames\(\) request"):
        for frame in renderer.frames(cornell, [None, None, "bad", None], depth=3):
            got.append(frame)
    assert len(got) == 2
    alone = renderer.render(cornell)
    assert all(np.array_equal(f.image, alone.image) for f in got)
    assert list(renderer.frames(cornell, [None])), "the renderer renders on after the error"
