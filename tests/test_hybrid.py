"""The hybrid gather (il="hybrid"): the far field against its numpy mirror on fresh random
scenes, the partition of unity between the kernel and the far field, and its energy against the
full gather (docs/VPL_FORM_FACTOR.md "2. Hybrid gather")."""

from __future__ import annotations

import numpy as np
import pytest
from test_indirect import light_clip, random_scene, seeds, vpl_buffers

from wgpu_il.reference import far_field as far_ref
from wgpu_il.reference import indirect as ref


# (64, 0, 4, 5): clusters of 16×16 texels, more than the split's 64 invocations per cluster
@pytest.mark.parametrize("rsm_size, level, far, k", [(64, 1, 8, 5), (64, 2, 4, 3), (32, 0, 8, 7),
                                                     (64, 0, 4, 5)])
def test_far_field_matches_numpy(rsm_size, level, far, k):
    """il.far_lowres (¼ res) = Σ_g E_g with Φ_g − Σ_{t∈g} w(t)Φ_t over every orientation group g
    of every cluster, from the GPU's own fine and coarse VPL maps; the coarse map itself = the
    numpy split of the fine map (far_vpl_split.wgsl), the position snapped onto the group."""
    from wgpu_il import Renderer

    for seed in seeds(1):
        scene = random_scene(seed)
        renderer = Renderer(24, 20, il="hybrid", rsm_size=rsm_size, vpl_level=level,
                            far_vpls=far, kernel=k, poison=True)
        frame = renderer.render(scene)
        fine = vpl_buffers(frame, "vpl" if level else "rsm")
        coarse = vpl_buffers(frame, "vplfar")
        cluster = fine[0].shape[0] // far
        assert coarse[0].shape[:2] == (far, 2 * far)
        expected = far_ref.split_clusters(fine, cluster)
        split = int((expected[0][:, far:, 3] != 0).sum())
        print(f"seed={seed}: {split} of {int((expected[0][:, :far, 3] != 0).sum())} clusters split")
        # a cluster whose split hangs on a float32 rounding (a near-tie of the brightest
        # texels, a normal at the split cosine or equally near both group normals) may be split
        # either way on random inputs (seen once in ~10 CI runs): compared everywhere else
        ambiguous = np.tile(_ambiguous_clusters(fine, cluster, far), (1, 2))
        differ = coarse[0][..., 3] != expected[0][..., 3]
        assert not np.any(differ & ~ambiguous), (
            f"vplfar coverage seed={seed}: split differently at {np.argwhere(differ & ~ambiguous)}")
        clear = ~(np.tile(differ[:, :far] | differ[:, far:], (1, 2)))
        for name, got, want in zip(("normal", "flux"), coarse[1:], expected[1:]):
            np.testing.assert_allclose(got[clear], want[clear], rtol=1e-5, atol=1e-6,
                                       err_msg=f"vplfar.{name} seed={seed}")
        # snapped onto a texel of the group's cluster, no further from the group's mean than
        # numpy's choice (ties between equally near texels may break either way in float32)
        fine_xyz = fine[0].reshape(far, cluster, far, cluster, 4)
        for cy, cx in zip(*np.nonzero(coarse[0][..., 3])):
            block = fine_xyz[cy, :, cx % far, :, :3].reshape(-1, 3)
            assert np.any(np.all(block == coarse[0][cy, cx, :3], axis=1)), f"VPL {cx, cy} off its texels"
        got = frame.buffers["il.far_lowres"][..., :3]
        got = frame.buffers["il.far_lowres"][..., :3]
        assert not np.isnan(got).any(), f"far field unwritten (seed={seed})"
        want = far_ref.far_field(frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"],
                                 fine, coarse, light_clip(renderer, scene), k, 0.0)
        err = np.abs(got - want) / (np.abs(want) + 1e-4 * np.abs(want).max())
        print(f"seed={seed}: far field max rel. error {err.max():.2e}, "
              f"{np.count_nonzero(want.sum(-1))} lit pixels of {want.shape[0] * want.shape[1]}")
        assert err.max() < 1e-3, f"seed={seed}"


#: relative margin under which a split decision counts as a float32 rounding (f32 ulp ~6e-8,
#: the shader's sums of up to 64 texels ~1e-6)
SPLIT_MARGIN = 1e-5


def _ambiguous_clusters(fine_vpls, cluster: int, far: int) -> np.ndarray:
    """(far, far) bool: clusters whose split (far_ref.split_clusters) has a decision within
    SPLIT_MARGIN of flipping: the brightest texel's choice, a texel against the split cosine,
    a texel between the two group normals."""
    out = np.zeros((far, far), bool)
    for cy, cx, _, n, f in far_ref.live_clusters(fine_vpls, cluster):
        w = f[:, :3] @ far_ref.LUMINANCE
        seed = n[int(np.argmax(w))]
        # texels about as bright as the brightest, facing elsewhere: either may seed
        rivals = w >= w.max() * (1 - SPLIT_MARGIN)
        near_tie = bool(np.any(np.abs(n[rivals] - seed).max(-1) > 1e-6))
        at_cos = np.abs(n @ seed - far_ref.SPLIT_COS).min() < SPLIT_MARGIN
        in_a = n @ seed >= far_ref.SPLIT_COS
        between = False
        if (~in_a).any():
            na = (w[in_a, None] * n[in_a]).sum(0)
            nb = (w[~in_a, None] * n[~in_a]).sum(0)
            na, nb = (v / max(np.linalg.norm(v), 1e-30) for v in (na, nb))
            between = np.abs(n @ na - n @ nb).min() < SPLIT_MARGIN
        out[cy, cx] = near_tie or at_cos or between
    return out


def test_partition_of_unity():
    """Near + far counts every fine texel's flux once, per channel, whatever the receiver's
    sub-texel position: Σ_t w(t)Φ_t + Σ_c (Φ_c − Σ_{t∈c} w(t)Φ_t) = Σ_t Φ_t; clusters wholly
    outside the kernel keep all of Φ_c, those wholly inside its weight-1 interior none, so for
    them near + far equals the full gather at either level exactly."""
    rng = np.random.default_rng()
    size, cluster, k = 32, 4, 9
    flux = np.zeros((size, size, 4))
    flux[..., :3] = rng.uniform(0, 1, (size, size, 3)) * (rng.uniform(size=(size, size, 1)) > 0.2)
    for _ in range(50):
        t0 = rng.integers(-k, size + k, 2)
        sub = rng.uniform(0, 1, 2)
        w = far_ref.kernel_weights(t0, sub, True, k, size)
        far = far_ref.far_fluxes(flux, w, cluster)
        near = (w[..., None] * flux[..., :3]).sum((0, 1))
        np.testing.assert_allclose(near + far.sum((0, 1)), flux[..., :3].sum((0, 1)), rtol=1e-12)
        blocks = w.reshape(size // cluster, cluster, size // cluster, cluster)
        phi_c = flux[..., :3].reshape(size // cluster, cluster, size // cluster, cluster, 3).sum((1, 3))
        outside = np.all(blocks == 0, axis=(1, 3))
        inside = np.all(blocks == 1, axis=(1, 3))
        np.testing.assert_array_equal(far[outside], phi_c[outside])
        np.testing.assert_allclose(far[inside], 0.0, atol=1e-12)
        assert np.all(far >= -1e-12)
    assert not far_ref.kernel_weights(t0, sub, False, k, size).any()


def test_hybrid_has_the_full_gathers_energy():
    """On the Cornell box the kernel alone gathers a fraction of the light (its 16² VPLs of the
    64² map reach ~1/16 of the view: 0 %, 12 %, 53 % of the full gather by third at 96²); near +
    far (level 1, split clusters) has the full gather's energy in every third (measured 1.023,
    0.976, 0.956; level 2 with one VPL per cluster: 1.016, 0.991, 0.930). The bottom
    third's loss comes from merging RSM texels at all, not from the far field's 8×8 clusters
    (before snapping VPLs onto surfaces the far field had 0.89 of full − kernel there, and 0.90
    with far_vpls = 64, the kernel's own 4×4 VPLs as far field): close to a corner a merged
    VPL's disk, with its centre's cosines, underestimates the patch's light."""
    import wgpu_il
    from wgpu_il import Renderer

    scene = wgpu_il.load_scene("cornell")
    # shadows off and one buffer read back: il.upsampled is the unshadowed IL (the blocked IL is
    # its own texture), bit-identical to the default settings' (checked), and the full gather's
    # blocked pass (every VPL traced per pixel) took 92 of this test's 103 s on lavapipe
    il = {mode: Renderer(96, 96, il=mode, shadows="off").render(scene, buffers=["il.upsampled"])
          .buffers["il.upsampled"][..., :3] for mode in ("kernel", "hybrid", "full")}
    for third in range(3):
        rows = slice(32 * third, 32 * (third + 1))
        energy = {m: float(v[rows].sum()) for m, v in il.items()}
        print(f"third {third}: kernel {energy['kernel'] / energy['full']:.3f}, "
              f"hybrid {energy['hybrid'] / energy['full']:.3f} of the full gather")
        assert energy["kernel"] < (0.01 if third == 0 else 0.6) * energy["full"]
        assert 0.9 < energy["hybrid"] / energy["full"] < 1.05


def test_near_plus_far_is_the_full_gather_with_one_texel_clusters():
    """With far_vpls = the kernel's VPL-map side, every cluster is one fine texel (wholly inside,
    outside or on the border of the kernel, never split), so near + far at the same receivers
    must be the full gather over that VPL map: Σ_t w(t)·E_t + Σ_t (1 − w(t))·E_t = Σ_t E_t."""
    from wgpu_il import Renderer

    for seed in seeds(1):
        scene = random_scene(seed)
        renderer = Renderer(24, 20, il="hybrid", il_scale=0.25, rsm_size=32, vpl_level=1,
                            far_vpls=16, kernel=9, poison=True)
        frame = renderer.render(scene)
        near = frame.buffers["il.lowres"][..., :3].astype(float)
        far = frame.buffers["il.far_lowres"][..., :3].astype(float)
        assert near.shape == far.shape
        full = ref.gather("full", frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"],
                          vpl_buffers(frame, "vpl"), light_clip(renderer, scene), 9, 0.0,
                          il_scale=0.25)
        err = np.abs(near + far - full) / (np.abs(full) + 1e-5 * np.abs(full).max())
        print(f"seed={seed}: near + far vs full gather over the VPL map: max rel. error "
              f"{err.max():.2e}; the kernel alone has {near.sum() / full.sum():.1%} of it")
        assert err.max() < 1e-4, f"seed={seed}"
