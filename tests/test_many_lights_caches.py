"""Frames of many lights (benchmarks/many_lights.py) keep the per-light work of a frame out of
the frames whose lights did not change: the light views' list (ViewUniforms.light_views), their
uniform slots at once (FrameUniforms.add_all), the views' budget flags (LightPlan._view_flags),
the views' contexts (FrameContext.copies), the frame's other light kinds (LightPlan.other_kinds)
and the emissive view as the last one (FrameContext.emissive_context). These pin that the image
is what it was: many lights at once equal each alone summed, and a light edited between frames
(in place, numbers or arrays; or replaced by an equal copy) renders as a fresh renderer does."""

import math

import numpy as np
import pytest

from wgpu_il.gpu.uniforms import SLOT_ALIGNMENT, FrameUniforms

SMALL = dict(rsm_size=32, kernel=5, shadows="grid")


def _lights(n):
    """`n` lights of every kind (a point light every fifth: six views), deterministic."""
    from wgpu_il import DirectionalLight, PointLight, SpotLight

    rng = np.random.default_rng(7)
    out = []
    for i in range(n):
        p = rng.random(3) * [0.5, 0.4, 0.5] + [-0.25, 0.1, -0.25]  # in the box
        c = 0.5 + 0.5 * rng.random(3)
        if i % 5 == 2:
            out.append(PointLight(position=p, color=c, intensity=0.02, name=f"point{i}"))
        elif i % 5 == 4:
            out.append(DirectionalLight(direction=(rng.random() - 0.5, -1, rng.random() - 0.5),
                                        color=c, intensity=0.1, name=f"sun{i}"))
        else:
            out.append(SpotLight(position=p, direction=(rng.random() - 0.5, -1, rng.random() - 0.5), color=c,
                                 intensity=0.2, outer_cone_angle=math.radians(50),
                                 inner_cone_angle=math.radians(30), name=f"spot{i}"))
    return out


def _direct(renderer, scene, lights):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the light budget's one warning
        frame = renderer.render(scene, lights=lights, buffers=["direct", "hdr"])
    return frame.buffers["direct"][..., :3], frame


@pytest.mark.gpu
def test_many_direct_only_lights_are_the_sum_of_each_alone():
    """12 lights (3 point lights: 22 views) over both budgets: the direct light of all of them
    at once equals each one's alone, summed (each view at its own uniform slot, kind and
    flags), unshadowed beyond max_shadowed_lights as alone with max_shadowed_lights=1 is not:
    alone, each light is the first and shadowed, so the lights beyond the budget are compared
    against a renderer whose every light is unshadowed but the first."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene, lights = make_cornell(), _lights(12)
    budget = Renderer(32, 24, il="off", max_il_lights=2, max_shadowed_lights=3, **SMALL)
    together, frame = _direct(budget, scene, lights)
    assert frame.stats["lights"] == 12 and frame.stats["light_views"] == 22
    assert frame.stats["shadowed_lights"] == 3
    alone = Renderer(32, 24, il="off", **SMALL)
    # a light beyond the shadow budget: lit as the second light of a frame whose first is dark
    from wgpu_il import DirectionalLight

    dark = DirectionalLight(direction=(0, -1, 0), intensity=0.0, name="dark")
    unshadowed = Renderer(32, 24, il="off", max_shadowed_lights=1, **SMALL)
    summed, lit = np.zeros_like(together), 0
    for i, light in enumerate(lights):
        if i < 3:
            part = _direct(alone, scene, [light])[0]
        else:
            part = _direct(unshadowed, scene, [dark, light])[0]
        lit += part.max() > 0  # (a spot low by the back wall lights what the camera can't see)
        summed += part
    assert lit >= 9 and lit < 12 or lit == 12, lit  # most lights show: the test can fail
    rel = np.abs(together - summed).max() / summed.max()
    assert rel < 1e-5, rel


@pytest.mark.gpu
@pytest.mark.parametrize("edit", ["intensity", "position in place", "color in place",
                                  "equal copy", "kind", "order"])
def test_a_light_changed_between_frames_is_rendered(edit):
    """The same renderer, frame after frame of the same 9 lights, then one edited: the next frame
    is a fresh renderer's of the edited lights (the light views' list is kept only while every
    light has its values, kind and identity of the last frame)."""
    import copy

    from wgpu_il import PointLight, Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene, lights = make_cornell(), _lights(9)
    settings = dict(max_il_lights=2, max_shadowed_lights=2, **SMALL)
    r = Renderer(32, 24, **settings)
    before = [_direct(r, scene, lights)[1].buffers["hdr"] for _ in range(2)]
    np.testing.assert_array_equal(before[0], before[1])
    spot = lights[6]  # beyond both budgets: direct-only, unshadowed; it lights the floor
    if edit == "intensity":
        spot.intensity *= 4
    elif edit == "position in place":
        spot.position[1] -= 0.2  # the same array object, new values
    elif edit == "color in place":
        spot.color[:] = (1.0, 0.1, 0.1)
    elif edit == "equal copy":
        lights[6] = copy.deepcopy(spot)
    elif edit == "kind":
        lights[6] = PointLight(position=spot.position.copy(), intensity=0.5, name="now a point")
    else:
        # a spot within both budgets trades places with the point light beyond them: as many
        # views, six of them casting IL now and not one (the views' flags follow the faces)
        lights[1], lights[2] = lights[2], lights[1]
    got, frame = _direct(r, scene, lights)
    want, fresh = _direct(Renderer(32, 24, **settings), scene, lights)
    for stat in ("lights", "light_views", "il_lights", "shadowed_lights"):
        assert frame.stats[stat] == fresh.stats[stat], stat
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(frame.buffers["hdr"], fresh.buffers["hdr"])
    if edit != "equal copy":
        assert not np.array_equal(frame.buffers["hdr"], before[0])  # the edit shows


@pytest.mark.gpu
def test_the_pipelined_loop_picks_up_a_light_edited_between_frames():
    """frames(): the lights edited between two requests (the loop records frame i+1 while frame
    i is in flight) render as a fresh renderer's frame of them."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    scene.lights = _lights(8)
    settings = dict(max_il_lights=2, max_shadowed_lights=2, **SMALL)
    r = Renderer(32, 24, **settings)

    def requests():
        for i in range(4):
            if i == 2:
                scene.lights[6].intensity *= 3  # a direct-only, unshadowed light
                scene.lights[6].position[0] += 0.1
            yield None

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frames = list(r.frames(scene, requests(), buffers=["direct"]))
        want = Renderer(32, 24, **settings).render(scene, buffers=["direct"])
    np.testing.assert_array_equal(frames[1].buffers["direct"], frames[0].buffers["direct"])
    assert not np.array_equal(frames[2].buffers["direct"], frames[1].buffers["direct"])
    np.testing.assert_array_equal(frames[3].buffers["direct"], want.buffers["direct"])


def test_light_views_are_kept_only_while_every_light_is_the_same():
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.lights.kinds import light_kind

    lights = _lights(6)
    kinds = [light_kind(x) for x in lights]
    views = ViewUniforms()
    bounds = np.array([[-1, 0, -1], [1, 1, 1]], np.float32)
    first = views.light_views(lights, kinds, bounds, 32, 64)
    assert len(first) == 5 + 6
    assert views.light_views(lights, kinds, bounds, 32, 64) is first
    slots = views.light_slots(first)  # their packed uniforms, one tuple while they are kept
    assert slots == tuple(v[3] for v in first) and views.light_slots(first) is slots
    lights[0].position[0] += 0.25  # in place: the same object, new values
    moved = views.light_views(lights, kinds, bounds, 32, 64)
    assert views.light_slots(moved) == tuple(v[3] for v in moved) != slots
    assert moved is not first and moved[0][3] != first[0][3]
    assert moved[1:] == first[1:]
    assert views.light_views(lights, kinds, bounds, 32, 128) is not moved  # a new size
    import copy

    again = views.light_views(lights, kinds, bounds, 32, 128)
    twin = copy.deepcopy(lights[1])
    swapped = views.light_views([lights[0], twin, *lights[2:]], kinds, bounds, 32, 128)
    assert swapped is not again and swapped[1][0] is twin  # the views name the frame's lights
    # their slots after a light moved, where the last views' slots were never asked for
    assert views.light_views(lights, kinds, bounds, 32, 128) is views.light_views(
        lights, kinds, bounds, 32, 128)
    lights[4].direction[0] += 0.25
    moved = views.light_views(lights, kinds, bounds, 32, 128)
    assert views.light_slots(moved) == tuple(v[3] for v in moved)


def _views_of(views, lights):
    """light_views of `lights` at the test's sizes, by `views` (a ViewUniforms)."""
    from wgpu_il.lights.kinds import light_kind

    bounds = np.array([[-1, 0, -1], [1, 1, 1]], np.float32)
    return views.light_views(lights, tuple(light_kind(x) for x in lights), bounds, 32, 64)


def _edit_position_strided(lights):
    lights[0].position[1] -= 0.125  # a strided view: value_key's tobytes, no bytes join


def _strided(lights):
    lights[0].position = np.arange(9.0)[::3] * 0.01 + 0.2  # not C-contiguous
    return lights


def _edit(edit, lights, step=0):
    """`edit` made to `lights` (spot, spot, point, spot, sun, spot), `step` its how-many-th."""
    import copy

    from wgpu_il import PointLight

    spot, point = lights[1], lights[2]
    sign = -1 if step % 2 else 1  # (in place: back and forth, a frame's values again too)
    if edit == "position in place":
        spot.position[0] += 0.125 * sign
    elif edit == "direction in place":
        spot.direction[:] = spot.direction[[2, 1, 0]]
    elif edit == "colour in place":
        point.color[2] = 0.125 * (step + 1)
    elif edit == "intensity":
        spot.intensity *= 2
    elif edit == "intensity to an equal float":
        spot.intensity = float(str(spot.intensity))  # another object, the same value
    elif edit == "colour as a list":
        spot.color = [1.0, 0.25, 0.125 * (step + 1)]
    elif edit == "colour list in place":
        spot.color[1] = 0.125 * (step + 1)
    elif edit == "colour list rebound":  # a new list where a list was, then edited in place
        if step % 2:
            spot.color[0] = 0.5 / step
        else:
            spot.color = [0.75, 0.5, 0.25 / (step + 1)]
    elif edit == "position rebound":  # a new array of the same size, then edited in place
        if step % 2:
            spot.position[1] -= 0.0625
        else:
            spot.position = spot.position + 0.0625
    elif edit == "position rebound equal":
        spot.position = spot.position.copy()  # a new array, the same values
    elif edit == "position as a tuple":
        spot.position = tuple(np.add(spot.position, 0.0625 * sign))  # no array where one was
    elif edit == "position tuple of 0-d arrays in place":  # (a tuple holding arrays)
        spot.position[0][...] = spot.position[0] + 0.125 * sign
    elif edit == "a set attribute":  # (no hash: its key's dict ended in "unhashable type")
        if step:
            spot.tags.add(f"tag{step}")  # in place
        else:
            spot.tags = {"hero"}
    elif edit == "one colour of two lights in place":  # (lights[3] holds the same array)
        spot.color[0] = 0.125 * (step + 1)
    elif edit == "a light listed twice":  # (lights[-1] is lights[1] too)
        spot.position[0] += 0.125 * sign
    elif edit == "values swapped between lights":  # (back to a frame's values at each other)
        spot.__dict__, lights[3].__dict__ = lights[3].__dict__, spot.__dict__
    elif edit == "position of float32":
        spot.position = spot.position.astype(np.float32) + 0.0625 * sign  # 12 bytes, not 24
    elif edit == "two lights":
        spot.position[2] -= 0.0625
        point.color[0] = 0.25 * (step + 1)
    elif edit == "value moved to the next light":  # as many values in all, one light's fewer
        if "name" in vars(spot):
            del spot.name
            point.note = "one more"
        else:
            spot.name = "back"
            del point.note
    elif edit == "range":
        point.range = 0.75 + step
    elif edit == "name":
        spot.name = f"renamed{step}"
    elif edit == "attribute added":
        spot.note = f"new{step}"
    elif edit == "light added":
        lights.append(copy.deepcopy(lights[0]))
    elif edit == "light removed":
        del lights[3 if len(lights) > 4 else -1]
    elif edit == "reordered":
        lights[0], lights[1] = lights[1], lights[0]
    elif edit == "kind":
        lights[1] = PointLight(position=spot.position, color=spot.color, intensity=0.2)
    elif edit == "equal copy":
        lights[1] = copy.deepcopy(spot)
    else:
        _edit_position_strided(lights)


def _same_views(got, want):
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a[0] is b[0] and a[1] is b[1] and a[3] == b[3] and a[4] == b[4]
        assert np.array_equal(a[2].clip_from_world, b[2].clip_from_world) and a[2].face == b[2].face


EDITS = ["position in place", "direction in place", "colour in place", "intensity",
         "intensity to an equal float", "colour as a list", "colour list in place",
         "colour list rebound", "position rebound", "position rebound equal",
         "position as a tuple", "position tuple of 0-d arrays in place", "a set attribute",
         "one colour of two lights in place", "a light listed twice",
         "values swapped between lights", "position of float32", "two lights",
         "value moved to the next light", "range", "name", "attribute added", "light added",
         "light removed", "reordered", "kind", "equal copy", "strided position in place"]


@pytest.mark.parametrize("edit", EDITS)
def test_light_views_see_every_edit_of_a_frame_of_the_same_lights(edit):
    """The frame of the same lights (by identity) finds the lights that may have changed
    without a value_key each (ViewUniforms._Held, _follow): every edit that changes a light's
    values is still seen at the next frame, its views those of a fresh ViewUniforms, and a
    frame of nothing changed gets the same list again (also where the colour is a list, or a
    position not C-contiguous); so are the same edit again and a light moving in place in the
    frames after it (each found from what the last frame's lights held)."""
    from wgpu_il.frame.view_uniforms import ViewUniforms

    lights = _lights(6)  # spot, spot, point, spot, sun, spot
    if edit in ("colour list in place", "colour list rebound"):
        lights[1].color = [1.0, 0.5, 0.25]
    if edit == "strided position in place":
        _strided(lights)
    if edit == "position tuple of 0-d arrays in place":
        lights[1].position = tuple(map(np.array, lights[1].position))
    if edit == "one colour of two lights in place":
        lights[3].color = lights[1].color
    if edit == "a light listed twice":
        lights.append(lights[1])
    kept = ViewUniforms()
    first = _views_of(kept, lights)
    assert _views_of(kept, lights) is first and _views_of(kept, list(lights)) is first
    kept.light_slots(first)
    _edit(edit, lights)
    got, want = _views_of(kept, lights), _views_of(ViewUniforms(), lights)
    _same_views(got, want)
    if edit in ("intensity to an equal float", "name", "attribute added", "equal copy",
                "position rebound equal", "value moved to the next light", "a set attribute"):
        assert [v[3] for v in got] == [v[3] for v in first]  # nothing packed differs
    else:
        assert [v[3] for v in got] != [v[3] for v in first]  # the edit shows
    if edit in ("intensity to an equal float", "position rebound equal"):
        assert got is first  # its value_key is the last frame's (equal values)
    else:
        assert got is not first
    assert _views_of(kept, lights) is got  # and kept again from then on
    for step in range(1, 4):  # the edit again, with the first and last lights moving in place
        _edit(edit, lights, step)
        lights[0].position[1] += 0.03125
        last = lights[-1]
        (last.position if hasattr(last, "position") else last.direction)[0] -= 0.03125
        got = _views_of(kept, lights)
        _same_views(got, _views_of(ViewUniforms(), lights))
        assert kept.light_slots(got) == tuple(v[3] for v in got)  # (patched with the views)
        held = kept._held  # what the frame's lights hold now: none flagged at the next
        assert held is None or held.changed(lights, held.kinds, held.sizes)[0] == []
        assert _views_of(kept, lights) is got


def test_what_lights_hold_is_kept_from_their_second_frame_on(monkeypatch):
    """What the lights hold (_Held) is kept from the second frame of the same light objects on,
    moving or not; then a frame with one of them moved makes that light's value_key alone
    (ViewUniforms._follow), its views put in a copy of the last list, the others the same
    tuples. A frame of new light objects every frame (equal values) keeps nothing (it would
    pay for it every frame)."""
    import copy

    from wgpu_il.frame import view_uniforms
    from wgpu_il.frame.view_uniforms import ViewUniforms

    keyed = []
    value_key = view_uniforms.value_key
    monkeypatch.setattr(view_uniforms, "value_key", lambda x: keyed.append(x) or value_key(x))
    lights, kept = _lights(5), ViewUniforms()
    for _ in range(3):
        _views_of(kept, copy.deepcopy(lights))
        assert kept._held is None
    views = _views_of(kept, lights)
    assert kept._held is None
    for frame in range(4):
        lights[3].position[0] += 0.01  # moving
        keyed.clear()
        moved = _views_of(kept, lights)
        assert kept._held is not None
        if frame:  # from the third frame of these lights on: the moved light's key alone
            assert keyed == [lights[3]]
            assert [a is b for a, b in zip(moved, views)] == [v[0] is not lights[3] for v in views]
        views = moved
    keyed.clear()
    assert _views_of(kept, lights) is views and keyed == []  # still: no key at all
    for _ in range(40):  # the keys of a light's old positions are not kept without end
        lights[3].position[0] += 0.01
        _views_of(kept, lights)
    assert len(kept._lights) <= 2 * len(lights) + 16


def test_a_light_edited_to_nan_is_refused_every_frame_until_put_right():
    """A light made NaN after frames of nothing changed is refused by the next frame, and by
    every frame after while it stays NaN (nothing of the failed frame is kept as seen), and
    rendered again once its old value is back."""
    from wgpu_il.errors import SceneError
    from wgpu_il.frame.view_uniforms import ViewUniforms

    lights, kept = _lights(5), ViewUniforms()
    first = _views_of(kept, lights)
    assert _views_of(kept, lights) is first
    old = lights[3].intensity
    lights[3].intensity = float("nan")
    for _ in range(2):
        with pytest.raises(SceneError, match="not finite"):
            _views_of(kept, lights)
    lights[3].position[0] = np.inf  # in place, while refused
    lights[3].intensity = old
    with pytest.raises(SceneError, match="position is not finite"):
        _views_of(kept, lights)
    lights[3].position[0] = 0.0
    got = _views_of(kept, lights)
    assert [v[3] for v in got] == [v[3] for v in _views_of(ViewUniforms(), lights)]


def test_held_values_do_not_run_on_into_the_next_lights():
    """_Held compares the frame's values as one list: a value leaving one light's end for the
    next light's beginning (the same objects in the same order) is a change, as value_key sees
    it (one light has a value fewer); and where a light gains a value its next light loses (as
    many values in all), the light that gained it is not taken for the next (`changed`: None,
    every key made)."""
    from wgpu_il.frame.view_uniforms import _Held

    class Light:
        def __init__(self, **values):
            self.__dict__.update(values)

    moved = object()
    a, b = Light(x=1.5, y=moved), Light(z=2.5)
    held = _Held.of([a, b], ("kind", "kind"), ())
    assert held.unchanged([a, b], ("kind", "kind"), ())
    assert held.changed([a, b], ("kind", "kind"), ())[0] == []
    del a.y
    b.__dict__ = {"w": moved, "z": b.z}
    assert not held.unchanged([a, b], ("kind", "kind"), ())
    a, b = Light(p=np.zeros(3)), Light(q=np.ones(3), r=1.0)
    held = _Held.of([a, b], ("kind", "kind"), ())
    a.s = np.full(3, 2.0)  # [a: p, s | b: q] where [a: p | b: q, r] was
    del b.r
    seen = held.changed([a, b], ("kind", "kind"), ())
    assert seen is None or 0 in seen[0]
    c = Light(p=np.zeros(3), t="x")
    held = _Held.of([a, c], ("kind", "kind"), ())
    c.p[1] = 0.5  # in place, and a value of the other light rebound: each flagged
    a.s = np.full(3, 3.0)
    assert held.changed([a, c], ("kind", "kind"), ())[0] == [0, 1]


def _plan_and_views(lights, settings):
    from wgpu_il.frame.plan import LightPlan
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.scenes.builtins import make_cornell

    plan = LightPlan.of(settings, make_cornell(), lights, lambda scene: False)
    views = ViewUniforms()
    bounds = np.array([[-1, 0, -1], [1, 1, 1]], np.float32)
    return plan, views, lambda: views.light_views(plan.lights, plan.kinds, bounds, 32, 64)


_FIELDS = {n: object() for n in ("gpu", "textures", "timer", "sizes", "uniforms", "camera_view",
                                  "light_view", "frame_group")}


def _frame_context(**fields):
    from wgpu_il.passes.base import FrameContext

    return FrameContext(**{**_FIELDS, "camera_offset": 0, "light_offset": 256, **fields})


def _copied_as_before(ctx, views, offsets, plan):
    """What view_contexts made before ViewContexts: FrameContext.copies of each view's fields."""
    from wgpu_il.lights.trace_budget import view_thinning
    from wgpu_il.passes.base import shadows_on

    il, shadowed = plan._view_flags(views)
    traced = [a and b for a, b in zip(il, shadowed)] if shadows_on(ctx.settings) else [False] * len(views)
    thinning = view_thinning(ctx.settings, views, traced)
    ctx.trace_thinning = thinning[0]
    return [ctx] + ctx.copies([
        {"light": view[0], "light_kind": view[1], "projection": view[2],
         "light_offset": offsets[i], "light_index": i, "light_il": il[i],
         "light_shadowed": shadowed[i], "trace_thinning": thinning[i]}
        for i, view in enumerate(views) if i > 0])


def _same_value(x, y) -> bool:
    """The same object, or equal numbers, strings or tuples of them (ViewContexts keeps the last
    frame's of those: plan._same)."""
    plain = (int, float, bool, str, tuple, type(None))
    return x is y or (type(x) is type(y) and isinstance(x, plain) and x == y)


def _same_contexts(got, want):
    assert len(got) == len(want) and got[0] is want[0]
    for a, b in zip(got[1:], want[1:]):
        assert type(a) is type(b) and list(vars(a)) == list(vars(b))
        assert all(_same_value(x, y) for x, y in zip(vars(a).values(), vars(b).values())), [
            k for k in vars(a) if not _same_value(vars(a)[k], vars(b)[k])]


def test_view_flags_are_those_of_the_views_faces():
    """LightPlan._view_flags gives the last flags again for the same list, or another of the
    same faces (a light moved); views of other faces (as many of them) get their own, what a
    fresh plan makes, and the list of them again its own too."""
    from wgpu_il.frame.plan import LightPlan
    from wgpu_il.scenes.builtins import make_cornell
    from wgpu_il.settings import RenderSettings

    settings = RenderSettings(max_il_lights=2, max_shadowed_lights=3)
    lights = _lights(6)
    plan, _, light_views = _plan_and_views(lights, settings)
    v = light_views()
    first = plan._view_flags(v)
    assert plan._view_flags(v) is first and plan._view_flags(list(v)) is first
    lights[0].position[0] += 0.01  # moved: its view another tuple, the same face
    assert plan._view_flags(light_views()) is first
    swapped = [*v[:2], *v[8:], *v[2:8]]  # the point light's six faces last
    fresh = LightPlan.of(settings, make_cornell(), lights, lambda scene: False)
    assert plan._view_flags(swapped) == fresh._view_flags(swapped) != first
    assert plan._view_flags(swapped) == fresh._view_flags(swapped)


def test_view_contexts_of_the_last_frames_views_are_made_as_before():
    """LightPlan.view_contexts copies a frame of the same views from the last frame's
    (ViewContexts): every context is what FrameContext.copies made before, field for field (the
    same objects, in the same order), whatever of the first context changed (the camera's
    stats, the scene, a field added), a new list of new contexts every frame, and a context a
    pass changed leaves the next frame's as they were; new views, slots or settings make
    them afresh."""
    from wgpu_il.settings import RenderSettings

    settings = RenderSettings(max_il_lights=3, max_shadowed_lights=2, il="hybrid",
                              shadows="grid", trace_budget="shared")
    lights = _lights(9)
    plan, views, light_views = _plan_and_views(lights, settings)
    v = light_views()
    offsets = [256 * (i + 1) for i in range(len(v))]
    shared = dict(settings=settings, scene=object(), gpu_scene=object())
    frames = []
    for i in range(10):
        # made anew every frame: the camera's stats, equal numbers and tuples (kept: plan._same)
        fields = dict(shared, camera_stats={"camera": i}, light_count=int("1500"),
                      vpls=("rsm", int("64") * (2 if i == 6 else 1)))
        if i == 4:
            offsets = [o + 256 for o in offsets]  # the same views at other slots
        if i == 5:
            fields["light_offset"] = 0  # view 0's own fields: never the later views'
            fields["light"] = object()
        if i == 6:
            fields["scene"] = object()  # a new scene: the field changes in every context
        if i == 8:
            fields["settings"] = settings = RenderSettings(
                max_il_lights=3, max_shadowed_lights=2, il="hybrid", shadows="grid",
                trace_budget="per-light")
        ctx = _frame_context(**fields)
        if i == 7:
            ctx.extra = "a field of its own"
        if i == 9:
            lights[5].intensity *= 2  # new views
            v, offsets = light_views(), offsets[::-1]
        got = plan.view_contexts(ctx, v, offsets)
        _same_contexts(got, _copied_as_before(ctx, v, offsets, plan))
        if i == 2:  # an equal tuple made anew: the kept one, nothing set anew in the kept dicts
            assert got[1].vpls is frames[1][1].vpls is not ctx.vpls
        assert not any(c is d for c in got for prev in frames for d in prev)
        got[2].light_il, got[3].structure = "changed", "by a pass"  # leave the next frame alone
        frames.append(got)
    assert {c.trace_thinning for c in frames[7]} != {1} and {c.trace_thinning for c in frames[8]} == {1}


def test_view_contexts_of_lights_moving_are_made_as_before():
    """A frame of the same lights, one or two of them moved or dimmed (new views: ViewContexts
    follows them, its kept dicts given the moved views' projections and every view's trace
    thinning anew): every context is what FrameContext.copies made before, field for field, from
    the first frame on; a light added, or another order, makes them afresh."""
    from wgpu_il.settings import RenderSettings

    settings = RenderSettings(max_il_lights=4, max_shadowed_lights=4, il="hybrid",
                              shadows="grid", trace_budget="shared")
    lights = _lights(9)
    plan, views, light_views = _plan_and_views(lights, settings)
    shared = dict(settings=settings, scene=object(), gpu_scene=object())
    made, thinnings, others_rethinned = set(), [], False
    for i in range(12):
        moving = lights[1 + i % 3]  # an IL light, a shadowed one, one of neither, in turn
        if hasattr(moving, "position"):
            moving.position[0] += 0.01
        moving.intensity *= 8.0 if i % 2 else 0.125  # its power: every traced view's thinning
        if i == 7:
            lights[0].position[2] -= 0.01  # view 0's light too (its context is the frame's)
        v = light_views()
        offsets = [256 * (k + 1) for k in range(len(v))]
        ctx = _frame_context(**shared)
        got = plan.view_contexts(ctx, v, offsets)
        _same_contexts(got, _copied_as_before(ctx, v, offsets, plan))
        made.add(plan._contexts["last"])  # (the objects: an id alone may be a new one's)
        thinning = tuple(c.trace_thinning for c in got)
        if thinnings:  # a view of a light that did not move, thinned anew by the others' power
            others_rethinned |= any(a != b and c.light is not moving  # (view 0's is ctx's)
                                    for a, b, c in zip(thinning[1:], thinnings[-1][1:], got[1:]))
        thinnings.append(thinning)
    assert len(made) == 1, "the same lights moving: one ViewContexts followed them"
    assert others_rethinned, "a still light's view thinned anew as the others' powers moved"
    # another light object in a view's place (an equal copy, its kind): its own contexts
    import copy

    v = light_views()
    offsets, twin = [256 * (k + 1) for k in range(len(v))], copy.deepcopy(v[3][0])
    for views in (v, [*v[:3], (twin, *v[3][1:]), *v[4:]]):
        ctx = _frame_context(**shared)
        got = plan.view_contexts(ctx, views, offsets)
        _same_contexts(got, _copied_as_before(ctx, views, offsets, plan))
    assert got[3].light is twin and plan._contexts["last"] not in made
    # and a light added: not followed (the plan of other lights is another plan: the same plan
    # given a view list of another length, as a kind's views would be, makes them afresh)
    v = light_views()
    ctx = _frame_context(**shared)
    shorter, offsets = v[:-1], [256 * (k + 1) for k in range(len(v) - 1)]
    got = plan.view_contexts(ctx, shorter, offsets)
    _same_contexts(got, _copied_as_before(ctx, shorter, offsets, plan))
    assert plan._contexts["last"] not in made


def _light_view_passes_as_before(renderer, contexts) -> list:
    """lights.loop.light_view_passes as it was: a walk over every view for each of its sets."""
    from wgpu_il.lights.loop import light_sum_pass
    from wgpu_il.passes.direct import UnshadowedDirectPass
    from wgpu_il.passes.direct_batch import DirectBatchPass, batch_kinds, batched_views

    kinds = {}
    for c in contexts:
        kinds.setdefault(c.light_kind.key, c.light_kind)
    batched = batched_views(renderer, contexts)
    ids = {id(c) for c in batched}
    unshadowed = {id(c.light_kind) for c in contexts if not c.light_shadowed and id(c) not in ids}
    saved, passes = renderer._light_kind, []
    try:
        for kind in kinds.values():
            renderer._light_kind = kind
            passes += renderer.active_passes()
            if id(kind) in unshadowed:
                passes.append(renderer._instance(UnshadowedDirectPass))
        for kind in batch_kinds(batched):
            renderer._light_kind = kind
            passes.append(renderer._instance(DirectBatchPass))
    finally:
        renderer._light_kind = saved
    passes.append(light_sum_pass(renderer))
    return list({id(p): p for p in passes}.values())


@pytest.mark.gpu
def test_light_view_passes_are_those_of_every_views_walk(monkeypatch):
    """light_view_passes walks each distinct kind and (kind, flags) once: the same passes, in the
    same order, as the walks over every view of before, with the batch on and off, with a
    light-view hook, and with views whose flags were changed after the plan made them."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.lights import loop
    from wgpu_il.passes import direct_batch
    from wgpu_il.scenes.builtins import make_cornell

    r = Renderer(32, 24, max_il_lights=3, max_shadowed_lights=2, **SMALL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r.render(make_cornell(), lights=_lights(12), buffers=())
    views = list(r.frame_context.light_views)
    edited = [views[0]] + [c.replace(light_shadowed=not c.light_shadowed) if i % 3 == 0
                           else c.replace(light_il=True) if i % 3 == 1 else c
                           for i, c in enumerate(views[1:])]
    edited[-1] = edited[-1].replace(emissive_view=True, light_il=False, light_shadowed=False)
    seen = set()
    for hooks in ([], [lambda encoder, c: None]):
        r.light_view_hooks[:] = hooks
        for on in (True, False):
            monkeypatch.setattr(direct_batch, "ENABLED", on)
            for contexts in (views, edited):
                got = loop.light_view_passes(r, contexts)
                want = _light_view_passes_as_before(r, contexts)
                assert [id(p) for p in got] == [id(p) for p in want]
                seen.add(tuple(type(p).__name__ for p in got))
    r.light_view_hooks[:] = []
    assert len(seen) >= 3  # the batch, the unshadowed direct light, neither: all were met


def test_camera_stats_are_the_last_frames_dict_while_equal():
    """ViewUniforms.camera_stats: the same dict while the frame's camera stats are equal (the
    light views' kept contexts then change nothing), a new one when they differ."""
    from wgpu_il.frame.result import camera_stats
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.scene import Camera
    from wgpu_il.scenes.builtins import make_cornell

    scene, views, camera = make_cornell(), ViewUniforms(), Camera.look_at((0, 1, 3), (0, 1, 0))
    scene.cameras = [camera]
    first = views.camera_stats(scene, camera)
    assert first == camera_stats(scene, camera) and first["camera"] == 0
    assert views.camera_stats(scene, camera) is first
    camera.name = "renamed"
    renamed = views.camera_stats(scene, camera)
    assert renamed == {"camera": 0, "camera_name": "renamed"} and renamed is not first
    scene.cameras = []
    assert views.camera_stats(scene, camera) == {"camera": None, "camera_name": "renamed"}


def test_add_all_is_add_one_by_one(gpu):
    """add_all: the offsets and bytes of add() of each in turn, equal slots once, one growth
    past the capacity (both buffers written at flush), and outside a frame a write at once."""
    d = gpu.device
    raws = [np.full(n, v, np.float32).tobytes() for n, v in
            ((52, 1.0), (4, 2.0), (52, 1.0), (4, 3.0), (64, 4.0), (4, 2.0))]
    one = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
    bulk = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
    for u in (one, bulk):
        u.begin()
        u.add(raws[1])
    expected = [one.add(raw) for raw in raws]
    old = bulk.buffer
    assert bulk.add_all(raws) == expected
    assert bytes(bulk.data) == bytes(one.data) and bulk.mark() == one.mark()
    assert bulk.slots_since(0) == one.slots_since(0)
    assert bulk.capacity == one.capacity and bulk.buffer is not old and bulk.outgrown
    bulk.flush(d.queue)
    assert bulk.writes == 2  # the new buffer and the outgrown one's part
    assert d.queue.read_buffer(bulk.buffer)[:len(bulk.data)] == bytes(bulk.data)
    one.flush(d.queue)
    new = np.full(4, 9.0, np.float32).tobytes()
    assert bulk.add_all([raws[0]]) == [expected[0]] and bulk.writes == 2  # found: no write
    writes = one.writes
    assert bulk.add_all([new]) == [one.add(new)]  # new bytes: written at once, as add() does
    assert bulk.writes - 2 == one.writes - writes > 0
    offset = bulk.slots_since(0)[-1][1]
    assert d.queue.read_buffer(bulk.buffer)[offset:offset + 16] == new


def test_add_all_of_the_last_tuple_again_is_add_one_by_one(gpu):
    """add_all of the tuple it was given last (a frame's light views, ViewUniforms.light_slots),
    after the same slots as then, adds the block it made then: the offsets, bytes, slots and
    growth of add() of each in turn; so it does after a camera of other bytes (a camera
    moving), where none of its raws found the camera's slot; after a camera equal to a light
    view's, or a block made after one, or one of another length, it adds them one by one."""
    d = gpu.device
    raws = tuple(np.full(n, v, np.float32).tobytes() for n, v in
                 ((52, 1.0), (4, 2.0), (52, 1.0), (4, 3.0), (64, 4.0), (4, 2.0), (8, 5.0)))
    camera, other = np.full(40, 7.0, np.float32).tobytes(), raws[3]
    bulk = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
    blocks = []
    add_block = bulk._add_block
    bulk._add_block = lambda block: blocks.append(1) or add_block(block)
    moved = [np.full(40, 7.0 + k, np.float32).tobytes() for k in (1, 2, 3)]
    longer = np.full(80, 6.0, np.float32).tobytes()  # two slots' length: the offsets move
    for i, first in enumerate((camera, camera, other, other, camera, camera, *moved, longer,
                               raws[0])):
        one = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
        for u in (one, bulk):
            u.begin()
            u.add(first)
        expected = [one.add(raw) for raw in raws]
        got = bulk.add_all(raws)
        assert got == expected and bytes(bulk.data) == bytes(one.data)
        assert bulk.slots_since(0) == one.slots_since(0) and bulk.end_of(3) == one.end_of(3)
        assert bulk.capacity == one.capacity
        got.append(-1)  # the caller's list: the next frame's offsets are not changed by it
        extra = np.full(4, 9.0 + i, np.float32).tobytes()
        assert bulk.add(extra) == one.add(extra) and bulk.add(raws[4]) == one.add(raws[4])
        bulk.flush(d.queue)
    # kept from the second time on: the first camera's second frame keeps it, the other's
    # then its own (the same tuple again: it found the other's slot), each next frame adds
    # it as one block; then the camera's own, which the cameras moving add too
    assert len(blocks) == 5
    assert d.queue.read_buffer(bulk.buffer)[:len(bulk.data)] == bytes(bulk.data)


def test_add_all_of_a_few_slots_changed_is_add_one_by_one(gpu, monkeypatch):
    """add_all of a tuple of as many raws as the kept block's, a few of them others (a light
    moved: its views' slots), puts them in the block's place where each is the only raw at
    its slot (gpu.uniforms._Block.patched), and is add() of each in turn: the offsets, bytes, slots
    and growth; one refers to a slot others share, equals the camera's or another raw's, two
    new ones equal, another length: added one by one, as add() would."""
    from wgpu_il.gpu import uniforms as gpu_uniforms

    d = gpu.device
    f = [np.full(n, v, np.float32).tobytes() for n, v in
         ((52, 1.0), (4, 2.0), (52, 3.0), (64, 4.0), (4, 5.0), (8, 6.0))]
    camera = np.full(52, 7.0, np.float32).tobytes()

    def new(v, n=52):
        return np.full(n, v, np.float32).tobytes()

    def at(raws, **changed):
        out = list(raws)
        for i, raw in changed.items():
            out[int(i[1:])] = raw
        return tuple(out)

    base = (f[0], f[1], f[0], f[2], f[3], f[4], f[5], new(30.0))  # f[0] twice: a shared slot
    moved = at(base, i3=new(8.0))
    frames = [base, base, moved, at(moved, i3=new(9.0)), at(base, i3=new(10.0), i6=new(11.0, 8)),
              tuple(list(base)), base,  # another tuple of the same objects; the first again
              at(base, i0=new(12.0)),  # a raw whose slot another raw shares
              at(base, i3=new(15.0, 40)),  # another length
              at(base, i3=camera),  # the camera's bytes
              at(base, i3=f[0]),  # another raw's bytes
              at(base, i3=new(13.0), i7=new(13.0)),  # two new raws equal
              at(base, i3=new(14.0)), base]
    patched = []
    patch = gpu_uniforms._Block.patched
    monkeypatch.setattr(gpu_uniforms._Block, "patched", lambda block, raws, found: patched.append(
        patch(block, raws, found)) or patched[-1])

    def added(frames):
        bulk = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
        for i, raws in enumerate(frames):
            one = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
            for u in (one, bulk):
                u.begin()
                u.add(camera)
            expected = [one.add(raw) for raw in raws]
            got = bulk.add_all(raws)
            assert got == expected, i
            assert bytes(bulk.data) == bytes(one.data)
            assert bulk.slots_since(0) == one.slots_since(0)
            assert bulk.mark() == one.mark() and bulk.end_of(one.mark()) == one.end_of(one.mark())
            extra = new(20.0 + i, 4)
            assert bulk.add(extra) == one.add(extra) and bulk.add(f[3]) == one.add(f[3])
            assert bulk.capacity >= len(bulk.data) == len(one.data)
            bulk.flush(d.queue)
            assert d.queue.read_buffer(bulk.buffer)[:len(bulk.data)] == bytes(bulk.data)
        out = patched[:]
        patched.clear()
        return out

    # moved, again, two, back, the same objects; the five others one by one; moved, back
    assert added(frames) == [True] * 5 + [False] * 5 + [True] * 2
    # a light moving from the first frame on: its block kept at the second, patched from the
    # third; then a light more (its second frame keeps a block of as many raws)
    moving = [at(base, i3=new(40.0 + k)) for k in range(4)]
    more = [(*raws, new(60.0 + k)) for k, raws in enumerate(moving)]
    assert added(moving + more) == [True, True, False, False, True, True]



def test_a_block_patched_after_another_camera_is_add_one_by_one_after_its_own(gpu):
    """A block made after camera C, patched after camera D (a raw now equal to C's bytes: found
    after D nowhere), then added after C again: the raw equal to C finds C's slot, as add()
    does, not the block's own (_Block.patched refuses a raw equal to a slot of its `before`).
    The fuzzer that found it compared add_all with add() over random tuples and cameras."""
    d = gpu.device
    c, other = np.full(52, 7.0, np.float32).tobytes(), np.full(52, 8.0, np.float32).tobytes()
    a, b = (np.full(52, v, np.float32).tobytes() for v in (1.0, 2.0))
    bulk = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
    moved = (a, c)  # (the same tuple twice: the block patched to it is added as it is)
    for camera, raws in ((c, (a, b)), (c, (a, b)), (other, moved), (c, moved)):
        one = FrameUniforms(d, initial_bytes=2 * SLOT_ALIGNMENT)
        for u in (one, bulk):
            u.begin()
            u.add(camera)
        expected = [one.add(raw) for raw in raws]
        assert bulk.add_all(raws) == expected
        assert bytes(bulk.data) == bytes(one.data) and bulk.slots_since(0) == one.slots_since(0)
        bulk.flush(d.queue)


def test_look_at_cross_products_are_numpys_bit_for_bit():
    """core.arrays.cross3 (look_at_matrix's, every light view packed) is np.cross to the bit: the
    light views' matrices, and so the image, are what they were."""
    from wgpu_il.core.arrays import cross3 as _cross
    from wgpu_il.scene import _normalized, look_at_matrix

    rng = np.random.default_rng(3)
    for _ in range(2000):
        a = rng.normal(size=3) * 10.0 ** rng.integers(-6, 7)
        b = rng.normal(size=3) * 10.0 ** rng.integers(-6, 7)
        assert np.array_equal(_cross(a, b), np.cross(a, b))
    m = look_at_matrix((0.1, 0.5, 0.2), (0.3, 0.0, -0.1))
    forward = _normalized(np.array([0.3, 0.0, -0.1]) - [0.1, 0.5, 0.2], "forward")
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    np.testing.assert_array_equal(m[:3, 0], right)
    np.testing.assert_array_equal(m[:3, 1], np.cross(right, forward))


def test_the_budget_warning_of_many_lights_stays_one_line():
    """1,000 lights over both budgets: the one warning names the first six of each and how
    many more (and the emissive meshes, last, by their own words), so both sentences fit a
    message line (messages.MAX_LINE). Named in full, 996 names made a 10 kB warning whose
    CLI line, cut at MAX_LINE, lost the max_shadowed_lights sentence."""
    from wgpu_il.core.messages import MAX_LINE, one_line
    from wgpu_il.lights.budget import LightBudget
    from wgpu_il.lights.emissive import EMISSIVE_MESHES
    from wgpu_il.settings import RenderSettings

    lights = _lights(1000)
    lights[7].name = "a light whose name goes on and on " * 4
    s = RenderSettings(max_il_lights=4, max_shadowed_lights=2)
    message = LightBudget.of(s, lights, EMISSIVE_MESHES).message(s)
    assert len(message) <= MAX_LINE and one_line(message) == message
    long = "a light whose name goes on and on a lig…"  # its first 39 characters
    assert message == (
        "max_il_lights=4: 997 of 1001 lights are lit directly only (no indirect light): sun4, "
        f"spot5, spot6, {long}, spot8, sun9, emissive meshes (seen, lighting nothing) and 990 "
        "more; max_shadowed_lights=2: 998 of 1001 lights are lit without shadows (no shadow "
        f"map, no indirect shadows): point2, spot3, sun4, spot5, spot6, {long} and 992 more")


def test_lights_left_out_of_many_are_named_in_one_line():
    """--lights 4 of 1,000: the warning names the first six left out and how many more, and
    keeps its fix (--lights all) within the line the CLI prints (messages.MAX_LINE)."""
    from wgpu_il.core.messages import MAX_LINE
    from wgpu_il.scenes.builtins import make_cornell
    from wgpu_il.scenes.load import choose_lights

    scene = make_cornell()
    scene.lights = _lights(1000)
    with pytest.warns(UserWarning) as caught:
        choose_lights(scene, "4")
    (message,) = [str(w.message) for w in caught]
    assert len(scene.lights) == 4 and len(message) <= MAX_LINE
    assert message == ("rendering 4 of the scene's 1000 lights (--lights 4); not rendered: sun4, "
                       "spot5, spot6, point7, spot8, sun9 and 990 more (--lights all renders "
                       "every one)")
