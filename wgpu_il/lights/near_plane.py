"""The near plane of a light's perspective views (a spot, a point light's six cube faces), from
the scene's triangles: as far out as depth precision wants, but never past the nearest geometry
the view sees, so that nothing the light sees is clipped out of its shadow map and RSM.

Why: the near plane used to be zfar·10⁻³ alone. A point light 1 mm above the floor of a 2 m room,
0.5 m from a wall, has a +x cube face whose far plane is 1.5 m, so its near plane was 1.5 mm and
the floor between 1 and 1.5 mm in front of it was clipped: 160 of that face's 1024 texels (at
32²) got no VPL, 10.6 % of its flux, and a shade 1.2 mm in front of the bulb cast no shadow: the
shadow map lit all 576 pixels of the wall behind it (tests/test_light_near.py).

The far plane: at infinity (core/projection.py). At 1.01× the scene box's farthest corner, a
face whose geometry all lies at that distance (the same light's −y face, whose floor is 1 mm
away and whose far plane was 1.01 mm) had depth 1 − 10⁻⁵ there, and float32 rounding of the
clip coordinates (~6·10⁻⁸ m on 1 m coordinates, over w = 1 mm: 6·10⁻⁵) pushed the whole floor
past the far plane: the face lost every texel, and with the +x face's loss the RSM held 81.6 %
of the light's 4π·ρ·I. At infinity the farthest geometry has depth
1 − n/z ≤ 1 − 5·10⁻⁴.

Depth precision (depth32float, "less", standard z): the depth error of a float32 z/w near the far
plane, in world units, grows as zfar/znear. Measured (numpy, float32 clip_from_world · point against
float64, points at 0.9–1.0 zfar of a 90° face), as a fraction of the normal offset the shadow
lookup gives a surface facing the light (direct.wgsl: 0.125 texel): n/f = 10⁻³ 0.25 at S = 1024
(0.49 at S = 2048); 5·10⁻⁴ 0.98 (1.95); 2.5·10⁻⁴ 2.9 (5.8). So the near plane stays at
10⁻³·zfar (NEAR_FAR_RATIO, as before) unless geometry is nearer, and never comes closer than
5·10⁻⁴·zfar (MIN_NEAR_FAR_RATIO): at worst one offset's error at the far end at S = 1024.
Geometry nearer than that is still clipped (a light 0.75 mm from a surface 1.5 m away along the
view's axis); a reversed-z or linear-depth map would lift the limit (a later change: every depth
compare and bias would flip).

Cost: per-mesh boxes first, then per-triangle boxes of the meshes near the light (cached until
the mesh moves), then an exact plane bound for the few triangles within reach of the view's
default near plane. The Cornell box's spot: ~0.1 ms.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

#: the near plane at most this fraction of the far distance (the precision budget above)
NEAR_FAR_RATIO = 1e-3
#: and at least this fraction, however near the geometry is (one face-on normal offset of
#: float32 depth error at the far plane of a 1024² map)
MIN_NEAR_FAR_RATIO = 5e-4
#: the near plane stands this fraction in front of the nearest geometry's lower bound, so that
#: float32 rounding of a surface exactly at that depth cannot push it out
NEAR_MARGIN = 0.9


def _box_distance(lo: np.ndarray, hi: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Distance from `point` to each axis-aligned box (rows of lo, hi); 0 inside."""
    gap = np.maximum(np.maximum(lo - point, point - hi), 0.0)
    return np.sqrt(np.einsum("ij,ij->i", gap, gap))


def nearest_depth_in_frustum(corners: np.ndarray, view: np.ndarray, tan_half: float) -> float:
    """A lower bound of the depth (along the view's −z) of every point of the triangles
    `corners` (T×3×3, world) that lies inside the square frustum |x|, |y| ≤ tan_half·depth of
    `view` (4×4 world → view); inf when none reaches into it.

    Per triangle, the larger of two bounds, both exact for a triangle facing the light:
    its vertices' least depth (depth is linear on a triangle), and the least depth of its plane
    inside the frustum, |e| / max over the frustum's corner directions w of s·m·w (the plane
    m·y = e in view space, s = sign e: the plane's points d·w have d = e/(m·w))."""
    if len(corners) == 0:
        return math.inf
    local = corners @ view[:3, :3].T + view[:3, 3]  # T×3×3, the light at the origin
    depth = -local[..., 2]
    x, y, t = local[..., 0], local[..., 1], tan_half
    outside = (np.all(depth <= 0, axis=1) | np.all(x > t * depth, axis=1)
               | np.all(x < -t * depth, axis=1) | np.all(y > t * depth, axis=1)
               | np.all(y < -t * depth, axis=1))
    local, depth = local[~outside], depth[~outside]
    if len(local) == 0:
        return math.inf
    normal = np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0])
    length = np.linalg.norm(normal, axis=1)
    degenerate = length < 1e-30
    normal = normal / np.where(degenerate, 1.0, length)[:, None]
    offset = np.einsum("ij,ij->i", normal, local[:, 0])  # the plane n·y = e
    m = normal * np.where(offset < 0, -1.0, 1.0)[:, None]
    # w = (±t, ±t, −1): the largest m·w over the frustum's cross-section
    reach = -m[:, 2] + t * (np.abs(m[:, 0]) + np.abs(m[:, 1]))
    plane_bound = np.where((reach > 0) & ~degenerate,
                           np.abs(offset) / np.maximum(reach, 1e-300), 0.0)
    bound = np.maximum(np.maximum(depth.min(axis=1), plane_bound), 0.0)
    return float(bound.min())


class NearGeometry:
    """The scene's triangles as the light views' near planes need them (GpuScene's world-space
    copy): `near_plane(view, tan_half, zfar)`. Per-triangle boxes are kept per mesh until that
    mesh is written again (GpuScene.mesh_versions)."""

    def __init__(self, gpu_scene):
        # weakly: the GpuScene holds this (its near_geometry), and the cycle kept every
        # replaced scene's GPU copy (vertex buffers, textures) alive until Python's cyclic
        # collector ran (13 of them in a sequence of 60 scenes through one renderer)
        self._gpu_scene = weakref.ref(gpu_scene)
        self._boxes: dict = {}  # mesh index → (its write version, triangle lo, triangle hi)
        self._meshes = None  # (the latest mesh version, every mesh's lo, hi)

    @property
    def gpu_scene(self):
        return self._gpu_scene()

    def _triangle_boxes(self, index: int):
        scene = self.gpu_scene
        version = scene.mesh_versions[index]
        cached = self._boxes.get(index)
        if cached is None or cached[0] != version:
            r = scene.ranges[index]
            tri = scene.world_triangles[r.first_triangle:r.first_triangle + r.triangle_count]
            corners = scene.world_positions[tri].astype(np.float64)
            cached = (version, corners.min(axis=1), corners.max(axis=1))
            self._boxes[index] = cached
        return cached[1], cached[2]

    def _mesh_boxes(self):
        """Every mesh's box as two M×3 arrays (an empty mesh: lo = +inf, never near)."""
        scene = self.gpu_scene
        stamp = max(scene.mesh_versions, default=0)
        if self._meshes is None or self._meshes[0] != stamp:
            empty = (np.full(3, np.inf), np.full(3, -np.inf))
            boxes = [b if b is not None and r.triangle_count else empty
                     for b, r in zip(scene.mesh_bounds, scene.ranges)]
            self._meshes = (stamp, np.array([b[0] for b in boxes], float).reshape(-1, 3),
                            np.array([b[1] for b in boxes], float).reshape(-1, 3))
        return self._meshes[1], self._meshes[2]

    def triangles_near(self, point: np.ndarray, radius: float) -> np.ndarray:
        """World corners (T×3×3, float64) of every triangle whose box lies within `radius`."""
        scene = self.gpu_scene
        found = []
        mesh_lo, mesh_hi = self._mesh_boxes()
        for index in np.flatnonzero(_box_distance(mesh_lo, mesh_hi, point) <= radius):
            r = scene.ranges[index]
            lo, hi = self._triangle_boxes(int(index))
            near = np.flatnonzero(_box_distance(lo, hi, point) <= radius)
            if len(near):
                tri = scene.world_triangles[r.first_triangle + near]
                found.append(scene.world_positions[tri].astype(np.float64))
        return np.concatenate(found) if found else np.zeros((0, 3, 3))

    def near_plane(self, position, view: np.ndarray, tan_half: float, zfar: float) -> float:
        """The near distance of a square perspective view (half-angle atan(tan_half)) from the
        light at `position`: NEAR_FAR_RATIO·zfar, or nearer where geometry inside the view is,
        never below MIN_NEAR_FAR_RATIO·zfar (the module's docstring says why)."""
        default = zfar * NEAR_FAR_RATIO
        # a point inside the frustum at depth d lies within d·√(1 + 2 tan²) of the light
        reach = default * math.sqrt(1.0 + 2.0 * tan_half * tan_half)
        corners = self.triangles_near(np.asarray(position, float), reach)
        nearest = nearest_depth_in_frustum(corners, view, tan_half)
        return float(min(default, max(NEAR_MARGIN * nearest, zfar * MIN_NEAR_FAR_RATIO)))
