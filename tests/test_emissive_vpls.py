"""Emissive meshes light the scene (issue 15, step 2): VPLs sampled on the emitting triangles
(area-weighted, stratified, flux π·L_e·A/N each), gathered for every receiver and traced for
indirect shadows. References: the VPLs' own numpy properties, a numpy Σ of their irradiance
(the GPU gather exactly), the form-factor integral of a small emissive quad (the VPL estimate
converges to it), numpy brute-force visibility for the blocked part, and rebuilds on motion."""

import math

import numpy as np
import pytest

from wgpu_il.lights.emissive import emissive_irradiance, sample_emissive_vpls, vpl_side, vpl_texels

L_E = np.array([2.0, 3.0, 4.0])  # emitted radiance of the lamp, W/(sr·m²)
HEIGHT = 0.6                     # the lamp's height above the floor
HALF = 0.3                       # the lamp's half side: a 0.6 m square facing down


def lamp_scene(light=True, blocker=False):
    """A grey floor (ρ = 0.5) under a square lamp facing down (single-sided: the camera above
    sees through its back), a zero-intensity spot or no punctual light at all."""
    from wgpu_il import Camera, Material, Mesh, Scene, SpotLight

    from conftest import box_mesh, plane_mesh

    h, a = HEIGHT, HALF
    lamp = Mesh("lamp", positions=[[-a, h, -a], [a, h, -a], [a, h, a], [-a, h, a]],
                indices=[[0, 1, 2], [0, 2, 3]], material=1,  # counter-clockwise from below
                normals=np.tile([0.0, -1.0, 0.0], (4, 1)))
    meshes = [plane_mesh(3.0), lamp]
    if blocker:
        meshes.append(box_mesh([-0.1, 0.2, -0.1], [0.1, 0.3, 0.1], "blocker", material=0))
    materials = [Material("grey", [0.5, 0.5, 0.5, 1]),
                 Material("lamp", [0.2, 0.2, 0.2, 1], emissive=L_E / 4, emissive_strength=4.0)]
    camera = Camera.look_at((0, 2.2, 1.6), (0, 0, 0), yfov_degrees=55)
    lights = [SpotLight([0, 3, 0], [0, -1, 0], intensity=0.0)] if light else []
    return Scene(meshes, materials, [camera], lights, name="lamp")


def lamp_irradiance(x, n=240):
    """E(x) at floor points x (P, 3) under the lamp: L_e ∫ cos θ_e cos θ_r / r² dA, midpoint
    rule on n² cells of the lamp (cos θ_e = cos θ_r = h/r: E = L_e ∫ h²/r⁴ dA)."""
    u = ((np.arange(n) + 0.5) / n * 2 - 1) * HALF
    gx, gz = np.meshgrid(u, u)
    cell = (2 * HALF / n) ** 2
    # 64 points at a time: the same sums row by row (bit-identical, checked), without
    # (P, n²) temporaries of ~0.3 GB at 700 points (10.4 -> 1.8 s on lavapipe's loaded host)
    irradiance = []
    for rows in range(0, len(x), 64):
        q = x[rows:rows + 64]
        dx = q[:, 0][:, None] - gx.ravel()[None]
        dz = q[:, 2][:, None] - gz.ravel()[None]
        h = HEIGHT - q[:, 1][:, None]
        r2 = dx * dx + dz * dz + h * h
        irradiance.append(np.sum(h * h / (r2 * r2), axis=1) * cell)
    return np.concatenate(irradiance)[:, None] * L_E


def floor_points(count=400, extent=1.2, seed=0):
    rng = np.random.default_rng(seed)
    x = np.zeros((count, 3))
    x[:, [0, 2]] = rng.uniform(-extent, extent, (count, 2))
    return x


def test_vpls_are_area_weighted_stratified_and_carry_the_emitted_power():
    """Σ Φ_j = π·L_e·A exactly (one-sided Lambertian emitter); every VPL lies on an emitting
    triangle with its face normal; each triangle gets its area's share of the N VPLs to within
    one (stratified); the VPLs are the same every call (seeded)."""
    from wgpu_il import Material, Mesh, Scene

    big = Mesh("big", [[0, 0, 0], [2, 0, 0], [0, 0, 1]], [[0, 2, 1]], material=1)  # area 1, normal +y
    small = Mesh("small", [[0, 1, 0], [0, 1, 0.5], [0, 1.5, 0]], [[0, 1, 2]], material=1)  # 1/8, −x
    dark = Mesh("dark", [[5, 0, 0], [6, 0, 0], [5, 0, 1]], [[0, 2, 1]], material=0)
    scene = Scene([big, small, dark], [Material("plain"), Material("glow", emissive=[1, 2, 3],
                                                                    emissive_strength=2.0)])

    class Geometry:  # what sample_emissive_vpls reads of a GpuScene
        from wgpu_il.gpu.scene import world_geometry
        positions, _, _, world_triangles, _ = world_geometry(scene)
        world_positions = positions

    from wgpu_il.gpu.scene import MeshRange

    Geometry.ranges = [MeshRange(0, 3, 0, 1), MeshRange(3, 3, 1, 1), MeshRange(6, 3, 2, 1)]
    vpls = sample_emissive_vpls(scene, Geometry, 90)
    assert len(vpls) == 90 and vpls.total_area == pytest.approx(1.125) and vpls.triangles == 2
    np.testing.assert_allclose(vpls.flux.sum(0), math.pi * np.array([2, 4, 6]) * 1.125, rtol=1e-12)
    np.testing.assert_allclose(vpls.area, 1.125 / 90)
    on_big = np.abs(vpls.position[:, 1]) < 1e-12
    on_small = np.abs(vpls.position[:, 0]) < 1e-12
    assert np.all(on_big ^ on_small)
    assert abs(on_big.sum() - 80) <= 1 and abs(on_small.sum() - 10) <= 1
    np.testing.assert_allclose(vpls.normal[on_big], np.tile([0, 1, 0], (on_big.sum(), 1)), atol=1e-12)
    np.testing.assert_allclose(vpls.normal[on_small], np.tile([-1, 0, 0], (on_small.sum(), 1)), atol=1e-12)
    p = vpls.position[on_big]
    assert np.all((p[:, 0] >= 0) & (p[:, 2] >= 0) & (p[:, 0] / 2 + p[:, 2] <= 1 + 1e-12))
    again = sample_emissive_vpls(scene, Geometry, 90)
    np.testing.assert_array_equal(again.position, vpls.position)
    side = vpl_side(90)
    position, normal, flux = vpl_texels(vpls, side)
    assert side == 10 and position[..., 3].sum() == 90 and flux[..., 3].sum() == pytest.approx(1.125)


def test_vpl_estimate_converges_to_the_form_factor_integral():
    """The emissive VPLs' irradiance on the floor (numpy Σ, as the gather sums it) converges to
    the lamp's form-factor integral as N grows: each 4× more VPLs cut the rel. RMSE by ≥ 1.5×,
    below 0.5 % at 1024."""
    from wgpu_il.renderer import Renderer

    scene = lamp_scene()
    gpu_scene = Renderer(8, 8).upload(scene)
    x = floor_points()
    n = np.tile([0.0, 1.0, 0.0], (len(x), 1))
    exact = lamp_irradiance(x)
    errors = {}
    for count in (16, 64, 256, 1024):
        vpls = sample_emissive_vpls(scene, gpu_scene, count)
        estimate = emissive_irradiance(vpls, x, n)
        errors[count] = np.sqrt(np.mean((estimate - exact) ** 2) / np.mean(exact ** 2))
    print("emissive VPLs vs the form-factor integral, rel. RMSE:",
          {k: f"{v:.2e}" for k, v in errors.items()})
    counts = sorted(errors)
    assert all(errors[b] < errors[a] / 1.5 for a, b in zip(counts, counts[1:]))
    assert errors[1024] < 5e-3


@pytest.mark.parametrize("light", [True, False], ids=["with-a-spot", "emitters-only"])
def test_gpu_gather_of_the_emissive_vpls_matches_numpy_and_the_integral(light):
    """emissive.il_lowres (the emissive view's gather) = numpy Σ of the same VPLs at the
    receivers, to float32; the floor's radiance ρ/π·E against the form-factor integral (the
    gather's upsampling included) within 2 % rel. RMSE at the default 256 VPLs. A scene with no
    punctual light renders lit by its emitters alone."""
    from wgpu_il import Renderer

    scene = lamp_scene(light=light)
    r = Renderer(64, 48, il="hybrid")
    f = r.render(scene, buffers=["emissive.il_lowres", "indirect", "gbuffer.position",
                                 "gbuffer.normal"])
    assert f.stats["emissive_vpls"] == 256
    s = r.settings
    low = s.il_size
    qy, qx = np.mgrid[0:low[1], 0:low[0]]
    step = round(1 / s.il_scale)
    px = np.minimum(np.floor((qx + 0.5) * step).astype(int), s.width - 1)
    py = np.minimum(np.floor((qy + 0.5) * step).astype(int), s.height - 1)
    pos, nor = f.buffers["gbuffer.position"][py, px], f.buffers["gbuffer.normal"][py, px]
    fg = pos[..., 3] > 0
    ref = emissive_irradiance(r._emissive.vpls, pos[fg][:, :3].astype(np.float64),
                              nor[fg][:, :3].astype(np.float64))
    gpu = f.buffers["emissive.il_lowres"][fg][:, :3]
    assert ref.max() > 0.5
    np.testing.assert_allclose(gpu, ref, rtol=2e-4, atol=1e-6 * ref.max())

    position = f.buffers["gbuffer.position"]
    floor = (position[..., 3] > 0) & (np.abs(position[..., 1]) < 1e-4)
    floor &= np.hypot(position[..., 0], position[..., 2]) < 1.2
    expected = 0.5 / math.pi * lamp_irradiance(position[floor][:, :3].astype(np.float64))
    ours = f.buffers["indirect"][floor][:, :3]
    rel_rmse = np.sqrt(np.mean((ours - expected) ** 2) / np.mean(expected ** 2))
    print(f"floor under the lamp vs the form-factor integral: rel. RMSE {rel_rmse:.2e}")
    assert floor.sum() > 800 and rel_rmse < 0.02
    if not light:
        with_zero_spot = Renderer(64, 48, il="hybrid").render(lamp_scene(light=True))
        np.testing.assert_allclose(f.color, with_zero_spot.color, rtol=1e-6, atol=1e-7)


def test_moving_the_emitter_rebuilds_its_vpls():
    """Moving the lamp moves its VPLs (GpuScene.version): the reused renderer's frame equals
    a fresh renderer's frame of the moved scene, and differs from the frame before."""
    from wgpu_il import Renderer

    scene = lamp_scene()
    r = Renderer(48, 40, il="hybrid", shadows="grid")
    before = r.render(scene)
    moved = np.eye(4)
    moved[:3, 3] = (0.5, 0.1, -0.2)
    scene.set_transform("lamp", moved)
    after = r.render(scene)
    fresh = Renderer(48, 40, il="hybrid", shadows="grid").render(scene)
    np.testing.assert_array_equal(after.color, fresh.color)
    assert np.abs(after.color - before.color).max() > 0.05
    np.testing.assert_allclose(r._emissive.vpls.position[:, 1], HEIGHT + 0.1, atol=1e-6)


@pytest.mark.parametrize("shadows, scale", [("brute", None), ("grid", None), ("grid", 1.0)])
def test_emissive_vpls_cast_indirect_shadows_through_the_structure(shadows, scale):
    """A box between lamp and floor: the emissive view's emissive.blocked_lowres (at the
    lights' shadow_scale, or its own emissive_shadow_scale) = Σ_j E_j·[segment j blocked] with
    numpy brute-force visibility, to float32 (grazing segments bounded by their share), and the
    shadow shows on the floor."""
    from test_shadows import receivers

    from wgpu_il import Renderer
    from wgpu_il.passes.blocked import EPS_T
    from wgpu_il.reference.visibility import blocked_il

    scene = lamp_scene(blocker=True)
    r = Renderer(48, 40, il="hybrid", shadows=shadows, grid=8, shadow_scale=0.5,
                 emissive_vpls=64, emissive_shadow_scale=scale)
    f = r.render(scene, buffers=["emissive.blocked_lowres", "gbuffer.position", "gbuffer.normal",
                                 "indirect"])
    x, n, fg = receivers(f, r.settings.replace(shadow_scale=scale or 0.5))
    assert fg.shape[::-1] == r.settings.emissive_shadow_size
    gpu_scene = r.upload(scene)
    position, normal, flux = vpl_texels(r._emissive.vpls, vpl_side(64))
    ref = blocked_il(x, n, position, normal, flux, gpu_scene.world_positions,
                     gpu_scene.world_triangles, mode="full", d_min=r.settings.d_min,
                     offset=f.stats["shadow_offset"], eps_t=EPS_T)
    gpu = f.buffers["emissive.blocked_lowres"][fg]
    err = np.abs(gpu[:, :3] - ref["blocked"])
    allowed = ref["ambiguous"] + 1e-4 * (ref["blocked"] + ref["ambiguous"]) + 1e-7
    assert np.all(err <= allowed), f"max excess {np.max(err - allowed):.3g}"
    np.testing.assert_array_equal(gpu[:, 3], ref["segments"])
    blocked_px = (ref["blocked"] > 0).any(-1).sum()
    print(f"emissive/{shadows}: {ref['segment_count']} segments, {blocked_px} receivers with "
          f"blocked VPLs, Σ blocked GPU {gpu[:, :3].sum():.4f} / numpy {ref['blocked'].sum():.4f}")
    assert blocked_px > 20 and ref["grazing_segments"] <= 0.05 * ref["segment_count"]
    # under the box the floor is darker than beside it at the same distance from the lamp
    p = f.buffers["gbuffer.position"]
    floor = (p[..., 3] > 0) & (np.abs(p[..., 1]) < 1e-4)
    under = floor & (np.hypot(p[..., 0], p[..., 2]) < 0.2)  # the part the camera sees
    unshadowed = Renderer(48, 40, il="hybrid", emissive_vpls=64).render(
        scene, buffers=["indirect"]).buffers["indirect"]
    ratio = f.buffers["indirect"][under].mean() / unshadowed[under].mean()
    print(f"floor near the box: {ratio:.2f} of the unshadowed light ({under.sum()} pixels)")
    assert under.sum() > 10 and ratio < 0.9  # a penumbra: the 0.6 m lamp is 3× the box


def test_emissive_vpls_setting_is_checked_and_off_at_zero():
    from wgpu_il import Renderer
    from wgpu_il.errors import SettingsError

    with pytest.raises(SettingsError, match=r"emissive_vpls must be in 0\.\.16384"):
        Renderer(8, 8, emissive_vpls=-1)
    f = Renderer(32, 24, il="hybrid", emissive_vpls=0).render(lamp_scene(), buffers=["indirect"])
    assert f.stats["emissive_vpls"] == 0 and f.buffers["indirect"][..., :3].max() == 0  # dark spot


def test_pipelined_frames_with_a_moving_emitter_equal_single_renders():
    """Frames in flight (depth 3) rebuild the emissive VPLs at each frame's own geometry: bit
    for bit what render() gives one frame at a time."""
    from wgpu_il import Renderer
    from wgpu_il.frame.loop import FrameRequest

    def move(i):
        def prepare(scene):
            m = np.eye(4)
            m[:3, 3] = (0.15 * i, 0.05 * i, 0.0)
            scene.set_transform("lamp", m)
        return prepare

    kw = dict(il="hybrid", shadows="grid", emissive_vpls=64)
    requests = [FrameRequest(prepare=move(i)) for i in range(4)]
    scene = lamp_scene(blocker=True)
    expected = []
    single = Renderer(40, 32, **kw)
    for q in requests:
        q.prepare(scene)
        expected.append(single.render(scene, buffers=()))
    got = list(Renderer(40, 32, **kw).frames(lamp_scene(blocker=True), requests, depth=3))
    for i, (a, b) in enumerate(zip(got, expected)):
        np.testing.assert_array_equal(a.color, b.color, err_msg=f"frame {i}")
        assert a.stats["emissive_vpls"] == 64 and a.stats["segments_traced"] == b.stats["segments_traced"]
    assert not np.array_equal(got[0].color, got[-1].color)


def test_builtin_cornell_lamp_is_lit_by_its_lamp():
    """`cornell_lamp`: no punctual light, the ceiling lamp lights the floor to ρ/π·∫ L_e cos
    cos / r² dA (midpoint rule over the lamp; without indirect shadows no box hides it) within
    2 %, and the lamp itself shows at its L_e."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import CORNELL_LAMP_HALF, CORNELL_SIZE, make_cornell_lamp

    scene = make_cornell_lamp()
    assert scene.lights == []
    f = Renderer(96, 96).render(scene, buffers=["indirect", "direct", "gbuffer.position"])
    p = f.buffers["gbuffer.position"]
    near = ((p[..., 3] > 0) & (np.abs(p[..., 1]) < 1e-4)
            & (np.hypot(p[..., 0] + 0.15, p[..., 2] - 0.15) < 0.04))
    x = p[near][:, :3].astype(np.float64)
    hu, hv = CORNELL_LAMP_HALF
    height = CORNELL_SIZE - 0.001
    n = 200
    gx, gz = np.meshgrid(((np.arange(n) + 0.5) / n * 2 - 1) * hu, ((np.arange(n) + 0.5) / n * 2 - 1) * hv)
    r2 = (x[:, 0, None] - gx.ravel()) ** 2 + (x[:, 2, None] - gz.ravel()) ** 2 + height ** 2
    lamp = scene.materials[-1]
    e = lamp.emissive_radiance[0] * np.sum(height ** 2 / r2 ** 2, 1) * (4 * hu * hv / n ** 2)
    expected = 0.73 / math.pi * e
    ours = f.buffers["indirect"][near][:, 0]
    print(f"cornell_lamp floor: {ours.mean():.4f} vs {expected.mean():.4f} W/(sr·m²)")
    assert near.sum() > 10 and abs(ours.mean() / expected.mean() - 1) < 0.02
    seen = (p[..., 3] > 0) & (np.abs(p[..., 1] - height) < 1e-4)
    np.testing.assert_allclose(f.color[seen] - f.buffers["direct"][seen][:, :3],
                               np.broadcast_to(lamp.emissive_radiance, (seen.sum(), 3)), rtol=1e-5)


def test_emissive_shadow_scale_is_the_emissive_views_alone():
    """emissive_shadow_scale changes the emissive trace's resolution only: a spot's blocked IL
    (shadow.blocked_lowres, at shadow_scale) is bit for bit the same, the emissive view's is at
    its own size; a scale that is not one of shadow_scale's is refused in one line."""
    from test_emissive_budget import _lamp_and_spot

    from wgpu_il import Renderer
    from wgpu_il.errors import SettingsError

    with pytest.raises(SettingsError, match=r"emissive_shadow_scale must be one of \[1\.0, 0\.5, "
                                            r"0\.25\], got 0\.3"):
        Renderer(8, 8, emissive_shadow_scale=0.3)
    scene = _lamp_and_spot()
    parts = ["shadow.blocked_lowres", "emissive.blocked_lowres"]
    kw = dict(shadows="grid", emissive_vpls=16)
    same = Renderer(40, 32, **kw).render(scene, buffers=parts).buffers
    finer = Renderer(40, 32, emissive_shadow_scale=1.0, **kw).render(scene, buffers=parts).buffers
    np.testing.assert_array_equal(finer["shadow.blocked_lowres"], same["shadow.blocked_lowres"])
    assert same["emissive.blocked_lowres"].shape[:2] == (8, 10)  # ¼, as the spot's
    assert finer["emissive.blocked_lowres"].shape[:2] == (32, 40)
    assert finer["emissive.blocked_lowres"][..., :3].max() > 0
