"""Numeric hygiene at the boundary: every number that reaches the GPU from a file or an
option is finite and inside a range float32 shaders can work with, or it is refused with a
message naming it. The renderer computes in float32: a squared distance overflows at ~1.8e19,
so a coordinate of 1e20 (or a node scaled by 1e30) turns whole images black or NaN without
any error; a light of 1e39 cd is already infinite in float32.

Also: normals that are NaN or zero-length are regenerated from the geometry (with a warning),
a zero-scale node (legal glTF, used to hide things) gets an invertible-free normal matrix, and
the final image is checked for NaN/Inf before anything is written.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .errors import SceneError, SettingsError, WgpuIlError
from .scene import is_distance, vertex_normals
from .scene import normal_matrix as normal_matrix  # re-exported: it lives with the Mesh it serves

#: Largest world coordinate, metres (positions, camera and light placement). 1e9 m: squared
#: distances (1e18) and the cross products of the ray tests stay far from float32's 3.4e38.
MAX_COORDINATE = 1e9
#: Largest light colour × intensity per channel (cd or lux). The sun is ~1e5 lux; flux and
#: irradiance multiply this by up to ~1e2 (d_min clamp) and the exposure by up to 2^40 ≈ 1e12.
MAX_RADIANT = 1e15
#: Smallest camera field of view: below ~0.01° the projection's 1/tan(fov/2) leaves float32's
#: useful range together with the depth buffer's precision (a 1e-300° camera renders black).
MIN_YFOV = math.radians(0.01)
#: Smallest near plane, metres.
MIN_ZNEAR = 1e-6


class NonFiniteImageError(WgpuIlError):
    """The rendered image contains NaN or infinite pixels; it is not written."""


def finite_option(value: float, name: str, low: float, high: float) -> float:
    """`value` if finite and within [low, high], else a SettingsError naming option `name`."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high):
        raise SettingsError(f"{name} must be a finite number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def repair_normals(mesh) -> int:
    """Replace NaN, infinite or zero-length normals of `mesh` by geometric (area-weighted)
    vertex normals; returns how many were replaced (and warns when any were)."""
    n = np.asarray(mesh.normals, np.float64)
    length = np.linalg.norm(n, axis=1) if len(n) else np.zeros(0)
    bad = ~np.isfinite(length) | (length < 1e-12)
    count = int(bad.sum())
    if count:
        geometric = vertex_normals(mesh.positions, mesh.indices)
        fixed = np.where(bad[:, None], geometric, n).astype(np.float32)
        mesh.normals = np.ascontiguousarray(fixed)
        warnings.warn(f"mesh {mesh.name!r}: {count} of {len(n)} normals are NaN, infinite or "
                      "zero-length; regenerated from the geometry")
    return count


def _check_vector(v, what: str, limit: float = MAX_COORDINATE):
    a = np.asarray(v, np.float64)
    if not np.all(np.isfinite(a)):
        raise SceneError(f"{what} is not finite")
    top = float(np.abs(a).max()) if a.size else 0.0
    if top > limit:
        raise SceneError(f"{what} reaches {top:.3g}, beyond ±{limit:g} (float32 rendering "
                         "cannot resolve it); move or scale it closer to the origin")


def check_camera(camera, what: str = "camera") -> None:
    _check_vector(camera.world_from_camera, f"{what} position/orientation")
    if not camera.yfov >= MIN_YFOV:
        raise SceneError(f"{what} field of view {math.degrees(camera.yfov):.3g}° is below the "
                         f"smallest supported {math.degrees(MIN_YFOV):g}°")
    if not (math.isfinite(camera.znear) and MIN_ZNEAR <= camera.znear <= MAX_COORDINATE):
        raise SceneError(f"{what} znear {camera.znear:g} must be in [{MIN_ZNEAR:g}, "
                         f"{MAX_COORDINATE:g}] m")
    if camera.zfar is not None and not (math.isfinite(camera.zfar) and camera.zfar <= 1e30):
        raise SceneError(f"{what} zfar {camera.zfar:g} must be finite (or absent: infinite)")
    if camera.aspect is not None and not (math.isfinite(camera.aspect)
                                          and 1e-4 <= camera.aspect <= 1e4):
        raise SceneError(f"{what} aspect ratio {camera.aspect:g} must be in [1e-4, 1e4]")


def check_light(light, what: str = "light") -> None:
    name = f"{what} {getattr(light, 'name', '')!r}".strip()
    radiant = np.asarray(light.color, np.float64) * float(light.intensity)
    if not np.all(np.isfinite(radiant)) or float(radiant.max(initial=0.0)) > MAX_RADIANT:
        raise SceneError(f"{name}: colour × intensity {float(np.max(radiant)):.3g} exceeds "
                         f"{MAX_RADIANT:g} (cd or lux): float32 radiometry would overflow to "
                         "infinity; lower the intensity")
    if hasattr(light, "position"):
        _check_vector(light.position, f"{name} position")
    rng = getattr(light, "range", None)
    if rng is not None and not is_distance(rng):
        raise SceneError(f"{name}: range must be a positive finite number, got {rng!r}")


def check_scene(scene) -> None:
    """Refuse non-finite or out-of-range numbers anywhere in `scene`; repair bad normals."""
    for mesh in scene.meshes:
        _check_vector(mesh.transform, f"mesh {mesh.name!r}: node transform")
        if len(mesh.positions):
            lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])], np.float64)
            world = corners @ mesh.transform[:3, :3].T + mesh.transform[:3, 3]
            _check_vector(world, f"mesh {mesh.name!r}: its world-space bounds")
        repair_normals(mesh)
        if not np.all(np.isfinite(mesh.uvs)):
            raise SceneError(f"mesh {mesh.name!r}: texture coordinates contain NaN or infinity")
    for i, camera in enumerate(scene.cameras):
        check_camera(camera, f"camera {i}")
    for light in scene.lights:
        check_light(light)
    for anim in scene.animations:
        for ch in getattr(anim, "channels", ()):
            values = ch.sampler.output
            limit = MAX_COORDINATE if ch.path == "translation" else 1e6
            _check_vector(values, f"animation {anim.name!r} {ch.path} values", limit)


def check_image(color: np.ndarray, what: str = "the rendered image") -> None:
    """Raise NonFiniteImageError when `color` holds NaN or Inf: such an image is wrong, and
    writing it would hide that."""
    a = np.asarray(color)
    if a.dtype.kind != "f":
        return
    bad = ~np.isfinite(a)
    if bad.any():
        pixels = int(bad.reshape(a.shape[0], a.shape[1], -1).any(axis=2).sum()) if a.ndim >= 2 \
            else int(bad.sum())
        raise NonFiniteImageError(
            f"{what} has {pixels} non-finite (NaN/Inf) pixel(s): not written. The scene's "
            "numbers (light intensity, transforms, normals) or options are out of float32's "
            "range; please report it if they look ordinary")


def check_animate_options(args) -> None:
    """`wgpu-il animate`'s float options: finite and in ranges that keep the plan bounded."""
    finite_option(args.fps, "--fps", 1e-3, 1000.0)
    finite_option(args.start, "--start", -1e9, 1e9)
    finite_option(args.orbit_degrees, "--orbit-degrees", -1e6, 1e6)
    finite_option(args.sweep_degrees, "--sweep-degrees", -360.0, 360.0)
    finite_option(args.quality, "--quality", 1.0, 10.0)


def check_render_options(args) -> None:
    """The render options that are floats: finite (argparse's float() accepts 'nan', 'inf')."""
    finite_option(args.exposure, "--exposure", -40.0, 40.0)
    finite_option(args.d_min, "--d-min", 0.0, 1e3)
    finite_option(args.temporal, "--temporal", 0.0, 0.999)
