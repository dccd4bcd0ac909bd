"""il="hybrid" with indirect shadows traces the kernel's (K+1)² VPLs as `near_shadows` says
(settings.py; passes/blocked.py NEAR_SHADOW_UNITS): every texel, G×G groups merged into one
segment each, or one in S of them per pixel with the rest blocked in the traced ones' ratio.
The near field's part of the trace (its VPL chunks of the pass's partial sums) against the
numpy reference (reference/visibility.py blocked_il), on fresh random scenes; and the options
against tracing every kernel VPL on the Cornell box."""

from __future__ import annotations

import numpy as np
import pytest
from test_indirect import random_scene, seeds
from test_shadows import receivers

from wgpu_il.passes.blocked import NEAR_SHADOW_UNITS
from wgpu_il.settings import NEAR_SHADOWS, RenderSettings

pytestmark = pytest.mark.gpu

#: K = 7 (an 8×8 union) on a 32² RSM, a small far field; brute force: exact visibility, so only
#: the near field's option differs from the reference
SMALL = dict(il="hybrid", rsm_size=32, kernel=7, vpl_level=0, shadows="brute", grid=8,
             shadow_scale=0.5, d_min=0.01, far_vpls=4)


def test_every_choice_has_its_units():
    assert set(NEAR_SHADOWS) == set(NEAR_SHADOW_UNITS)
    assert NEAR_SHADOW_UNITS["all"] == (1, 1, 0.0)
    assert RenderSettings().near_shadows in NEAR_SHADOWS


def near_partial(renderer) -> tuple[np.ndarray, int]:
    """The last trace's partial sums of the chunks that hold the near field's units only, summed
    per pixel (low-res H×W×4: blocked rgb, segments), and the VPLs per invocation."""
    from wgpu_il.gpu import resources as g

    blocked = renderer.passes["blocked"]
    layout = blocked.recorded
    row = -(-(blocked.kernel_size + 1) // blocked.near_group)
    near = row * row
    assert near % layout.used == 0, "a chunk mixes near and far VPLs"
    w, h = renderer.settings.shadow_size
    partial = g.read_buffer(renderer.device, blocked.partial, np.float32)
    partial = partial[:layout.pixels * layout.chunks * 4].reshape(layout.chunks, h, w, 4)
    return partial[:near // layout.used].astype(np.float64).sum(axis=0), layout.used


@pytest.mark.parametrize("option,kernel,chunk", [
    *((o, 7, 16) for o in ("all", "merge2", "merge4", "stride2", "stride4", "merge2-stride2",
                           "merge2-split25", "merge2-split50")),
    # K = 15: a chunk of all 256 units, four of the trace's 64-unit windows, each of whose
    # strided units are traced after it from its mask (blocked_il.wgsl DEFER_WINDOW)
    ("stride4", 15, 256)])
def test_near_field_trace_matches_numpy(option, kernel, chunk):
    """The near chunks' blocked light and segments per pixel = numpy's Σ over the option's
    units (float64, brute-force visibility), up to segments that graze an edge."""
    from wgpu_il import Renderer
    from wgpu_il.lights.kinds import light_projection
    from wgpu_il.passes.blocked import EPS_T
    from wgpu_il.reference.visibility import blocked_il

    group, stride, split = NEAR_SHADOW_UNITS[option]
    units = (-(-(kernel + 1) // group)) ** 2
    blocked_pixels = 0
    for seed in seeds(2):
        scene = random_scene(seed)
        r = Renderer(48, 40, **{**SMALL, "kernel": kernel}, near_shadows=option)
        # chunks of the near units alone (and the stride's ratio over `chunk` units at most)
        r.passes["blocked"].chunk = min(chunk, units)
        f = r.render(scene, buffers=["gbuffer.position", "gbuffer.normal", "rsm.position",
                                     "rsm.normal", "rsm.flux", "shadow.blocked_lowres"])
        s = r.settings
        x, n, fg = receivers(f, s)
        gpu, chunk = near_partial(r)
        gpu = gpu[fg]
        gpu_scene = r.upload(scene)
        clip = light_projection(scene.light, gpu_scene.bounds, s.rsm_size).clip_from_world
        prefix, _ = r.vpl_source()
        py, px = np.nonzero(fg)
        ref = blocked_il(x, n, f.buffers[f"{prefix}.position"], f.buffers[f"{prefix}.normal"],
                         f.buffers[f"{prefix}.flux"], gpu_scene.world_positions,
                         gpu_scene.world_triangles, mode="kernel", light_clip=clip,
                         kernel=s.kernel, d_min=s.d_min, offset=f.stats["shadow_offset"],
                         eps_t=EPS_T, near_group=group, near_stride=stride, near_split=split,
                         pixels=np.stack([px, py], -1), chunk=chunk)
        ok = ~ref["near_texel_edge"]
        assert ok.mean() > 0.95
        # segments per pixel, but for units whose contribution float32 rounds to 0 or not
        miss = np.abs(gpu[ok, 3] - ref["segments"][ok])
        assert np.all(miss <= ref["marginal_segments"][ok]), f"seed={seed}: {miss.max()}"
        assert miss.sum() <= 0.02 * ref["segments"][ok].sum() + 1, f"seed={seed}"
        err = np.abs(gpu[ok, :3] - ref["blocked"][ok])
        allowed = ref["ambiguous"][ok] + 1e-4 * (ref["blocked"][ok] + ref["ambiguous"][ok]) + 1e-7
        assert np.all(err <= allowed), f"seed={seed}: max excess {np.max(err - allowed):.3g}"
        blocked_px = int((ref["blocked"][ok] > 0).any(-1).sum())
        print(f"{option} seed={seed}: {ref['segment_count']} near segments, "
              f"{ref['grazing_segments']} grazing, {blocked_px} pixels with blocked near VPLs, "
              f"Σ GPU {gpu[:, :3].sum():.5f} numpy {ref['blocked'].sum():.5f}")
        blocked_pixels += blocked_px
    assert blocked_pixels > 10, "too few near shadows: the test would prove nothing"


def test_fewer_near_segments_keep_the_blocked_light():
    """On the Cornell box (brute force): every option traces fewer segments than `all` and keeps
    the blocked light and the indirect image close to it."""
    import wgpu_il
    from wgpu_il import Renderer

    scene = wgpu_il.load_scene("cornell")
    out = {}
    for option in NEAR_SHADOWS:
        frame = Renderer(64, 48, il="hybrid", shadows="brute", near_shadows=option).render(
            scene, buffers=["shadow.blocked_lowres", "indirect"])
        out[option] = (frame.buffers["shadow.blocked_lowres"][..., :3].astype(float),
                       frame.buffers["indirect"][..., :3].astype(float),
                       frame.stats["segments_traced"])
    blocked_all, indirect_all, segments_all = out["all"]
    for option, (blocked, indirect, segments) in out.items():
        total = blocked.sum() / blocked_all.sum()
        image = np.sqrt(((indirect - indirect_all) ** 2).sum() / (indirect_all ** 2).sum())
        print(f"{option}: segments {segments_all} -> {segments} ({segments / segments_all:.0%}), "
              f"blocked light {total:.4f} of tracing all, indirect image rel. difference "
              f"{image:.4f}")
        # measured (64×48): at most 0.7 % off in blocked light and 0.8 % in the image (merge4);
        # the default (merge2-split50) 80 % of the segments, 0.14 % and 0.16 %
        if option != "all":
            assert segments < segments_all, option
        assert abs(total - 1) < 0.015, option
        assert image < 0.015, option
    _, default_indirect, default_segments = out[RenderSettings().near_shadows]
    assert default_segments < 0.9 * segments_all
    assert np.sqrt(((default_indirect - indirect_all) ** 2).sum() / (indirect_all ** 2).sum()) < 0.005
