"""One Renderer reused across many scenes, as a notebook or a dataset script does (API audit
13): what a frame caches must neither grow with the number of scenes nor be found again by a
later scene that happens to reuse a freed object's id."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from wgpu_il import Camera, Material, Mesh, Scene, SpotLight


def _emitter_scene(emissive) -> Scene:
    quad = Mesh("quad", np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32),
                np.array([[0, 1, 2], [0, 2, 3]]))
    return Scene([quad], [Material("lamp", emissive=emissive)],
                 [Camera.look_at((0, 0, 2), (0, 0, 0))],
                 [SpotLight.look_at((0, 0, 1.5), (0, 0, 0), intensity=0.0)])


@pytest.fixture()
def renderer(gpu):
    from wgpu_il import Renderer

    return Renderer(32, 24, il="off", shadows="off", rsm_size=32, kernel=3)


def test_a_cached_bind_group_keeps_what_it_binds(renderer):
    """The composite pass binds each scene's emission buffer and kept its bind groups by the
    buffers' ids alone: once a scene was freed, the next scene's buffer could take its id and
    be drawn with the freed scene's bind group (a fresh red emitter came out green, the colour
    of a scene rendered before it; 2 of 40 alternating scenes on lavapipe). The cache now holds
    the resources it binds, so no id it is keyed by can be reused."""
    red = _emitter_scene((1, 0, 0))
    renderer.render(red, buffers=())
    emission = weakref.ref(renderer.gpu_scene.emission)
    renderer.render(_emitter_scene((0, 1, 0)), buffers=())
    del red
    gc.collect()
    assert emission() is not None  # alive while a bind group keyed by its id is cached
    colour = renderer.render(_emitter_scene((1, 0, 0)), buffers=()).color[12, 16]
    np.testing.assert_allclose(colour, [1, 0, 0])


def test_scenes_rendered_one_after_another_leave_a_bounded_cache(renderer):
    """30 scenes through one renderer kept 30 composite bind groups (and the emission buffers
    they bind) until the image size changed."""
    from wgpu_il.passes.base import BIND_GROUPS_KEPT

    for i in range(BIND_GROUPS_KEPT + 6):
        frame = renderer.render(_emitter_scene((1, 0, 0) if i % 2 else (0, 1, 0)), buffers=())
        np.testing.assert_allclose(frame.color[12, 16], (1, 0, 0) if i % 2 else (0, 1, 0))
    assert len(renderer.passes["composite"]._bind_groups) <= BIND_GROUPS_KEPT


def test_a_camera_aspect_the_image_does_not_have_is_said_once(renderer, recwarn):
    """Camera(aspect=2) rendered at 32×24 framed as aspect None does, without a word (API audit
    13; the CLI said it of a file camera, the Python API did not): one warning naming the size
    that frames it, at the caller's line, once per aspect and image size."""
    import warnings

    from wgpu_il.frame.view_uniforms import CameraAspectWarning
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    camera = scene.camera
    wide = Camera(camera.world_from_camera, camera.yfov, aspect=2.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):
            renderer.render(scene, camera=wide, buffers=())
        renderer.render(scene, camera=Camera(camera.world_from_camera, camera.yfov, aspect=4 / 3),
                        buffers=())  # the image's own: nothing to say
    assert [str(w.message) for w in caught] == [
        "the camera's aspect 2 is not the image's 32×24 (1.333): the image keeps the camera's "
        "vertical field of view and shows less at the sides than the camera frames; a 48×24 "
        "image frames it as the camera does (Renderer.resize; in a batch spec, its width and "
        "height)"]
    assert caught[0].category is CameraAspectWarning and caught[0].filename == __file__
    renderer.resize(48, 24)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        renderer.render(scene, camera=wide, buffers=())


def test_the_light_budget_warning_names_the_callers_line(gpu):
    """It named render()'s own line in renderer.py ("ctx, passes = self.begin_frame(...)"),
    not the caller's, as the other frame warnings do (API audit 13)."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    renderer = Renderer(32, 24, il="kernel", shadows="off", rsm_size=32, kernel=3, max_il_lights=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        renderer.render(builtin_scene("cornell4"), buffers=())
    assert [w.filename for w in caught] == [__file__], [str(w.message) for w in caught]
    assert "lit directly only" in str(caught[0].message)


def _held_without_cycles(make):
    """What `make()` leaves alive once dropped, counted with the cyclic collector off (as it is
    between its rare full passes): the GPU objects a reference cycle keeps."""
    from wgpu import diagnostics

    gc.collect()
    gc.disable()
    try:
        before = diagnostics.object_counts.get_dict()
        make()
        after = diagnostics.object_counts.get_dict()
    finally:
        gc.enable()
        gc.collect()
    return {kind: after[kind]["count"] - before[kind]["count"]
            for kind in ("Texture", "Buffer") if after[kind]["count"] != before[kind]["count"]}


def test_a_deleted_renderer_frees_its_gpu_memory_without_the_cyclic_collector(gpu):
    """`del renderer` freed none of its textures until Python's cyclic collector ran: the
    renderer held a bound method of itself (ViewStructures), and each frame's context listed
    itself among its light views (API audit 13: 4 renderers of 256², 72 MB after their del)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")

    def render_and_drop():
        renderer = Renderer(64, 48, rsm_size=32, kernel=3, shadows="grid")
        renderer.render(scene, buffers=())
        del renderer

    render_and_drop()  # the shaders' and pipelines' caches, made once per process
    assert _held_without_cycles(render_and_drop) == {}


def test_a_sequence_of_scenes_keeps_only_the_current_ones_gpu_copy(renderer):
    """Each replaced scene's GPU copy (vertex buffers, material textures) stayed alive until the
    cyclic collector ran: GpuScene and its NearGeometry held each other (13 of 60 scenes were
    still held in a run through one renderer)."""
    from wgpu_il.gpu.scene import GpuScene

    def scenes():
        for _ in range(6):
            renderer.render(_emitter_scene((1, 0, 0)), buffers=())

    renderer.render(_emitter_scene((1, 0, 0)), buffers=())
    held = _held_without_cycles(scenes)
    # one small buffer a scene stays, on purpose: the composite's cached bind groups keep the
    # emission buffers they bind (at most BIND_GROUPS_KEPT: the first test above)
    assert held.get("Texture", 0) == 0 and held.get("Buffer", 0) <= 6, held
    gc.disable()
    try:
        scenes()
        assert sum(isinstance(o, GpuScene) for o in gc.get_objects()) == 1
    finally:
        gc.enable()


def test_a_renderer_used_from_two_threads_renders_each_frame_whole(gpu):
    """Two threads rendering two cameras with one Renderer (render() in one, frames() in the
    other) got each other's frames now and then, without a word (2 of 30 images wrong on
    lavapipe, API audit 14): a frame is prepared in the renderer's shared uniforms, textures
    and packed views. Its methods now hold the renderer's lock (core.threads.serialized): every
    frame is the one its thread asked for."""
    import threading

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    renderer = Renderer(32, 24, il="kernel", shadows="off", rsm_size=32, kernel=3)
    scene = builtin_scene("cornell")
    cameras = [scene.camera, Camera.look_at((0.3, 0.5, 1.5), (0, 0.4, 0))]
    expected = [renderer.render(scene, camera=c, buffers=()).color for c in cameras]
    wrong, errors, rounds = [], [], 20

    def by_render():
        for i in range(rounds):
            if not np.array_equal(renderer.render(scene, camera=cameras[0], buffers=()).color,
                                  expected[0]):
                wrong.append(("render", i))

    def by_frames():
        for i, frame in enumerate(renderer.frames(scene, [(cameras[1], None)] * rounds, depth=2)):
            if not np.array_equal(frame.color, expected[1]):
                wrong.append(("frames", i))

    def run(work):
        try:
            work()
        except Exception as e:  # noqa: BLE001 - reported by the assertion below
            errors.append(repr(e))

    threads = [threading.Thread(target=run, args=(work,)) for work in (by_render, by_frames)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and wrong == [], (errors, wrong)


@pytest.mark.parametrize("lights", [1, 2])  # the single-light frame's hooks, the light loop's
def test_a_light_view_hook_that_waits_for_the_renderer_is_an_error_not_a_deadlock(
        gpu, monkeypatch, lights):
    """A light-view hook runs inside the frame with the renderer's lock held: one that waited
    for another thread using the renderer waited for ever (that thread waited for the lock),
    which the docs only warned of. That thread now raises one WgpuIlError line once the hook
    has held the lock past HOOK_WAIT_S, the hook goes on and the frame ends; a use of the
    renderer from inside the hook itself is refused in one line (it began a frame inside the
    frame being encoded)."""
    import copy
    import threading

    from wgpu_il import Renderer
    from wgpu_il.core import threads
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.scenes.builtins import builtin_scene

    monkeypatch.setattr(threads, "HOOK_WAIT_S", 0.3)
    renderer = Renderer(32, 24, il="kernel", shadows="off", rsm_size=32, kernel=3)
    scene = builtin_scene("cornell")
    if lights == 2:
        scene.lights.append(copy.deepcopy(scene.light))  # a second view: the light loop
    expected = renderer.render(scene, buffers=()).color
    errors, waited = [], []

    def other():
        try:
            renderer.render(scene, buffers=())
        except WgpuIlError as e:
            errors.append(str(e))

    def waits_for_a_thread(encoder, ctx):
        if waited:
            return
        thread = threading.Thread(target=other)
        thread.start()
        thread.join(timeout=20)  # without the error: 20 s, and the thread still waiting
        waited.append(thread.is_alive())

    renderer.light_view_hooks.append(waits_for_a_thread)
    frame = renderer.render(scene, buffers=())
    assert waited == [False] and np.array_equal(frame.color, expected), waited
    assert len(errors) == 1 and errors[0].startswith("waited 0.3 s for this Renderer while a "
                                                     "light-view hook"), errors
    assert "deadlock" in errors[0] and "\n" not in errors[0]

    def uses_the_renderer(encoder, ctx):
        renderer.configure(kernel=5)

    renderer.light_view_hooks[:] = [uses_the_renderer]
    with pytest.raises(WgpuIlError, match=r"^Renderer\.configure\(\) called from a light-view hook"):
        renderer.render(scene, buffers=())
    renderer.light_view_hooks.clear()
    assert renderer.settings.kernel == 3
    np.testing.assert_array_equal(renderer.render(scene, buffers=()).color, expected)


def test_close_frees_the_gpu_memory_and_any_later_call_says_it_was_closed(gpu):
    """A renderer held its textures and buffers until the garbage collector came for it, with no
    way to free them while a name (a notebook's `r`, a list of renderers) still held it (API
    audit 14). close() frees them now; every later call is one WgpuIlError line."""
    from wgpu import diagnostics

    from wgpu_il import Renderer
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")

    def counts():
        gc.collect()
        now = diagnostics.object_counts.get_dict()
        return {kind: now[kind]["count"] for kind in ("Texture", "Buffer")}

    before = counts()
    renderer = Renderer(64, 48, rsm_size=32, kernel=3, shadows="grid")
    renderer.render(scene, buffers=())
    pending = renderer.frames(scene, [None] * 3, depth=2)
    next(pending)
    assert counts()["Texture"] > before["Texture"]
    renderer.close()
    del pending  # its ring's read-back buffers are the loop's
    assert counts() == before  # the renderer itself still held
    closed = r"^this Renderer was closed \(Renderer\.close\(\)\): make a new Renderer$"
    for call in (lambda: renderer.render(scene), lambda: renderer.frames(scene, [None]),
                 lambda: renderer.configure(kernel=5), lambda: renderer.resize(32, 24),
                 lambda: renderer.buffer_names(scene), lambda: renderer.gpu_scene,
                 lambda: renderer.passes,
                 lambda: setattr(renderer, "settings", renderer.settings.replace(kernel=5))):
        with pytest.raises(WgpuIlError, match=closed):
            call()
    renderer.close()  # a second close does nothing
    assert renderer.settings.width == 64  # what it was made with, still to read
    with Renderer(32, 24, rsm_size=32, kernel=3, shadows="off") as scoped:
        assert scoped.render(scene, buffers=()).color.shape == (24, 32, 3)
    with pytest.raises(WgpuIlError, match=closed):
        scoped.render(scene)
    assert counts() == before


def test_a_sequence_closed_or_its_renderer_closed_frees_its_frames_in_flight_at_once(gpu):
    """A frame in flight's pending map held its read-back buffer (wgpu-py keeps each unresolved
    promise, its handler the buffer) until the GPU finished it: a frames() generator closed
    mid-way, or a renderer closed with one still held, freed that buffer at some later moment
    (the test above passed only because its slow gc.collect() gave the map time to finish; with
    gc.freeze() it failed every time), and the ring's buffers stayed while the generator was
    held. Counted here at once, the collector off: nothing may wait for it or for the GPU."""
    from wgpu import diagnostics

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    def buffers():
        return diagnostics.object_counts.get_dict()["Buffer"]["count"]

    scene = builtin_scene("cornell")
    gc.collect()
    before = buffers()
    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    renderer.render(scene, buffers=())
    frames = renderer.frames(scene, [None] * 4, depth=2)  # a warm-up: what frames() keeps
    next(frames)
    frames.close()
    gc.collect()
    own = buffers()  # the renderer's own
    gc.disable()
    try:
        frames = renderer.frames(scene, [None] * 4, depth=2)
        next(frames)  # frame 1 in flight, its map pending
        assert buffers() == own + 2  # the ring's two slots
        frames.close()
        assert buffers() == own
        held = renderer.frames(scene, [None] * 4, depth=2)
        next(held)
        renderer.close()  # with `held` still held: its ring freed too
        assert buffers() == before
    finally:
        gc.enable()


def test_a_sequence_in_flight_when_its_renderer_closes_says_so(gpu):
    from wgpu_il import Renderer
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.scenes.builtins import builtin_scene

    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    frames = renderer.frames(builtin_scene("cornell"), [None] * 4, depth=2)
    next(frames)
    renderer.close()
    with pytest.raises(WgpuIlError, match=r"^this Renderer was closed"):
        next(frames)


def test_a_renderer_pickled_or_copied_is_one_line_naming_what_to_do(gpu, capfd):
    """pickle.dumps(renderer) (a multiprocessing pool's argument) and copy.deepcopy of an object
    holding one reached the device's cffi handles ("cannot pickle '_cffi_backend._CDataBase'
    object"), then the half-made adapter copies' finalizers printed "Exception ignored"
    tracebacks (API audit 14)."""
    import copy
    import pickle

    from wgpu_il import Renderer

    renderer = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    for call in (pickle.dumps, copy.deepcopy, copy.copy):
        with pytest.raises(TypeError, match=r"^a Renderer holds GPU objects: it cannot be pickled "
                                            r"or copied; make one where it is used \(Renderer\("
                                            r"\*\*vars\(renderer\.settings\)\)"):
            call(renderer)
    gc.collect()
    assert "Exception ignored" not in capfd.readouterr().err
    assert Renderer(**vars(renderer.settings)).settings == renderer.settings
