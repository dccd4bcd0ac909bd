"""Proxy blockers (shadows="proxies", issue 16): the fits against their definition, the GPU trace
against wgpu_il/reference/proxies.py on fresh random segments, and the error of proxy shadows
against exact tracing (brute force) on the Cornell box and the atrium."""

import numpy as np
import pytest

from wgpu_il.reference import proxies as ref
from wgpu_il.scenes.builtins import make_cornell

pytestmark = pytest.mark.gpu


def rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q


def test_box_fit_of_a_rotated_box_is_the_box():
    """The 8 corners of a rotated 1 × 2 × 4 box: the fitted box is that box (|u|∞ = 1 at every
    corner), the ellipsoid its circumscribed one (|u| = 1 at every corner)."""
    corners = np.array([[x, y, z] for x in (-.5, .5) for y in (-1, 1) for z in (-2, 2)])
    rot, shift = rotation(3), np.array([0.3, -1.0, 2.0])
    v = corners @ rot.T + shift
    c, a = ref.fit(v, ref.BOX, 1e-6)
    np.testing.assert_allclose(c, shift, atol=1e-9)
    np.testing.assert_allclose(np.abs((v - c) @ a.T), 1.0, atol=1e-9)
    c, a = ref.fit(v, ref.ELLIPSOID, 1e-6)
    np.testing.assert_allclose(np.linalg.norm((v - c) @ a.T, axis=1), 1.0, atol=1e-9)


@pytest.mark.parametrize("kind", ["boxes", "ellipsoids"])
def test_gpu_proxy_trace_matches_numpy(kind):
    """4,000 random segments through the Cornell box's proxies: the GPU trace
    (structures/proxies.wgsl through blocked.trace_segments) equals the float64 reference on all
    but segments within rounding of a primitive's surface (at most 0.1 %)."""
    from wgpu_il import Renderer
    from wgpu_il.passes.blocked import trace_segments

    r = Renderer(32, 24, rsm_size=16, kernel=3, shadows="proxies", shadow_proxies=kind)
    r.render(make_cornell(), buffers=())
    structure = r.trace_structure()
    assert len(structure.prims) == len(make_cornell().meshes)
    lo, hi = (np.asarray(b) for b in r.gpu_scene.bounds)
    rng = np.random.default_rng(11)
    p0, p1 = rng.uniform(lo, hi, (4000, 3)), rng.uniform(lo, hi, (4000, 3))
    t = trace_segments(structure, p0.astype(np.float32), p1.astype(np.float32))
    want = ref.visibility(structure.prims, p0.astype(np.float32), p1.astype(np.float32))
    differ = int((t["structure"] != want).sum())
    print(f"{kind}: {int(want.sum())}/4000 blocked by the proxies, {int(t['brute'].sum())} by "
          f"the triangles; {differ} differ from numpy")
    assert t["structure_complete"].all() and 0.05 < want.mean() < 0.95
    assert differ <= 4


def blocked_error(scene, kind, **kw):
    """Relative RMSE and energy ratio of the blocked IL with proxies against exact tracing."""
    from wgpu_il import Renderer

    out = {}
    for mode in ("proxies", "bvh"):  # bvh: exact (= brute force, tests/test_bvh.py)
        f = Renderer(64, 48, shadows=mode, shadow_proxies=kind, **kw).render(
            scene, buffers=["shadow.blocked_lowres"])
        out[mode] = f.buffers["shadow.blocked_lowres"][..., :3].astype(np.float64)
    a, b = out["proxies"], out["bvh"]
    return float(np.sqrt(((a - b) ** 2).mean() / (b ** 2).mean())), float(a.sum() / b.sum())


@pytest.mark.parametrize("kind", ["boxes", "ellipsoids"])
def test_proxy_shadow_error_against_exact(kind):
    """Blocked IL of the proxies against exact tracing, 64×48, K = 7: the measured relative
    RMSE (docs/SHADOW_STRUCTURES.md; measured on lavapipe: boxes 0.49 Cornell / 0.94 atrium,
    ellipsoids 0.84 / 0.91) stays within 1.25× of it: proxy shadows are coarse, and a mesh
    never shadows itself (segments with an end inside its primitive ignore it)."""
    from wgpu_il.scenes.load import load_scene

    kw = dict(il="kernel", rsm_size=32, kernel=7, vpl_level=0, shadow_scale=0.5)
    cornell = blocked_error(make_cornell(), kind, **kw)
    atrium = blocked_error(load_scene("atrium"), kind, **kw)
    print(f"{kind}: cornell rel RMSE {cornell[0]:.3f}, energy {cornell[1]:.3f}; atrium rel RMSE "
          f"{atrium[0]:.3f}, energy {atrium[1]:.3f}")
    bound = {"boxes": (0.62, 1.18), "ellipsoids": (1.05, 1.14)}[kind]
    assert cornell[0] < bound[0] and atrium[0] < bound[1]
    assert 0.3 < cornell[1] < 1.5 and 0.3 < atrium[1] < 1.5  # some blocked energy, not all
