"""A light's near plane (lights/near_plane.py): a spot's or a point light's cube face's near plane comes
from the nearest geometry it sees, so that a light 1 mm from a surface loses none of it from its
RSM or shadow map. The near plane used to be zfar·10⁻³ alone: 1.5 mm for the light below, whose
+x face then clipped the floor between 1 and 1.5 mm in front of the light."""

import math

import numpy as np
import pytest

from conftest import box_mesh

#: 1 mm above the floor of the 2 m room, 0.5 m from its −x wall: the +x cube face's (and a spot
#: aimed at +x) far plane is 1.5 m away, its old near plane 1.5 mm
LIGHT_AT = (-0.5, -0.999, 0.0)
ALBEDO = 0.7


def _room(light, shade=False):
    """A closed 2 m box facing inwards (as tests/test_point_light.py's room), a camera at its
    centre looking at the +x wall; `shade`: a 2 × 1 cm plate standing 1.2 mm in front of the light
    (a lamp's shade), which hides the whole +x wall from it."""
    from wgpu_il import Camera, Material, Mesh, Scene

    outside = box_mesh([-1, -1, -1], [1, 1, 1], "room")
    corners = np.asarray(outside.positions)[np.asarray(outside.indices)[:, ::-1]].reshape(-1, 3)
    meshes = [Mesh("room", positions=corners, indices=np.arange(len(corners)).reshape(-1, 3))]
    if shade:
        x = LIGHT_AT[0] + 1.2e-3
        meshes.append(box_mesh([x, -1.0, -0.01], [x + 2e-4, -0.99, 0.01], "shade"))
    camera = Camera.look_at((0, 0, 0), (1, 0, 0), yfov_degrees=60)
    return Scene(meshes, [Material("white", [ALBEDO, ALBEDO, ALBEDO, 1])], [camera], [light],
                 name="room")


def _lights():
    from wgpu_il import SpotLight
    from wgpu_il.scene import PointLight

    return {"point": PointLight(position=LIGHT_AT, intensity=2.0),
            "spot": SpotLight(position=LIGHT_AT, direction=(1, 0, 0), intensity=2.0,
                              inner_cone_angle=math.radians(30),
                              outer_cone_angle=math.radians(45))}


def test_near_plane_stops_short_of_the_nearest_geometry():
    """The bound is exact for a plane facing the view and for one seen at the frustum's edge,
    the default (10⁻³·zfar) stands when nothing is nearer, and the floor of 5·10⁻⁴·zfar holds."""
    from wgpu_il.lights.near_plane import NEAR_MARGIN, nearest_depth_in_frustum

    view = np.eye(4)  # the light at the origin looking down −z
    # a floor 1 mm below the light, seen at the bottom edge of a 90° view: depth ≥ 1 mm there
    floor = np.array([[[-5, -1e-3, 5], [5, -1e-3, 5], [0, -1e-3, -5]]], float)
    assert math.isclose(nearest_depth_in_frustum(floor, view, 1.0), 1e-3, rel_tol=1e-9)
    # with a 60° half-angle, from depth 1 mm / tan 60°
    assert math.isclose(nearest_depth_in_frustum(floor, view, math.tan(math.radians(60))),
                        1e-3 / math.tan(math.radians(60)), rel_tol=1e-9)
    # a wall facing the view 2 mm ahead; one behind the light and one beside the frustum: unseen
    wall = np.array([[[-1, -1, -2e-3], [1, -1, -2e-3], [0, 1, -2e-3]]], float)
    behind = wall * [1, 1, -1]
    beside = np.array([[[1, -1, -1e-3], [2, -1, -1e-3], [2, 1, -1e-3]]], float)
    assert math.isclose(nearest_depth_in_frustum(wall, view, 1.0), 2e-3, rel_tol=1e-9)
    assert nearest_depth_in_frustum(np.concatenate([behind, beside]), view, 1.0) == math.inf
    # a random triangle's bound never exceeds the depth of any of its points inside the frustum
    rng = np.random.default_rng(7)
    for _ in range(200):
        tri = rng.uniform(-0.01, 0.01, (1, 3, 3))
        bound = nearest_depth_in_frustum(tri, view, 1.0)
        w = rng.dirichlet((1, 1, 1), 4000) @ tri[0]
        depth = -w[:, 2]
        inside = (depth > 0) & (np.abs(w[:, :2]).max(1) <= depth)
        if inside.any():
            assert bound <= depth[inside].min() * (1 + 1e-9)
    assert NEAR_MARGIN < 1


@pytest.mark.gpu
@pytest.mark.parametrize("kind", ["point", "spot"])
def test_rsm_keeps_the_floor_under_a_light_1mm_above_it(kind):
    """Every RSM texel of every face sees the closed room (position.w = 1) and the RSM's flux is
    the light's: ρ·I·Σ ΔΩ_j·f(α_j) (a point light: ρ·I·4π, per face ρ·I·4π/6; a spot:
    its falloff over its square view). Before (R = 32): the point light's +x face lost the floor
    within 1.5 mm of the light (160 of 1024 texels, 10.6 % of that face's flux) and its −y face
    all of it (the floor 1 mm away pushed past its 1.01 mm far plane by float32 rounding): the
    RSM held 81.6 % of ρ·I·4π; the spot lost the same 160 texels (1.4 % of its flux). After:
    none, and the flux is within 2·10⁻⁴ (the midpoint rule's error)."""
    from wgpu_il import Renderer
    from wgpu_il.viewer.light_views import LightCapture

    light = _lights()[kind]
    scene = _room(light)
    R = 32
    renderer = Renderer(16, 16, rsm_size=R, il="off", shadows="off")
    capture = LightCapture(renderer)
    capture.aim(light, ["rsm.flux", "rsm.position"])
    renderer.render(scene, buffers=())
    faces = capture.arrays()
    capture.detach()
    a = 2.0 / R
    u = (np.arange(R) + 0.5) * a - 1.0
    cos3 = 1 / (1 + u[None, :] ** 2 + u[:, None] ** 2) ** 1.5
    if kind == "point":
        expected = ALBEDO * light.radiant_color[0] * 4 * math.pi
    else:  # the spot's square view, tan(45°) = 1: the cube face's texels, its cone falloff
        cos_i, cos_o = math.cos(light.inner_cone_angle), math.cos(light.outer_cone_angle)
        falloff = np.clip((cos3 ** (1 / 3) - cos_o) / (cos_i - cos_o), 0, 1) ** 2
        expected = ALBEDO * light.radiant_color[0] * (a * a * cos3 * falloff).sum()
    total, missing = 0.0, 0
    for (_, name), texels in faces.items():
        if name == "rsm.position":
            missing += int((texels[..., 3] != 1).sum())
        else:
            total += float(texels[..., 0].astype(np.float64).sum())
    assert missing == 0, f"{missing} texels see nothing: clipped by the near plane"
    assert abs(total / expected - 1) < 1e-3, total / expected


@pytest.mark.gpu
@pytest.mark.parametrize("kind", ["point", "spot"])
def test_a_shade_1mm_from_the_light_casts_its_shadow(kind):
    """A plate 1.2 mm in front of the light hides the whole +x wall from it: no direct light
    there, shadow-mapped as traced (exact). Before, the plate lay in front of the 1.5 mm near
    plane, was clipped from the shadow map, and the shadow map lit every pixel of the wall the
    light reaches (point 576 of 576, spot 516) where the trace lit none."""
    from wgpu_il import Renderer

    light = _lights()[kind]
    scene = _room(light, shade=True)
    lit = {}
    for direct_shadows in ("map", "traced"):
        frame = Renderer(24, 24, il="off", shadows="off", direct_shadows=direct_shadows).render(
            scene, buffers=["direct", "gbuffer.position"])
        assert np.all(frame.buffers["gbuffer.position"][..., 0] > 0.999)  # all the +x wall
        lit[direct_shadows] = int((frame.buffers["direct"][..., :3].max(-1) > 0).sum())
    assert lit == {"map": 0, "traced": 0}, lit
    # without the shade the same wall is lit (the spot's cone: 516 of 576): the test can fail
    frame = Renderer(24, 24, il="off", shadows="off").render(_room(light), buffers=["direct"])
    assert (frame.buffers["direct"][..., :3].max(-1) > 0).sum() > 500


@pytest.mark.gpu
def test_near_plane_follows_a_moving_shade():
    """The near plane is found again when geometry moves (GpuScene.mesh_versions, the light
    views' cache keyed by the geometry's version): a shade 0.3 m in front of a light 10 mm above
    the floor (near plane 1.5 mm: the floor is farther) hides little of the +x wall; moved to
    1.2 mm in front of it, all of it, in the same renderer's next frame."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight

    light = PointLight(position=(LIGHT_AT[0], -0.99, 0.0), intensity=2.0)
    scene = _room(light)
    x = LIGHT_AT[0] + 1.2e-3
    scene.meshes.append(box_mesh([x, -1.0, -0.01], [x + 2e-4, -0.98, 0.01], "shade"))
    away = np.eye(4)
    away[0, 3] = 0.3
    renderer = Renderer(24, 24, il="off", shadows="off")
    lit = []
    for transform in (away, np.eye(4)):
        scene.meshes[-1].transform = transform
        direct = renderer.render(scene, buffers=["direct"]).buffers["direct"]
        lit.append(int((direct[..., :3].max(-1) > 0).sum()))
    assert lit[0] > 500 and lit[1] == 0, lit
