"""The far field written by the blocked-IL trace (passes/far_field.py far_field_fused,
blocked_il.wgsl FUSED_FAR): with indirect shadows at the far field's resolution, the trace's own
sum of the coarse VPLs replaces the far field pass, and the frame equals the one with the
separate pass (up to the order of a float sum)."""

import numpy as np
import pytest

from wgpu_il import Renderer
from wgpu_il.passes import far_field
from wgpu_il.settings import RenderSettings

BUFFERS = ["il.far_lowres", "il.upsampled", "shadow.blocked_lowres"]


def _frames(monkeypatch, scene, **settings):
    """The frame with the far field fused, then with the separate pass (fresh renderers)."""
    frames = []
    for fused in (True, False):
        monkeypatch.setattr(far_field, "FUSE_FAR_FIELD", fused)
        r = Renderer(96, 80, il="hybrid", shadows="grid", **settings)
        frames.append(r.render(scene, buffers=BUFFERS))
    return frames


def _assert_same(a, b):
    for name in BUFFERS:
        x, y = a.buffers[name], b.buffers[name]
        scale = max(float(np.abs(y).max()), 1e-6)
        np.testing.assert_allclose(x, y, rtol=0, atol=2e-6 * scale, err_msg=name)
    assert float(np.abs(b.buffers["il.far_lowres"][..., :3]).max()) > 0.01  # a far field to lose
    np.testing.assert_allclose(a.color, b.color, rtol=0, atol=1e-5)


def test_fused_far_field_equals_the_far_field_pass(monkeypatch):
    from wgpu_il.scenes.load import load_scene

    fused, separate = _frames(monkeypatch, load_scene("cornell"))
    assert "far_field" not in fused.timings and "far_field" in separate.timings
    _assert_same(fused, separate)
    # the far field's evaluations are the trace's, which the bench's VPL rate leaves out
    far_vpls = 2 * RenderSettings().far_vpls ** 2
    assert fused.stats["far_vpl_evaluations_in_trace"] == fused.stats["far_field_pixels"] * far_vpls
    assert "far_vpl_evaluations_in_trace" not in separate.stats


@pytest.mark.filterwarnings("ignore:max_shadowed_lights=1")
def test_views_over_the_shadow_budget_keep_the_far_field_pass(monkeypatch):
    """cornell4 (2 spots, a point light's six faces, a sun) with one shadowed light: that
    light's far field comes from its trace, the others' from the far field pass."""
    from wgpu_il.scenes.load import load_scene

    scene = load_scene("cornell4")
    fused, separate = _frames(monkeypatch, scene, max_shadowed_lights=1)
    assert "far_field" in fused.timings  # the unshadowed views'
    _assert_same(fused, separate)


@pytest.mark.parametrize("changes, fused", [
    ({}, True),
    ({"shadow_scale": 0.5}, False),  # the trace's pixels are not the far field's
    ({"shadows": "off"}, False),
    ({"il": "kernel"}, False),
])
def test_which_frames_fuse(changes, fused):
    settings = RenderSettings(**{"il": "hybrid", "shadows": "grid", **changes})
    assert far_field.far_field_fused(settings) is fused
    assert far_field.far_field_fused(settings, light_shadowed=False) is False
