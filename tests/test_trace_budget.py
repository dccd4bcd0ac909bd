"""The shared trace budget (wgpu_il/lights/trace_budget.py): the light views of a frame thin their
blocked-IL traces by their share of the lights' power. Pinned three ways: the kinds' view power
against numeric integration of their radiometry, the thinning against its rule, and a
several-light frame against the same frame traced per light and with every VPL traced: fewer
segments, everything but the blocked IL bit for bit, the blocked IL within a bound."""

import math

import numpy as np
import pytest

from wgpu_il.lights.trace_budget import MAX_THINNING, thinning_for


def test_thinning_follows_the_share_of_power():
    assert thinning_for([1.0]) == [1]
    assert thinning_for([1.0, 1.0]) == [2, 2]
    assert thinning_for([3.0, 1.0]) == [1, 4]          # Σ/p = 1.33 → 1, 4 → 4
    assert thinning_for([1.0] * 8) == [8] * 8
    assert thinning_for([1.0, 1e-6]) == [1, MAX_THINNING]
    assert thinning_for([1.0, 0.0]) == [1, MAX_THINNING]  # nothing to block: the most
    assert thinning_for([0.0, 0.0]) == [1, 1]          # no power at all: as alone
    assert thinning_for([]) == []


def test_view_power_matches_the_kinds_radiometry():
    """A spot's power is I·∫ falloff dΩ with spot.wgsl's falloff (numeric integration over the
    cone), a point face's I·4π/6, a directional view's E × its RSM's area."""
    from wgpu_il import DirectionalLight, PointLight, SpotLight
    from wgpu_il.lights.kinds import light_kind, luminance

    bounds = ((-1.0, 0.0, -1.0), (1.0, 2.0, 1.0))
    for inner, outer in ((30, 50), (45, 60), (0, 40), (39.99, 40)):
        spot = SpotLight(position=(0, 1.5, 0), direction=(0, -1, 0), intensity=2.0,
                         color=(1, 0.5, 0.25), inner_cone_angle=math.radians(inner),
                         outer_cone_angle=math.radians(outer))
        kind = light_kind(spot)
        view = kind.projections(spot, bounds, 64)[0]
        cos_i, cos_o = math.cos(spot.inner_cone_angle), math.cos(spot.outer_cone_angle)
        u = np.linspace(cos_o, 1.0, 200_001)  # u = cos α; dΩ = 2π du
        t = np.clip((u - cos_o) / max(1e-3, cos_i - cos_o), 0.0, 1.0)
        expected = luminance(spot.radiant_color) * 2 * np.pi * np.trapezoid(t * t, u)
        assert kind.view_power(spot, view) == pytest.approx(expected, rel=1e-6), (inner, outer)
    point = PointLight(position=(0, 1, 0), intensity=3.0)
    faces = light_kind(point).projections(point, bounds, 64)
    powers = [light_kind(point).view_power(point, f) for f in faces]
    assert sum(powers) == pytest.approx(3.0 * 4 * np.pi)
    sun = DirectionalLight(direction=(0.2, -1.0, 0.1), intensity=0.5)
    view = light_kind(sun).projections(sun, bounds, 64)[0]
    side = view.resolution * view.texel_side
    assert light_kind(sun).view_power(sun, view) == pytest.approx(0.5 * side * side)
    assert side > 2.0  # the view covers the 2 m box: the area is the fitted view's


def _lights():
    from wgpu_il import DirectionalLight, PointLight, SpotLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    second = SpotLight(position=(0.2, 0.4, 0.2), direction=(-1, -0.6, -1), intensity=0.3,
                       color=(1, 0.7, 0.5), outer_cone_angle=math.radians(50),
                       inner_cone_angle=math.radians(30), name="second")
    bulb = PointLight(position=(0.12, 0.36, 0.1), intensity=0.05, name="bulb")
    sun = DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.5)
    return scene, [scene.light, second, bulb, sun]


@pytest.mark.gpu
def test_shared_budget_traces_less_and_changes_only_the_blocked_light():
    from wgpu_il import Renderer

    scene, lights = _lights()
    kw = dict(il="hybrid", shadows="grid", rsm_size=64)
    names = ["direct", "il.upsampled", "il.far_lowres", "shadow.blocked", "indirect"]
    frames, thinning = {}, {}
    for budget, extra in (("shared", {}), ("per-light", {}),
                          ("exact", dict(far_shadow_stride=1, near_shadows="all"))):
        r = Renderer(64, 48, trace_budget="per-light" if budget == "exact" else budget,
                     **extra, **kw)
        frames[budget] = r.render(scene, lights=lights, buffers=names)
        thinning[budget] = [c.trace_thinning for c in r._frame_lights]
        if budget == "shared":  # one light alone: as if per light, bit for bit
            alone = r.render(scene, light=lights[0], buffers=names).buffers
            single = Renderer(64, 48, trace_budget="per-light", **kw).render(
                scene, light=lights[0], buffers=names).buffers
            for name in names:
                assert np.array_equal(alone[name], single[name]), name
    assert thinning["per-light"] == [1] * 9
    assert "trace_thinning" not in frames["per-light"].stats
    assert frames["shared"].stats["trace_thinning"] == thinning["shared"]  # said out loud
    # the ceiling spot carries most of the power; the others are thinned, most by far
    assert thinning["shared"][0] <= 2 and max(thinning["shared"]) >= 8, thinning["shared"]
    shared, per, exact = frames["shared"], frames["per-light"], frames["exact"]
    segments = {k: f.stats["segments_traced"] for k, f in frames.items()}
    assert segments["shared"] < 0.5 * segments["per-light"] < segments["exact"], segments
    for name in ("direct", "il.upsampled", "il.far_lowres"):
        assert np.array_equal(shared.buffers[name], per.buffers[name]), name
    blocked = {k: f.buffers["shadow.blocked"][..., :3] for k, f in frames.items()}
    assert not np.array_equal(blocked["shared"], blocked["per-light"])  # it did thin

    def error(k):
        ours, truth = frames[k].buffers["indirect"][..., :3], exact.buffers["indirect"][..., :3]
        rel = np.sqrt(np.mean((ours - truth) ** 2) / np.mean(truth ** 2))
        return float(rel), float(ours.sum() / truth.sum())

    rel_shared, energy_shared = error("shared")
    rel_per, _ = error("per-light")
    # measured at this size: per-light 0.0xx, shared 0.0xx (see lights/trace_budget.py for 128²)
    assert rel_shared < 0.05 and abs(energy_shared - 1) < 0.02, (rel_shared, energy_shared)
    assert rel_per < rel_shared < 6 * rel_per + 0.01, (rel_per, rel_shared)


@pytest.mark.gpu
def test_far_thin_walks_fewer_coarse_vpls_and_keeps_the_light(monkeypatch):
    """WGPU_IL_FAR_THIN (an A/B for a GPU, off by default): the spot and directional views the
    budget thins 8× or more gather their far field at half their C. Their far VPLs per pixel
    fall to a quarter; the indirect light stays within a bound of every VPL traced."""
    from wgpu_il import Renderer
    from wgpu_il.passes import far_field

    scene, lights = _lights()
    kw = dict(il="hybrid", shadows="grid", rsm_size=64)
    frames = {}
    for thin in (False, True):
        monkeypatch.setattr(far_field, "FAR_THIN", thin)
        r = Renderer(64, 48, **kw)
        frames[thin] = r.render(scene, lights=lights, buffers=["indirect"])
        thinned = [c for c in r._frame_lights if far_field.view_far_thinned(c)]
        assert bool(thinned) == thin
        assert all(c.trace_thinning >= far_field.FAR_THIN_AT and c.light_kind.far_divisor == 1
                   for c in thinned)
    exact = Renderer(64, 48, trace_budget="per-light", far_shadow_stride=1, near_shadows="all",
                     **kw).render(scene, lights=lights, buffers=["indirect"])
    evaluations = {k: f.stats["vpl_evaluations"] for k, f in frames.items()}
    assert evaluations[True] < evaluations[False], evaluations
    truth = exact.buffers["indirect"][..., :3]
    ours = frames[True].buffers["indirect"][..., :3]
    rel = float(np.sqrt(np.mean((ours - truth) ** 2) / np.mean(truth ** 2)))
    # measured at this size: 2,064,384 evaluations against 2,211,840, rel. RMSE 0.0256 and
    # 98.9 % of the energy
    assert rel < 0.06 and abs(float(ours.sum() / truth.sum()) - 1) < 0.03, rel
