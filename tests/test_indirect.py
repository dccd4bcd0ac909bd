"""One-bounce indirect light from the RSM (issue 4): the GPU gather against a numpy mirror, the
nine-block kernel against the naive four-kernel blend, the physics of a floor bouncing onto a
wall, bilateral upsampling, the RSM's energy, settings errors and Cornell-box colour bleeding.

Random scenes take a fresh seed each run; set WGPU_IL_TEST_SEED to replay one (every failure
message prints the seed it ran with)."""

import math
import os

import numpy as np
import pytest

from wgpu_il.reference import indirect as ref

from conftest import box_mesh, plane_mesh

# ----------------------------------------------------------------------------- helpers


def panel(name, centre, normal, u_axis, half_u, half_v, material=0):
    """A rectangle facing `normal` (counter-clockwise seen from that side)."""
    from wgpu_il import Mesh

    c, n, u = (np.asarray(a, float) for a in (centre, normal, u_axis))
    v = np.cross(n, u)
    corners = [c - half_u * u - half_v * v, c + half_u * u - half_v * v,
               c + half_u * u + half_v * v, c - half_u * u + half_v * v]
    return Mesh(name, positions=corners, indices=[[0, 1, 2], [0, 2, 3]], material=material,
                normals=np.tile(n, (4, 1)))


def flat_box(lo, hi, name="box", material=0):
    """Closed axis-aligned box, 24 vertices so every face is flat-shaded (conftest's box_mesh
    shares its 8 corners, so its normals bend across each face)."""
    from wgpu_il import Mesh

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    positions, normals, indices = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.eye(3)[(axis + 1) % 3]
            v = np.cross(n, u)  # u × v = n: counter-clockwise from outside
            base = len(positions)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                positions.append(c + (n + du * u + dv * v) * h)
                normals.append(n)
            indices += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Mesh(name, positions=positions, indices=indices, normals=normals, material=material)


def dilate(mask, r):
    """Pixels within Chebyshev distance r of `mask`."""
    h, w = mask.shape
    padded = np.pad(mask, r)
    out = np.zeros_like(mask)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            out |= padded[dy:dy + h, dx:dx + w]
    return out


def masked_range(image, mask, r):
    """Per pixel, min and max of `image` over the pixels of `mask` within Chebyshev distance r
    (+inf / −inf where there are none)."""
    h, w = mask.shape
    img = np.pad(image.astype(float), r)
    m = np.pad(mask, r)
    lo, hi = np.full((h, w), np.inf), np.full((h, w), -np.inf)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            win, ok = img[dy:dy + h, dx:dx + w], m[dy:dy + h, dx:dx + w]
            lo = np.where(ok, np.minimum(lo, win), lo)
            hi = np.where(ok, np.maximum(hi, win), hi)
    return lo, hi


def seeds(count):
    """`count` seeds: fresh each run, or WGPU_IL_TEST_SEED (and its successors) to replay."""
    fixed = os.environ.get("WGPU_IL_TEST_SEED")
    base = int(fixed) if fixed else int(np.random.SeedSequence().entropy % 2**31)
    return [base + i for i in range(count)]


def random_scene(seed):
    """A floor, 2–4 random boxes (on the floor or floating) around a random spot on it, an
    upright plate (double-sided) behind them, random albedos; a spot light at a random place
    aimed at that spot; a camera on a random orbit in front of the plate looking at it."""
    from wgpu_il import Camera, Material, Scene, SpotLight

    rng = np.random.default_rng(seed)
    materials = [Material(f"m{i}", [*rng.uniform(0.05, 0.95, 3), 1.0], double_sided=bool(i == 3))
                 for i in range(4)]
    meshes = [plane_mesh(half=2.0, name="floor")]
    meshes[0].material = int(rng.integers(0, 3))
    target = np.array([rng.uniform(-0.5, 0.5), 0.0, rng.uniform(-0.5, 0.5)])
    for i in range(int(rng.integers(2, 5))):
        size = rng.uniform(0.1, 0.5, 3)
        lo = target + [rng.uniform(-0.7, 0.4), 0.0 if rng.random() < 0.6 else rng.uniform(0.05, 0.4),
                       rng.uniform(-0.7, 0.4)]
        meshes.append(box_mesh(lo, lo + size, name=f"box{i}", material=int(rng.integers(0, 3))))
    yaw = rng.uniform(0, 2 * math.pi)
    normal = np.array([math.cos(yaw), 0.0, math.sin(yaw)])
    centre = target - rng.uniform(0.6, 1.0) * normal + [0.0, rng.uniform(0.4, 0.8), 0.0]
    meshes.append(panel("plate", centre, normal, [0, 1, 0], rng.uniform(0.3, 0.8),
                        rng.uniform(0.5, 1.2), material=3))
    outer = math.radians(rng.uniform(25, 60))
    light = SpotLight.look_at(target + [rng.uniform(-0.8, 0.8), rng.uniform(1.0, 2.0), rng.uniform(-0.8, 0.8)],
                              target, intensity=float(rng.uniform(2, 20)), color=rng.uniform(0.3, 1.0, 3),
                              outer_cone_angle=outer, inner_cone_angle=outer * rng.uniform(0, 0.9))
    a, e = yaw + rng.uniform(-1.2, 1.2), rng.uniform(0.35, 1.0)  # on the plate's front side
    eye = target + rng.uniform(1.8, 3.0) * np.array([math.cos(a) * math.cos(e), math.sin(e),
                                                     math.sin(a) * math.cos(e)])
    camera = Camera.look_at(eye, target + [0, 0.2, 0], yfov_degrees=55)
    return Scene(meshes, materials, [camera], [light], name=f"random{seed}")


def light_clip(renderer, scene):
    """The light's clip_from_world as the renderer builds it: from the GPU scene's bounds."""
    from wgpu_il.lights.kinds import light_projection

    return light_projection(scene.light, renderer.upload(scene).bounds,
                            renderer.settings.rsm_size).clip_from_world


def vpl_buffers(frame, prefix):
    return tuple(frame.buffers[f"{prefix}.{k}"] for k in ("position", "normal", "flux"))


def relative_error(gpu, expected, allowance=0.0):
    """Per-pixel relative error of an irradiance image (max over channels), after taking off an
    absolute `allowance` (per pixel and channel); pixels whose reference is 0 count against a
    floor of 1e-6 × the image's maximum."""
    scale = np.maximum(np.abs(expected), 1e-6 * np.abs(expected).max())
    excess = np.maximum(np.abs(gpu - expected) - allowance, 0.0)
    return (excess / np.maximum(scale, 1e-30)).max(-1)


# ----------------------------------------------------------------------------- gather vs numpy

GATHER_CASES = [  # (mode, rsm_size, vpl_level, kernel)
    ("kernel", 32, 0, 9),
    ("kernel", 64, 1, 7),
    ("kernel", 64, 2, 5),
    ("naive4", 32, 0, 7),
    ("naive4", 64, 1, 5),
    ("full", 32, 0, 5),
    ("full", 32, 1, 5),  # `full` gathers the level-0 RSM whatever vpl_level says
]


@pytest.mark.parametrize("mode,rsm_size,level,k", GATHER_CASES)
def test_gather_matches_numpy(mode, rsm_size, level, k):
    """Two random scenes in which ≥ 15 receivers get light (a scene with fewer is still checked,
    and another drawn), each at a random IL scale and d_min."""
    from wgpu_il import Renderer

    well_lit, candidates = 0, seeds(6)
    for seed in candidates:
        scene = random_scene(seed)
        rng = np.random.default_rng(seed + 1000)
        il_scale = [1.0, 0.5][int(rng.integers(0, 2))]
        d_min = float(rng.uniform(0.02, 0.2))
        renderer = Renderer(40, 32, il=mode, kernel=k, rsm_size=rsm_size, vpl_level=level,
                            il_scale=il_scale, d_min=d_min, poison=True)
        frame = renderer.render(scene)
        il = frame.buffers["il.lowres"]
        what = f"seed={seed} mode={mode} R={rsm_size} L={level} K={k} il_scale={il_scale}"
        assert not np.isnan(il).any(), f"unwritten IL texels ({what})"
        prefix = "vpl" if mode != "full" and level > 0 else "rsm"
        if mode == "full":
            assert "vpl.flux" not in frame.buffers, "full mode must gather the level-0 RSM"
        vpls = vpl_buffers(frame, prefix)
        assert vpls[0].shape[0] == rsm_size >> (level if prefix == "vpl" else 0)
        expected, rounding = ref.gather(
            mode, frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"], vpls,
            light_clip(renderer, scene), k, d_min, il_scale, sensitivity=True)
        assert il.shape[:2] == expected.shape[:2]
        lit = (expected.max(-1) > 0).sum()
        # Two kinds of pixel are ill-conditioned in float32, however the sum is done: receivers
        # on a texel boundary (stx or sty ≈ 0 or 1), whose light comes through an edge column
        # weighted by stx itself, and VPLs seen at grazing angles (cos ≈ 0). There an ulp of
        # rounding moves E by more than 1e-4 of itself; the reference bounds that (ref.gather's
        # `sensitivity`) and those pixels get the bound on top of the 1e-4.
        plain = relative_error(il[..., :3], expected)
        rel = relative_error(il[..., :3], expected, rounding)
        print(f"{what}: max relative error {plain.max():.2e} over {lit} lit receivers; "
              f"{(plain > 1e-4).sum()} ill-conditioned above 1e-4, {rel.max():.2e} beyond "
              "their rounding bound")
        assert rel.max() <= 1e-4, f"GPU gather differs from numpy by {rel.max():.2e} ({what})"
        well_lit += lit >= 15
        if well_lit == 2:
            break
    assert well_lit == 2, f"seeds {candidates}: too few scenes with ≥ 15 receivers lit"


def distance_from(points, mean):
    """Per texel, the distance of a VPL map's position (xyz) from the merged mean's."""
    return np.linalg.norm(points[..., :3].astype(float) - mean[..., :3], axis=-1)


def check_snapped_positions(got, rsm_position, level):
    """A merged VPL's position (vpl_downsample.wgsl SNAP_TO_SURFACE) is one of its block's
    covered texels, the one nearest the flux-weighted mean (ties, e.g. the four central texels
    of a uniformly lit block, float32 may break either way); coverage as the numpy merge's."""
    b = 1 << level
    for cy in range(got.shape[0]):
        for cx in range(got.shape[1]):
            p = got[cy, cx]
            block = rsm_position[cy * b:(cy + 1) * b, cx * b:(cx + 1) * b].reshape(-1, 4)
            block = block[block[:, 3] != 0, :3]
            assert p[3] == (1.0 if len(block) else 0.0), f"coverage of VPL {cx, cy}"
            if not len(block):
                continue
            assert np.any(np.all(block == p[:3], axis=1)), f"VPL {cx, cy} off its texels"


@pytest.mark.parametrize("level", [1, 2, 3])
def test_vpl_map_matches_numpy(level):
    """The VPL map = the numpy merge (reference/indirect.py downsample_vpls, snap=True)."""
    from wgpu_il import Renderer

    for seed in seeds(1):
        scene = random_scene(seed)
        frame = Renderer(16, 16, rsm_size=32, vpl_level=level, kernel=1, poison=True).render(scene)
        rsm = vpl_buffers(frame, "rsm")
        expected = ref.downsample_vpls(*rsm, level, snap=True)
        for name, want in zip(("position", "normal", "flux"), expected):
            got = frame.buffers[f"vpl.{name}"]
            assert not np.isnan(got).any(), f"vpl.{name} unwritten (seed={seed})"
            if name == "position":
                check_snapped_positions(got, rsm[0], level)
                # nearest to the mean: as near as the numpy merge's choice, to rounding
                mean = ref.downsample_vpls(*rsm, level)[0]
                assert np.all(distance_from(got, mean) <= distance_from(want, mean) * (1 + 1e-4)
                              + 1e-6), f"seed={seed}"
                continue
            np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6,
                                       err_msg=f"vpl.{name} level {level} seed={seed}")


# ----------------------------------------------------------------------------- nine blocks = naive4


def border_scene(light_kind):
    """Where the RSM's border carries flux. "directional": straight down, so its orthographic
    RSM is the 1.2 m floor (plus a 1% margin) and thin walls stand on the floor's edges: their
    inner faces lie within half a texel of the map's border, so even the 2×2 union of K = 1
    hangs over it. "spot": a hard cone (inner 33°, outer 35°) whose square RSM edge cuts the
    floor and boxes; its texels carry flux up to the border's midpoints."""
    from wgpu_il import Camera, DirectionalLight, Material, Scene, SpotLight

    materials = [Material("grey", [0.7, 0.7, 0.7, 1]), Material("orange", [0.9, 0.5, 0.2, 1]),
                 Material("blue", [0.2, 0.3, 0.8, 1])]
    meshes = [plane_mesh(half=0.6, name="floor"),
              box_mesh([-0.6, 0, -0.4], [-0.585, 0.3, 0.4], "left", 1),
              box_mesh([0.585, 0, -0.4], [0.6, 0.25, 0.4], "right", 2),
              box_mesh([-0.4, 0, -0.6], [0.4, 0.35, -0.585], "back", 1),
              box_mesh([-0.1, 0, -0.1], [0.1, 0.2, 0.1], "middle", 2)]
    if light_kind == "directional":
        light = DirectionalLight([0.0, -1.0, 0.0], intensity=3.0)
    else:
        light = SpotLight.look_at([0.05, 0.9, 0.02], [0, 0, 0], intensity=5.0,
                                  outer_cone_angle=math.radians(35), inner_cone_angle=math.radians(33))
    camera = Camera.look_at((0.0, 1.5, 1.3), (0, 0, -0.1), yfov_degrees=60)
    return Scene(meshes, materials, [camera], [light], name=f"border-{light_kind}")


@pytest.mark.parametrize("light_kind", ["directional", "spot"])
def test_nine_block_equals_naive4(light_kind):
    """For every K the two forms agree to float rounding, also where the kernel hangs over the
    map's border (R = 16, so K = 15 spans the whole map)."""
    from wgpu_il import Renderer

    scene = border_scene(light_kind)
    r = 16
    for k in (1, 3, 5, 7, 15):
        images = {}
        for mode in ("kernel", "naive4"):
            renderer = Renderer(32, 32, il=mode, kernel=k, rsm_size=r, vpl_level=0, il_scale=1.0,
                                d_min=0.05, poison=True)
            frame = renderer.render(scene)
            images[mode] = frame.buffers["il.lowres"][..., :3]
            assert not np.isnan(images[mode]).any(), f"{mode} K={k}: unwritten IL texels"
        # Receivers that get light and whose (K+1)² union crosses the RSM border.
        clip = light_clip(renderer, scene)
        crossing = 0
        for x, e in zip(frame.buffers["gbuffer.position"].reshape(-1, 4), images["naive4"].reshape(-1, 3)):
            if x[3] == 0 or e.max() <= 0:
                continue
            t0, _, valid = ref.kernel_anchor(clip, r, x[:3])
            lo = t0 - (k - 1) // 2  # the union spans texels lo … lo + K
            if valid and (np.any(lo < 0) or np.any(lo + k > r - 1)):
                crossing += 1
        rel = relative_error(images["kernel"], images["naive4"])
        print(f"{light_kind} K={k}: nine-block vs naive4 max relative difference {rel.max():.2e} "
              f"({(images['naive4'].max(-1) > 0).sum()} lit receivers, {crossing} of them "
              "with the kernel over the RSM border)")
        if light_kind == "directional" or k > 1:  # the spot's 2×2 union stays inside the map
            assert crossing >= 10, f"K={k}: only {crossing} lit receivers have kernels over the border"
        assert rel.max() <= 1e-5, f"K={k}: nine-block differs from naive4 by {rel.max():.2e}"


# ----------------------------------------------------------------------------- physics

FLOOR_ALBEDO = np.array([0.8, 0.5, 0.3])


def gltf_falloff(light, cos_alpha):
    """KHR_lights_punctual's reference spot falloff, written out here (not the reference
    module's) so the physics checks below don't share code with what they check."""
    cos_outer, cos_inner = math.cos(light.outer_cone_angle), math.cos(light.inner_cone_angle)
    light_angle_scale = 1.0 / max(0.001, cos_inner - cos_outer)
    light_angle_offset = -cos_outer * light_angle_scale
    t = np.clip(cos_alpha * light_angle_scale + light_angle_offset, 0.0, 1.0)
    return t * t


def floor_and_wall():
    """A spot 1 m above a floor, aimed straight down (cone 20°/30°: a lit disk of radius
    0.577 m centred 0.7 m from a perpendicular wall at x = −0.2, facing +x). The wall lies
    outside the RSM's square, so all its light is one bounce off the floor; nothing occludes."""
    from wgpu_il import Camera, Material, Scene, SpotLight

    materials = [Material("floor", [*FLOOR_ALBEDO, 1]), Material("wall", [0.6, 0.6, 0.6, 1])]
    meshes = [panel("floor", (0.9, 0, 0), (0, 1, 0), (1, 0, 0), 1.1, 1.5, 0),
              panel("wall", (-0.2, 0.6, 0), (1, 0, 0), (0, 0, 1), 1.0, 0.6, 1)]
    light = SpotLight([0.5, 1.0, 0.0], [0, -1, 0], intensity=10.0, inner_cone_angle=math.radians(20),
                      outer_cone_angle=math.radians(30))
    camera = Camera.look_at((1.2, 0.35, 0.0), (-0.2, 0.35, 0.0), yfov_degrees=40)
    return Scene(meshes, materials, [camera], [light], name="floor-and-wall")


def wall_irradiance_quadrature(light, albedo, receivers, n_radial=48, n_angular=192):
    """One-bounce irradiance on the wall (normal +x) from the spot-lit floor (y = 0, normal +y),
    by Gauss–Legendre quadrature over the lit disk in polar coordinates around the light's foot
    (split at the inner cone's radius, where f(α) has a kink) and the periodic trapezoid rule in
    angle:  E(x) = ∫ L_floor(y) cos θ_y cos θ_x / d² dA,  L_floor = ρ/π · I·f(α)·cos θ_in / r²."""
    foot, h = light.position * [1, 0, 1], light.position[1]
    ri, ro = h * math.tan(light.inner_cone_angle), h * math.tan(light.outer_cone_angle)
    nodes, weights = np.polynomial.legendre.leggauss(n_radial)
    radii, radial_w = [], []
    for a, b in ((0.0, ri), (ri, ro)):
        radii.append((nodes + 1) / 2 * (b - a) + a)
        radial_w.append(weights / 2 * (b - a))
    radii, radial_w = np.concatenate(radii), np.concatenate(radial_w)
    phi = np.arange(n_angular) * 2 * math.pi / n_angular
    rr, pp = np.meshgrid(radii, phi, indexing="ij")
    area_w = (radial_w[:, None] * rr * (2 * math.pi / n_angular)).ravel()  # dA = ρ dρ dφ
    y = np.stack([foot[0] + rr * np.cos(pp), np.zeros_like(rr), foot[2] + rr * np.sin(pp)], -1).reshape(-1, 3)
    r2 = np.sum((light.position - y) ** 2, -1)
    cos_in = h / np.sqrt(r2)  # = cos α: the light points straight down
    radiance = (albedo[None, :] / math.pi * light.radiant_color * (gltf_falloff(light, cos_in) * cos_in / r2)[:, None])
    out = []
    for x in receivers:
        v = x - y
        d2 = np.sum(v * v, -1)
        cos_y, cos_x = v[:, 1] / np.sqrt(d2), -v[:, 0] / np.sqrt(d2)
        g = np.maximum(cos_y, 0) * np.maximum(cos_x, 0) / d2 * area_w
        out.append(g @ radiance)
    return np.array(out)


def test_full_gather_matches_floor_to_wall_quadrature():
    """`full` IL on the wall, 0.2–0.5 m up (away from the crease, where the integrand is
    singular), against the quadrature, with d_min = 0 and il_scale 1; for R = 16, 32, 64 the
    error must shrink (or stay below 0.1%) and be ≤ 3% at R = 64."""
    from wgpu_il import Renderer

    scene = floor_and_wall()
    errors = {}
    for r in (16, 32, 64):
        frame = Renderer(32, 32, il="full", rsm_size=r, il_scale=1.0, d_min=0.0, poison=True).render(scene)
        e = frame.buffers["il.lowres"][..., :3].astype(float)
        pos, nrm = frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"]
        on_wall = (pos[..., 3] == 1) & (nrm[..., 0] > 0.999)
        band = on_wall & (pos[..., 1] > 0.2) & (pos[..., 1] < 0.5) & (np.abs(pos[..., 2]) < 0.5)
        assert band.sum() > 50
        receivers = pos[band][:, :3].astype(float)
        expected = wall_irradiance_quadrature(scene.light, FLOOR_ALBEDO, receivers)
        if r == 16:  # the quadrature itself has converged
            finer = wall_irradiance_quadrature(scene.light, FLOOR_ALBEDO, receivers, 96, 384)
            assert np.abs(finer / expected - 1).max() < 1e-5
        rel = np.abs(e[band] / expected - 1)
        errors[r] = rel.max()
        # il_scale 1: the upsampler copies; the composite adds ρ/π·E to the direct light.
        np.testing.assert_array_equal(frame.buffers["il.upsampled"], frame.buffers["il.lowres"])
        albedo = frame.buffers["gbuffer.albedo"][..., :3]
        np.testing.assert_allclose(frame.buffers["indirect"][..., :3], albedo / math.pi * e, rtol=1e-5, atol=1e-9)
        np.testing.assert_allclose(frame.buffers["hdr"][..., :3], frame.buffers["direct"][..., :3]
                                   + frame.buffers["indirect"][..., :3], rtol=1e-6, atol=1e-9)
        print(f"R={r}: full-gather wall irradiance vs quadrature: max relative error {rel.max():.3%}, "
              f"mean {rel.mean():.3%} over {band.sum()} receivers (E = {expected.min():.4f}…{expected.max():.4f})")
    assert errors[64] <= 0.03
    assert errors[64] <= errors[32] * 1.05 + 1e-3 and errors[32] <= errors[16] * 1.05 + 1e-3, errors


# ----------------------------------------------------------------------------- energy


def test_rsm_flux_and_energy(spot_over_plane):
    """Per texel, Φ_j = ρ·c·I·f(α_j)·a²cos³β_j; in total, ρ × the flux into the cone,
    c·I·∫f dΩ = c·I·2π[(1 − cos θi) + (cos θi − cos θo)/3] (the plane catches all of it);
    and merging the RSM into a VPL map keeps every watt."""
    from wgpu_il import Renderer

    scene, rho = spot_over_plane, 0.5
    light = scene.light
    emitted = rho * light.radiant_color * ref.spot_cone_integral(light)
    # the closed form against a fine 1D quadrature over α
    alpha = np.linspace(0, light.outer_cone_angle, 200001)
    integrand = gltf_falloff(light, np.cos(alpha)) * 2 * math.pi * np.sin(alpha)
    assert abs(np.trapezoid(integrand, alpha) / ref.spot_cone_integral(light) - 1) < 1e-6
    for r in (32, 64, 128):
        frame = Renderer(16, 16, rsm_size=r, kernel=1, vpl_level=3, poison=True).render(scene)
        flux, pos = frame.buffers["rsm.flux"], frame.buffers["rsm.position"]
        assert np.all(pos[..., 3] == 1), "the plane fills the light's view"
        expected = ref.spot_rsm_flux(light, r, rho, pos[..., 3] == 1)
        np.testing.assert_allclose(flux[..., :3], expected, rtol=1e-4, atol=1e-5 * expected.max())
        total = flux[..., :3].astype(float).sum((0, 1))
        err = np.abs(total / emitted - 1).max()
        print(f"R={r}: RSM total flux {total.round(5)} W vs ρ·c·I·∫f dΩ = {emitted.round(5)} W: "
              f"error {err:.4%}; VPL map (level 3) total {frame.buffers['vpl.flux'][..., :3].sum((0, 1)).round(5)}")
        assert err <= 0.01
        np.testing.assert_allclose(frame.buffers["vpl.flux"][..., :3].astype(float).sum((0, 1)), total, rtol=1e-5)
    for level in (1, 2):
        frame = Renderer(16, 16, rsm_size=64, kernel=1, vpl_level=level).render(scene)
        np.testing.assert_allclose(frame.buffers["vpl.flux"][..., :3].astype(float).sum((0, 1)),
                                   frame.buffers["rsm.flux"][..., :3].astype(float).sum((0, 1)), rtol=1e-5)


@pytest.mark.parametrize("light_kind", ["directional", "spot"])
def test_rsm_keeps_the_far_end_of_sloped_surfaces(light_kind):
    """Every RSM texel whose central ray hits a tilted plate sees it, up to the plate's far end,
    which is where the light's fitted far plane lies. (The shadow map's slope-scaled depth bias
    once pushed that end past depth 1, and the depth test dropped it with its flux.)"""
    from wgpu_il import Camera, DirectionalLight, Material, Renderer, Scene, SpotLight

    theta = math.radians(35)
    light = (DirectionalLight([math.sin(theta), -math.cos(theta), 0.0], intensity=4.0)
             if light_kind == "directional" else
             SpotLight.look_at([-0.3, 1.0, 0], [0.3, 0, 0], outer_cone_angle=math.radians(50)))
    scene = Scene([panel("plate", (0, 0, 0), (0, 1, 0), (1, 0, 0), 0.5, 0.5)], [Material("m", [0.6, 0.4, 0.2, 1])],
                  [Camera.look_at((0, 2, 0.01), (0, 0, 0))], [light])
    for r in (32, 128):
        renderer = Renderer(16, 16, rsm_size=r, kernel=1, vpl_level=0)
        covered = renderer.render(scene).buffers["rsm.position"][..., 3] == 1
        # Each texel's central ray, unprojected from the light's clip space, against y = 0.
        inv = np.linalg.inv(light_clip(renderer, scene))
        c = (np.arange(r) + 0.5) / r * 2 - 1
        ndc_x, ndc_y = np.meshgrid(c, -c)
        ends = [np.stack([ndc_x, ndc_y, np.full_like(ndc_x, z), np.ones_like(ndc_x)], -1) @ inv.T for z in (0.0, 0.5)]
        a, b = (e[..., :3] / e[..., 3:] for e in ends)
        t = a[..., 1] / (a[..., 1] - b[..., 1])
        hit = a + t[..., None] * (b - a)
        inside = np.abs(hit[..., [0, 2]]).max(-1)
        expected = inside < 0.5 - 1e-4
        ambiguous = np.abs(inside - 0.5) <= 1e-4
        wrong = (covered != expected) & ~ambiguous
        print(f"{light_kind} R={r}: {covered.sum()} texels see the plate, {expected.sum()} rays hit it, "
              f"{wrong.sum()} disagree")
        assert not wrong.any(), f"{light_kind} R={r}: {wrong.sum()} texels disagree, e.g. at x = {hit[wrong][:3, 0]}"


def test_directional_rsm_energy():
    """Directional light: Φ_j = ρ·c·E·A_j with A_j the texel's area perpendicular to the light,
    so a 1 m² plate tilted by θ to the light reflects ρ·c·E·cos θ in total."""
    from wgpu_il import Camera, DirectionalLight, Material, Renderer, Scene

    theta = math.radians(35)
    light = DirectionalLight([math.sin(theta), -math.cos(theta), 0.0], color=[1.0, 0.9, 0.7], intensity=4.0)
    scene = Scene([panel("plate", (0, 0, 0), (0, 1, 0), (1, 0, 0), 0.5, 0.5)],
                  [Material("m", [0.6, 0.4, 0.2, 1])], [Camera.look_at((0, 2, 0.01), (0, 0, 0))], [light])
    expected = np.array([0.6, 0.4, 0.2]) * light.radiant_color * math.cos(theta)
    for r in (32, 128):
        frame = Renderer(16, 16, rsm_size=r, kernel=1, vpl_level=0, poison=True).render(scene)
        total = frame.buffers["rsm.flux"][..., :3].astype(float).sum((0, 1))
        err = np.abs(total / expected - 1).max()
        print(f"directional, R={r}: RSM total {total.round(5)} W vs ρ·c·E·A·cos θ = "
              f"{expected.round(5)} W: error {err:.3%}")
        assert err <= 0.02


# ----------------------------------------------------------------------------- upsampling


def box_before_wall():
    """A flat-shaded box (0.6 × 0.6 × 0.4 m) in front of a far wall (z = −1, facing +z, as the
    box's front face does), and a narrow spot lighting the floor between them. The wall gets
    much bounced light, the box none: its front face looks away from the lit patch and its top
    and sides don't reach it, so ρ·E jumps from bright to 0 across the box's silhouette."""
    from wgpu_il import Camera, Material, Scene, SpotLight

    meshes = [panel("floor", (0, 0, 0), (0, 1, 0), (1, 0, 0), 2.0, 2.0),
              panel("wall", (0, 1.0, -1.0), (0, 0, 1), (1, 0, 0), 2.0, 1.0),
              flat_box([-0.3, 0, -0.2], [0.3, 0.6, 0.2], "box")]
    light = SpotLight([0, 0.8, -0.6], [0, -1, 0], intensity=10.0, inner_cone_angle=math.radians(15),
                      outer_cone_angle=math.radians(20))
    camera = Camera.look_at((0.5, 0.6, 2.0), (0, 0.4, -1), yfov_degrees=40)
    return Scene(meshes, [Material("grey", [0.7, 0.7, 0.7, 1])], [camera], [light], name="box-before-wall")


def naive_bilinear(low, full_shape):
    """Plain bilinear upsampling of a half-res buffer (what the bilateral weights improve on)."""
    h, w = low.shape[:2]
    ys, xs = (np.arange(full_shape[0]) - 1) / 2, (np.arange(full_shape[1]) - 1) / 2
    y0, x0 = np.floor(ys).astype(int), np.floor(xs).astype(int)
    fy, fx = (ys - y0)[:, None, None], (xs - x0)[None, :, None]
    yc0, yc1 = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    xc0, xc1 = np.clip(x0, 0, w - 1), np.clip(x0 + 1, 0, w - 1)
    return ((1 - fy) * ((1 - fx) * low[yc0][:, xc0] + fx * low[yc0][:, xc1])
            + fy * ((1 - fx) * low[yc1][:, xc0] + fx * low[yc1][:, xc1]))


@pytest.mark.parametrize("size,il_scale", [((17, 13), 0.25), ((33, 21), 0.25), ((17, 13), 0.5), ((5, 5), 0.25)])
def test_il_samples_the_pixels_the_upsampler_assumes(size, il_scale):
    """Each low-res IL sample is the full-res IL at the pixel upsample.wgsl's sample_pixel names,
    also where the sizes don't divide (17 px at ¼ scale: 5 samples, 4 pixels apart)."""
    from wgpu_il import Renderer

    scene = box_before_wall()
    w, h = size
    settings = dict(il="full", rsm_size=16, d_min=0.05, poison=True)
    truth = Renderer(w, h, il_scale=1.0, **settings).render(scene).buffers["il.lowres"][..., :3]
    low = Renderer(w, h, il_scale=il_scale, **settings).render(scene).buffers["il.lowres"][..., :3]
    lh, lw = low.shape[:2]
    assert (lw, lh) == ref.il_size((w, h), il_scale)
    step_x, step_y = (math.ceil(np.float32(f) / np.float32(n) - 1e-4) for f, n in ((w, lw), (h, lh)))
    px = np.minimum(np.floor((np.arange(lw) + 0.5) * step_x).astype(int), w - 1)
    py = np.minimum(np.floor((np.arange(lh) + 0.5) * step_y).astype(int), h - 1)
    np.testing.assert_allclose(low, truth[py][:, px], rtol=1e-5, atol=1e-7)


def test_bilateral_upsampling():
    """Half-res IL upsampled vs IL computed at full res (both `full` mode, so the only difference
    is the upsampling): close on smooth surfaces; across the box's silhouette neither side takes
    the other's light (a plain bilinear upsampling does, as the last check shows)."""
    from wgpu_il import Renderer

    scene = box_before_wall()
    w = h = 64
    settings = dict(il="full", rsm_size=32, d_min=0.05, poison=True)
    truth = Renderer(w, h, il_scale=1.0, **settings).render(scene).buffers["il.lowres"][..., :3]
    frame = Renderer(w, h, il_scale=0.5, **settings).render(scene)
    up = frame.buffers["il.upsampled"][..., :3]
    assert not np.isnan(up).any()
    pos, nrm = frame.buffers["gbuffer.position"], frame.buffers["gbuffer.normal"][..., :3]
    depth = np.linalg.norm(pos[..., :3] - scene.camera.position, axis=-1)
    level = truth.max()

    # Smooth: every pixel of the 5×5 window on the same plane (normal within 2.6°, depth within 5%).
    smooth = np.zeros((h, w), bool)
    for y in range(2, h - 2):
        for x in range(2, w - 2):
            win = (slice(y - 2, y + 3), slice(x - 2, x + 3))
            smooth[y, x] = (pos[win][..., 3].all() and (nrm[win] @ nrm[y, x] > 0.999).all()
                            and (np.abs(depth[win] / depth[y, x] - 1) < 0.05).all())
    bright = smooth & (truth.max(-1) > 0.02 * level)
    rel = np.abs(up - truth)[bright].max(-1) / truth[bright].max(-1)
    print(f"smooth: {bright.sum()} pixels, relative error median {np.median(rel):.3%}, "
          f"95th percentile {np.percentile(rel, 95):.3%}, max {rel.max():.3%}")
    assert bright.sum() > 1000
    assert np.percentile(rel, 95) <= 0.01 and rel.max() <= 0.05

    # The silhouette: box front face (z = 0.2) and wall (z = −1), both facing +z, side by side.
    facing = nrm[..., 2] > 0.999
    box = facing & (np.abs(pos[..., 2] - 0.2) < 1e-4)
    wall = facing & (pos[..., 2] < -0.999)
    box_edge = box & dilate(wall, 2)
    wall_edge = wall & dilate(box, 2) & (truth.max(-1) > 0.05 * level)
    wall_level = truth[wall_edge].max(-1).mean()
    assert box_edge.sum() > 30 and wall_edge.sum() > 30
    assert truth[box_edge].max() <= 1e-3 * wall_level, "the box itself should get (almost) no IL"
    leak = up[box_edge].max(-1).max() / wall_level
    # Beside the box the wall's IL falls by ~10% a pixel, and a pixel at the silhouette has wall
    # samples on one side only: its value may be off by that gradient, but it must stay within
    # the range of the true wall light around it (within 3 pixels), with no box darkness mixed in.
    lo, hi = masked_range(truth[..., 0], wall, 3)
    below = 1 - up[..., 0][wall_edge] / lo[wall_edge]
    above = up[..., 0][wall_edge] / hi[wall_edge] - 1
    off = (np.abs(up - truth)[wall_edge].max(-1) / truth[wall_edge].max(-1)).max()
    naive = naive_bilinear(frame.buffers["il.lowres"][..., :3], (h, w))
    naive_leak = naive[box_edge].max(-1).max() / wall_level
    naive_below = (1 - naive[..., 0][wall_edge] / lo[wall_edge]).max()
    print(f"silhouette ({box_edge.sum()} box, {wall_edge.sum()} wall pixels): box pixels get at "
          f"most {leak:.3%} of the wall's light beside them (plain bilinear: {naive_leak:.0%}); "
          f"wall pixels differ from full-res IL by ≤ {off:.1%} and stay within their neighbours' "
          f"range (≤ {max(below.max(), 0):.2%} below, {max(above.max(), 0):.2%} above; plain "
          f"bilinear: {naive_below:.0%} below)")
    assert leak <= 0.01, f"wall light bleeds onto the box: {leak:.2%}"
    assert below.max() <= 0.01 and above.max() <= 0.01, "the box's darkness bleeds onto the wall"
    assert naive_leak > 0.3 and naive_below > 0.3, "the scene should defeat a plain bilinear upsampling"


# ----------------------------------------------------------------------------- settings


@pytest.mark.parametrize("settings,error,words", [
    (dict(kernel=4), "SettingsError", "odd"),
    (dict(kernel=0), "SettingsError", "odd and ≥ 1"),
    (dict(kernel=-3), "SettingsError", "odd and ≥ 1"),
    (dict(kernel=33, rsm_size=32, vpl_level=0), "SettingsError", "exceeds the RSM size 32"),
    (dict(kernel=9, rsm_size=32, vpl_level=2), "SettingsError", "exceeds the VPL map (8²"),
    (dict(il_scale=0.3), "SettingsError", "il_scale must be one of [1.0, 0.5, 0.25]"),
    (dict(il_scale=2), "SettingsError", "il_scale"),
    (dict(il="smooth"), "SettingsError", "il must be one of"),
    (dict(d_min=-0.1), "SettingsError", "d_min"),
    (dict(rsm_size=48, vpl_level=5), "SettingsError", "2^level must divide"),
    ("texture limit", "DeviceLimitError", "exceeds this GPU's texture limit"),
])
def test_bad_settings_are_refused(gpu, settings, error, words):
    import wgpu_il
    from wgpu_il import Renderer

    if settings == "texture limit":
        settings = dict(rsm_size=2 * gpu.limit("max-texture-dimension-2d"))
    with pytest.raises(getattr(wgpu_il, error)) as info:
        Renderer(16, 16, **settings)
    assert words in str(info.value), str(info.value)
    # the same through configure(), which keeps the old settings
    renderer = Renderer(16, 16, rsm_size=32, vpl_level=0, kernel=3)
    with pytest.raises(getattr(wgpu_il, error)):
        renderer.configure(**settings)
    assert renderer.settings.kernel == 3 and renderer.settings.rsm_size == 32


def test_cli_refuses_even_kernel(capsys, tmp_path):
    from wgpu_il.cli import main

    out = tmp_path / "x.npy"
    assert main(["render", "cornell", "--width", "8", "--height", "8", "--kernel", "4", "-o", str(out)]) == 1
    assert not out.exists()
    assert "kernel size K must be odd" in capsys.readouterr().err


# ----------------------------------------------------------------------------- Cornell box


def test_cornell_colour_bleeding(tmp_path):
    """`wgpu-il render cornell`: the tall white box's face turned toward the red wall gets no
    direct light (black with IL off); with IL on it is lit by the red wall, R/G well above the
    neutral ~1 of the directly lit white floor."""
    from wgpu_il.cli import main

    size = ["--width", "64", "--height", "64"]
    for name, extra in (("on", []), ("off", ["--il", "off"]),
                        ("normal", ["--buffer", "gbuffer.normal"]), ("position", ["--buffer", "gbuffer.position"])):
        assert main(["render", "cornell", *size, *extra, "-o", str(tmp_path / f"{name}.npy")]) == 0
    on, off, normal, position = (np.load(tmp_path / f"{n}.npy") for n in ("on", "off", "normal", "position"))
    yaw = math.radians(15.0)  # the tall box's placement (builtins.make_cornell)
    face = (normal[..., :3] @ [-math.cos(yaw), 0, math.sin(yaw)]) > 0.999
    floor = ((normal[..., 1] > 0.999) & (np.abs(position[..., 1]) < 1e-4)
             & (np.linalg.norm(position[..., [0, 2]], axis=-1) < 0.05))  # under the light
    assert face.sum() >= 20 and floor.sum() >= 4

    def red_over_green(img, mask):
        r, g = img[mask][:, 0].sum(), img[mask][:, 1].sum()
        return (r + 1e-9) / (g + 1e-9)  # a black face counts as neutral

    ratios = {k: red_over_green(img, face) for k, img in (("on", on), ("off", off))}
    neutral = red_over_green(on, floor)
    print(f"tall box face toward the red wall: R/G {ratios['on']:.2f} with IL, {ratios['off']:.2f} "
          f"without (radiance {off[face].max():.3g}); lit floor R/G {neutral:.2f}")
    assert abs(neutral - 1) < 0.1
    assert ratios["on"] > 1.5 and ratios["on"] > ratios["off"] + 0.5


def test_full_gather_beyond_the_loop_budget():
    """R = 256 is 65,536 VPLs per receiver: more loop iterations than lavapipe lets one
    invocation run, so the full gather is split into row bands (FULL_GATHER_CHUNK) summed
    across dispatches. The sum must still cover every texel: compare with numpy."""
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.passes.indirect import FULL_GATHER_CHUNK
    from wgpu_il.reference import indirect as ref

    r = 256
    assert r * r > 65535 and r * r > FULL_GATHER_CHUNK
    scene = wgpu_il.load_scene("cornell")
    renderer = Renderer(12, 10, il="full", rsm_size=r, il_scale=1.0, d_min=0.05, poison=True)
    frame = renderer.render(scene)
    b = frame.buffers
    vpls = (b["rsm.position"], b["rsm.normal"], b["rsm.flux"])
    from wgpu_il.lights.kinds import light_projection

    clip = light_projection(scene.light, renderer.upload(scene).bounds, r).clip_from_world
    expected = ref.gather("full", b["gbuffer.position"], b["gbuffer.normal"], vpls, clip, 1, 0.05)
    got = b["il.lowres"][..., :3]
    assert not np.isnan(got).any()
    lit = expected.max(-1) > 1e-6
    assert lit.sum() > 20
    rel = np.abs(got - expected)[lit] / np.maximum(expected[lit], 1e-12)
    assert rel.max() < 1e-4, f"max relative error {rel.max():.2e}: VPL rows missed?"
