"""Camera and light projections (WebGPU clip space: x, y ∈ [−1, 1] with +y up, z ∈ [0, 1])."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..lights.near_plane import NEAR_FAR_RATIO
from ..scene import Camera, look_at_matrix


def perspective(yfov: float, aspect: float, znear: float, zfar: float | None) -> np.ndarray:
    f = 1.0 / math.tan(yfov / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1], m[3, 2] = f / aspect, f, -1.0
    if zfar is None:  # infinite far plane: the limit of the matrix below as zfar → ∞
        m[2, 2], m[2, 3] = -1.0, -znear
    else:
        m[2, 2], m[2, 3] = zfar / (znear - zfar), znear * zfar / (znear - zfar)
    return m


def orthographic(half_width: float, half_height: float, znear: float, zfar: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0], m[1, 1] = 1.0 / half_width, 1.0 / half_height
    m[2, 2], m[2, 3] = -1.0 / (zfar - znear), -znear / (zfar - znear)
    return m


def camera_clip_from_world(camera: Camera, aspect: float) -> np.ndarray:
    view = np.linalg.inv(camera.world_from_camera)
    return perspective(camera.yfov, aspect, camera.znear, camera.zfar) @ view


def camera_ray_basis(camera: Camera, aspect: float) -> dict[str, list[float]]:
    """CameraUniforms' ray_right/ray_up/ray_forward: the ray through NDC (x, y) is
    ∝ forward + x·right + y·up, exactly the rays of camera_clip_from_world's projection; built
    from the camera's axes, not by unprojecting, which loses digits to cancellation near the eye."""
    axes = np.asarray(camera.world_from_camera, float)[:3, :3]
    tan_y = math.tan(camera.yfov / 2)
    return {"ray_right": [*(axes[:, 0] * tan_y * aspect), 0.0], "ray_up": [*(axes[:, 1] * tan_y), 0.0],
            "ray_forward": [*(-axes[:, 2]), 0.0]}


def _box_corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def unit_direction(light) -> np.ndarray:
    """A spot or directional light's direction as a unit vector: the constructor normalises
    it, but a field assigned between frames (`light.direction = target − light.position`)
    keeps the length it was given, and every use (cone falloff, n·l, the RSM's patch area, the
    orthographic RSM's eye) wants the direction alone."""
    d = np.asarray(light.direction, np.float64).reshape(-1)
    length = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if not (np.isfinite(length) and length > 1e-12):
        raise SceneError(f"light {getattr(light, 'name', '')!r}: direction must be 3 finite "
                         f"numbers, not the zero vector, got {light.direction!r}")
    return d / length


@dataclass
class LightProjection:
    """The RSM's projection and the per-texel measures docs/PIPELINE.md defines."""

    clip_from_world: np.ndarray
    resolution: int
    texel_side: float  # spot: on the image plane at distance 1; directional: metres
    tan_half_fov: float  # spot only (0 for directional)
    #: a perspective projection (clip w is the depth along the axis): the light map's near
    #: region and log buckets need it
    perspective: bool = False
    #: a point light's cube face (CUBE_FACES index); -1 for spot and directional views
    face: int = -1

    @property
    def texel_area(self) -> float:  # a²: sr at the axis (spot) or m² (directional)
        return self.texel_side ** 2


def near_plane(light, view, tan_half: float, zfar: float, near_geometry) -> float:
    """A perspective light view's near distance: lights.near_plane.NearGeometry's (the nearest
    geometry the view sees, within depth precision's bounds), or without the scene's
    triangles (near_geometry None: the tests' projections of a bare box) NEAR_FAR_RATIO·zfar."""
    if near_geometry is None:
        return zfar * NEAR_FAR_RATIO
    return near_geometry.near_plane(light.position, view, tan_half, zfar)


def spot_projection(light, bounds, resolution: int, near_geometry=None) -> LightProjection:
    """A spot light's RSM: the perspective view of the outer cone (docs/PIPELINE.md)."""
    lo, hi = (np.asarray(b, float) for b in bounds)
    corners = _box_corners(lo, hi)
    world_from_light = look_at_matrix(light.position, light.position + unit_direction(light))
    view = np.linalg.inv(world_from_light)
    depth = -(corners @ view[:3, :3].T + view[:3, 3])[:, 2]
    zfar = max(float(depth.max()) * 1.01, 1e-3)
    tan_half = math.tan(light.outer_cone_angle)
    # Near plane: a thousandth of the far distance, or nearer where geometry is (lights/near_plane.py
    # says why and measures depth32float's precision). Far plane: at infinity (lights/near_plane.py:
    # one at 1.01× the box's farthest corner lost whole faces to float32 rounding); the depth
    # 1 − n/z keeps the same precision as the finite one to 1/1000 (n/f ≤ 10⁻³)
    znear = near_plane(light, view, tan_half, zfar, near_geometry)
    proj = perspective(2 * light.outer_cone_angle, 1.0, znear, None)
    return LightProjection(proj @ view, resolution, 2 * tan_half / resolution, tan_half, True)


def directional_projection(light, bounds, resolution: int) -> LightProjection:
    """A directional light's RSM: an orthographic view fitted to the scene's box."""
    lo, hi = (np.asarray(b, float) for b in bounds)
    corners = _box_corners(lo, hi)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    eye = centre - unit_direction(light) * radius * 2
    view = np.linalg.inv(look_at_matrix(eye, centre))
    local = corners @ view[:3, :3].T + view[:3, 3]
    # Square texels: one half-extent for both axes, fitted to the scene's box; a 1% margin
    # keeps the outermost triangles off the map's border.
    mid = (local[:, :2].max(0) + local[:, :2].min(0)) / 2
    half = float((local[:, :2].max(0) - local[:, :2].min(0)).max()) / 2 * 1.01
    shift = np.eye(4)
    shift[:2, 3] = -mid
    znear = max(float(-local[:, 2].max()) - 0.01 * radius, 1e-4)
    zfar = float(-local[:, 2].min()) + 0.01 * radius
    proj = orthographic(half, half, znear, zfar) @ shift
    return LightProjection(proj @ view, resolution, 2 * half / resolution, 0.0, False)


#: the six faces of a point light's cube: (axis index, sign) in the order +x, −x, +y, −y, +z, −z
CUBE_FACES = tuple((axis, sign) for axis in range(3) for sign in (1.0, -1.0))


def cube_face_projection(light, bounds, resolution: int, face: int,
                         near_geometry=None) -> LightProjection:
    """Face `face` (CUBE_FACES) of a point light's cube: a 90° square perspective view along
    the face's axis. Texel solid angle ΔΩ = a²/(1+u²+v²)^{3/2} = a² cos³β, as a spot's with
    tan(fov/2) = 1 (docs/PIPELINE.md "Cube RSM for a point light")."""
    axis, sign = CUBE_FACES[face]
    forward = np.zeros(3)
    forward[axis] = sign
    lo, hi = (np.asarray(b, float) for b in bounds)
    corners = _box_corners(lo, hi)
    view = np.linalg.inv(look_at_matrix(light.position, light.position + forward))
    depth = -(corners @ view[:3, :3].T + view[:3, 3])[:, 2]
    zfar = max(float(depth.max()) * 1.01, 1e-3)
    znear = near_plane(light, view, 1.0, zfar, near_geometry)  # both planes as the spot's
    proj = perspective(math.pi / 2, 1.0, znear, None)
    return LightProjection(proj @ view, resolution, 2.0 / resolution, 1.0, True, face)
