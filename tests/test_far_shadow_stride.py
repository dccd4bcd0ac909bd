"""il="hybrid" with indirect shadows traces one in far_shadow_stride of the far field's weak
VPLs and blocks the others in the traced ones' ratio (blocked_il.wgsl, passes/blocked.py
FAR_IMPORTANCE): it must trace far fewer segments and keep the blocked light and the image of
tracing every one (exact brute-force visibility, so only the thinning differs)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("name", ["cornell", "occluder"])
def test_thinned_far_shadows_keep_the_blocked_light(name):
    import wgpu_il
    from wgpu_il import Renderer

    scene = wgpu_il.load_scene(name)
    out = {}
    for stride in (1, 4):
        frame = Renderer(64, 48, il="hybrid", shadows="brute", far_shadow_stride=stride).render(
            scene, buffers=["shadow.blocked_lowres", "indirect"])
        out[stride] = (frame.buffers["shadow.blocked_lowres"][..., :3].astype(float),
                       frame.buffers["indirect"][..., :3].astype(float),
                       frame.stats["segments_traced"])
    (blocked_all, indirect_all, segments_all), (blocked, indirect, segments) = out[1], out[4]
    total = blocked.sum() / blocked_all.sum()
    image = np.sqrt(((indirect - indirect_all) ** 2).sum() / (indirect_all ** 2).sum())
    print(f"{name}: segments {segments_all} -> {segments} ({segments / segments_all:.0%}), blocked "
          f"light {total:.3f} of tracing all, indirect image rel. difference {image:.4f}")
    # measured: Cornell 47 % of the segments, blocked 1.028, image 0.010; occluder 41 %, 1.002, 0.011
    assert segments < 0.6 * segments_all
    assert abs(total - 1) < 0.05
    assert image < 0.05


def test_a_split_chunk_traces_every_unit():
    """The thinned units' blocked share is estimated per invocation: chunks split by the
    retraces (lavapipe's loop limit: a light map on the atrium went 64 → 1 VPLs an invocation)
    left a thinned stratum with nothing traced and its skipped units unblocked (the atrium's
    indirect light drifted 4.3 % toward none shadowed). A split chunk traces every unit: the
    blocked light of stride 1, to float summation order."""
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.passes.blocked import MIN_THINNED_CHUNK

    scene = wgpu_il.load_scene("occluder")
    kw = dict(il="hybrid", shadows="grid")
    exact = Renderer(64, 48, far_shadow_stride=1, **kw).render(
        scene, buffers=["shadow.blocked_lowres"])
    split = Renderer(64, 48, far_shadow_stride=4, **kw)
    split.passes["blocked"].chunk = MIN_THINNED_CHUNK // 4  # as after a retrace
    frame = split.render(scene, buffers=["shadow.blocked_lowres"])
    assert frame.stats["segments_traced"] == exact.stats["segments_traced"]
    a = frame.buffers["shadow.blocked_lowres"][..., :3]
    b = exact.buffers["shadow.blocked_lowres"][..., :3]
    assert b.sum() > 0 and np.abs(a - b).max() <= 1e-5 * np.abs(b).max()
