"""glTF extensions that change how geometry or UVs are read: which ones we handle, Draco mesh
decoding (KHR_draco_mesh_compression, through the optional DracoPy package) and
KHR_texture_transform on the base colour texture.

EXT_meshopt_compression is refused: the PyPI packages that decode it (`meshoptimizer` 0.2.30a0,
an alpha of a wrapper; `meshopt` 0.1.1, a first release) are neither stable nor maintained
enough to depend on, so a file that requires it gets one line saying so and how to convert it.
"""

from __future__ import annotations

import json
import math

import numpy as np

#: Extensions whose data we read. KHR_mesh_quantization needs nothing beyond the accessor
#: reader's integer types; KHR_materials_emissive_strength scales the emissive factor
#: (Material.emissive_strength). Other material extensions are not here: they are warned.
EMISSIVE_STRENGTH = "KHR_materials_emissive_strength"
HANDLED = frozenset({"KHR_lights_punctual", "KHR_mesh_quantization", "KHR_draco_mesh_compression",
                     "KHR_texture_transform", EMISSIVE_STRENGTH})

#: Extensions that only add material detail this renderer does not model (diffuse-only
#: bounce): a file that *uses* them still renders, with a warning naming them.
MESHOPT = "EXT_meshopt_compression"
DRACO = "KHR_draco_mesh_compression"
TEXTURE_TRANSFORM = "KHR_texture_transform"

MESHOPT_REFUSAL = (f"uses {MESHOPT}, which wgpu_il cannot decode (no maintained Python decoder "
                   "exists); re-export without meshopt compression, e.g. `gltfpack -noq` or "
                   "`gltf-transform copy` after `gltf-transform meshopt --decode`")
DRACO_MISSING = (f"uses {DRACO}; decoding it needs the DracoPy package: "
                 "pip install 'wgpu_il[gltf]' (or pip install DracoPy)")


def malformed_lists(doc: dict) -> str | None:
    """What is wrong with extensionsRequired / extensionsUsed (None: arrays of names). A string
    there ("KHR_foo") was read as no extension at all: a file that requires one it cannot have
    rendered as if it required nothing."""
    for key in ("extensionsRequired", "extensionsUsed"):
        names = doc.get(key, [])
        if not isinstance(names, list) or not all(isinstance(e, str) for e in names):
            return (f"malformed glTF: '{key}' must be an array of extension names, got "
                    f"{json.dumps(names)[:80]}")
    return None


def on_materials(doc: dict) -> set[str]:
    """The extensions some material carries (the material-properties warning names them)."""
    return {key for mat in doc.get("materials", []) if isinstance(mat, dict)
            and isinstance(mat.get("extensions"), dict) for key in mat["extensions"]}


def unsupported_required(doc: dict) -> list[str]:
    """Names in extensionsRequired that we cannot honour, in file order."""
    required = doc.get("extensionsRequired", [])
    return [e for e in required if isinstance(e, str) and e not in HANDLED] if isinstance(required, list) else []


def ignored_used(doc: dict) -> list[str]:
    """Names in extensionsUsed (but not required) that we read nothing from: warned, not dropped
    silently, because a material or mesh may look different from the author's viewer."""
    used = doc.get("extensionsUsed", [])
    if not isinstance(used, list):
        return []
    return [e for e in used if isinstance(e, str) and e not in HANDLED]


def decode_draco(data: bytes, attribute_ids: dict, where: str):
    """Decode one Draco-compressed primitive. Returns (positions, indices, {glTF attribute name:
    (array as decoded, Draco data type or None)}). `attribute_ids` is the extension's map from
    glTF attribute name to Draco unique id; attributes are looked up by that id, so a file with
    two TEXCOORD sets gets each its own, and POSITION is among them when the map names it (its
    integers as stored: DracoPy's `points` are floats, divided by the type's maximum only when
    Draco's own normalized flag is set). Raises ValueError (turned into a SceneError by the
    reader) for undecodable bytes."""
    try:
        import DracoPy
    except ImportError:
        raise ImportError(DRACO_MISSING) from None
    try:
        mesh = DracoPy.decode(data)
    except Exception as e:  # DracoPy raises its own FileTypeException / ValueError / RuntimeError
        raise ValueError(f"{where}: Draco data could not be decoded: {type(e).__name__}: {e}") from None
    positions = np.asarray(mesh.points, np.float32).reshape(-1, 3)
    faces = getattr(mesh, "faces", None)
    if faces is None or len(faces) == 0:
        raise ValueError(f"{where}: the Draco data is a point cloud, not a triangle mesh")
    indices = np.asarray(faces, np.uint32).reshape(-1)
    attributes = {}
    for name, unique_id in attribute_ids.items():
        found = _draco_attribute(mesh, unique_id)
        if found is None:
            raise ValueError(f"{where}: the Draco data has no attribute with id {unique_id} ({name})")
        attributes[name] = found
    return positions, indices, attributes


def _draco_attribute(mesh, unique_id) -> tuple[np.ndarray, int | None] | None:
    """(values N×C as decoded, Draco data type) of the attribute with Draco unique id
    `unique_id` (the reader converts: JOINTS_n stay integers, the rest float32, normalized as
    their accessor says: draco_accessor_values)."""
    getter = getattr(mesh, "get_attribute_by_unique_id", None)
    if getter is not None:
        attr = getter(int(unique_id))
    else:  # older DracoPy: a list of dicts
        attr = next((a for a in getattr(mesh, "attributes", []) or []
                     if a.get("unique_id") == unique_id), None)
    if attr is None:
        return None
    data_type = attr.get("data_type")
    return (np.asarray(attr["data"]).reshape(len(mesh.points), -1),
            data_type if isinstance(data_type, int) else None)


#: Draco's signed integer data types (draco_types.h: DT_INT8, DT_INT16, DT_INT32) and their
#: maxima. DracoPy hands these over as float32, divided by the maximum only when the Draco
#: attribute's own normalized flag is set, and does not say whether it was.
DRACO_SIGNED = {1: ("int8", 127.0), 3: ("int16", 32767.0), 5: ("int32", 2147483647.0)}
#: glTF componentType → (smallest, largest) value and the divisor of a normalized one (3.11).
_COMPONENT_RANGE = {5120: (-128, 127, 127.0), 5121: (0, 255, 255.0), 5122: (-32768, 32767, 32767.0),
                    5123: (0, 65535, 65535.0), 5125: (0, 4294967295, 4294967295.0)}


def draco_accessor_values(values: np.ndarray, data_type, accessor: dict, what: str):
    """A decoded Draco attribute as its glTF accessor describes it: float32, normalized where
    the accessor says so. Returns (values, warning or None).

    KHR_draco_mesh_compression: the accessors "must match the decompressed data", so the
    accessor's componentType and normalized say how the decoded integers are read, whatever
    Draco's own normalized flag says. DracoPy gives unsigned integers as they are, but signed
    ones (DRACO_SIGNED) as floats scaled by Draco's flag, which it does not report; the
    integers are recovered from the values: a fraction means Draco scaled them, a magnitude
    above 1 that it did not. Values that are all -1, 0 or 1 fit both readings (a stored ±1 or
    a stored ±127 scaled): read as if Draco's flag matches the accessor's normalized, as an
    encoder that copies it writes them, and said in the returned warning."""
    ctype = accessor.get("componentType")
    normalized = bool(accessor.get("normalized")) and ctype in _COMPONENT_RANGE
    warning = None
    if values.dtype.kind in "iu":
        integers = values.astype(np.float64)
    elif data_type in DRACO_SIGNED and ctype in _COMPONENT_RANGE:
        name, maximum = DRACO_SIGNED[data_type]
        f = values.astype(np.float64)
        if not np.all(np.isfinite(f)):
            raise ValueError(f"{what}: the Draco data holds non-finite values")
        if np.any(f != np.round(f)):
            integers = np.round(f * maximum)  # Draco's flag set: DracoPy divided them
        elif np.abs(f).max(initial=0) > 1 or not np.any(f):
            integers = f  # Draco's flag not set: the integers themselves
        else:
            integers = f * maximum if normalized else f
            warning = (f"{what}: its Draco data holds {name} values that are all -1, 0 or 1: "
                       f"±1 stored, or ±{int(maximum)} divided by Draco's normalized flag "
                       "(DracoPy does not say which); read as "
                       f"{'±1 (normalized)' if normalized else 'the integers ±1'}, as its "
                       "accessor says; if the mesh looks wrong, re-encode it with Draco's "
                       "normalized flag matching the accessor's")
    else:  # float data, or an accessor of floats: the values as they are
        return values.astype(np.float32), None
    if ctype in _COMPONENT_RANGE and integers.size:
        low, high, _ = _COMPONENT_RANGE[ctype]
        if integers.min() < low or integers.max() > high:
            raise ValueError(f"{what}: the Draco data holds values from {integers.min():.0f} to "
                             f"{integers.max():.0f}, outside its accessor's componentType "
                             f"{ctype} ({low}..{high}); the accessor must match the decoded data")
    if normalized:
        return np.maximum(integers / _COMPONENT_RANGE[ctype][2], -1.0).astype(np.float32), warning
    return integers.astype(np.float32), warning


def texture_transform_matrix(transform: dict, where: str) -> np.ndarray:
    """KHR_texture_transform's 3×3 matrix T·R·S: uv' = M @ (u, v, 1), R = [[cos, sin], [-sin,
    cos]] as rows: "counter-clockwise" in UV space, whose v axis points down. The README's GLSL
    listing (mat3(cos, sin, 0, -sin, cos, 0, 0, 0, 1), column-major: rows [[cos, -sin], [sin,
    cos]]) turns the other way and is known wrong (KhronosGroup/glTF issue 1563); the sample
    model TextureTransformTest, three.js, Babylon.js, Blender and CesiumGltf all use this R."""
    try:
        ox, oy = (float(x) for x in transform.get("offset", [0.0, 0.0]))
        sx, sy = (float(x) for x in transform.get("scale", [1.0, 1.0]))
        angle = float(transform.get("rotation", 0.0))
    except (TypeError, ValueError):
        raise ValueError(f"{where}.{TEXTURE_TRANSFORM}: offset and scale must be 2 numbers, "
                         "rotation a number") from None
    if not all(math.isfinite(x) for x in (ox, oy, sx, sy, angle)):
        raise ValueError(f"{where}.{TEXTURE_TRANSFORM} has a non-finite offset, scale or rotation")
    c, s = math.cos(angle), math.sin(angle)
    translation = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]], np.float64)
    rotation = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]], np.float64)
    scale = np.array([[sx, 0, 0], [0, sy, 0], [0, 0, 1]], np.float64)
    return translation @ rotation @ scale


def apply_texture_transform(uvs: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """UVs (N×2) through the 3×3 KHR_texture_transform matrix, float32 out."""
    uv = np.asarray(uvs, np.float64)
    return (uv @ matrix[:2, :2].T + matrix[:2, 2]).astype(np.float32)
