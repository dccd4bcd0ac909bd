"""Numeric hygiene at the boundary: every number that reaches the GPU from a file or an
option is finite and inside a range float32 shaders can work with, or it is refused with a
message naming it. The renderer computes in float32: a squared distance overflows at ~1.8e19,
so a coordinate of 1e20 (or a node scaled by 1e30) turns whole images black or NaN without
any error; a light of 1e39 cd is already infinite in float32.

Also: normals that are NaN or zero-length are regenerated from the geometry (with a warning),
a zero-scale node (legal glTF, used to hide things) gets an invertible-free normal matrix, a
scene whose triangles all have zero area is refused, and the final image is checked for NaN/Inf
before anything is written. The renderer checks again what the Python API may have edited
since loading (check_scene and check_placement before GpuScene.sync uploads what changed;
check_light where view_uniforms packs a light's new values; check_material when the materials
changed), by the rules the scene classes check when they are made, only where something
changed.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import SceneError, SettingsError, WgpuIlError
from ..lights.kinds import light_kind
from ..scene import (
    Camera,
    Material,
    Mesh,
    affine4,
    camera_numbers,
    is_distance,
    matrix4,
    real_number,
    vertex_normals,
)
from ..scene import normal_matrix as normal_matrix  # re-exported: it lives with the Mesh it serves
from ..settings import MAX_D_MIN
from .mesh_checks import sound_meshes
from .messages import warn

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


def repair_normals(mesh, seen: dict | None = None) -> int:
    """Replace NaN, infinite or zero-length normals of `mesh` by geometric (area-weighted)
    vertex normals; returns how many were replaced (and warns when any were). `seen`:
    check_scene's record of the arrays already found sound (_passed)."""
    memory = _memory(mesh.normals) if seen is not None else None
    if _passed(seen, "normals", memory):
        return 0
    n = np.asarray(mesh.normals, np.float64)
    length = np.linalg.norm(n, axis=1) if len(n) else np.zeros(0)
    bad = ~np.isfinite(length) | (length < 1e-12)
    count = int(bad.sum())
    if count:
        geometric = vertex_normals(mesh.positions, mesh.indices)
        fixed = np.where(bad[:, None], geometric, n).astype(np.float32)
        mesh.normals = np.ascontiguousarray(fixed)
        warn(f"mesh {mesh.name!r}: {count} of {len(n)} normals are NaN, infinite or "
             "zero-length; regenerated from the geometry")
    else:
        _record(seen, "normals", memory, mesh.normals)
    return count


def _memory(a: np.ndarray) -> tuple:
    """What an array's values are within one check_scene call: its memory, as it reads it
    (meshes instanced from one glTF mesh hold views of the same arrays, a view object each).
    An array that owns its memory, or views all of an array that does, is known by that
    owner; any other view by its data address (__array_interface__: a few µs, as much as
    the check it saves on a small mesh)."""
    base = a.base
    if base is None:
        return "owner", id(a), a.shape, a.strides, a.dtype.str
    if (type(base) is np.ndarray and base.base is None and base.nbytes == a.nbytes
            and a.flags.c_contiguous and base.flags.c_contiguous):  # (so: from its first byte)
        return "owner", id(base), a.shape, a.strides, a.dtype.str
    return "address", a.__array_interface__["data"][0], a.shape, a.strides, a.dtype.str


def _passed(seen: dict | None, what: str, memory: tuple) -> bool:
    """Whether check `what` already passed for the values at `memory` in this check_scene
    call. Nothing writes a mesh's arrays during it (a repair assigns new ones), and `seen`
    holds each array it names, so that memory cannot be freed and reused meanwhile."""
    return seen is not None and (what, memory) in seen


def _record(seen: dict | None, what: str, memory: tuple, a: np.ndarray, value=None):
    if seen is not None:
        seen[what, memory] = (a, value)


def _check_vector(v, what: str, limit: float = MAX_COORDINATE):
    a = np.asarray(v, np.float64)
    # one reduction for both checks (it runs twice a mesh): the largest |value| is NaN or
    # infinite exactly when some value is
    top = float(np.abs(a).max()) if a.size else 0.0
    if not math.isfinite(top):
        raise SceneError(f"{what} is not finite")
    if top > limit:
        raise SceneError(f"{what} reaches {top:.3g}, beyond ±{limit:g} (float32 rendering "
                         "cannot resolve it); move or scale it closer to the origin")


def _is_rigid(matrix) -> bool:
    """Whether `matrix` is a rotation and a translation (1e-4 off orthonormal at most). The ray
    basis reads a camera's axes and the raster its matrix's inverse: the two agree only for a
    rotation (a scale, a mirror, a zero axis or a projective row drew two different images).
    Plain Python, as check_camera runs on every moved camera's frame: 3 µs (check_camera 13),
    against 110 for numpy's allclose and det."""
    m = np.asarray(matrix, np.float64)
    if m.shape != (4, 4):
        return False
    (a, b, c, _), (d, e, f, _), (g, h, i, _), last = m.tolist()
    if last != [0.0, 0.0, 0.0, 1.0]:
        return False
    x, y, z = (a, d, g), (b, e, h), (c, f, i)  # the columns: the camera's axes in the world
    for u, v, want in ((x, x, 1), (y, y, 1), (z, z, 1), (x, y, 0), (y, z, 0), (x, z, 0)):
        if not abs(u[0] * v[0] + u[1] * v[1] + u[2] * v[2] - want) <= 1e-4:
            return False
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0  # no mirror


def check_camera(camera, what: str = "camera") -> None:
    if not isinstance(camera, Camera):
        raise SceneError(f"{what} must be a wgpu_il.Camera (Camera.look_at(eye, target)), got "
                         f"{type(camera).__name__}")
    camera_numbers(camera, what)  # as Camera checks them: the API may have assigned a string
    if not isinstance(camera.world_from_camera, np.ndarray):
        # a list assigned since, taken as Camera takes it: Camera.position indexes the matrix
        # ("list indices must be integers or slices, not tuple")
        camera.world_from_camera = matrix4(camera.world_from_camera, f"{what} world_from_camera")
    _check_vector(camera.world_from_camera, f"{what} position/orientation")
    if not _is_rigid(camera.world_from_camera):
        raise SceneError(f"{what}: world_from_camera must be a rotation and a translation (no "
                         "scale, mirror or projection); build it with Camera.look_at or "
                         "wgpu_il.scenes.transforms.rigid")
    if not math.isfinite(camera.yfov):  # NaN was said to be "nan° below the smallest 0.01°"
        raise SceneError(f"{what} field of view must be a finite angle in radians, got "
                         f"{camera.yfov}")
    if not camera.yfov >= MIN_YFOV:
        raise SceneError(f"{what} field of view {math.degrees(camera.yfov):.3g}° is below the "
                         f"smallest supported {math.degrees(MIN_YFOV):g}°")
    if not (math.isfinite(camera.znear) and MIN_ZNEAR <= camera.znear <= MAX_COORDINATE):
        raise SceneError(f"{what} znear {camera.znear:g} must be in [{MIN_ZNEAR:g}, "
                         f"{MAX_COORDINATE:g}] m")
    if not camera.yfov < math.pi:
        raise SceneError(f"{what} field of view {math.degrees(camera.yfov):.3g}° must be below "
                         "180°")
    if camera.zfar is not None and not (math.isfinite(camera.zfar) and camera.zfar <= 1e30):
        raise SceneError(f"{what} zfar {camera.zfar:g} must be finite (or absent: infinite)")
    if camera.zfar is not None and not camera.zfar > camera.znear:
        raise SceneError(f"{what} zfar ({camera.zfar:g}) must exceed znear ({camera.znear:g})")
    if camera.aspect is not None and not (math.isfinite(camera.aspect)
                                          and 1e-4 <= camera.aspect <= 1e4):
        raise SceneError(f"{what} aspect ratio {camera.aspect:g} must be in [1e-4, 1e4]")


def check_light(light, what: str = "light") -> None:
    """What the light's class checks when it is made, again, before its values are packed
    (the Python API may edit a light between frames: a 172° cone, an inner angle past the
    outer one or a 2-vector position rendered without a word or failed deep in numpy), and
    its numbers against float32's range. Nothing is converted: the light's arrays stay the
    caller's (a prepare() may write them in place)."""
    name = f"{what} {getattr(light, 'name', '')!r}".strip()
    kind = light_kind(light)  # a registered kind's light, or the one-line SceneError
    for attr in ("position", "direction", "color"):
        value = getattr(light, attr, None)
        if attr != "color" and not hasattr(light, attr):
            continue
        if not (isinstance(value, (np.ndarray, list, tuple)) and np.shape(value) == (3,)
                and np.asarray(value).dtype.kind in "iuf"):
            raise SceneError(f"{name}: {attr} must be 3 numbers, got {value!r}")
    real_number(light.intensity, f"{name}: intensity")
    if kind.check is not None:
        kind.check(light, name)  # its own values (a spot's cone)
    radiant = np.asarray(light.color, np.float64) * float(light.intensity)
    if not np.all(np.isfinite(radiant)):
        raise SceneError(f"{name}: colour × intensity is not finite (NaN or infinity)")
    if float(radiant.min(initial=0.0)) < 0:
        raise SceneError(f"{name}: colour and intensity must be non-negative")
    if float(radiant.max(initial=0.0)) > MAX_RADIANT:
        raise SceneError(f"{name}: colour × intensity {float(np.max(radiant)):.3g} exceeds "
                         f"{MAX_RADIANT:g} (cd or lux): float32 radiometry would overflow to "
                         "infinity; lower the intensity")
    if hasattr(light, "position"):
        _check_vector(light.position, f"{name} position")
    if hasattr(light, "direction") and not np.all(np.isfinite(np.asarray(light.direction, float))):
        raise SceneError(f"{name} direction is not finite")
    rng = getattr(light, "range", None)
    if rng is not None and not is_distance(rng):
        raise SceneError(f"{name}: range must be a positive finite number, got {rng!r}")


def check_placement(mesh, seen: dict | None = None, memory: tuple | None = None) -> None:
    """`mesh`'s node transform and world-space bounds: finite and within ±MAX_COORDINATE. A
    transform assigned as a list is taken as Mesh takes it (an array; its winding test
    indexed the list: "list indices must be integers or slices, not tuple"). `seen`:
    check_scene's record, which keeps the bounds of positions another mesh shares (`memory`:
    theirs, _memory)."""
    m = affine4(mesh.transform, f"mesh {mesh.name!r}: transform")  # as Mesh reads it
    if not isinstance(mesh.transform, np.ndarray):
        mesh.transform = m
    _check_vector(m, f"mesh {mesh.name!r}: node transform")
    if len(mesh.positions):
        if seen is not None and memory is None:
            memory = _memory(mesh.positions)
        known = seen.get(("bounds", memory)) if seen is not None else None
        if known is None:
            lo, hi = mesh.positions.min(axis=0).astype(np.float64), mesh.positions.max(axis=0)
            _record(seen, "bounds", memory, mesh.positions, (lo, hi))
        else:
            lo, hi = known[1]
        # the farthest corner of the placed bounding box along each axis: |centre| + half
        # extent, without the eight corners (this runs for every moved mesh, every frame)
        centre = m[:3, :3] @ ((lo + hi) / 2) + m[:3, 3]
        _check_vector(np.abs(centre) + np.abs(m[:3, :3]) @ ((hi - lo) / 2),
                      f"mesh {mesh.name!r}: its world-space bounds")


def check_mesh(mesh, materials: int, seen: dict | None = None) -> int:
    """What Mesh checks when it is made, again (the Python API may assign new arrays or
    indices later), and its placement; bad normals repaired: returns how many. `seen`:
    check_scene's record of the arrays already found sound, so that the meshes of one glTF
    mesh instanced on 20,000 nodes check its arrays once (each array check here was its
    own numpy pass: ~100 µs a mesh, 2 s for such a file)."""
    if not isinstance(mesh, Mesh):
        raise SceneError(f"scene meshes must be wgpu_il.Mesh objects, got {type(mesh).__name__}")
    for attr in ("positions", "indices", "normals", "uvs"):
        if not isinstance(getattr(mesh, attr), np.ndarray):  # a list assigned: no .min()
            raise SceneError(f"mesh {mesh.name!r}: {attr} must be a numpy array (assign "
                             f"np.asarray(...)), got {type(getattr(mesh, attr)).__name__}")
    positions, indices = mesh.positions, mesh.indices
    n = len(positions)
    if positions.shape != (n, 3) or indices.ndim != 2 or indices.shape[1] != 3:
        raise SceneError(f"mesh {mesh.name!r}: positions must be N×3 and indices M×3 arrays")
    at = _memory(positions) if seen is not None else None
    if not _passed(seen, "positions", at):
        if not np.isfinite(positions).all():
            raise SceneError(f"mesh {mesh.name!r}: positions contain NaN or infinity")
        _record(seen, "positions", at, positions)
    if len(indices):
        index_at = (_memory(indices), n) if seen is not None else None  # (checked against n)
        if not _passed(seen, "indices", index_at):
            low = int(indices.min())
            if low < 0:  # as Mesh() says it (it was "an index refers past its 4 vertices")
                raise SceneError(f"mesh {mesh.name!r}: indices must be whole numbers ≥ 0, got {low}")
            if int(indices.max()) >= n:
                raise SceneError(f"mesh {mesh.name!r}: an index refers past its {n} vertices")
            _record(seen, "indices", index_at, indices)
    if len(mesh.normals) != n or len(mesh.uvs) != n:
        raise SceneError(f"mesh {mesh.name!r}: normals/uvs must have one entry per vertex")
    if indices.dtype.kind not in "iu":  # 2.5 assigned: an upload IndexError
        raise SceneError(f"mesh {mesh.name!r}: indices must be an integer array (assign "
                         f"np.asarray(..., np.uint32)), got dtype {indices.dtype}")
    if not isinstance(mesh.material, numbers.Integral) or isinstance(mesh.material, bool):
        # as Mesh checks it: 1.5 or "1" assigned failed in the upload's list indexing
        raise SceneError(f"mesh {mesh.name!r}: material must be an index into Scene.materials, "
                         f"got {mesh.material!r}")
    if not 0 <= mesh.material < materials:
        raise SceneError(f"mesh {mesh.name!r} refers to material {mesh.material}, but the "
                         f"scene has {materials}")
    check_placement(mesh, seen, at)
    repaired = repair_normals(mesh, seen)
    uvs_at = _memory(mesh.uvs) if seen is not None else None
    if not _passed(seen, "uvs", uvs_at):
        if not np.isfinite(mesh.uvs).all():
            raise SceneError(f"mesh {mesh.name!r}: texture coordinates contain NaN or infinity")
        _record(seen, "uvs", uvs_at, mesh.uvs)
    return repaired


def check_area(scene) -> None:
    """Refuse a scene whose triangles all have zero area where they are placed (a zero scale
    on every mesh's node, or only degenerate triangles): it would render all black, without a
    word. One mesh of area is enough (a zero-scale node hiding some meshes is legal glTF, and
    they are just not drawn). Skipped for a scene with animations: another pose may scale
    its meshes up. No triangles at all is GpuScene's error, the same words."""
    if scene.animations or scene.triangle_count == 0:
        return
    for mesh in scene.meshes:
        p = mesh.world_positions().astype(np.float64)  # what the GPU gets: float32
        tri = p[mesh.indices]
        if np.any(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) != 0):
            return
    raise SceneError(f"scene {scene.name!r} has no triangles to render: all "
                     f"{scene.triangle_count} have zero area where they are placed (a zero "
                     "scale on their nodes, or degenerate triangles)")


def check_material(material, index: int) -> None:
    """What Material checks when it is made, again, with its conversions (RGB base colour to
    RGBA, an RGB or grey texture to RGBA, tuples to arrays): the Python API may have edited it
    since (a NaN or negative base colour and a negative emissive strength rendered without a
    word, a float texture as garbage, an RGB one ended in a wgpu copy error). Only what is not
    in the canonical form is replaced: a valid array stays the same object (gpu_scene's
    material_key holds textures by identity)."""
    if not isinstance(material, Material):
        raise SceneError(f"scene materials[{index}] must be a wgpu_il.Material, got "
                         f"{type(material).__name__}")
    Material.__post_init__(material)


def check_scene(scene) -> int:
    """Refuse non-finite or out-of-range numbers anywhere in `scene`, out-of-range indices
    and a scene of zero area; repair bad normals (returns how many). Materials are checked
    (and brought to their canonical form) as Material does it."""
    for i, material in enumerate(scene.materials):
        check_material(material, i)
    seen = {}  # the arrays found sound, for the meshes that share them (check_mesh)
    # the meshes certainly sound, found for all at once (one numpy call a mesh was most of a
    # 20,000-mesh file's check); every other one is checked, repaired or refused by check_mesh
    # in scene order, as before: the same error names the same mesh
    sound = sound_meshes(scene.meshes, len(scene.materials), MAX_COORDINATE)
    repaired = sum(check_mesh(mesh, len(scene.materials), seen)
                   for mesh, known in zip(scene.meshes, sound) if not known)
    check_area(scene)
    for i, camera in enumerate(scene.cameras):
        check_camera(camera, f"camera {i}")
    for light in scene.lights:
        check_light(light)
    for anim in scene.animations:
        for ch in getattr(anim, "channels", ()):
            values = ch.sampler.output
            limit = MAX_COORDINATE if ch.path == "translation" else 1e6
            _check_vector(values, f"animation {anim.name!r} {ch.path} values", limit)
    return repaired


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
    finite_option(args.d_min, "--d-min", 0.0, MAX_D_MIN)
    finite_option(args.temporal, "--temporal", 0.0, 0.999)
