"""The emissive meshes in the light budget (issue 15): one member, the frame's last light,
counted against `max_il_lights` (beyond it the emitters light nothing, their emission still
shows) and `max_shadowed_lights` (beyond it their IL is not shadowed: no emissive trace), named
"emissive meshes" in the budget's one message. A scene lit by its emitters alone has them
first: always within both budgets."""

import math
import warnings

import numpy as np
import pytest

from wgpu_il.lights.budget import LightBudget
from wgpu_il.lights.emissive import EMISSIVE_MESHES
from wgpu_il.settings import RenderSettings

SIZE = (40, 40)


def _lamp_and_spot():
    """The Cornell box lit by its ceiling lamp and a spot aimed at the back wall."""
    from wgpu_il import SpotLight
    from wgpu_il.scenes.builtins import make_cornell_lamp

    scene = make_cornell_lamp()
    scene.lights = [SpotLight(position=(0.2, 0.45, 0.2), direction=(-0.5, -0.4, -1),
                              intensity=0.2, outer_cone_angle=math.radians(45),
                              inner_cone_angle=math.radians(30), name="spot")]
    return scene


def test_budget_counts_the_emissive_meshes_last_and_names_them():
    """Decisions and message without a GPU: the emissive meshes after the lights, cut first."""
    from wgpu_il import DirectionalLight

    sun, moon = DirectionalLight((0, -1, 0), name="sun"), DirectionalLight((1, -1, 0), name="moon")
    full = LightBudget.of(RenderSettings(), [sun, moon], EMISSIVE_MESHES)
    assert full.lights == (sun, moon, EMISSIVE_MESHES) and full.message(RenderSettings()) is None
    s = RenderSettings(max_il_lights=2, max_shadowed_lights=1)
    b = LightBudget.of(s, [sun, moon], EMISSIVE_MESHES)
    assert b.casts_il(moon) and not b.casts_il(EMISSIVE_MESHES)
    assert not b.is_shadowed(moon) and not b.is_shadowed(EMISSIVE_MESHES)
    # beyond max_il_lights the emitters light nothing, so there is nothing of theirs to shadow:
    # not counted shadowed, nor named unshadowed (the review of 2026-12-17 found "emissive
    # meshes (their indirect light not shadowed)" said of emitters lighting nothing, and
    # shadowed_lights counting them)
    assert b.shadowed == (sun,)
    assert b.message(s) == (
        "max_il_lights=2: 1 of 3 lights are lit directly only (no indirect light): emissive "
        "meshes (seen, lighting nothing); max_shadowed_lights=1: 1 of 3 lights are lit without "
        "shadows (no shadow map, no indirect shadows): moon")
    s = RenderSettings(max_il_lights=1)
    b = LightBudget.of(s, [sun], EMISSIVE_MESHES)
    assert b.shadowed == (sun,) and not b.is_shadowed(EMISSIVE_MESHES)
    assert b.message(s) == ("max_il_lights=1: 1 of 2 lights are lit directly only (no indirect "
                            "light): emissive meshes (seen, lighting nothing)")
    s = RenderSettings(max_shadowed_lights=2)
    b = LightBudget.of(s, [sun, moon], EMISSIVE_MESHES)
    assert b.casts_il(moon) and b.is_shadowed(moon)
    assert b.casts_il(EMISSIVE_MESHES) and not b.is_shadowed(EMISSIVE_MESHES)
    # the same lights without emitters: the same decisions for them, no message
    assert LightBudget.of(s, [sun, moon]).message(s) is None
    # lit by its emitters alone: they are the first member, within every budget
    alone = LightBudget.of(RenderSettings(max_il_lights=1, max_shadowed_lights=1), [],
                           EMISSIVE_MESHES)
    assert alone.casts_il(EMISSIVE_MESHES) and alone.is_shadowed(EMISSIVE_MESHES)
    assert alone.message(RenderSettings()) is None


@pytest.mark.gpu
def test_emitters_over_the_il_budget_give_the_frame_without_emissive_il():
    """max_il_lights=1 with a spot first: the frame is bit for bit the one with
    emissive_vpls=0 (the emitters light nothing; the lamp's emission still shows, at its
    L_e), one warning names the emissive meshes, and the stats say no emissive VPL ran."""
    from wgpu_il import Renderer

    scene = _lamp_and_spot()
    parts = ["indirect", "direct", "gbuffer.position"]
    r = Renderer(*SIZE, shadows="grid", max_il_lights=1)
    with pytest.warns(UserWarning, match=r"^max_il_lights=1: 1 of 2 lights are lit directly "
                                         r"only \(no indirect light\): emissive meshes \(seen, "
                                         r"lighting nothing\)$"):
        over = r.render(scene, buffers=parts)
    without = Renderer(*SIZE, shadows="grid", emissive_vpls=0).render(scene, buffers=parts)
    np.testing.assert_array_equal(over.color, without.color)
    np.testing.assert_array_equal(over.buffers["indirect"], without.buffers["indirect"])
    assert over.stats["emissive_vpls"] == 0
    # nothing of the emitters' is shadowed: they cast no IL and have no direct light
    assert (over.stats["lights"], over.stats["il_lights"], over.stats["shadowed_lights"]) == (2, 1, 1)
    lamp = scene.materials[-1].emissive_radiance
    p = over.buffers["gbuffer.position"]
    seen = (p[..., 3] > 0) & (np.abs(p[..., 1] - (0.555 - 0.001)) < 1e-4)
    assert seen.sum() >= 4
    np.testing.assert_allclose(over.color[seen] - over.buffers["direct"][seen][:, :3]
                               - over.buffers["indirect"][seen][:, :3],
                               np.broadcast_to(lamp, (seen.sum(), 3)), rtol=1e-5)
    # within the budget the emitters do light the box
    within = Renderer(*SIZE, shadows="grid").render(scene, buffers=["indirect"])
    assert within.stats["emissive_vpls"] == 256
    assert (within.buffers["indirect"][..., :3].sum()
            > 2 * without.buffers["indirect"][..., :3].sum())


@pytest.mark.gpu
def test_emitters_over_the_shadow_budget_gather_untraced(monkeypatch):
    """max_shadowed_lights=1 with a spot first: the emissive view gathers its IL as within the
    budget (il.upsampled the same) but traces nothing (no emissive trace recorded): the blocked
    IL is the spot's alone, as in the frame without emissive VPLs. An emitters-only scene with
    both budgets at 1 is lit and traced in full, without a warning."""
    from wgpu_il import Renderer
    from wgpu_il.lights.emissive import EmissiveBlockedPass
    from wgpu_il.scenes.builtins import make_cornell_lamp

    traced = []
    record = EmissiveBlockedPass.record
    monkeypatch.setattr(EmissiveBlockedPass, "record",
                        lambda self, encoder, ctx: (traced.append(1), record(self, encoder, ctx)))
    scene = _lamp_and_spot()
    parts = ["il.upsampled", "shadow.blocked", "indirect"]
    full = Renderer(*SIZE, shadows="grid").render(scene, buffers=parts).buffers
    assert traced == [1]
    r = Renderer(*SIZE, shadows="grid", max_shadowed_lights=1)
    with pytest.warns(UserWarning, match=r"^max_shadowed_lights=1: 1 of 2 lights are lit without "
                                         r"shadows .*: emissive meshes \(their indirect light not "
                                         r"shadowed\)$"):
        over = r.render(scene, buffers=parts)
    assert traced == [1] and over.stats["shadowed_lights"] == 1
    spot_only = Renderer(*SIZE, shadows="grid", emissive_vpls=0).render(scene, buffers=parts)
    np.testing.assert_array_equal(over.buffers["il.upsampled"], full["il.upsampled"])
    np.testing.assert_array_equal(over.buffers["shadow.blocked"][..., :3],
                                  spot_only.buffers["shadow.blocked"][..., :3])
    blocked_by_lamp = full["shadow.blocked"][..., :3] - spot_only.buffers["shadow.blocked"][..., :3]
    assert blocked_by_lamp.max() > 0  # the boxes do shadow the lamp's light when traced
    assert (over.buffers["indirect"] >= full["indirect"] - 1e-6).all()

    traced.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        alone = Renderer(*SIZE, shadows="grid", max_il_lights=1, max_shadowed_lights=1).render(
            make_cornell_lamp(), buffers=())
    assert traced == [1] and alone.stats["emissive_vpls"] == 256
    assert (alone.stats["lights"], alone.stats["il_lights"], alone.stats["shadowed_lights"]) \
        == (1, 1, 1)


@pytest.mark.gpu
def test_emitters_without_area_are_no_member_of_the_budget():
    """A material that emits on meshes of no area places no VPL and records no emissive view,
    so the budget neither names it in its warning nor counts it in the stats (it used to: the
    review of 2026-12-17 found 'emissive meshes (their indirect light not shadowed)' said of a
    lamp scaled to nothing)."""
    from wgpu_il import Renderer

    scene = _lamp_and_spot()
    lamp = next(i for i, mesh in enumerate(scene.meshes)
                if scene.materials[mesh.material].emits)
    scene.meshes[lamp].transform = np.diag([0.0, 0.0, 0.0, 1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # one punctual light within both budgets: no warning
        frame = Renderer(*SIZE, shadows="grid", max_shadowed_lights=1).render(scene, buffers=())
    assert (frame.stats["lights"], frame.stats["il_lights"], frame.stats["shadowed_lights"],
            frame.stats["emissive_vpls"]) == (1, 1, 1, 0)


@pytest.mark.gpu
def test_emitters_only_scene_whose_emitters_have_no_area_is_warned_of():
    """A scene with no light but emitters of no area renders unlit (nothing lights it, nothing
    is seen): said in one warning, as the same scene with emissive_vpls=0 is (the review of
    2026-12-17 found it rendered black without a word)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell_lamp

    scene = make_cornell_lamp()
    lamp = next(i for i, mesh in enumerate(scene.meshes)
                if scene.materials[mesh.material].emits)
    scene.meshes[lamp].transform = np.diag([0.0, 0.0, 0.0, 1.0])
    with pytest.warns(UserWarning, match=r"^scene 'cornell_lamp' has no light, and its emitting "
                                         r"meshes have no area: nothing lights it$"):
        frame = Renderer(*SIZE).render(scene, buffers=())
    assert frame.stats["lights"] == 0 and frame.color.max() == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the listing does not warn
        Renderer(*SIZE).buffer_names(scene)


@pytest.mark.gpu
def test_shadowed_lights_counts_the_emitters_only_with_indirect_shadows():
    """The emissive meshes have no direct light: their only shadow is their traced indirect
    shadow, so with shadows="off" they are not a shadowed light, while the spot keeps its
    shadow map (the review of 2026-12-17 found them counted either way). With il="off" they
    light nothing and are no light of the frame at all."""
    from wgpu_il import Renderer

    scene = _lamp_and_spot()
    counted = {}
    for shadows, il in (("grid", "kernel"), ("off", "kernel"), ("grid", "off")):
        stats = Renderer(16, 16, shadows=shadows, il=il, emissive_vpls=16).render(scene).stats
        counted[shadows, il] = (stats["lights"], stats["shadowed_lights"])
    assert counted == {("grid", "kernel"): (2, 2), ("off", "kernel"): (2, 1),
                       ("grid", "off"): (1, 1)}
