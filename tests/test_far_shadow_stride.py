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
