"""The scene model: meshes with world transforms, materials, cameras and punctual lights.

Conventions follow glTF 2.0: metres, right-handed, +Y up; a camera looks down its local −Z with
+Y up; a light shines down its local −Z. Colours are linear RGB. Spot intensity is in candela
(W/sr per unit of RGB), directional intensity in lux (W/m²). Emission (glTF emissiveFactor ×
emissiveTexture × KHR_materials_emissive_strength) is read as radiance in W/(sr·m²) per unit of
RGB, the same reading of photometric units as radiometric ones (candela as W/sr: nits as
W/(sr·m²)).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from .core.arrays import MESH_ARRAYS, cross3, own_array
from .errors import SceneError


def real_number(value, what: str) -> float:
    """`value` as a float when it is a real number (numpy scalars too; not a bool, not a
    string), else a SceneError naming `what`: a string or None met the range checks' `<` and
    ended in Python's "'<' not supported between instances of 'float' and 'str'"."""
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)):
        return float(value)
    raise SceneError(f"{what} must be a number, got {value!r}")


def _floats(v, what: str, shape: str) -> np.ndarray:
    """`v` as a float64 array, or a SceneError saying what `what` must be (`shape`): numpy's
    own "could not convert string to float" names neither the value nor the fix."""
    if isinstance(v, np.ndarray) and v.dtype.kind == "c":  # numpy's ComplexWarning, parts dropped
        raise SceneError(f"{what} must be {shape}, got complex numbers (take .real, or abs())")
    try:
        return np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{what} must be {shape}, got {v!r}") from None


def _float32_vector(v, what: str, shape: str) -> np.ndarray:
    """`v` as a flat float32 array: `v` itself when it is one already (core.numeric.check_material
    runs Material's checks again on edited materials: an array given stays the material's)."""
    if isinstance(v, np.ndarray) and v.dtype == np.float32 and v.ndim == 1:
        return v
    return _floats(v, what, shape).astype(np.float32).reshape(-1)


def _vec3(v, what) -> np.ndarray:
    a = _floats(v, what, "3 finite numbers").reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise SceneError(f"{what} must be 3 finite numbers, got {v!r}")
    return a


def matrix4(m, what: str) -> np.ndarray:
    """A 4×4 float64 matrix from `m` (4×4, or its 16 values row by row), else a SceneError:
    a 3×3 rotation given for a transform ended in numpy's "cannot reshape array of size 9"."""
    a = _floats(m, what, "a 4×4 matrix")
    if a.size != 16:
        raise SceneError(f"{what} must be a 4×4 matrix, got an array of shape {a.shape}")
    return a.reshape(4, 4)


#: the fix named where a trimesh mesh stands for a Mesh (the likeliest stranger in a scene)
TRIMESH_HINT = "wrap a trimesh mesh as Mesh(name, mesh.vertices, mesh.faces)"


def trimesh_hint(items, prefix: str) -> str:
    """`prefix` + TRIMESH_HINT when one of `items` is a trimesh mesh, else ""."""
    return prefix + TRIMESH_HINT if any(type(x).__name__ == "Trimesh" for x in items) else ""


def affine4(m, what: str) -> np.ndarray:
    """matrix4(m) whose last row is 0, 0, 0, 1 (as glTF's node matrices are), else a SceneError: vertices
    are placed by the upper 3×4 alone, so a projective last row was dropped without a word."""
    a = matrix4(m, what)
    values = a.ravel().tolist()  # plain floats: 5 -> 1.5 µs a call, once a mesh (20,000 in a file)
    if not all(map(math.isfinite, values)):
        raise SceneError(f"{what} must be finite numbers, got {a.tolist()}")
    # (within rounding: an inverse or a product computed in float32 is off by an ulp or so)
    if values[12:] != [0.0, 0.0, 0.0, 1.0] and not all(
            abs(v - want) <= 1e-6 for v, want in zip(values[12:], (0.0, 0.0, 0.0, 1.0))):
        raise SceneError(f"{what} must be affine, its last row 0, 0, 0, 1, got "
                         f"{', '.join(f'{v:g}' for v in a[3])}")
    return a


def check_cone(inner, outer, what: str = "spot") -> None:
    """A spot's cone angles (radians): 0 ≤ inner ≤ outer ≤ 85°, the widest one shadow map and
    RSM hold. SpotLight checks them when it is made and core.numeric.check_light again before a
    frame packs them (an edited `outer_cone_angle = 3.0` rendered a 172° cone without a word)."""
    inner, outer = real_number(inner, f"{what} inner cone angle"), real_number(
        outer, f"{what} outer cone angle")
    # inner = outer is a hard edge (Blender's Spot Blend 0 exports it): the glTF falloff's
    # scale 1/max(1e-3, cos inner − cos outer) keeps it finite
    if not (0.0 <= inner <= outer <= math.pi / 2 and outer > 0.0):
        raise SceneError(
            f"{what} cone angles must satisfy 0 ≤ inner ≤ outer ≤ π/2 (glTF), outer > 0, got "
            f"inner={inner:.4g}, outer={outer:.4g} rad")
    if outer > MAX_SPOT_OUTER_CONE:
        # The RSM is a perspective projection of the outer cone: beyond ~85° its texels
        # stretch without bound and the RSM loses all resolution at the centre.
        raise SceneError(
            f"{what} outer cone angle {math.degrees(outer):.4g}° is above "
            f"{MAX_SPOT_OUTER_DEGREES:g}°, the widest one shadow map can capture: use at most "
            f"{MAX_SPOT_OUTER_DEGREES:g}°, or a point light for light over a wider angle")


def _normalized(v, what) -> np.ndarray:
    a = _vec3(v, what)
    # scaled by its largest component first: the norm of a finite vector beyond ~1e154 (a
    # light at 1e300) overflows in numpy with a raw RuntimeWarning, and the unit vector is 0
    scale = float(np.max(np.abs(a)))
    unit = a / scale if scale > 0 else a
    n = scale * float(np.linalg.norm(unit))
    if n < 1e-12:
        raise SceneError(f"{what} must not be the zero vector")
    return unit / float(np.linalg.norm(unit))


def _texture_rgba(texture, what: str) -> np.ndarray | None:
    """An H×W×4 uint8 image from an H×W, H×W×3 or H×W×4 uint8 one (None stays None)."""
    if texture is None:
        return None
    t = np.asarray(texture)
    if t.ndim == 2:
        t = np.stack([t, t, t, np.full_like(t, 255)], axis=-1)
    if t.ndim != 3 or t.shape[2] not in (3, 4) or t.dtype != np.uint8:
        raise SceneError(f"{what} must be an H×W×3/4 uint8 image")
    if t.shape[0] == 0 or t.shape[1] == 0:  # wgpu's "Dimension Y is zero" at the upload
        raise SceneError(f"{what} has no pixels (shape {t.shape}): give at least 1×1, or None")
    if t.shape[2] == 3:
        t = np.concatenate([t, np.full(t.shape[:2] + (1,), 255, np.uint8)], axis=-1)
    # the material's own, read-only (as a mesh's arrays): the upload compares it by identity,
    # and another view of the caller's image could edit it unseen; check_material runs this
    # on every edited material, so an image assigned since (`m.texture = image`) is owned too
    return own_array(np.ascontiguousarray(t), texture)


def _light_colour(color, intensity) -> np.ndarray:
    """A light's colour as a float64 3-vector, colour and intensity finite and non-negative."""
    color, intensity = _vec3(color, "light colour"), real_number(intensity, "light intensity")
    if np.any(color < 0) or not (intensity >= 0 and math.isfinite(intensity)):
        raise SceneError("light colour and intensity must be finite and non-negative, got "
                         f"colour {color.tolist()} and intensity {intensity!r}")
    return color


def is_distance(value) -> bool:
    """A positive finite real number of any type, not a bool (numpy scalars too: a range)."""
    real = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    return real and math.isfinite(value) and value > 0


def _light_range(reach, what: str) -> float | None:
    """glTF `range`: None (no cutoff) or a positive finite distance in metres, as a float."""
    if reach is None:
        return None
    if not is_distance(reach):
        raise SceneError(f"{what} range must be a positive finite distance in metres (None: no "
                         f"cutoff), got {reach!r}")
    return float(reach)


#: Material, Mesh, Camera and the lights compare by identity (and hash): by value, the
#: dataclass == met their numpy arrays, so `scene.lights.remove(light)`, `.index(...)` and
#: `light in lights` raised numpy's "truth value of an array ... is ambiguous" for any two
#: lights (and any two meshes of one name), and none could be a set member or a dict key
@dataclass(eq=False)  # by identity (above)
class Material:
    name: str = "default"
    #: linear RGBA factor (glTF baseColorFactor), multiplied with the texture
    base_color: np.ndarray = field(default_factory=lambda: np.ones(4, np.float32))
    #: H×W×4 uint8 image, sRGB-encoded (glTF baseColorTexture), or None
    texture: np.ndarray | None = None
    #: glTF doubleSided: False means back faces are culled
    double_sided: bool = False
    #: linear RGB emission factor (glTF emissiveFactor); emitted radiance L_e = emissive ×
    #: emissive_texture × emissive_strength in W/(sr·m²) per unit of RGB
    emissive: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float32))
    #: H×W×4 sRGB uint8 image (glTF emissiveTexture) or None, read with the base colour's UVs
    emissive_texture: np.ndarray | None = None
    #: KHR_materials_emissive_strength: a scalar on emissive (glTF keeps the factor in [0, 1])
    emissive_strength: float = 1.0

    def __post_init__(self):
        c = _float32_vector(self.base_color, f"material {self.name!r}: base colour",
                            "3 or 4 non-negative numbers")
        if c.shape == (3,):
            c = np.append(c, np.float32(1.0))
        if c.shape != (4,) or not np.all(np.isfinite(c)) or np.any(c < 0):
            raise SceneError(f"material {self.name!r}: base colour must be 3 or 4 non-negative numbers")
        if np.any(c[:3] > 1):
            # the shaders draw a component above 1 as 1: (5, 1, 1) was white without a word (the
            # loaders clamp a file's and say so: gltf_not_drawn.BRIGHT_BASE, obj.py)
            raise SceneError(f"material {self.name!r}: base colour components must be at most 1 "
                             f"(an albedo; they are drawn as 1), got "
                             f"{', '.join(f'{v:g}' for v in c[:3])}: brighten the light instead")
        self.base_color = c
        self.texture = _texture_rgba(self.texture, f"material {self.name!r}: texture")
        if not isinstance(self.double_sided, (bool, np.bool_)):  # "no" was truthy: two-sided
            raise SceneError(f"material {self.name!r}: double_sided must be True or False, got "
                             f"{self.double_sided!r}")
        self.double_sided = bool(self.double_sided)
        e = _float32_vector(self.emissive, f"material {self.name!r}: emissive",
                            "3 non-negative numbers")
        if e.shape != (3,) or not np.all(np.isfinite(e)) or np.any(e < 0):
            raise SceneError(f"material {self.name!r}: emissive must be 3 non-negative numbers")
        self.emissive = e
        strength = real_number(self.emissive_strength, f"material {self.name!r}: emissive strength")
        if not (strength >= 0 and math.isfinite(strength)):
            raise SceneError(f"material {self.name!r}: emissive strength must be a non-negative "
                             f"finite number, got {self.emissive_strength!r}")
        if not np.all(np.isfinite(e * np.float32(strength))):
            raise SceneError(f"material {self.name!r}: emissive × strength overflows float32")
        self.emissive_strength = strength
        self.emissive_texture = _texture_rgba(self.emissive_texture,
                                              f"material {self.name!r}: emissive texture")

    @property
    def emissive_radiance(self) -> np.ndarray:
        """emissive × strength (float32 RGB): L_e where the emissive texture is white."""
        # asarray: the Python API may have assigned a tuple since (core.numeric.check_material
        # makes it an array, but the light plan asks before the upload checks it)
        return (np.asarray(self.emissive, np.float32)
                * np.float32(self.emissive_strength)).astype(np.float32)

    @property
    def emits(self) -> bool:
        """Some texel of this material emits light (the texture may still be black)."""
        if self.emissive_strength == 0 or not any(np.asarray(self.emissive).tolist()):
            # a zero factor emits nothing: answered without numpy's reductions, since every
            # frame asks each material (frame.plan.LightPlan; 3 materials: 34 -> 8 us, lavapipe)
            return False
        return bool(np.any(self.emissive_radiance > 0))


def _rows(values, width: int, what: str) -> np.ndarray:
    """An (N, width) C-ordered float32 array from N×width or N·width flat values (one already: itself).
    Any other shape is refused: reshape(-1, 3) alone read 3 (x, y, z, w) points as 4 of garbage."""
    a = values
    if not isinstance(a, np.ndarray) or a.dtype.kind not in "iuf":  # float32 stays uncopied
        a = _floats(values, what, f"an N×{width} array of numbers")
    if not (a.ndim == 2 and a.shape[1] == width) and not (a.ndim == 1 and a.size % width == 0):
        raise SceneError(f"{what} must be an N×{width} array (or N·{width} flat values), got "
                         f"shape {a.shape}")
    if type(a) is np.ndarray and a.dtype == np.float32 and a.ndim == 2 and a.flags.c_contiguous:
        return a  # (a loader's: 8,000 primitives made ~24,000 views and errstates; no subclass)
    with np.errstate(over="ignore"):  # numpy's raw note; what overflows is refused by name
        return np.ascontiguousarray(a, np.float32).reshape(-1, width)


def _indices(values, what: str) -> np.ndarray:
    """An (M, 3) uint32 array of vertex indices from M×3 or 3M flat whole numbers ≥ 0 (floats
    too, when whole: some tools write them so). uint32 alone turned 0.5 into 0 and −1 into
    4294967295, which the range check then called "past its vertices"."""
    a = np.asarray(values)
    if a.dtype.kind not in "iuf" and a.size:
        raise SceneError(f"{what}: indices must be whole numbers, got dtype {a.dtype}")
    if not (a.ndim == 2 and a.shape[1] == 3) and not (a.ndim == 1 and a.size % 3 == 0):
        raise SceneError(f"{what}: indices must be an M×3 array (or 3M flat values), got "
                         f"shape {a.shape}")
    # (unsigned ones, as the loaders give, need no pass over them: 5M triangles' worth)
    if a.size and a.dtype.kind == "f" and not (np.all(np.isfinite(a)) and np.all(a == np.round(a))):
        raise SceneError(f"{what}: indices must be whole numbers ≥ 0")
    if a.size and a.dtype.kind != "u" and a.min() < 0:
        raise SceneError(f"{what}: indices must be whole numbers ≥ 0, got {a.min()}")
    if a.size and (a.dtype.itemsize > 4 or a.dtype.kind == "f") and a.max() > 0xFFFFFFFF:
        # uint32 wrapped it: index 2^40 became 0, a triangle of other vertices without a word
        raise SceneError(f"{what}: an index ({a.max():.0f}) is beyond 2^32 − 1, the largest a "
                         "uint32 index buffer holds")
    return np.ascontiguousarray(a, np.uint32).reshape(-1, 3)


@dataclass(eq=False)  # by identity (Material says why)
class Mesh:
    """A triangle mesh in object space plus the node transform that places it in the world.
    Its arrays are its own and read-only (own_array): assign new ones (`mesh.positions =
    moved`) to change them; the arrays given are frozen too."""

    name: str
    positions: np.ndarray  # (N, 3) float32, object space
    indices: np.ndarray  # (M, 3) uint32
    material: int = 0  # index into Scene.materials
    normals: np.ndarray | None = None  # (N, 3) float32; computed (area-weighted) when None
    uvs: np.ndarray | None = None  # (N, 2) float32 (glTF TEXCOORD_0: origin top-left)
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))  # world from object

    def __setattr__(self, name, value):
        # an array assigned once the mesh is made (`mesh.positions = moved`) is owned as the
        # constructor's are: a view of the caller's writable memory would be edited unseen
        if name in MESH_ARRAYS and isinstance(value, np.ndarray) and "_owned" in self.__dict__:
            value = own_array(value, value)
        object.__setattr__(self, name, value)

    def __post_init__(self):
        given = self.positions
        given_arrays = {name: getattr(self, name) for name in MESH_ARRAYS}
        self.positions = _rows(given, 3, f"mesh {self.name!r}: positions")
        self.indices = _indices(self.indices, f"mesh {self.name!r}")
        n = len(self.positions)
        if len(self.indices) and int(self.indices.max()) >= n:
            raise SceneError(f"mesh {self.name!r}: an index refers past its {n} vertices")
        if not np.isfinite(self.positions).all():
            # finite as given, but past float32's range (1e39 in float64 arrays)
            past = np.all(np.isfinite(np.asarray(given, np.float64)))
            raise SceneError(f"mesh {self.name!r}: positions contain NaN or infinity"
                             + (" (in float32: beyond ±3.4e38)" if past else ""))
        if self.normals is None:
            self.normals = vertex_normals(self.positions, self.indices)
        self.normals = _rows(self.normals, 3, f"mesh {self.name!r}: normals")
        if self.uvs is None:
            self.uvs = np.zeros((n, 2), np.float32)
        self.uvs = _rows(self.uvs, 2, f"mesh {self.name!r}: uvs")
        if len(self.normals) != n or len(self.uvs) != n:
            raise SceneError(f"mesh {self.name!r}: normals/uvs must have one entry per vertex")
        self.transform = affine4(self.transform, f"mesh {self.name!r}: transform")
        if not isinstance(self.material, numbers.Integral) or isinstance(self.material, bool):
            raise SceneError(f"mesh {self.name!r}: material must be an index into "
                             f"Scene.materials, got {self.material!r}")
        self.material = int(self.material)
        for name in MESH_ARRAYS:  # once every check has passed: a refused Mesh froze nothing
            object.__setattr__(self, name, own_array(getattr(self, name), given_arrays[name]))
        object.__setattr__(self, "_owned", True)

    def __repr__(self) -> str:
        """One line: the dataclass's repr printed its four arrays (cornell's Scene: 9 KB)."""
        return (f"Mesh({self.name!r}, {len(self.positions)} vertices, {len(self.indices)} "
                f"triangles, material={self.material})")

    @property
    def triangle_count(self) -> int:
        return len(self.indices)

    def world_positions(self) -> np.ndarray:
        p = self.positions.astype(np.float64) @ self.transform[:3, :3].T + self.transform[:3, 3]
        return p.astype(np.float32)

    def world_normals(self) -> np.ndarray:
        matrix = normal_matrix(self.transform[:3, :3])  # zero scale too: no inverse needed
        n = self.normals.astype(np.float64) @ matrix.T
        length = np.linalg.norm(n, axis=1)
        # a transform that flattens the mesh (scale 0 along one axis) maps the normals that lie
        # in the flattened plane to zero: a sphere squashed into a disk, at its rim; the shaders'
        # normalize() would make those NaN, so they take the flattened geometry's own normals
        lost = length <= 1e-9 * max(float(length.max(initial=0.0)), 1e-30)
        if lost.any():
            n[lost] = vertex_normals(self.world_positions(), self.indices)[lost]
            length[lost] = 1.0
        return (n / np.maximum(length, 1e-30)[:, None]).astype(np.float32)

    def flips_winding(self) -> bool:
        """A mirroring transform turns counter-clockwise front faces clockwise (glTF 3.7.4)."""
        return bool(np.linalg.det(self.transform[:3, :3]) < 0)


def normal_matrix(m3: np.ndarray) -> np.ndarray:
    """The matrix that carries normals through `m3`: (M⁻¹)ᵀ when `m3` is invertible; for a
    singular one (a zero-scale node: legal glTF, used to hide meshes) the cofactor matrix with
    det's sign, which is (M⁻¹)ᵀ·|det| where it exists and stays defined where not (its mesh has
    zero area, so nothing of it is drawn)."""
    m3 = np.asarray(m3, np.float64)
    det = float(np.linalg.det(m3))
    if abs(det) > 1e-300 and np.isfinite(det):
        try:
            return np.linalg.inv(m3).T
        except np.linalg.LinAlgError:
            pass
    a, b, c = m3[:, 0], m3[:, 1], m3[:, 2]
    cof = np.column_stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)])
    return -cof if det < 0 else cof


def vertex_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals; vertices of degenerate triangles get +Y."""
    p = positions.astype(np.float64)
    normals = np.zeros_like(p)
    if len(indices):
        a, b, c = (p[indices[:, k]] for k in range(3))
        face = np.cross(b - a, c - a)  # length = 2 × area: the area weighting
        for k in range(3):
            np.add.at(normals, indices[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-30, normals / np.maximum(length, 1e-30), [0.0, 1.0, 0.0])
    return normals.astype(np.float32)


def look_at_matrix(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World-from-local matrix of an object at `eye` whose −Z axis points at `target`."""
    eye = _vec3(eye, "eye")
    forward = _normalized(_vec3(target, "target") - eye, "look direction (target − eye)")
    up = _normalized(up, "up")
    if abs(float(np.dot(forward, up))) > 0.999:  # looking along up: pick another up
        up = np.array([0.0, 0.0, -1.0]) if abs(forward[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = cross3(forward, up)
    right /= np.linalg.norm(right)
    true_up = cross3(right, forward)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, -forward, eye
    return m


def camera_numbers(camera, what: str = "camera") -> None:
    """A camera's yfov and znear, and zfar and aspect when given, are real numbers: when it is made
    and (core.numeric.check_camera) when a frame packs it (a string assigned since met the range checks' `<`)."""
    for name in ("yfov", "znear", "zfar", "aspect"):
        value = getattr(camera, name)
        if value is not None or name in ("yfov", "znear"):
            real_number(value, f"{what} {name}")


@dataclass(eq=False)  # by identity (Material says why)
class Camera:
    """A perspective camera (glTF `perspective`)."""

    world_from_camera: np.ndarray = field(default_factory=lambda: np.eye(4))
    yfov: float = math.radians(45.0)  # vertical field of view, radians
    #: glTF's aspectRatio. The image keeps its own aspect and the vertical field of view (as
    #: glTF viewers draw a camera): one that differs is said (frame/view_uniforms.py), not used
    aspect: float | None = None
    znear: float = 0.01
    zfar: float | None = None  # None: infinite far plane (glTF allows it)
    name: str = ""  # what --camera NAME / render(camera=NAME) pick (glTF: its node's name)

    def __post_init__(self):
        self.world_from_camera = matrix4(self.world_from_camera, "camera world_from_camera")
        camera_numbers(self)
        if not isinstance(self.name, str):  # export-scene wrote it as the glTF node's name
            raise SceneError(f"camera name must be a str, got {type(self.name).__name__}")
        if not (0.0 < self.yfov < math.pi):
            raise SceneError(f"camera yfov must be in (0, π) radians, got {self.yfov}")
        if not self.znear > 0:
            raise SceneError(f"camera znear must be > 0, got {self.znear}")
        if self.zfar is not None and not self.zfar > self.znear:
            raise SceneError(f"camera zfar ({self.zfar}) must exceed znear ({self.znear})")
        if self.aspect is not None and not self.aspect > 0:
            raise SceneError(f"camera aspect must be > 0, got {self.aspect}")

    @classmethod
    def look_at(cls, eye, target, up=(0, 1, 0), yfov_degrees=45.0, **kw) -> Camera:
        return cls(look_at_matrix(eye, target, up), math.radians(yfov_degrees), **kw)

    @property
    def position(self) -> np.ndarray:
        return self.world_from_camera[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        f = -self.world_from_camera[:3, 2]
        return f / np.linalg.norm(f)


#: the widest spot cone (outer angle) one perspective shadow map and RSM can hold (SpotLight;
#: the glTF loader clamps wider ones to it, with a warning: scenes/gltf_lights.py)
MAX_SPOT_OUTER_DEGREES = 85.0
MAX_SPOT_OUTER_CONE = math.radians(MAX_SPOT_OUTER_DEGREES)


def check_spot_cone(light, what: str = "spot") -> None:
    """A SpotLight's cone angles (check_cone), when it is made and (lights.kinds.SPOT's `check`) when
    a frame packs values edited since: an outer cone edited to 2 rad between frames packed
    tan(2) < 0 into its projection, and a NaN one a NaN frame."""
    check_cone(light.inner_cone_angle, light.outer_cone_angle, what)


def radiant_color(light) -> np.ndarray:
    """A light's colour × intensity; asarray: a colour assigned as a list (check_light takes any
    3 numbers) ended in "can't multiply sequence by non-int of type 'float'"."""
    return np.asarray(light.color, np.float64) * float(light.intensity)


@dataclass(eq=False)  # by identity (Material says why)
class SpotLight:
    """glTF KHR_lights_punctual spot light; cone angles in radians, 0 ≤ inner ≤ outer ≤ π/2
    (inner = outer: a hard edge)."""

    position: np.ndarray
    direction: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    intensity: float = 1.0  # candela
    inner_cone_angle: float = 0.0
    outer_cone_angle: float = math.pi / 4
    range: float | None = None
    name: str = "spot"

    def __post_init__(self):
        self.position = _vec3(self.position, "spot light position")
        self.direction = _normalized(self.direction, "spot light direction")
        self.color = _light_colour(self.color, self.intensity)
        self.range = _light_range(self.range, "spot light")
        check_spot_cone(self)

    @classmethod
    def look_at(cls, position, target, **kw) -> SpotLight:
        p = _vec3(position, "spot light position")
        return cls(p, _vec3(target, "spot light target") - p, **kw)

    @property
    def radiant_color(self) -> np.ndarray:
        return radiant_color(self)


@dataclass(eq=False)  # by identity (Material says why)
class DirectionalLight:
    """glTF KHR_lights_punctual directional light; `direction` is where the light travels."""

    direction: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    intensity: float = 1.0  # lux
    name: str = "sun"

    def __post_init__(self):
        self.direction = _normalized(self.direction, "directional light direction")
        self.color = _light_colour(self.color, self.intensity)

    @property
    def radiant_color(self) -> np.ndarray:
        return radiant_color(self)


@dataclass(eq=False)  # by identity (Material says why)
class PointLight:
    """glTF KHR_lights_punctual point light: intensity in candela in every direction. Its RSM and
    shadow map are a cube of six 90° faces (lights/kinds.py POINT)."""

    position: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    intensity: float = 1.0  # candela
    range: float | None = None
    name: str = "point"

    def __post_init__(self):
        self.position = _vec3(self.position, "point light position")
        self.color = _light_colour(self.color, self.intensity)
        self.range = _light_range(self.range, "point light")

    @property
    def radiant_color(self) -> np.ndarray:
        return radiant_color(self)


Light = SpotLight | DirectionalLight | PointLight


def light_list(lights, what: str = "lights=") -> list:
    """`lights` (a list, tuple or other iterable of lights) as a list; one light given there
    is an error naming light= (list() of it ended in "'SpotLight' object is not iterable")."""
    # one light of any kind (a registered one from outside the package too: it has an intensity)
    if isinstance(lights, str) or hasattr(lights, "intensity"):
        raise SceneError(f"{what} takes a list of lights, got one {type(lights).__name__}: pass "
                         "light=... for one light, or lights=[...]")
    try:
        return list(lights)
    except TypeError:
        raise SceneError(f"{what} takes a list of lights, got {type(lights).__name__}") from None


@dataclass
class Scene:
    meshes: list[Mesh] = field(default_factory=list)
    materials: list[Material] = field(default_factory=lambda: [Material()])
    cameras: list[Camera] = field(default_factory=list)
    lights: list[Light] = field(default_factory=list)
    name: str = "scene"
    #: the node hierarchy of a loaded glTF file (`animation.Node`), empty for scenes built in code
    nodes: list = field(default_factory=list)
    #: glTF animations (`animation.Animation`), played with `evaluate(t)`
    animations: list = field(default_factory=list)

    def __post_init__(self):
        for what in ("meshes", "materials", "cameras", "lights"):
            setattr(self, what, self._list(what, getattr(self, what)))
        for what, items, cls in (("meshes", self.meshes, Mesh), ("materials", self.materials,
                                                                 Material)):
            if not all(isinstance(x, cls) for x in items):
                raise SceneError(f"Scene {what} must be a list of {cls.__name__} objects, got "
                                 f"{items!r:.80}{trimesh_hint(items, '; ')}")
        for m in self.meshes:
            if not 0 <= m.material < len(self.materials):
                raise SceneError(f"mesh {m.name!r} refers to material {m.material}, "
                                 f"but the scene has {len(self.materials)}")

    @staticmethod
    def _list(what: str, items) -> list:
        """`items` as a list (a list given stays that list): a generator was consumed by the
        type check, leaving a scene without meshes ("has no triangles"), and one light or
        camera given for the list failed at the first frame ("'SpotLight' object is not
        iterable", "'Camera' object is not subscriptable")."""
        if isinstance(items, list):
            return items
        of = {"meshes": "Mesh objects", "materials": "Material objects",
              "cameras": "Camera objects", "lights": "lights"}[what]
        if isinstance(items, (Mesh, Material, Camera)) or hasattr(items, "intensity"):
            raise SceneError(f"Scene {what} must be a list of {of}, got one "
                             f"{type(items).__name__}: Scene({what}=[...])")
        if isinstance(items, (str, bytes)) or not hasattr(items, "__iter__"):
            raise SceneError(f"Scene {what} must be a list of {of}, got {items!r:.80}")
        return list(items)

    @property
    def camera(self) -> Camera | None:
        return self.cameras[0] if self.cameras else None

    @property
    def light(self) -> Light | None:
        return self.lights[0] if self.lights else None

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space axis-aligned bounds (lo, hi) of all meshes."""
        if not self.meshes or self.triangle_count == 0:
            raise SceneError(f"scene {self.name!r} has no triangles")
        pts = np.concatenate([m.world_positions() for m in self.meshes if len(m.positions)])
        return pts.min(axis=0).astype(np.float64), pts.max(axis=0).astype(np.float64)

    def mesh(self, name: str) -> Mesh:
        """The mesh named `name`, which must be unique (set_transform("m", ...) moved the first
        of two meshes named "m" without a word; the loaders give unique names)."""
        found = [m for m in self.meshes if m.name == name]
        if len(found) > 1:
            raise SceneError(f"scene {self.name!r} has {len(found)} meshes named {name!r}: give "
                             "them distinct names, or set mesh.transform on the one meant")
        if found:
            return found[0]
        near = "".join(f" (did you mean {n!r}?)" for n in difflib.get_close_matches(
            str(name), [m.name for m in self.meshes], n=1))
        raise SceneError(f"scene {self.name!r} has no mesh named {name!r}{near}; it has "
                         f"{[m.name for m in self.meshes]}")

    def copy(self) -> Scene:
        """A copy that can be moved independently: new meshes (sharing the vertex arrays),
        cameras, lights and nodes; materials and animations are shared."""
        meshes = [dataclasses.replace(m, transform=m.transform.copy()) for m in self.meshes]
        cameras = [dataclasses.replace(c, world_from_camera=c.world_from_camera.copy())
                   for c in self.cameras]
        # their own arrays: replace() hands the same position/direction/colour arrays over
        lights = [dataclasses.replace(light, **{k: v.copy() for k, v in vars(light).items()
                                                if isinstance(v, np.ndarray)})
                  for light in self.lights]
        new = {id(a): b for a, b in zip(self.meshes + self.cameras + self.lights,
                                        meshes + cameras + lights)}
        nodes = [n.remapped(new) for n in self.nodes]
        return dataclasses.replace(self, meshes=meshes, cameras=cameras, lights=lights,
                                   nodes=nodes, animations=list(self.animations))

    # -- moving things between frames (see also Renderer.render(camera=, light=)) ---------------

    def set_transform(self, mesh_name: str, matrix) -> Mesh:
        """Place mesh `mesh_name` in the world with the 4×4 world-from-object `matrix`. The
        next render re-uploads only this mesh's vertices. Returns the mesh. A zero scale is
        taken, as by `mesh.transform` and glTF (it hides the mesh): |det| < 1e-12 was refused
        as "singular (zero scale)", and with it a model in micrometres scaled by 1e-6 to metres."""
        m = np.array(affine4(matrix, f"transform of mesh {mesh_name!r}"))  # finite, affine
        mesh = self.mesh(mesh_name)
        mesh.transform = m
        return mesh

    def node(self, name: str):
        """The glTF node named `name` (see `nodes`)."""
        for n in self.nodes:
            if n.name == name:
                return n
        if not self.nodes and any(m.name == name for m in self.meshes):
            # built-in and OBJ scenes have meshes but no node hierarchy: "it has []" left the
            # user with nothing to try
            raise SceneError(f"scene {self.name!r} has no node hierarchy (only glTF files "
                             f"have one); move its mesh with scene.mesh({name!r}).transform")
        raise SceneError(f"scene {self.name!r} has no node named {name!r}; "
                         f"it has {[n.name for n in self.nodes]}")

    def set_node_transform(self, name: str, matrix=None, *, translation=None, rotation=None,
                           scale=None):
        """Set a node's local transform (a 4×4 `matrix`, or any of translation, rotation as an
        x, y, z, w quaternion, scale) and move every mesh, camera and light below it."""
        from .scenes.animation import set_node_transform

        set_node_transform(self, name, matrix, translation=translation, rotation=rotation,
                           scale=scale)

    def animation(self, name_or_index):
        """An animation by name or index."""
        from .scenes.animation import find_animation

        return find_animation(self, name_or_index)

    def evaluate(self, t: float, animation=None, loop: bool = False):
        """Pose the scene at time `t` seconds: animated nodes take their sampled translation,
        rotation and scale, and meshes, cameras and lights attached to nodes follow. `animation`:
        a name, an index, an Animation, or None for all at once; `loop`: t wraps onto [start, end)."""
        from .scenes.animation import evaluate

        evaluate(self, t, animation, loop)
