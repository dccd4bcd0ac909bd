"""Uniform layouts, defined once.

Each `Struct` lists its fields with WGSL types; from that one list we derive both the numpy
structured dtype (with WGSL's alignment rules, so offsets match byte for byte) and the WGSL
struct declaration that shaders receive through `#include <layouts>`. Host and shader therefore
cannot drift apart.
"""

from __future__ import annotations

import numpy as np

# WGSL type -> (alignment, size, numpy base type, element shape); WGSL spec §13.4 "Memory layout".
_TYPES = {
    "f32": (4, 4, np.float32, ()),
    "u32": (4, 4, np.uint32, ()),
    "i32": (4, 4, np.int32, ()),
    "vec2f": (8, 8, np.float32, (2,)),
    "vec2u": (8, 8, np.uint32, (2,)),
    "vec3f": (16, 12, np.float32, (3,)),  # 12 bytes: a following f32 or u32 fills its vec4's w
    "vec4f": (16, 16, np.float32, (4,)),
    "vec4u": (16, 16, np.uint32, (4,)),
    "vec4i": (16, 16, np.int32, (4,)),
    "mat4x4f": (16, 64, np.float32, (4, 4)),  # column-major: numpy row i holds column i
}


class Struct:
    def __init__(self, name: str, fields: list[tuple[str, str]]):
        self.name = name
        self.fields = fields
        names, formats, offsets = [], [], []
        offset, align = 0, 1
        for field, wgsl_type in fields:
            a, size, base, shape = _TYPES[wgsl_type]  # KeyError: type not supported here
            offset = -(-offset // a) * a
            names.append(field)
            formats.append((base, shape) if shape else base)
            offsets.append(offset)
            offset += size
            align = max(align, a)
        self.size = -(-offset // align) * align
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                               "itemsize": self.size})

    @property
    def wgsl(self) -> str:
        body = "".join(f"    {f}: {t},\n" for f, t in self.fields)
        return f"struct {self.name} {{\n{body}}}\n"

    def pack(self, **values) -> np.ndarray:
        """One struct instance as bytes-ready numpy; every field must be given."""
        missing = set(self.dtype.names) - set(values)
        extra = set(values) - set(self.dtype.names)
        if missing or extra:
            raise KeyError(f"{self.name}: missing {sorted(missing)}, unknown {sorted(extra)}")
        a = np.zeros(1, self.dtype)
        for k, v in values.items():
            v = np.asarray(v)
            if _TYPES[dict(self.fields)[k]][3] == (4, 4):
                v = v.T  # numpy matrices are row-major; WGSL stores columns
            a[k] = v
        return a


def mat4(m) -> np.ndarray:
    return np.asarray(m, np.float64).reshape(4, 4)


CAMERA = Struct("CameraUniforms", [
    ("clip_from_world", "mat4x4f"),
    ("world_from_clip", "mat4x4f"),
    ("eye", "vec4f"),          # xyz camera position
    ("viewport", "vec4f"),     # width, height, 1/width, 1/height of the full-res target
    # the pixel ray at NDC (x, y) is ∝ ray_forward + x·ray_right + y·ray_up (xyz; w = 0): the
    # camera's axes, scaled by the half-extents of the image plane at distance 1
    ("ray_right", "vec4f"),
    ("ray_up", "vec4f"),
    ("ray_forward", "vec4f"),
])

#: what every light kind's uniforms begin with (lights/kinds.py), in this order: passes that need only
#: the light's RSM projection (the IL gather, the blocked IL) bind any kind's buffer as this
LIGHT_VIEW_FIELDS = [
    ("clip_from_world", "mat4x4f"),  # the light's (RSM / shadow map) projection
    ("rsm", "vec4f"),            # R, 1/R, texel side a (spot: on the image plane at distance 1;
                                 # directional: metres), texel area a² (sr at the axis / m²)
    ("shadow", "vec4f"),         # the direct light's shadow map (passes/shadow_map.py): normal offset
                                 # (texels), texel side and PCF radius (units of rsm.z), the share
                                 # of the map's side the view draws (top left; a cube face: ½)
]
LIGHT_VIEW = Struct("LightView", LIGHT_VIEW_FIELDS)

#: one typed struct per light kind (lights/kinds.py), aliased to LightUniforms by its <light> include
SPOT_LIGHT = Struct("SpotLightUniforms", LIGHT_VIEW_FIELDS + [
    ("position", "vec4f"),       # xyz; w: 1 / glTF range (0: unlimited)
    ("direction", "vec4f"),      # xyz: unit direction the light travels along (its axis)
    ("radiant", "vec4f"),        # rgb = colour × intensity (cd)
    ("cone", "vec4f"),           # cos(inner), cos(outer), glTF scale 1/max(1e-3, cos i − cos o), tan(fov/2)
])
DIRECTIONAL_LIGHT = Struct("DirectionalLightUniforms", LIGHT_VIEW_FIELDS + [
    ("direction", "vec4f"),      # xyz: unit direction the light travels along
    ("radiant", "vec4f"),        # rgb = colour × illuminance (lux)
])

#: one face of a point light's cube (lights/kinds.py POINT): a 90° perspective view along ±axis
POINT_LIGHT = Struct("PointLightUniforms", LIGHT_VIEW_FIELDS + [
    ("position", "vec4f"),       # xyz; w: 1 / glTF range (0: unlimited)
    ("direction", "vec4f"),      # xyz: the face's axis (unit, ±x/±y/±z); w: the axis index 0..2
    ("radiant", "vec4f"),        # rgb = colour × intensity (cd)
])

MATERIAL = Struct("MaterialUniforms", [
    ("base_color", "vec4f"),     # linear RGBA factor
    ("flags", "vec4u"),          # x: 1 when a base colour texture is bound; y: the G-buffer's
                                 # emissive code (EMISSIVE_NONE or 1 + material index);
                                 # z: 1 when an emissive texture is bound
])

IL_PARAMS = Struct("IndirectParams", [
    ("size", "vec4u"),           # low-res width, height; full-res width, height
    ("scale", "vec4f"),          # full-res pixels per low-res pixel (x, y), d_min², VPL map side
    ("rows", "vec4u"),           # full mode: VPL rows [x, y) of this chunk; z = 1 on the first
                                 # chunk, w = 1 on the last (kernel modes: one chunk, 0 0 1 1)
])

UPSAMPLE_PARAMS = Struct("UpsampleParams", [
    ("size", "vec4u"),           # low-res width, height; full-res width, height
    ("weights", "vec4f"),        # normal power, depth sharpness (1/relative depth), min weight, unused
])

COMPOSITE_PARAMS = Struct("CompositeParams", [
    ("flags", "vec4u"),          # x: indirect on, y: blocked IL subtracted
])

TEMPORAL_PARAMS = Struct("TemporalParams", [
    ("previous_clip_from_world", "mat4x4f"),  # last frame's camera projection
    ("eye", "vec4f"),            # xyz: this frame's camera position
    ("flags", "vec4u"),          # x: history valid, y: blocked IL to subtract
    ("weights", "vec4f"),        # x: history weight α, y: position tolerance (× eye distance)
])

TONEMAP_PARAMS = Struct("TonemapParams", [
    ("exposure", "vec4f"),       # x: linear scale = 2^EV, y: operator id
])

GRID_PARAMS = Struct("GridParams", [
    ("origin", "vec4f"),         # xyz: min corner of the grid box (m); w: endpoint offset along
                                 # the normals against self-shadowing (m)
    ("cell", "vec4f"),           # xyz: cell size (m); w: unused
    ("inv_cell", "vec4f"),       # xyz: 1 / cell size; w: unused
    ("dims", "vec4u"),           # x: N (cells per axis), y: node capacity, z: blocker triangles,
                                 # w: unused (2D dispatches rebuild linear indices from num_workgroups)
    ("walk", "vec4u"),           # x: outer list-walk iterations, ceil(capacity / LIST_CHUNK) + 1;
                                 # y: blocker range count; z: big-triangle capacity; w: occupancy
                                 # grid only: cells ignored at each end of a segment (else 0)
])

BVH_PARAMS = Struct("BvhParams", [
    ("origin", "vec4f"),         # xyz: min corner of the blocker box (the Morton grid's origin);
                                 # w: endpoint lift (m), as GridParams origin.w
    ("scale", "vec4f"),          # xyz: Morton steps per metre (1024 / box extent); w: box padding (m)
    ("dims", "vec4u"),           # x: leaves n, y: first packed leaf (vec4u index, 4·(n − 1)),
                                 # z: blocker triangles (= n), w: unused
    ("walk", "vec4u"),           # x: outer trace iterations, ceil(n / LIST_CHUNK) + 1;
                                 # y: blocker range count; z: the build's tag (bvh.py TREE_*,
                                 # copied into state[3]); w: unused
])

DIRECT_TRACED_PARAMS = Struct("DirectTracedParams", [
    ("extent", "vec4f"),         # xyz: centre of the blocker box; w: endpoint lift (m)
    ("beyond", "vec4f"),         # x: a directional light's segment length past the box centre
                                 # (twice the box diagonal + 1 m: past every blocker); yzw: 0
])

RADIX_PARAMS = Struct("RadixParams", [
    ("digit", "vec4u"),          # x: shift of this pass's digit (radix_sort.wgsl DIGIT_BITS), y: key count, z: blocks
])

LIGHTMAP_PARAMS = Struct("LightmapParams", [
    ("clip_from_world", "mat4x4f"),  # the light's projection (LightView.clip_from_world): the map is
                                     # its NDC square, S×S texels, texel (0, 0) at NDC (−1, +1)
    ("dims", "vec4u"),           # x: S (texels per side), y: B (depth buckets per texel), z: node
                                 # capacity, w: blocker triangles
    ("walk", "vec4u"),           # x: outer list-walk iterations; y: blocker range count; z: big-
                                 # triangle capacity; w: 1 when the near region is on (spot light)
    ("depth", "vec4f"),          # light-space depth of a world point p: dot(xyz, p) + w (spot:
                                 # clip w, metres along the axis; directional: clip z)
    ("buckets", "vec4f"),        # x: depth where bucket 0 starts, y: buckets per depth unit,
                                 # z: bucket-range padding (buckets), w: unused
    ("near", "vec4f"),           # x: clip w where the near region ends (m), y: its margin (m),
                                 # z: texel padding of the footprint test (texels), w: unused
])

BLOCKED_PARAMS = Struct("BlockedParams", [
    ("vpls", "vec4u"),           # x: VPLs per pixel, y: VPLs per chunk, z: chunks, w: VPL row
                                 # length (K+1 for the kernel, R for the full RSM)
    ("lift", "vec4f"),           # x: endpoint lift along the normals (m): the structure's
                                 # `offset` (no structure has to bind GridParams for it); yzw: 0
])

BLUR_PARAMS = Struct("BlurParams", [
    ("size", "vec4u"),           # low-res width, height; full-res width, height
    ("weights", "vec4f"),        # normal power, depth sharpness, min weight, spatial σ (low-res texels)
])

#: one coarse VPL of the hybrid gather's far field (passes/far_field.py FarVplMapPass): the far
#: field and the blocked IL read them from a buffer (a uniform array for C ≤ 16, else storage:
#: CoarseVplRecords), at the same index in every invocation (a broadcast per warp), not from the
#: coarse map's textures (five texture loads per VPL, bound by the texture units' issue rate on
#: NVIDIA). Record i is the coarse map's texel (i mod 2C, i div 2C): cluster c's group A at
#: c.y·2C + c.x, its group B C records on.
COARSE_VPL_RECORD = Struct("CoarseVplRecord", [
    ("position", "vec3f"),       # the group's VPL: its texel nearest its flux-weighted mean
    ("area", "f32"),             # Σ of its texels' patch areas
    ("normal", "vec3f"),         # the group's flux-weighted mean normal, kept for an empty group
                                 # (the kernel's subtraction tests a texel against both groups')
    ("flags", "u32"),            # COARSE_VPL_LIVE: the group has texels; COARSE_VPL_HAS_B: the
                                 # cluster's group B has texels (the same bit in A and B)
    ("flux", "vec3f"),           # Φ_g: Σ of its texels' flux (0 for an empty group)
    ("unused", "f32"),
])

#: one dispatch of the direct-only lights' batch (passes/direct_batch.py)
DIRECT_BATCH_PARAMS = Struct("DirectBatchParams", [
    ("lights", "vec4u"),         # x: the dispatch's first record, y: its records; zw: unused
])

ALL = [CAMERA, LIGHT_VIEW, SPOT_LIGHT, DIRECTIONAL_LIGHT, POINT_LIGHT, MATERIAL, IL_PARAMS, UPSAMPLE_PARAMS,
       COMPOSITE_PARAMS, TEMPORAL_PARAMS, TONEMAP_PARAMS, GRID_PARAMS, BLOCKED_PARAMS, BLUR_PARAMS,
       LIGHTMAP_PARAMS, BVH_PARAMS, RADIX_PARAMS, DIRECT_TRACED_PARAMS, COARSE_VPL_RECORD,
       DIRECT_BATCH_PARAMS]


#: numeric codes shared by host and shaders, emitted as WGSL `const`s by `#include <layouts>`
#: (so the two sides cannot disagree). IL modes: the gather's override IL_MODE (each `il`
#: mode's code is its entry in frame/gathers.py)
IL_KERNEL, IL_NAIVE4, IL_FULL, IL_HYBRID = 0, 1, 2, 3
#: state[1] overflow bits of the structure builds (common/structure_build.wgsl)
NODES_FULL, BIG_FULL = 1, 2
#: the end of a linked list (list heads are cleared to it)
LIST_END = 0xFFFFFFFF
#: tonemap operators (TonemapParams.exposure.y)
TONEMAP_CODES = {"aces": 0, "reinhard": 1, "clamp": 2}
#: the high 16 bits of the packed G-buffer texel's w (common/gbuffer_packing.wgsl): a surface
#: that does not emit; an emitting one stores 1 + its material index (never 0: "drawn")
EMISSIVE_NONE = 0xFFFF
#: CoarseVplRecord.flags bits
COARSE_VPL_LIVE, COARSE_VPL_HAS_B = 1, 2

CONSTANTS = [
    ("IL_KERNEL", "u32", IL_KERNEL),   # nine-block smooth kernel: (K+1)² evaluations
    ("IL_NAIVE4", "u32", IL_NAIVE4),   # four kernels blended bilinearly: 4·K² evaluations
    ("IL_FULL", "u32", IL_FULL),       # every RSM texel
    ("IL_HYBRID", "u32", IL_HYBRID),   # the kernel as near field + C² coarse VPLs as far field
    ("NODES_FULL", "u32", NODES_FULL),  # the node pool was too small (host grows it)
    ("BIG_FULL", "u32", BIG_FULL),      # more big triangles than the queue holds
    ("LIST_END", "u32", LIST_END),
    ("EMISSIVE_NONE", "u32", EMISSIVE_NONE),
    ("COARSE_VPL_LIVE", "u32", COARSE_VPL_LIVE),    # CoarseVplRecord.flags: the group has texels
    ("COARSE_VPL_HAS_B", "u32", COARSE_VPL_HAS_B),  # its cluster's group B has texels
    ("TONEMAP_ACES", "f32", TONEMAP_CODES["aces"]),          # Narkowicz's fit of ACES
    ("TONEMAP_REINHARD", "f32", TONEMAP_CODES["reinhard"]),  # x / (1 + x)
    ("TONEMAP_CLAMP", "f32", TONEMAP_CODES["clamp"]),        # exposure only
]


def _wgsl_value(wgsl_type: str, value) -> str:
    if wgsl_type == "u32":
        return f"{int(value):#x}u" if value > 0xFFFF else f"{int(value)}u"
    if wgsl_type == "i32":
        return f"{int(value)}i"
    return repr(float(value))


#: structs declared by `#include <layouts>` besides ALL: those of light kinds registered from
#: outside the package (lights.kinds.register_light_kind), by name
DECLARED: dict[str, Struct] = {}


def declare_struct(struct: Struct) -> None:
    """Declare `struct` in `#include <layouts>` too (nothing for one of ALL). A ValueError for
    a different struct of a name already declared: WGSL refuses two."""
    if struct in ALL:
        return
    other = DECLARED.get(struct.name) or next((s for s in ALL if s.name == struct.name), None)
    if other is not None and other is not struct:
        raise ValueError(f"a struct named {struct.name} is declared already")
    DECLARED[struct.name] = struct


def forget_struct(struct: Struct) -> None:
    if DECLARED.get(struct.name) is struct:
        del DECLARED[struct.name]


def wgsl_declarations() -> str:
    consts = "".join(f"const {name}: {t} = {_wgsl_value(t, v)};\n" for name, t, v in CONSTANTS)
    return ("// Generated from wgpu_il/gpu/layouts.py: edit there, not here.\n" + consts + "\n"
            + "\n".join(s.wgsl for s in [*ALL, *DECLARED.values()]))
