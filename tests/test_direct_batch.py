"""The direct-only lights' batch (passes/direct_batch.py): the lights beyond both budgets of the
built-in kinds lit in a few dispatches, a loop per pixel over their uniform slots. Pinned: its
image is the numpy reference's (wgpu_il/reference/direct.py) for spot, point and directional
lights mixed, with the list split across dispatches too; the same frame as the per-view path
(ENABLED False); a replayed frame picks up a light edited between frames; a light kind added
from outside keeps the per-view path."""

import math
import warnings

import numpy as np
import pytest

from wgpu_il.passes import direct_batch

from conftest import run_kernel

SMALL = dict(rsm_size=32, kernel=5, shadows="grid")


def _lights(n, seed=3):
    """`n` lights of the three built-in kinds, some with a glTF range, lighting the box."""
    from wgpu_il import DirectionalLight, PointLight, SpotLight

    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p = rng.random(3) * [0.5, 0.3, 0.5] + [-0.25, 0.2, -0.25]
        c = 0.5 + 0.5 * rng.random(3)
        rng_range = float(0.4 + rng.random()) if i % 2 else None
        if i % 3 == 1:
            out.append(PointLight(position=p, color=c, intensity=0.05, range=rng_range,
                                  name=f"point{i}"))
        elif i % 3 == 2:
            out.append(DirectionalLight(direction=(rng.random() - 0.5, -1, rng.random() - 0.5),
                                        color=c, intensity=0.2, name=f"sun{i}"))
        else:
            out.append(SpotLight(position=p, direction=(rng.random() - 0.5, -1,
                                                        rng.random() - 0.5),
                                 color=c, intensity=0.3, range=rng_range,
                                 outer_cone_angle=math.radians(55),
                                 inner_cone_angle=math.radians(25), name=f"spot{i}"))
    return out


def _render(renderer, scene, lights, names=("direct", "hdr")):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the light budget's one warning
        return renderer.render(scene, lights=lights, buffers=list(names))


def _batches(renderer) -> int:
    """How many DirectBatchPass instances (one per kind) the renderer made."""
    return sum(isinstance(p, direct_batch.DirectBatchPass) for p in renderer._pass_cache.values())


def _against_reference(lights, **settings):
    """The direct light of a dark first light (shadowed, the budgets' one) and `lights`, all
    beyond both budgets, against the numpy reference: relative to the brightest pixel."""
    from wgpu_il import DirectionalLight, Renderer
    from wgpu_il.reference.direct import unshadowed_direct
    from wgpu_il.scenes.builtins import make_cornell

    dark = DirectionalLight(direction=(0, -1, 0), intensity=0.0, name="dark")
    r = Renderer(32, 24, il="off", max_il_lights=1, max_shadowed_lights=1, **SMALL, **settings)
    frame = _render(r, make_cornell(), [dark, *lights],
                    ("direct", "gbuffer.position", "gbuffer.normal", "gbuffer.albedo"))
    b = frame.buffers
    want = unshadowed_direct(lights, b["gbuffer.position"], b["gbuffer.normal"],
                             b["gbuffer.albedo"])
    got = b["direct"][..., :3]
    assert want.max() > 0 and (want > 0).mean() > 0.3  # the lights light most of the image
    return r, np.abs(got - want).max() / want.max()


@pytest.mark.gpu
def test_the_batch_is_the_reference_for_spot_point_and_directional_lights():
    lights = _lights(9)
    r, rel = _against_reference(lights)
    assert _batches(r) == 3  # one pipeline per kind: the batch lit them, not the views
    assert rel < 1e-4, rel


@pytest.mark.gpu
def test_more_lights_than_one_dispatch_holds_are_split(monkeypatch):
    """LIGHTS_PER_DISPATCH lowered to 2: 7 spots in 4 dispatches, 4 point lights in 2, each
    dispatch's share added to the sum; the image is still the reference's."""
    monkeypatch.setattr(direct_batch, "LIGHTS_PER_DISPATCH", 2)
    calls = []
    record = direct_batch.DirectBatchPass.dispatch

    def counted(self, *args, **kwargs):
        calls.append(self)
        return record(self, *args, **kwargs)

    monkeypatch.setattr(direct_batch.DirectBatchPass, "dispatch", counted)
    lights = [each for each in _lights(21) if type(each).__name__ != "DirectionalLight"]
    spots = sum(type(each).__name__ == "SpotLight" for each in lights)
    points = len(lights) - spots
    r, rel = _against_reference(lights)
    assert len(calls) == -(-spots // 2) + -(-points // 2), (len(calls), spots, points)
    assert rel < 1e-4, rel


@pytest.mark.gpu
@pytest.mark.parametrize("il", ["kernel", "off"])
def test_the_batch_renders_what_the_per_view_path_does(il, monkeypatch):
    """30 lights over budgets of 2 and 3 (IL, shadows and the direct-only lights in one frame):
    the batch's frame is the per-view path's within float rounding, and the light counts in
    the stats are the same."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene, lights, frames = make_cornell(), _lights(30, seed=5), {}
    for on in (False, True):
        monkeypatch.setattr(direct_batch, "ENABLED", on)
        r = Renderer(32, 24, il=il, max_il_lights=2, max_shadowed_lights=3, **SMALL)
        frames[on] = _render(r, scene, lights)
        assert _batches(r) == (3 if on else 0)
    for name in ("direct", "hdr"):
        a, b = frames[True].buffers[name][..., :3], frames[False].buffers[name][..., :3]
        assert b.max() > 0
        rel = np.abs(a - b).max() / b.max()
        assert rel < 1e-5, (name, rel)
    for stat in ("lights", "light_views", "il_lights", "shadowed_lights"):
        assert frames[True].stats[stat] == frames[False].stats[stat], stat


@pytest.mark.gpu
@pytest.mark.parametrize("edit", ["spot", "point", "directional"])
def test_a_replayed_frame_shows_a_batched_light_edited_in_place(edit):
    """Frames of the same lights are replayed (the batch's record is not run); a batched light
    of each kind edited in place between two of them (the same slots: the frame is replayed
    still) renders as a fresh renderer's frame of the edited lights."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene, lights = make_cornell(), _lights(12, seed=11)
    settings = dict(max_il_lights=2, max_shadowed_lights=2, **SMALL)
    r = Renderer(32, 24, **settings)
    before = [_render(r, scene, lights).buffers["hdr"] for _ in range(3)]
    np.testing.assert_array_equal(before[0], before[2])
    assert r.replay.replayed >= 1  # the third frame replayed the second's recording
    kind = {"spot": "SpotLight", "point": "PointLight", "directional": "DirectionalLight"}[edit]
    light = [each for each in lights[3:] if type(each).__name__ == kind][0]  # beyond both
    light.intensity *= 6
    light.color[:] = (1.0, 0.2, 0.1)
    replayed = r.replay.replayed
    got = _render(r, scene, lights)
    assert r.replay.replayed == replayed + 1  # replayed, not recorded: the slots are read anew
    want = _render(Renderer(32, 24, **settings), scene, lights)
    np.testing.assert_array_equal(got.buffers["direct"], want.buffers["direct"])
    np.testing.assert_array_equal(got.buffers["hdr"], want.buffers["hdr"])
    assert not np.array_equal(got.buffers["hdr"], before[0])  # the edit shows


@pytest.mark.gpu
def test_a_light_kind_from_outside_keeps_the_per_view_path(monkeypatch):
    """A kind registered from outside the package (its WGSL need not define whole_light) over
    both budgets is lit by its own views' passes, the built-in kinds' by the batch; the frame
    is the per-view path's."""
    from wgpu_il import Renderer, SpotLight
    from wgpu_il.lights import loop
    from wgpu_il.lights.kinds import SPOT, LightKind, register_light_kind, unregister_light_kind
    from wgpu_il.scenes.builtins import make_cornell

    class OtherSpot(SpotLight):
        pass

    kind = register_light_kind(LightKind("other_spot", OtherSpot, SPOT.struct, SPOT.shader,
                                         SPOT.projections, SPOT.fields))
    try:
        spots = [each for each in _lights(12) if type(each) is SpotLight]
        other = OtherSpot(position=spots[1].position, direction=spots[1].direction,
                          intensity=0.5, name="other")
        lights = [spots[0], other, *spots[2:]]
        frames, seen = {}, []
        batched_views = loop.batched_views
        monkeypatch.setattr(loop, "batched_views", lambda *a: seen.append(batched_views(*a))
                            or seen[-1])
        for on in (False, True):
            monkeypatch.setattr(direct_batch, "ENABLED", on)
            r = Renderer(32, 24, il="off", max_il_lights=1, max_shadowed_lights=1, **SMALL)
            frames[on] = _render(r, make_cornell(), lights).buffers["direct"][..., :3]
            batched = seen[-1]
            assert all(c.light_kind is SPOT for c in batched)
            assert len(batched) == (len(lights) - 2 if on else 0)
            assert _batches(r) == on
        rel = np.abs(frames[True] - frames[False]).max() / frames[False].max()
        assert rel < 1e-5, rel
    finally:
        unregister_light_kind(kind)



_FACES_SHADER = """
#include <layouts>
#include "lights/point.wgsl"

@group(0) @binding(0) var<storage, read> xs: array<vec4f>;
@group(0) @binding(1) var<storage, read_write> lit: array<vec2u>;

fn lights_x(light: LightUniforms, x: vec3f) -> bool {
    return cone_falloff(light, sample_light(light, x).cos_alpha) > 0.0;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= arrayLength(&xs)) {
        return;
    }
    let x = xs[id.x].xyz;
    var face: LightUniforms;  // the light at the origin, no range: position 0
    var faces = 0u;
    for (var f = 0u; f < 6u; f++) {  // core/projection.py CUBE_FACES: (axis, +1), (axis, -1)
        var direction = vec4f(0.0, 0.0, 0.0, f32(f / 2u));
        direction[f / 2u] = select(1.0, -1.0, f % 2u == 1u);
        face.direction = direction;
        faces += u32(lights_x(face, x));
    }
    face.direction = vec4f(1.0, 0.0, 0.0, 0.0);  // the batch's record: face 0
    lit[id.x] = vec2u(faces, u32(lights_x(whole_light(face, x), x)));
}
"""


@pytest.mark.gpu
def test_a_point_lights_whole_record_lights_what_its_faces_do_at_cube_edges(gpu, tmp_path):
    """At directions of near-equal major components (the cube's edges and corners), the face
    whole_light picks lights x exactly where one of the six faces does: sample_light picks a
    face's share from the *normalised* direction, where rounding can make two components equal
    (a tie goes to the lower axis) that were not in x − position; a choice from the
    unnormalised one left such pixels dark in the batch."""
    from wgpu_il.gpu import shaders

    path = tmp_path / "faces.wgsl"
    path.write_text(_FACES_SHADER, encoding="utf-8")
    # directions of two major components one float32 step apart, in every axis pair and sign,
    # of lengths below 1 (1/|d| scales them onto a coarser grid, where rounding can tie them),
    # and near-corners of three such components
    rng = np.random.default_rng(7)
    xs = []
    for _ in range(3000):
        v = (rng.random(3, dtype=np.float32) * np.float32(1.6) - np.float32(0.8))
        i, j = rng.permutation(3)[:2]
        v[j] = np.copysign(np.nextafter(abs(v[i]), np.float32(2)), v[j])
        if rng.random() < 0.2:
            v[3 - i - j] = np.copysign(np.nextafter(abs(v[j]), np.float32(2)), v[3 - i - j])
        xs.append([*v, 0.0])
    xs = np.asarray(xs, np.float32)
    out = run_kernel(gpu.device, shaders.load(str(path)), xs, len(xs) * 8, len(xs))
    lit = np.frombuffer(out, np.uint32).reshape(-1, 2)
    assert (lit[:, 0] == 1).all()  # the six faces partition the sphere: each x lit once
    wrong = np.flatnonzero(lit[:, 1] != 1)
    assert wrong.size == 0, (wrong.size, xs[wrong[:4]])


@pytest.mark.gpu
def test_the_lights_slots_are_bound_within_the_storage_limit_when_the_batch_grows_the_buffer(
        monkeypatch):
    """The batch is taken while the frame's uniform buffer fits a storage binding, but its own
    params are added after that check: a buffer they grow past the limit (doubling) was bound
    whole as storage, beyond max-storage-buffer-binding-size (a validation error on a device
    at its limit). The lights' slots all lie below the size checked: only that much is bound.
    Here the limit is lowered to the buffer's size after a first frame, and one light a
    dispatch makes the batch's params outgrow it; the frame is still a fresh renderer's."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    key = "max-storage-buffer-binding-size"
    # 150 spots (one view each): the views and params fit the first 64 KiB buffer, and 149
    # params more (one a light) outgrow it
    scene = make_cornell()
    lights = [each for each in _lights(450, seed=2) if type(each).__name__ == "SpotLight"]
    settings = dict(il="off", max_il_lights=1, max_shadowed_lights=1, **SMALL)
    r = Renderer(32, 24, **settings)
    _render(r, scene, lights)
    limit = r.uniforms.capacity
    monkeypatch.setitem(r.gpu.limits, key, limit)
    monkeypatch.setattr(direct_batch, "LIGHTS_PER_DISPATCH", 1)
    bound, bind = [], direct_batch.DirectBatchPass.bind

    def seen(self, k, resources):
        slots = resources["slots"]
        bound.append(slots["size"] if isinstance(slots, dict) else slots.size)
        return bind(self, k, resources)

    monkeypatch.setattr(direct_batch.DirectBatchPass, "bind", seen)
    got = _render(r, scene, lights).buffers["direct"]
    assert r.uniforms.capacity > limit  # the batch's params outgrew the buffer checked
    assert bound and max(bound) <= limit, (max(bound), limit)
    monkeypatch.setattr(direct_batch.DirectBatchPass, "bind", bind)
    want = _render(Renderer(32, 24, **settings), scene, lights).buffers["direct"]
    np.testing.assert_array_equal(got, want)
