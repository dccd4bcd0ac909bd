"""The project's warnings name the user's line, whichever path inside the package raises them
(API audit 14): a warning raised while frames()' generator recorded a frame (the camera's
aspect, the light budget, a scene lit by nothing) pointed into wgpu_il/frameloop.py, since
each call site counted its own fixed `stacklevel`; they all go through messages.warn now."""

from __future__ import annotations

import warnings

import pytest

from wgpu_il import Camera
from wgpu_il.frameloop import FrameLoop, FrameRequest
from wgpu_il.scenes.builtins import builtin_scene

BASE = dict(il="kernel", shadows="off", rsm_size=32, kernel=3)


@pytest.fixture(scope="module")
def renderer(gpu):
    from wgpu_il import Renderer

    return Renderer(32, 24, **BASE)


def _caught(call):
    """The warnings `call()` raises, each as (filename, message); each is the package's own
    category (WgpuIlWarning: filtered by it, since `module=` now names the caller's)."""
    from wgpu_il import WgpuIlWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    assert caught, "no warning was raised"
    assert all(issubclass(w.category, WgpuIlWarning) for w in caught), caught
    return [(w.filename, str(w.message)) for w in caught]


def _wide(scene):
    """The scene's camera with an aspect of 2, said of a 32×24 image (CameraAspectWarning)."""
    camera = scene.camera
    return Camera(camera.world_from_camera, camera.yfov, aspect=2.0)


def _unlit():
    """cornell_lamp (lit by its emitting lamp alone) with il="off": its emitters light nothing."""
    return builtin_scene("cornell_lamp")


CALLS = {
    "render: camera aspect": lambda r: r.render(builtin_scene("cornell"),
                                                camera=_wide(builtin_scene("cornell")),
                                                buffers=()),
    "frames: camera aspect": lambda r: list(r.frames(builtin_scene("cornell"),
                                                     [(_wide(builtin_scene("cornell")), None)])),
    "frames: FrameRequest, depth 1": lambda r: [f for f in r.frames(
        builtin_scene("cornell"), [FrameRequest(camera=_wide(builtin_scene("cornell")))],
        depth=1)],
    "frames: the light budget": lambda r: list(r.frames(builtin_scene("cornell4"), [None, None])),
    "render: the light budget": lambda r: r.render(builtin_scene("cornell4"), buffers=()),
    "frames: a scene its emitters cannot light": lambda r: list(r.frames(_unlit(), [None])),
    "render: a scene its emitters cannot light": lambda r: r.render(_unlit(), buffers=()),
}


@pytest.mark.gpu
@pytest.mark.parametrize("path", list(CALLS))
def test_a_frame_warning_names_the_callers_line(gpu, path):
    from wgpu_il import Renderer

    # a fresh renderer: each says a camera's aspect or a budget once
    settings = dict(BASE, max_il_lights=1) if "budget" in path else dict(BASE)
    if "emitters" in path:
        settings["il"] = "off"
    renderer = Renderer(32, 24, **settings)
    caught = _caught(lambda: CALLS[path](renderer))
    assert [f for f, _ in caught] == [__file__] * len(caught), caught


@pytest.mark.gpu
def test_a_frame_loops_warning_names_the_line_that_submits(gpu):
    """FrameLoop.submit (the viewer's and bench's loop) from the caller's own line too."""
    from wgpu_il import Renderer

    loop = FrameLoop(Renderer(32, 24, **BASE), depth=2)
    scene = builtin_scene("cornell")
    caught = _caught(lambda: loop.submit(scene, FrameRequest(camera=_wide(scene))))
    loop.drain()
    assert [f for f, _ in caught] == [__file__], caught


def test_a_loader_warning_names_the_load_scene_line(tmp_path):
    """The OBJ loader's "only faces are drawn" from load_scene's caller, not from obj.py."""
    from wgpu_il import load_scene

    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nl 1 2\n")
    caught = _caught(lambda: load_scene(path))
    assert [f for f, _ in caught] == [__file__], caught
    assert "only faces are drawn" in caught[0][1]


def test_warn_counts_the_package_frames_of_any_depth():
    """messages.warn from two and from four package frames deep both name this line."""
    from wgpu_il import numeric  # any package module: its frames are the package's
    from wgpu_il.messages import warn

    def nested(depth):
        # package frames, as compiled into a package file: each calls the next
        code = compile("def f(n, warn):\n    return warn('deep') if n == 0 else f(n - 1, warn)\n",
                       numeric.__file__, "exec")
        space = {}
        exec(code, space)
        return lambda: space["f"](depth, warn)

    for depth in (0, 3):
        assert [f for f, _ in _caught(nested(depth))] == [__file__]


def test_the_packages_warnings_are_filtered_by_their_category(tmp_path):
    """All of them pointed at the caller's line, `warnings.filterwarnings(module="wgpu_il")`
    no longer reaches them: their category does."""
    from wgpu_il import WgpuIlWarning, load_scene

    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nl 1 2\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", WgpuIlWarning)
        load_scene(path)  # "only faces are drawn": ignored, not raised
