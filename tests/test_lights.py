"""Light kinds (wgpu_il/lights/kinds.py): one typed uniform struct per kind that begins with the
shared light view, one registry that maps a scene light to its kind, and a renderer that
switches kinds between frames with the same results as fresh renderers."""

import math

import numpy as np
import pytest

from wgpu_il.gpu.layouts import LIGHT_VIEW, LIGHT_VIEW_FIELDS


def test_every_kind_begins_with_the_light_view():
    """The IL and blocked-IL passes bind any kind's buffer as LightView: same leading fields at
    the same offsets; one buffer of UNIFORM_BYTES holds every kind."""
    from wgpu_il.lights.kinds import LIGHT_KINDS, UNIFORM_BYTES

    for kind in LIGHT_KINDS.values():
        assert kind.struct.fields[:len(LIGHT_VIEW_FIELDS)] == LIGHT_VIEW_FIELDS
        for name in LIGHT_VIEW.dtype.names:
            assert kind.struct.dtype.fields[name][1] == LIGHT_VIEW.dtype.fields[name][1]
        assert kind.struct.size <= UNIFORM_BYTES


def test_unsupported_light_is_a_scene_error():
    from wgpu_il.errors import SceneError
    from wgpu_il.lights.kinds import SPOT, light_kind
    from wgpu_il.scene import SpotLight

    class Tinted(SpotLight):  # a subclass keeps its base's kind
        pass

    assert light_kind(Tinted(position=[0, 1, 0], direction=[0, -1, 0])) is SPOT
    with pytest.raises(SceneError, match="unsupported light type object"):
        light_kind(object())


def test_every_light_kind_is_importable_from_the_package():
    """`from wgpu_il import PointLight` works as it does for the other kinds (the no-light
    error tells users to pass PointLight(...)); before, it raised ImportError."""
    import wgpu_il
    from wgpu_il.lights.kinds import LIGHT_KINDS

    for kind in LIGHT_KINDS.values():
        name = kind.scene_type.__name__
        assert getattr(wgpu_il, name) is kind.scene_type and name in wgpu_il.__all__, name


def test_a_copied_scene_moves_its_lights_on_their_own():
    """Scene.copy() promises lights that can be moved independently; a copied light shared
    its position, direction and colour arrays with the original, so `copy.light.position[1]
    += 1` (or an in-place colour change) moved the original's light too."""
    from wgpu_il.scene import DirectionalLight, PointLight, Scene, SpotLight

    lights = [SpotLight([0, 1, 0], [0, -1, 0]), PointLight([1, 2, 3]),
              DirectionalLight([0, -1, 0])]
    scene = Scene(lights=lights)
    before = [{k: np.array(v) for k, v in vars(x).items() if isinstance(v, np.ndarray)}
              for x in lights]
    copy = scene.copy()
    for light in copy.lights:
        for value in vars(light).values():
            if isinstance(value, np.ndarray):
                value += 0.25  # in place
    for light, fields in zip(scene.lights, before):
        for name, value in fields.items():
            np.testing.assert_array_equal(getattr(light, name), value, err_msg=name)


@pytest.mark.parametrize("make", ["spot", "point"])
def test_a_range_that_is_no_distance_is_refused_when_the_light_is_made(make):
    """glTF `range` is a distance > 0 (None: no cutoff). A light built in Python with range
    −2 or 0 rendered with no cutoff at all (lights.kinds.inverse_range reads "not > 0" as none) and
    range "3" raised a raw TypeError at render time; now each is a one-line SceneError when
    the light is made, and a numpy scalar is kept as a float."""
    from wgpu_il.errors import SceneError
    from wgpu_il.scene import PointLight, SpotLight

    def light(reach):
        if make == "spot":
            return SpotLight([0, 1, 0], [0, -1, 0], range=reach)
        return PointLight([0, 1, 0], range=reach)

    for bad in (-2.0, 0, float("nan"), float("inf"), "3", True):
        with pytest.raises(SceneError, match="range must be a positive finite distance"):
            light(bad)
    assert light(None).range is None
    kept = light(np.float32(2.5)).range
    assert kept == 2.5 and type(kept) is float


@pytest.mark.gpu
@pytest.mark.parametrize("kind", ["spot", "directional"])
def test_a_direction_assigned_unnormalised_renders_as_its_unit_vector(kind):
    """Moving a light between frames by assigning its fields (`light.direction = target −
    light.position`) is as good as constructing it: the direction is a direction whatever its
    length. Before, the packed uniforms took it as given: a directional light's direct light
    scaled with |d| (2× for d = (0, −2, 0)), a spot's cone falloff saw cos α × |d|."""
    from wgpu_il import Camera, DirectionalLight, Material, Renderer, Scene, SpotLight

    from conftest import plane_mesh

    unit = np.array([0.3, -1.0, 0.2]) / np.linalg.norm([0.3, -1.0, 0.2])
    make = (lambda d: SpotLight([0.1, 1.5, 0], d, intensity=4.0, outer_cone_angle=0.6,
                                inner_cone_angle=0.4)) if kind == "spot" else (
        lambda d: DirectionalLight(d, intensity=2.0))
    scene = Scene([plane_mesh(half=2)], [Material("grey", [0.6, 0.6, 0.6, 1])],
                  [Camera.look_at((0, 3, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=60)],
                  [make(unit)])
    renderer = Renderer(24, 24, rsm_size=64, kernel=5, shadows="off")
    names = ["direct", "rsm.flux"]
    reference = renderer.render(scene, buffers=names).buffers
    moved = make(unit)
    moved.direction = 2.5 * unit  # assigned, not constructed: no __post_init__
    got = renderer.render(scene, lights=[moved], buffers=names).buffers
    for name in names:
        scale = np.abs(reference[name][..., :3]).max()
        assert scale > 0, name
        error = np.abs(got[name][..., :3] - reference[name][..., :3]).max() / scale
        assert error < 1e-5, (name, error)


@pytest.mark.gpu
def test_switching_light_kinds_matches_fresh_renderers(spot_over_plane):
    """Spot → directional → spot in one renderer (its RSM and direct pipelines are per kind):
    each frame equals a fresh renderer's, bit for bit."""
    from wgpu_il import DirectionalLight, Renderer

    directional = DirectionalLight(direction=[0.3, -1.0, 0.2], intensity=3.0,
                                   color=[1.0, 0.5, 0.25])
    kw = dict(il="kernel", rsm_size=32, kernel=7, vpl_level=1)
    r = Renderer(40, 32, **kw)
    frames = [r.render(spot_over_plane, buffers=()).color,
              r.render(spot_over_plane, light=directional, buffers=()).color,
              r.render(spot_over_plane, buffers=()).color]
    fresh_spot = Renderer(40, 32, **kw).render(spot_over_plane, buffers=()).color
    fresh_dir = Renderer(40, 32, **kw).render(spot_over_plane, light=directional,
                                              buffers=()).color
    np.testing.assert_array_equal(frames[0], fresh_spot)
    np.testing.assert_array_equal(frames[1], fresh_dir)
    np.testing.assert_array_equal(frames[2], fresh_spot)
    assert not np.allclose(fresh_spot, fresh_dir)
    # the directional frame's direct light is ρ/π·E·cosθ on the plane (test_direct's analytic case)
    cos_theta = 1.0 / math.sqrt(0.3 ** 2 + 1 + 0.2 ** 2)
    expected = 0.5 / math.pi * 3.0 * np.array([1.0, 0.5, 0.25]) * cos_theta
    d = r.render(spot_over_plane, light=directional, buffers=["direct"]).buffers["direct"]
    np.testing.assert_allclose(d[..., :3].reshape(-1, 3), np.tile(expected, (40 * 32, 1)),
                               rtol=1e-4)


@pytest.mark.parametrize("inner, outer, match", [
    (0.1, 2.0, "must satisfy 0 ≤ inner ≤ outer ≤ π/2"), (0.1, float("nan"), "must satisfy"),
    (0.9, 0.5, "must satisfy"), (0.1, math.radians(88), "is above 85°")])
def test_a_spot_cone_edited_after_a_frame_is_checked_by_the_next(inner, outer, match):
    """lights.kinds.SPOT's `check` (scene.check_spot_cone, SpotLight's own check when made) runs where
    view_uniforms packs new values: an outer cone edited to 2 rad between frames packed
    tan(2) < 0 into the spot's projection, a NaN one a NaN frame, with no error."""
    from wgpu_il.errors import SceneError
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.lights.kinds import light_kind
    from wgpu_il.scene import SpotLight

    light = SpotLight.look_at((0, 1, 0), (0, 0, 0))
    views, bounds = ViewUniforms(), (np.full(3, -1.0), np.full(3, 1.0))
    views.light_views([light], [light_kind(light)], bounds, 64, 64)
    light.inner_cone_angle, light.outer_cone_angle = inner, outer
    with pytest.raises(SceneError, match=match):
        views.light_views([light], [light_kind(light)], bounds, 64, 64)
