"""Point lights (lights/kinds.py POINT): a cube of six 90° faces, each one light view with its own
shadow map, RSM, IL and blocked IL; each face lights only the directions whose major axis is
its own, so the faces partition the sphere."""

import math

import numpy as np
import pytest

from conftest import box_mesh, plane_mesh


def test_cube_texel_solid_angles_sum_to_four_pi():
    """ΔΩ = a²/(1+u²+v²)^{3/2} over the R² texel centres of each face, six faces: 4π (the
    midpoint rule's error falls as 1/R²)."""
    from wgpu_il.lights.kinds import POINT
    from wgpu_il.scene import PointLight

    light = PointLight(position=[0.1, 0.2, 0.3])
    for R in (64, 256):
        total = 0.0
        for projection in POINT.projections(light, ([-1, -1, -1], [1, 1, 1]), R):
            a = projection.texel_side
            u = (np.arange(R) + 0.5) * a - 1.0
            uu, vv = np.meshgrid(u, u)
            total += (a * a / (1 + uu**2 + vv**2) ** 1.5).sum()
        assert abs(total - 4 * math.pi) / (4 * math.pi) < 2.0 / R**2, (R, total)


def test_cube_faces_look_along_the_six_axes():
    from wgpu_il.lights.kinds import POINT
    from wgpu_il.scene import PointLight

    light = PointLight(position=[0.0, 1.0, 0.0])
    axes = []
    for projection in POINT.projections(light, ([-1, 0, -1], [1, 2, 1]), 32):
        # the point one unit along the face's axis projects to the face's centre
        fields = POINT.fields(light, projection)
        axis = np.asarray(fields["direction"][:3])
        clip = projection.clip_from_world @ np.array([*(light.position + axis), 1.0])
        np.testing.assert_allclose(clip[:2] / clip[3], 0, atol=1e-9)
        axes.append(tuple(axis))
    assert sorted(axes) == sorted({(s * (i == 0), s * (i == 1), s * (i == 2))
                                   for i in range(3) for s in (1.0, -1.0)})


def _point_over_plane():
    from wgpu_il import Camera, Material, Scene
    from wgpu_il.scene import PointLight

    light = PointLight(position=[0.3, 1.5, -0.2], intensity=6.0, color=[1.0, 0.8, 0.6])
    camera = Camera.look_at((0, 4, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=90)
    return Scene([plane_mesh()], [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], [light],
                 name="plane")


@pytest.mark.gpu
def test_point_radiance_on_plane():
    """L = ρ/π · c·I · cos θ / r² everywhere on the plane (no shadows): the faces that see it
    (−y and the four sides near the horizon) add up to it with no seam, to the spot's 1%."""
    from wgpu_il import Renderer

    scene = _point_over_plane()
    light = scene.light
    frame = Renderer(64, 64, il="off").render(scene, buffers=["direct", "gbuffer.position"])
    direct = frame.buffers["direct"][..., :3]
    x = frame.buffers["gbuffer.position"][..., :3]
    v = light.position - x
    r2 = (v**2).sum(-1)
    cos = v[..., 1] / np.sqrt(r2)
    expected = 0.5 / np.pi * light.radiant_color * (cos / r2)[..., None]
    assert frame.stats["light_views"] == 6
    rel = np.abs(direct - expected) / expected
    assert rel.max() < 0.01, f"max relative error {rel.max():.4f}"


def _room_with_point_light():
    """Inside a closed 2 m box (flat-shaded, facing inwards), a point light 0.5 m above the
    floor: the −y face meets the side faces on the floor at |x| = 0.5 and |z| = 0.5."""
    from wgpu_il import Camera, Material, Mesh, Scene
    from wgpu_il.scene import PointLight

    outside = box_mesh([-1, -1, -1], [1, 1, 1], "room")
    corners = np.asarray(outside.positions)[np.asarray(outside.indices)[:, ::-1]].reshape(-1, 3)
    room = Mesh("room", positions=corners, indices=np.arange(len(corners)).reshape(-1, 3))
    light = PointLight(position=[0, -0.5, 0], intensity=2.0)
    camera = Camera.look_at((0, 0.95, 0.0), (0, -1, 0), up=(0, 0, -1), yfov_degrees=50)
    return Scene([room], [Material("white", [0.7, 0.7, 0.7, 1])], [camera], [light], name="room")


@pytest.mark.gpu
def test_point_light_in_a_closed_box_is_seamless():
    """Direct light is exact across the cube's seams (the faces partition the sphere), and the
    floor's IL has no jump there: the full gather (every VPL of every face) is smooth, and the
    hybrid gather (kernel clamped to each face + the far field over each face's coarse VPLs)
    stays within a measured bound of it with no step larger than the bound. Measured (64²,
    R = 64): direct 1.1e-5 max rel.; largest step between neighbouring pixels 1.7% of the mean
    (full), 2.9% (hybrid); hybrid vs full 12.9% max of the mean (6.0% when each face's far
    field had a whole light's C: 16 per side of a 16² VPL map, every coarse VPL one texel;
    a face has C/2 now, lights.kinds.POINT far_divisor)."""
    from wgpu_il import Renderer

    scene = _room_with_point_light()
    light = scene.light
    il = {}
    for mode in ("full", "hybrid"):
        frame = Renderer(64, 64, rsm_size=64, il=mode, shadows="off").render(
            scene, buffers=["il.upsampled", "gbuffer.position", "direct"])
        il[mode] = frame.buffers["il.upsampled"][..., 0]
    x = frame.buffers["gbuffer.position"][..., :3]
    assert x[..., 1].max() < -0.99 and x[..., 0].min() < -0.6 < 0.6 < x[..., 0].max()
    v = light.position - x
    r2 = (v**2).sum(-1)
    expected = 0.7 / np.pi * 2.0 * (v[..., 1] / np.sqrt(r2)) / r2
    direct = frame.buffers["direct"][..., 0]
    assert (np.abs(direct - expected) / expected).max() < 1e-3
    mean = il["full"].mean()
    for mode, bound in (("full", 0.03), ("hybrid", 0.06)):
        steps = max(np.abs(np.diff(il[mode], axis=a)).max() for a in (0, 1))
        assert steps < bound * mean, (mode, steps / mean)
    assert np.abs(il["hybrid"] - il["full"]).max() < 0.15 * mean


@pytest.mark.gpu
def test_point_light_adds_to_a_spot():
    """Superposition across kinds: point + spot equals the two alone (direct, IL, blocked)."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    point = PointLight(position=[0.1, 0.3, 0.1], intensity=0.05)
    # each view traced as if alone: the shared trace budget thins a view by its share of the
    # frame's lights (tests/test_trace_budget.py), which alone it does not have
    r = Renderer(40, 32, rsm_size=64, shadows="grid", trace_budget="per-light")
    names = ["direct", "il.upsampled", "shadow.blocked"]
    a = r.render(scene, lights=[scene.light], buffers=names).buffers
    b = r.render(scene, lights=[point], buffers=names).buffers
    ab = r.render(scene, lights=[scene.light, point], buffers=names).buffers
    for name in names:
        summed = a[name][..., :3] + b[name][..., :3]
        assert np.abs(b[name][..., :3]).max() > 0, name
        rel = np.abs(ab[name][..., :3] - summed).max() / np.abs(summed).max()
        assert rel < 1e-5, (name, rel)


@pytest.mark.gpu
@pytest.mark.parametrize("kind", ["point", "spot"])
@pytest.mark.parametrize("direct_shadows", ["map", "traced"])
def test_range_is_the_gltf_smooth_cutoff(kind, direct_shadows):
    """glTF `range`: L = ρ/π·c·I·cos θ·clamp(1 − (d/range)⁴, 0, 1)²/d² (the square of the spec's
    recommended window: common/lighting.wgsl says why), for point and spot lights,
    shadow-mapped or traced; beyond the range, no light."""
    from wgpu_il import Renderer, SpotLight

    scene = _point_over_plane()
    light = scene.light
    light.range = 2.5
    if kind == "spot":
        light = SpotLight(position=light.position, direction=[0, -1, 0], intensity=6.0,
                          color=light.color, outer_cone_angle=math.radians(80),
                          inner_cone_angle=math.radians(79), range=2.5)
    frame = Renderer(64, 64, il="off", direct_shadows=direct_shadows).render(scene, lights=[light],
                                                                             buffers=["direct", "gbuffer.position"])
    direct = frame.buffers["direct"][..., :3]
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    v = light.position - x
    r2 = (v**2).sum(-1)
    window = np.clip(1 - (r2 / 2.5**2) ** 2, 0, 1) ** 2
    expected = 0.5 / np.pi * light.radiant_color * (v[..., 1] / np.sqrt(r2) * window / r2)[..., None]
    inside = window > 0.05
    cos_axis = v[..., 1] / np.sqrt(r2)
    if kind == "spot":  # inside the inner cone only (the cone's falloff is not pinned here)
        inside &= cos_axis > math.cos(math.radians(78))
    assert inside.sum() > 500 and (window == 0).sum() > 100
    rel = np.abs(direct - expected)[inside] / expected[inside]
    assert rel.max() < 0.01, rel.max()
    assert np.all(direct[window == 0] == 0)


@pytest.mark.gpu
def test_cube_rsm_flux_per_texel_and_per_face():
    """The six faces' RSMs as the GPU writes them (captured after each face's passes:
    viewer/light_views.LightCapture): per texel Φ_j = ρ·c·I·ΔΩ_j·window(r_j), ΔΩ_j =
    a²/(1+u²+v²)^{3/2} from the texel's own (u, v) (docs/PIPELINE.md "Cube RSM"); without a
    range, in a closed room, every face reflects ρ·c·I·4π/6 wherever the light is (the faces
    partition the sphere), and the six sum to ρ·c·I·4π. Measured (R = 32): per texel within 5e-6
    rel., each face and the total 2.4e-4 over (the midpoint rule's error)."""
    from wgpu_il import Renderer
    from wgpu_il.viewer.light_views import LightCapture

    scene = _room_with_point_light()
    light = scene.light
    light.position = np.array([0.3, 0.2, -0.6])
    light.color = np.array([1.0, 0.5, 0.25])
    R, rho = 32, 0.7
    a = 2.0 / R
    u = (np.arange(R) + 0.5) * a - 1.0
    solid_angle = a * a / (1 + u[None, :] ** 2 + u[:, None] ** 2) ** 1.5
    renderer = Renderer(16, 16, rsm_size=R, il="off", shadows="off")
    capture = LightCapture(renderer)
    for reach in (None, 1.2):
        light.range = reach
        capture.aim(light, ["rsm.flux", "rsm.position"])
        renderer.render(scene, buffers=())
        faces = capture.arrays()
        total = 0.0
        for face in range(6):
            flux = faces[(face, "rsm.flux")][..., :3].astype(np.float64)
            position = faces[(face, "rsm.position")]
            assert np.all(position[..., 3] == 1), "the room fills every face"
            d2 = ((position[..., :3] - light.position) ** 2).sum(-1)
            window = 1.0 if reach is None else np.clip(1 - (d2 / reach**2) ** 2, 0, 1) ** 2
            # the RSM keeps albedo as 16-bit unorm (wgsl/common/rsm_packing.wgsl): ρ to its step
            stored = np.round(rho * 65535) / 65535
            expected = stored * light.radiant_color * (solid_angle * window)[..., None]
            np.testing.assert_allclose(flux, expected, rtol=1e-5, atol=1e-6 * expected.max())
            if reach is None:
                share = flux.sum((0, 1)) / (rho * light.radiant_color * 4 * math.pi / 6)
                assert np.abs(share - 1).max() < 1e-3, (face, share)
            total += flux.sum((0, 1))
        if reach is None:
            assert np.abs(total / (rho * light.radiant_color * 4 * math.pi) - 1).max() < 1e-3
        else:
            assert total[0] < 0.9 * rho * 4 * math.pi  # the range took some: the test can fail
    capture.detach()
