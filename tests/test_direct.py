"""Foundation: adapter, G-buffer exactness, direct-light radiometry and shadows (issue 2)."""

import math

import numpy as np

from conftest import box_mesh, spot_radiance


def test_vulkan_adapter(gpu):
    assert gpu.info["backend_type"] == "Vulkan", gpu.info
    assert "timestamp-query" in gpu.features or gpu.info["adapter_type"] != "CPU"


def test_gbuffer_matches_camera_rays(spot_over_plane):
    from wgpu_il import Renderer
    from wgpu_il.core.projection import camera_clip_from_world

    w, h = 64, 48
    frame = Renderer(w, h, il="off").render(spot_over_plane)
    pos = frame.buffers["gbuffer.position"]
    assert np.all(pos[..., 3] == 1)  # the plane fills the view
    # Cast each pixel centre's ray through the inverse projection; intersect it with y = 0.
    inv = np.linalg.inv(camera_clip_from_world(spot_over_plane.camera, w / h))
    px, py = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    ndc = np.stack([px / w * 2 - 1, 1 - py / h * 2], -1)
    near = np.concatenate([ndc, np.zeros_like(ndc[..., :1]), np.ones_like(ndc[..., :1])], -1) @ inv.T
    far = np.concatenate([ndc, np.full_like(ndc[..., :1], 0.5), np.ones_like(ndc[..., :1])], -1) @ inv.T
    a, b = near[..., :3] / near[..., 3:], far[..., :3] / far[..., 3:]
    t = a[..., 1] / (a[..., 1] - b[..., 1])
    hit = a + t[..., None] * (b - a)
    np.testing.assert_allclose(pos[..., :3], hit, atol=2e-5 * 4)  # float32 at ~4 m range
    np.testing.assert_allclose(frame.buffers["gbuffer.normal"][..., :3].reshape(-1, 3),
                               np.tile([0, 1, 0], (w * h, 1)), atol=1e-6)
    # 16-bit unorm in the packed G-buffer (common/gbuffer_packing.wgsl): within half a step
    np.testing.assert_allclose(frame.buffers["gbuffer.albedo"][..., :3], 0.5, rtol=0, atol=0.5 / 65535)


def test_spot_radiance_on_plane(spot_over_plane):
    from wgpu_il import Renderer

    scene = spot_over_plane
    frame = Renderer(96, 96, il="off", poison=True).render(scene)
    direct = frame.buffers["direct"][..., :3]
    assert not np.isnan(direct).any(), "unwritten texels"
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    expected = spot_radiance(scene.light, 0.5, x, np.array([0, 1, 0]))
    lit = expected[..., 0] > 0.02 * expected[..., 0].max()
    assert lit.sum() > 1000
    rel = np.abs(direct - expected)[lit] / expected[lit]
    assert rel.max() < 0.01, f"max relative error {rel.max():.4f}"
    # Outside the outer cone: exactly zero.
    d = x - scene.light.position
    cos_alpha = -d[..., 1] / np.linalg.norm(d, axis=-1)
    outside = cos_alpha < math.cos(scene.light.outer_cone_angle) - 1e-4
    assert outside.sum() > 100
    assert np.all(direct[outside] == 0)
    # The falloff region (between the cones) is where the glTF t² curve matters: check it too.
    ramp = ((cos_alpha < math.cos(scene.light.inner_cone_angle) - 0.01)
            & (cos_alpha > math.cos(scene.light.outer_cone_angle) + 0.01))
    assert ramp.sum() > 200
    np.testing.assert_allclose(direct[ramp], expected[ramp], rtol=0.01, atol=1e-6)
    # Composite with IL off: the HDR colour is the direct light.
    np.testing.assert_allclose(frame.color, direct, rtol=1e-6)


def _inside_convex(points, hull, margin):
    """Signed test: True where points lie inside the counter-clockwise convex polygon by more than margin."""
    inside = np.ones(points.shape[:-1], bool)
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)  # outward for CCW
        inside &= (points - a) @ normal < -margin
    return inside


def _cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _convex_hull(pts):
    pts = sorted(map(tuple, pts))
    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _cross2(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2])) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]
    return np.array(half(pts) + half(pts[::-1]))


def test_box_shadow_region(spot_over_plane):
    from wgpu_il import Camera, Renderer

    scene = spot_over_plane
    lo, hi = np.array([0.6, 0.0, -0.2]), np.array([0.9, 0.5, 0.2])
    scene.meshes.append(box_mesh(lo, hi))
    # Look straight down at the shadow, which falls beyond the box (away from the light).
    scene.cameras = [Camera.look_at((1.2, 3, 0.001), (1.2, 0, 0), up=(0, 0, -1), yfov_degrees=50)]
    frame = Renderer(128, 128, il="off").render(scene)
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    on_floor = np.abs(x[..., 1]) < 1e-4
    unshadowed = spot_radiance(scene.light, 0.5, x, np.array([0, 1, 0]))[..., 0]
    direct = frame.buffers["direct"][..., 0]
    # Shadow of a box from a point light: hull of the corners projected onto the floor from the light.
    corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
    p = scene.light.position
    t = p[1] / (p[1] - corners[:, 1])
    proj = (p + t[:, None] * (corners - p))[:, [0, 2]]
    hull = _convex_hull(proj)
    xz = x[..., [0, 2]]
    margin = 0.03  # PCF blurs about a texel or two around the edge (~1 cm here)
    dark = on_floor & _inside_convex(xz, hull, margin)
    outside_hull = ~_inside_convex(xz, hull, -margin)
    lit = on_floor & outside_hull & (unshadowed > 0.05 * unshadowed.max())
    assert dark.sum() > 50 and lit.sum() > 500
    assert np.all(direct[dark] < 1e-3 * unshadowed.max()), "light inside the predicted shadow"
    rel = np.abs(direct[lit] - unshadowed[lit]) / unshadowed[lit]
    assert rel.max() < 0.01, f"lit floor deviates by {rel.max():.4f} (shadow acne or leak)"


def test_poison_leaves_no_unwritten_texels(spot_over_plane):
    from wgpu_il import Renderer

    frame = Renderer(40, 30, poison=True).render(spot_over_plane)
    for name, data in frame.buffers.items():
        if data.dtype == np.float32:
            assert not np.isnan(data).any(), f"{name} has unwritten texels"


def test_renderer_reused_across_scenes_and_sizes(spot_over_plane):
    """One renderer, two scenes, two sizes: each frame equals a fresh renderer's frame."""
    import wgpu_il
    from wgpu_il import Renderer

    cornell = wgpu_il.load_scene("cornell")
    settings = dict(rsm_size=64, kernel=5, vpl_level=1)
    shared = Renderer(40, 30, **settings)
    a1 = shared.render(cornell, buffers=()).color
    b1 = shared.render(spot_over_plane, buffers=()).color
    shared.resize(24, 20)
    c1 = shared.render(cornell, buffers=()).color
    assert c1.shape == (20, 24, 3)
    shared.resize(40, 30)
    np.testing.assert_array_equal(shared.render(cornell, buffers=()).color, a1)
    np.testing.assert_array_equal(Renderer(40, 30, **settings).render(spot_over_plane, buffers=()).color, b1)
    np.testing.assert_array_equal(Renderer(24, 20, **settings).render(cornell, buffers=()).color, c1)


def test_directional_light_radiance():
    """A directional light of E lux on a plane: L = ρ/π·E·cosθ everywhere it is unshadowed."""
    from wgpu_il import Camera, DirectionalLight, Material, Renderer, Scene

    from conftest import plane_mesh

    d = np.array([0.3, -1.0, 0.2])
    light = DirectionalLight(direction=d, intensity=3.0, color=[1.0, 0.5, 0.25])
    scene = Scene([plane_mesh(half=2)], [Material("grey", [0.6, 0.6, 0.6, 1])],
                  [Camera.look_at((0, 3, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=40)], [light])
    frame = Renderer(48, 48, il="off").render(scene)
    cos_theta = -d[1] / np.linalg.norm(d)
    expected = 0.6 / math.pi * 3.0 * np.array([1.0, 0.5, 0.25]) * cos_theta
    direct = frame.buffers["direct"][..., :3].reshape(-1, 3)
    np.testing.assert_allclose(direct, np.tile(expected, (len(direct), 1)), rtol=1e-4)


def test_gbuffer_background_ignores_stale_and_poisoned_texels(spot_over_plane):
    """The packed G-buffer target is not cleared (passes/gbuffer.py): after a frame that filled
    it, and with poison on, pixels where nothing is drawn must still read as "no surface"."""
    from wgpu_il import Renderer
    from wgpu_il.scene import Camera

    r = Renderer(40, 32, il="off", poison=True)
    filled = r.render(spot_over_plane, buffers=["gbuffer.position"])
    assert np.all(filled.buffers["gbuffer.position"][..., 3] == 1)
    # half the view above the horizon: the plane's edge is far away, the top rows see nothing
    sideways = Camera.look_at((0, 0.5, 0), (0, 0.5, -1), yfov_degrees=60)
    frame = r.render(spot_over_plane, camera=sideways)
    b = frame.buffers
    sky = b["gbuffer.depth"][..., 0] >= 1.0
    assert 0 < sky.sum() < sky.size
    for name in ("gbuffer.position", "gbuffer.normal", "gbuffer.albedo"):
        assert np.all(b[name][sky] == 0), name
    assert np.all(b["gbuffer.position"][~sky][:, 3] == 1)
    np.testing.assert_allclose(b["gbuffer.position"][~sky][:, 1], 0, atol=1e-5)  # on the plane
    assert np.all(frame.color[sky] == 0)
