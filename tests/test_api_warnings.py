"""The project's warnings name the user's line, whichever path inside the package raises them
(API audit 14): a warning raised while frames()' generator recorded a frame (the camera's
aspect, the light budget, a scene lit by nothing) pointed into wgpu_il/frame/loop.py, since
each call site counted its own fixed `stacklevel`; they all go through core.messages.warn now."""

from __future__ import annotations

import warnings

import pytest

from wgpu_il import Camera
from wgpu_il.frame.loop import FrameLoop, FrameRequest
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


@pytest.mark.gpu
def test_a_budget_warning_made_an_error_refuses_every_such_frame(gpu):
    """With warnings made errors, the first render() over the light budget raised, and the
    second, of the same lights, rendered without a word: BudgetWarning remembered the budget
    as said before saying it."""
    from wgpu_il import Renderer, WgpuIlWarning

    renderer, scene = Renderer(32, 24, **dict(BASE, max_il_lights=1)), builtin_scene("cornell4")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(2):  # the same lights: the same plan and budget (LightPlans)
            with pytest.raises(WgpuIlWarning, match="max_il_lights"):
                renderer.render(scene, buffers=())


def test_warn_counts_the_package_frames_of_any_depth():
    """core.messages.warn from two and from four package frames deep both name this line."""
    from wgpu_il.core import numeric  # any package module: its frames are the package's
    from wgpu_il.core.messages import warn

    def nested(depth):
        # package frames, as compiled into a package file: each calls the next
        code = compile("def f(n, warn):\n    return warn('deep') if n == 0 else f(n - 1, warn)\n",
                       numeric.__file__, "exec")
        space = {}
        exec(code, space)
        return lambda: space["f"](depth, warn)

    for depth in (0, 3):
        assert [f for f, _ in _caught(nested(depth))] == [__file__]


def test_a_warning_in_a_thread_names_a_package_line_not_the_thread_machinerys():
    """From a thread whose only frames outside the package are the thread's machinery (the
    batch's writer threads: output.files.publish's hard-link warning), the warning named
    concurrent/futures/thread.py:58 or threading.py:982, lines that say nothing of it; now the
    outermost package frame. A user's function run in a thread is still the line named."""
    import concurrent.futures
    import threading

    from wgpu_il.core import numeric
    from wgpu_il.core.messages import warn

    code = compile("def f(text, warn):\n    return warn(text)\n", numeric.__file__, "exec")
    space = {}
    exec(code, space)
    in_package = space["f"]

    def in_pool():
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            pool.submit(in_package, "pool", warn).result()

    def in_thread(target, args):
        thread = threading.Thread(target=target, args=args)
        thread.start()
        thread.join()

    def users_own():
        in_package("user's", warn)  # this line: the user's frame in the thread

    assert [f for f, _ in _caught(in_pool)] == [numeric.__file__]
    assert [f for f, _ in _caught(lambda: in_thread(in_package, ("thread", warn)))] == [
        numeric.__file__]
    assert [f for f, _ in _caught(lambda: in_thread(users_own, ()))] == [__file__]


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


def test_every_warning_of_the_package_goes_through_messages_warn():
    """A `warnings.warn` of the package's own points into the package, not at the caller's line,
    and its category is not WgpuIlWarning: three such came back in this session's merges of
    branches written before core.messages.warn. Only core/messages.py may call it (and showwarning-style
    hooks that print, not raise, are not calls of it)."""
    import ast
    from pathlib import Path

    package = Path(__file__).resolve().parent.parent / "wgpu_il"
    found = []
    for path in sorted(package.rglob("*.py")):
        if path.relative_to(package).as_posix() == "core/messages.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "warn" and isinstance(node.func.value, ast.Name)
                    and node.func.value.id == "warnings"):
                found.append(f"{path.relative_to(package)}:{node.lineno}")
    assert not found, f"warnings.warn outside core/messages.py (use messages.warn): {found}"
