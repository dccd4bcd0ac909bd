"""One uniform buffer with dynamic offsets (wgpu_il/gpu/uniforms.py, issue 14 "Cheaper recording"):
the slot arithmetic, one write a frame (none when nothing changed), growth in the middle of a
frame, and the renderer's caches against fresh renderers when settings, size, camera, light or
scene change between frames."""

import dataclasses

import numpy as np
import pytest

from wgpu_il.gpu.bindings import Group, Texture, Uniform
from wgpu_il.gpu.layouts import CAMERA, TONEMAP_PARAMS
from wgpu_il.gpu.uniforms import SLOT_ALIGNMENT, FrameUniforms, Packed
from wgpu_il.scene import Camera, PointLight
from wgpu_il.scenes.builtins import make_cornell, make_cornell_lamp, make_occluder

#: shadows pinned off (the default "auto" traces the grid): the cache test turns them on as a change
SMALL = dict(rsm_size=32, kernel=5, shadows="off")


def test_dynamic_declarations():
    """A dynamic uniform's layout entry asks for a dynamic offset; the group lists its dynamic
    bindings in binding order (the order of set_bind_group's offsets); a struct named by type
    alone needs its binding size."""
    group = Group((Texture("t"), Uniform("b", CAMERA, dynamic=True), Uniform("a", TONEMAP_PARAMS),
                   Uniform("c", TONEMAP_PARAMS, dynamic=True)), "g")
    assert group.dynamic == ("b", "c")
    assert Uniform("b", CAMERA, dynamic=True).entry()["buffer"]["has_dynamic_offset"] is True
    assert Uniform("a", CAMERA).entry()["buffer"]["has_dynamic_offset"] is False
    assert Uniform("l", "LightUniforms", dynamic=True, size=160).binding_size == 160
    with pytest.raises(ValueError, match="give its size"):
        Uniform("l", "LightUniforms", dynamic=True)


def test_packed_repacks_only_on_a_new_key():
    calls = []
    packed = Packed()

    def make(v):
        calls.append(v)
        return np.array([v], np.float32)

    a = packed((1,), lambda: make(1.0))
    assert packed((1,), lambda: make(2.0)) is a and calls == [1.0]
    assert packed((2,), lambda: make(2.0)) == np.float32(2.0).tobytes() and calls == [1.0, 2.0]


@pytest.mark.gpu
def test_slots_writes_and_growth(gpu):
    """Slots are 256-byte aligned (or the device's larger alignment), identical bytes share one,
    rewind re-adds at the same offsets, a frame is one write_buffer and an unchanged frame none;
    a frame that outgrows the buffer mid-way writes the old buffer's part too (commands recorded
    before the growth bind it) and binds a new generation. Read back, both hold the slots."""
    d = gpu.device
    u = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
    align = u.alignment
    assert align >= SLOT_ALIGNMENT and align % int(d.limits["min-uniform-buffer-offset-alignment"]) == 0
    a, b, c = (np.full(n, v, np.float32).tobytes() for n, v in ((52, 1.0), (4, 2.0), (4, 3.0)))
    u.begin()
    assert [u.add(a), u.add(b), u.add(a)] == [0, align, 0]
    mark = u.mark()
    old, generation = u.buffer, u.generation
    assert u.add(c) == 2 * align  # beyond the initial two slots: a new buffer
    assert u.generation != generation and u.capacity == 4 * align and u.buffer is not old
    u.flush(d.queue)
    assert u.writes == 2  # the new buffer and the old one's part
    for buffer, slots in ((u.buffer, (a, b, c)), (old, (a, b))):
        raw = d.queue.read_buffer(buffer)
        for i, slot in enumerate(slots):
            assert raw[i * align:i * align + len(slot)] == slot
    for _ in range(3):  # the same frame again: same offsets, no write
        u.begin()
        assert [u.add(a), u.add(b)] == [0, align]
        u.rewind(mark)
        assert u.add(c) == 2 * align
        u.flush(d.queue)
    assert u.writes == 2
    u.begin()
    u.add(a)
    u.add(c)
    u.flush(d.queue)
    assert u.writes == 3  # changed: one write
    # after the frame (a tool recording one pass): known bytes find their slot, new ones are
    # written at once
    assert u.add(c) == align and u.writes == 3
    assert u.add(b) == 2 * align and u.writes == 4
    assert d.queue.read_buffer(u.buffer)[2 * align:2 * align + len(b)] == b


def _moved_camera(scene, dx):
    cam = scene.camera
    return Camera.look_at(cam.position + np.array([dx, 0.02, 0.0]), cam.position + cam.forward,
                          yfov_degrees=np.degrees(cam.yfov))


@pytest.mark.gpu
def test_add_slots_adds_a_recorded_frames_slots_at_their_offsets(gpu):
    """add_slots (a replayed frame's params, frame/replay.py) leaves the uniforms as the same
    add()s one by one do, and adds nothing where one of them would not land at its recorded
    offset: a slot already there (add would share it), another start, past the capacity."""
    d = gpu.device
    raws = [np.full(n, v, np.float32).tobytes() for n, v in ((52, 1.0), (4, 2.0), (70, 3.0))]
    one = FrameUniforms(d, initial_bytes=8 * SLOT_ALIGNMENT)
    one.begin()
    one.add(raws[0])
    mark = one.mark()
    offsets = [one.add(raw) for raw in raws[1:]]
    slots = one.slots_since(mark)
    assert [o for _, o in slots] == offsets
    bulk = FrameUniforms(d, initial_bytes=8 * SLOT_ALIGNMENT)
    bulk.begin()
    bulk.add(raws[0])
    assert bulk.add_slots(slots)
    assert bulk.data == one.data and bulk.slots_since(mark) == slots
    assert bulk.end_of(bulk.mark()) == one.end_of(one.mark())
    assert bulk.add(raws[2]) == offsets[-1]  # found, as add() finds its own
    for first in ([], [raws[1]], [raws[0], raws[2]]):  # another start; a slot there already
        other = FrameUniforms(d, initial_bytes=8 * SLOT_ALIGNMENT)
        other.begin()
        for raw in first:
            other.add(raw)
        before = bytes(other.data)
        assert not other.add_slots(slots) and bytes(other.data) == before
    small = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)  # the last slot past it
    small.begin()
    small.add(raws[0])
    assert not small.add_slots(slots) and small.mark() == 1


def test_one_uniform_write_a_frame_and_none_when_still():
    """A still frame writes no uniform at all; a moving camera (or light) one write_buffer a
    frame, however many passes have params."""
    from wgpu_il import Renderer

    scene = make_cornell()
    r = Renderer(24, 16, **{**SMALL, "shadows": "grid"})
    r.render(scene, buffers=(), read_image=False)
    writes = r.uniforms.writes
    for _ in range(3):
        r.render(scene, buffers=(), read_image=False)
    assert r.uniforms.writes == writes
    for i in range(3):
        r.render(scene, _moved_camera(scene, 0.01 * (i + 1)), buffers=(), read_image=False)
    assert r.uniforms.writes == writes + 3


def _same(a, b, what):
    np.testing.assert_array_equal(a.color, b.color, err_msg=what)
    np.testing.assert_array_equal(a.image, b.image, err_msg=what)


@pytest.mark.gpu
@pytest.mark.filterwarnings("ignore:max_shadowed_lights")
def test_caches_follow_changes_between_frames():
    """One renderer taken through a sequence of changes (settings that change pass params,
    pipelines or the frame's passes, the image size, the camera, the light, the light count,
    another scene), rendering after each, gives bit for bit what a fresh renderer gives for the
    same frame: no packed params, bind group, bundle, texture set or light view is kept past the
    change that invalidates it. Consecutive frames differ, so a stale cache would show."""
    from wgpu_il import Renderer

    scene, other, lamp = make_cornell(), make_occluder(), make_cornell_lamp()
    light = scene.light
    second = dataclasses.replace(light, position=light.position + np.array([-0.2, -0.1, 0.1]),
                                 intensity=0.5 * light.intensity, name="second")
    point = PointLight(position=np.array([0.1, 0.45, 0.1]), intensity=0.5)
    moved = dataclasses.replace(light, position=light.position + np.array([0.1, 0.0, 0.0]))
    steps = [  # (what, settings changed, size, scene, camera, lights)
        ("defaults", {}, (24, 16), scene, None, None),
        ("exposure", {"exposure": 1.0}, (24, 16), scene, None, None),
        ("tonemap", {"tonemap": "reinhard"}, (24, 16), scene, None, None),
        ("d_min", {"d_min": 0.2}, (24, 16), scene, None, None),
        ("grid shadows", {"shadows": "grid"}, (24, 16), scene, None, None),
        ("kernel il", {"il": "kernel"}, (24, 16), scene, None, None),
        ("resized", {}, (32, 24), scene, None, None),
        ("camera", {}, (32, 24), scene, _moved_camera(scene, 0.05), None),
        ("light", {}, (32, 24), scene, None, [moved]),
        ("point light too", {}, (32, 24), scene, None, [moved, point]),
        ("one light again", {}, (32, 24), scene, None, [light]),
        ("other scene", {}, (32, 24), other, None, None),
        ("traced direct", {"direct_shadows": "traced"}, (32, 24), scene, None, None),
        # (a first temporal frame has no history: as without it, so the camera moves too)
        ("temporal", {"temporal": 0.5}, (32, 24), scene, _moved_camera(scene, 0.08), None),
        ("shadows off", {"shadows": "off", "temporal": 0.0}, (32, 24), scene, None, None),
        # the newcomers on the same uniforms: a light over the shadow budget (UnshadowedDirectPass
        # at its view's offset), the emissive view's passes, a light map per light view
        ("shadow budget", {"shadows": "grid", "max_shadowed_lights": 1}, (32, 24), scene, None,
         [moved, point]),
        ("emitters", {}, (32, 24), lamp, None, None),
        ("light map per view", {"shadows": "lightmap", "max_shadowed_lights": None,
                                "lightmap_size": 64}, (32, 24), scene, None, [light, second]),
    ]
    kept = Renderer(24, 16, **SMALL)
    settings = dict(SMALL)
    previous = None
    for what, changes, size, sc, camera, lights in steps:
        settings.update(changes)
        kept.configure(width=size[0], height=size[1], **changes)
        got = kept.render(sc, camera, lights=lights, buffers=())
        fresh = Renderer(*size, **settings).render(sc, camera, lights=lights, buffers=())
        _same(got, fresh, what)
        if previous is not None:
            assert not (np.array_equal(got.color, previous.color)
                        and np.array_equal(got.image, previous.image)), f"{what}: no change"
        previous = got


@pytest.mark.gpu
def test_growth_at_every_slot_keeps_the_image():
    """The uniform buffer outgrown at each slot of a frame in turn (it starts k slots big, for
    every k up to the frame's slot count): every pass adds its slots before it binds, so the
    frame is the one of a renderer that never grows."""
    from wgpu_il import Renderer

    scene = make_cornell()
    expected = Renderer(24, 16, **{**SMALL, "shadows": "grid"}).render(scene, buffers=())
    r = Renderer(24, 16, **{**SMALL, "shadows": "grid"})
    slots = len(r.uniforms.data) // r.uniforms.alignment if r.render(scene, buffers=()) else 0
    assert slots >= 10  # camera, light, and the params of ten passes or more (some shared)
    for k in range(1, slots + 1):
        r.uniforms = FrameUniforms(r.device, initial_bytes=k * SLOT_ALIGNMENT)
        _same(r.render(scene, buffers=()), expected, f"grown at slot {k}")


@pytest.mark.gpu
def test_growth_in_the_middle_of_a_frame_keeps_the_image():
    """A renderer whose uniform buffer starts at one slot grows it while recording (the light
    views, then the passes' params: several generations in one frame) and still gives the
    frames of a renderer that never grows, single light and seven light views, pipelined too."""
    from wgpu_il import Renderer

    scene = make_cornell()
    point = PointLight(position=np.array([0.1, 0.45, 0.1]), intensity=0.5)
    for lights in ([scene.light], [scene.light, point]):
        normal = Renderer(24, 16, **{**SMALL, "shadows": "grid"})
        tiny = Renderer(24, 16, **{**SMALL, "shadows": "grid"})
        tiny.uniforms = FrameUniforms(tiny.device, initial_bytes=1)
        expected = normal.render(scene, lights=lights, buffers=())
        _same(tiny.render(scene, lights=lights, buffers=()), expected, f"{len(lights)} lights")
        # from one slot: grown at least twice within the frame (256 → 512 → 1024 bytes …)
        assert tiny.uniforms.capacity >= 4 * tiny.uniforms.alignment
        requests = [(_moved_camera(scene, 0.01 * i), lights) for i in range(3)]
        want = [normal.render(scene, c, lights=ls, buffers=()) for c, ls in requests]
        piped = Renderer(24, 16, **{**SMALL, "shadows": "grid"})
        piped.uniforms = FrameUniforms(piped.device, initial_bytes=1)
        got = list(piped.frames(scene, requests))
        assert len(got) == len(want)
        for a, b in zip(got, want):
            _same(a, b, "pipelined")


@pytest.mark.gpu
@pytest.mark.filterwarnings("ignore:max_shadowed_lights")
def test_growth_with_the_emissive_view_and_an_unshadowed_light():
    """From one slot, grown while recording a frame with the emissive meshes' view (its gather,
    upsampling, blocked IL and blur on their own param slots) and, with a light over the
    `max_shadowed_lights` budget (its direct light at its view's offset; the emissive meshes,
    the budget's last light, then untraced), the frame of a renderer that never grows."""
    from wgpu_il import Renderer

    lamp = make_cornell_lamp()
    lights = [PointLight(position=np.array([0.1, 0.45, 0.1]), intensity=0.5),
              PointLight(position=np.array([-0.2, 0.3, 0.0]), intensity=0.3)]
    kw = dict(SMALL, shadows="grid", max_shadowed_lights=1, emissive_vpls=16)
    normal = Renderer(24, 16, **kw)
    tiny = Renderer(24, 16, **kw)
    tiny.uniforms = FrameUniforms(tiny.device, initial_bytes=1)
    expected = normal.render(lamp, lights=lights, buffers=())
    assert expected.stats["emissive_vpls"] == 16
    # the two point lights and the emissive meshes, one of them shadowed
    assert (expected.stats["lights"], expected.stats["shadowed_lights"]) == (3, 1)
    _same(tiny.render(lamp, lights=lights, buffers=()), expected, "emissive + unshadowed")
    assert tiny.uniforms.capacity >= 4 * tiny.uniforms.alignment
    for r in (normal, tiny):  # every light traced: the emissive trace and blur's slots too
        r.configure(max_shadowed_lights=None)
    tiny.uniforms = FrameUniforms(tiny.device, initial_bytes=1)  # from one slot again
    expected = normal.render(lamp, lights=lights, buffers=())
    assert expected.stats["shadowed_lights"] == 3
    _same(tiny.render(lamp, lights=lights, buffers=()), expected, "emissive traced")
