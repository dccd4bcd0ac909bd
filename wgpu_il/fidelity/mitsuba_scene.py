"""A `Scene` as a Mitsuba 3 scene that follows every convention of our renderer
(docs/FIDELITY.md, "Conventions"), so that its path-traced images are the ground truth ours
should converge to.

- Spot light: glTF KHR_lights_punctual's falloff exactly (`scale = 1/max(1e-3, cos θi − cos θo)`,
  `t = clamp(cos α·scale − cos θo·scale, 0, 1)`, `f = t²`). Mitsuba's built-in `spot` ramps
  linearly in the angle between the cones instead, so the light is a Python emitter plugin
  (`gltf_spot`) with the same fields as the built-in's delta-position emitter. Intensity: candela
  read as W/sr per unit of RGB, which is what Mitsuba's radiant intensity is.
- Point light: the same plugin with no cone (`gltf_point`), candela read as W/sr.
- Range (spot and point): glTF's smooth cutoff, the renderer's `range_window`,
  clamp(1 − (d/range)⁴, 0, 1)², multiplied into the inverse-square falloff.
- Directional light: Mitsuba's `directional`, whose `irradiance` is W/m² perpendicular to the
  light: our lux read as W/m².
- Materials: Lambertian (`diffuse`) with albedo = baseColorFactor × baseColorTexture, the texture
  decoded from sRGB to linear and multiplied by the factor before bilinear filtering with
  repeat wrapping, as the GPU's rgba8unorm-srgb sampler does (glTF uv origin top-left, which is
  also Mitsuba's). glTF `doubleSided` materials are wrapped in `twosided`; single-sided ones
  are black from behind in Mitsuba but still block light, where our rasteriser culls their back
  faces (`scan_back_faces` counts where that matters: nowhere in the built-in scenes).
- Geometry: world-space triangles with our vertex normals as Mitsuba's shading normals, and
  winding reversed under mirroring transforms (as gpu_scene does).
- Camera: a pinhole whose rays are exactly ours (`camera_rays`): the renderer shades each pixel's
  centre with no anti-aliasing, so the reference traces only pixel-centre rays (Mitsuba's film
  and reconstruction filter are not used).

Mitsuba is imported only here and only on demand: it is the optional `[reference]` extra,
never a runtime dependency.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import WgpuIlError
from ..gpu.scene import world_attributes
from ..lights.kinds import light_kind
from ..scene import Scene

#: Mitsuba variants in order of preference. The reference needs a vectorised (JIT) variant:
#: it traces one wavefront of pixel-centre rays. `llvm_ad_rgb` runs on the CPU through libLLVM,
#: which Mesa's lavapipe already depends on; `cuda_ad_rgb` needs an NVIDIA GPU.
VARIANTS = ("llvm_ad_rgb", "cuda_ad_rgb")
#: name of the Python emitter plugin with the glTF spot falloff
SPOT_PLUGIN = "gltf_spot"
#: the same plugin without a cone: a glTF point light (with its range cutoff, which Mitsuba's
#: built-in `point` lacks)
POINT_PLUGIN = "gltf_point"


class ReferenceUnavailable(WgpuIlError):
    """Mitsuba (the optional `[reference]` extra) or a usable variant of it is missing."""


_registered: set[str] = set()


#: Dr.Jit 1.5's LLVM backend emits llvm.minimum/maximum, which LLVM 15 (Debian 12's, the one
#: Mesa links) cannot compile for x86 ("Cannot select: fminimum"): it needs LLVM ≥ 16
MIN_LLVM = 16


def _choose_libllvm() -> bool:
    """Point Dr.Jit at the newest libLLVM-N.so with N ≥ MIN_LLVM unless DRJIT_LIBLLVM_PATH is
    set: left alone, it may load an older one that crashes the process on the first kernel.
    False if there is none (and no DRJIT_LIBLLVM_PATH)."""
    import glob
    import os
    import re

    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return True
    found = []
    for path in glob.glob("/usr/lib/*/libLLVM*.so*") + glob.glob("/usr/lib/llvm-*/lib/libLLVM*.so*"):
        m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(path))
        if m and int(m.group(1)) >= MIN_LLVM:
            found.append((int(m.group(1)), path))
    if found:
        os.environ["DRJIT_LIBLLVM_PATH"] = max(found)[1]
    return bool(found)


def import_mitsuba(variant: str | None = None):
    """`mitsuba`, set to `variant` (default: the first of VARIANTS that works), with the
    `gltf_spot` plugin registered. Raises ReferenceUnavailable with the fix."""
    llvm_ok = _choose_libllvm()
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError:
        raise ReferenceUnavailable(
            "path-traced references need Mitsuba 3: pip install 'wgpu_il[reference]' "
            "(or pip install mitsuba)") from None
    available = mi.variants()
    candidates = [variant] if variant else [v for v in VARIANTS if v in available]
    errors, llvm_failed = [], False
    for name in candidates:
        if name not in available:
            errors.append(f"{name}: not built into this Mitsuba (it has {available})")
            continue
        llvm_failed |= name.startswith("llvm_")  # tried and (below) failed: past it, returned
        if name.startswith("llvm_") and not llvm_ok:
            errors.append(f"{name}: no libLLVM ≥ {MIN_LLVM} found")
            continue
        if not name.startswith(("llvm_", "cuda_")):
            errors.append(f"{name}: a scalar variant cannot trace the reference's wavefront")
            continue
        try:
            mi.set_variant(name)
            dr.eval(mi.Float([1.0]) + 1.0)  # starts the JIT backend: fails without libLLVM/CUDA
        except Exception as e:  # noqa: BLE001 (Mitsuba raises RuntimeError, ImportError, ...)
            errors.append(f"{name}: {str(e).splitlines()[0] if str(e) else type(e).__name__}")
            continue
        if name not in _registered:
            spot = _spot_plugin_class(mi, dr)
            mi.register_emitter(SPOT_PLUGIN, spot)
            mi.register_emitter(POINT_PLUGIN, _point_plugin_class(mi, dr, spot))
            _registered.add(name)
        return mi
    # the fix of what failed: the libLLVM advice followed every failure, a --variant that is
    # not built in or a scalar one too, where llvm_ad_rgb itself worked
    fixes = [f"llvm_ad_rgb needs libLLVM ≥ {MIN_LLVM} (Debian 12: apt-get install libllvm19)"
             ] if llvm_failed else []
    if variant and variant not in VARIANTS:
        fixes.append(f"give the variant {' or '.join(VARIANTS)} (--variant), or none for the "
                     "first that works")
    raise ReferenceUnavailable(
        "no usable Mitsuba variant for the reference ("
        + "; ".join(errors or [f"this Mitsuba has neither {' nor '.join(VARIANTS)} (it has "
                               f"{available})"]) + ")" + (": " if fixes else "") + "; ".join(fixes))


def _spot_plugin_class(mi, dr):
    """The glTF spot light as a Mitsuba emitter, defined for the current variant."""

    class GltfSpot(mi.Emitter):
        """Delta-position spot light with glTF KHR_lights_punctual's angular falloff.
        Properties: `position`, `direction` (unit, where the light shines), `intensity`
        (RGB, W/sr), `cos_inner`, `cos_outer` (cosines of the cone angles), `inv_range`
        (1 / glTF range; 0: none)."""

        def __init__(self, props):
            super().__init__(props)
            self.m_flags = mi.EmitterFlags.DeltaPosition
            self.position = mi.ScalarPoint3f(props["position"])
            self.axis = dr.normalize(mi.ScalarVector3f(props["direction"]))
            self.intensity = mi.ScalarColor3f(props["intensity"])
            self.cos_outer = float(props["cos_outer"])
            self.scale = 1.0 / max(1e-3, float(props["cos_inner"]) - self.cos_outer)
            self.inv_range = float(props["inv_range"]) if "inv_range" in props else 0.0
            # an orthonormal frame around the axis, for sample_ray's cone directions
            axis = np.array(self.axis, np.float64)
            side = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
            side /= np.linalg.norm(side)
            self.frame = (side, np.cross(axis, side), axis)

        def falloff(self, cos_alpha):
            t = dr.clip(cos_alpha * self.scale - self.cos_outer * self.scale, 0.0, 1.0)
            return t * t

        def window(self, dist):
            """glTF's smooth range cutoff (common/lighting.wgsl range_window); 1 without range."""
            if self.inv_range == 0.0:
                return mi.Float(1.0)
            q = dr.square(dist * self.inv_range)
            w = dr.clip(1.0 - q * q, 0.0, 1.0)
            return w * w

        def sample_direction(self, it, sample, active=True):
            ds = dr.zeros(mi.DirectionSample3f, dr.width(it.p))
            ds.p = mi.Point3f(self.position)
            ds.pdf = mi.Float(1.0)
            ds.time = it.time
            ds.delta = mi.Bool(True)
            ds.emitter = mi.EmitterPtr(self)
            to_light = ds.p - it.p
            ds.dist = dr.norm(to_light)
            inv_dist = dr.rcp(ds.dist)
            ds.d = to_light * inv_dist
            cos_alpha = dr.dot(-ds.d, mi.Vector3f(self.axis))
            weight = mi.Color3f(self.intensity) * (self.falloff(cos_alpha) * self.window(ds.dist)
                                                   * dr.square(inv_dist))
            return ds, dr.select(active, weight, 0.0)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval_direction(self, it, ds, active=True):
            return mi.Color3f(0.0)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            # particle tracing: uniform directions in the outer cone, weighted by I·f/pdf
            local = mi.warp.square_to_uniform_cone(sample2, self.cos_outer)
            pdf = mi.warp.square_to_uniform_cone_pdf(local, self.cos_outer)
            s, t, n = (mi.Vector3f(*(float(c) for c in v)) for v in self.frame)
            d = s * local.x + t * local.y + n * local.z
            ray = mi.Ray3f(mi.Point3f(self.position), d, time, dr.zeros(mi.Color0f))
            weight = mi.Color3f(self.intensity) * (self.falloff(local.z) / pdf)
            return ray, dr.select(active, weight, 0.0)

        def sample_position(self, time, sample, active=True):
            ps = dr.zeros(mi.PositionSample3f, dr.width(sample))
            ps.p = mi.Point3f(self.position)
            ps.n = mi.Normal3f(self.axis)
            ps.time = time
            ps.pdf = mi.Float(1.0)
            ps.delta = mi.Bool(True)
            return ps, mi.Float(1.0)

        def pdf_position(self, ps, active=True):
            return mi.Float(0.0)

        def eval(self, si, active=True):
            return mi.Color3f(0.0)

        def sample_wavelengths(self, si, sample, active=True):
            return dr.zeros(mi.Color0f), mi.Color3f(self.intensity)

        def bbox(self):
            return mi.ScalarBoundingBox3f(self.position)

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return (f"GltfSpot[position={list(self.position)}, axis={list(self.axis)}, "
                    f"intensity={list(self.intensity)}, cos_outer={self.cos_outer}, "
                    f"scale={self.scale}]")

    return GltfSpot


def _point_plugin_class(mi, dr, spot_class):
    """The glTF point light: the spot plugin lit in every direction (falloff 1)."""

    class GltfPoint(spot_class):
        """Delta-position point light. Properties: `position`, `intensity` (RGB, W/sr),
        `inv_range` (1 / glTF range; 0: none)."""

        def __init__(self, props):
            props["direction"] = mi.ScalarVector3f(0.0, 0.0, 1.0)  # the frame only
            props["cos_inner"], props["cos_outer"] = 1.0, -1.0
            super().__init__(props)

        def falloff(self, cos_alpha):
            return dr.full(mi.Float, 1.0, dr.width(cos_alpha))

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            d = mi.warp.square_to_uniform_sphere(sample2)
            ray = mi.Ray3f(mi.Point3f(self.position), d, time, dr.zeros(mi.Color0f))
            weight = mi.Color3f(self.intensity) * (4.0 * math.pi)
            return ray, dr.select(active, weight, 0.0)

        def to_string(self):
            return (f"GltfPoint[position={list(self.position)}, "
                    f"intensity={list(self.intensity)}, inv_range={self.inv_range}]")

    return GltfPoint


# ----------------------------------------------------------------------------- conversion


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB decoding curve (IEC 61966-2-1) that rgba8unorm-srgb textures apply."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def material_albedo_texture(material) -> np.ndarray | None:
    """Linear H×W×3 float32 albedo (factor × decoded texture), or None without a texture."""
    if material.texture is None:
        return None
    texel = srgb_to_linear(material.texture[..., :3].astype(np.float64) / 255.0)
    return (texel * material.base_color[:3].astype(np.float64)).astype(np.float32)


def _bsdf(mi, material) -> dict:
    texture = material_albedo_texture(material)
    if texture is None:
        reflectance = {"type": "rgb", "value": [float(x) for x in material.base_color[:3]]}
    else:
        reflectance = {"type": "bitmap", "bitmap": mi.Bitmap(texture), "raw": True,
                       "filter_type": "bilinear", "wrap_mode": "repeat"}
    bsdf = {"type": "diffuse", "reflectance": reflectance}
    return {"type": "twosided", "bsdf": bsdf} if material.double_sided else bsdf


def material_emission_texture(material) -> np.ndarray | None:
    """Linear H×W×3 float32 emitted radiance (emissive × strength × decoded texture), or None
    without an emissive texture."""
    if material.emissive_texture is None:
        return None
    texel = srgb_to_linear(material.emissive_texture[..., :3].astype(np.float64) / 255.0)
    return (texel * material.emissive_radiance.astype(np.float64)).astype(np.float32)


def emitter_dict(mi, material) -> dict:
    """glTF emission as Mitsuba's `area` emitter: `radiance` L_e = emissive × strength ×
    texture (W/(sr·m²) per RGB unit, as our candela are W/sr), baked like the albedo into a
    linear bitmap (bilinear, repeat, raw). Mitsuba's area light emits on the front side only
    (a double-sided material's back gets its own emitter: `mitsuba_scene`'s back copy)."""
    texture = material_emission_texture(material)
    if texture is None:
        radiance = {"type": "rgb", "value": [float(x) for x in material.emissive_radiance]}
    else:
        radiance = {"type": "bitmap", "bitmap": mi.Bitmap(texture), "raw": True,
                    "filter_type": "bilinear", "wrap_mode": "repeat"}
    return {"type": "area", "radiance": radiance}


#: the back copy of a double-sided emitter (mitsuba_scene) lies this far behind the surface, as a
#: fraction of the scene's bounding-box diagonal (0.1 mm in a 1 m box): far enough that a ray
#: from either side meets its own side's copy first at single precision, near enough that
#: nothing lit or seen moves measurably
BACK_EMITTER_OFFSET = 1e-4
#: shape id suffix of the back copy (`_primary` maps it to the same mesh)
BACK_SUFFIX = "_back"


def _mesh(mi, mesh, index: int, bsdf, emitter=None, back_offset: float | None = None):
    """`mesh` as a Mitsuba mesh; `back_offset` (metres): its back-facing copy instead, the
    winding and normals reversed and every vertex moved that far back along its normal."""
    positions, normals = world_attributes(mesh)
    triangles = mesh.indices[:, [0, 2, 1]] if mesh.flips_winding() else mesh.indices
    name = mesh_id(index)
    if back_offset is not None:
        positions = positions - back_offset * normals
        normals, triangles, name = -normals, triangles[:, [0, 2, 1]], name + BACK_SUFFIX
    props = mi.Properties()
    props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    m = mi.Mesh(name, len(positions), len(triangles), props=props,
                has_vertex_normals=True, has_vertex_texcoords=True)
    params = mi.traverse(m)
    params["vertex_positions"] = mi.Float(positions.astype(np.float32).ravel())
    params["vertex_normals"] = mi.Float(normals.astype(np.float32).ravel())
    params["vertex_texcoords"] = mi.Float(mesh.uvs.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(np.ascontiguousarray(triangles, np.uint32).ravel())
    params.update()
    return m


def mesh_id(index: int) -> str:
    """The Mitsuba shape id of `scene.meshes[index]`."""
    return f"mesh{index}"


def _inverse_range(light) -> float:
    return 1.0 / float(light.range) if getattr(light, "range", None) else 0.0


def _spot_dict(mi, light) -> dict:
    return {"type": SPOT_PLUGIN, "position": [float(x) for x in light.position],
            "direction": [float(x) for x in light.direction],
            "intensity": [float(x) for x in light.radiant_color],
            "cos_inner": math.cos(light.inner_cone_angle),
            "cos_outer": math.cos(light.outer_cone_angle),
            "inv_range": _inverse_range(light)}


def _point_dict(mi, light) -> dict:
    return {"type": POINT_PLUGIN, "position": [float(x) for x in light.position],
            "intensity": [float(x) for x in light.radiant_color],
            "inv_range": _inverse_range(light)}


def _directional_dict(mi, light) -> dict:
    return {"type": "directional", "direction": [float(x) for x in light.direction],
            "irradiance": {"type": "rgb", "value": [float(x) for x in light.radiant_color]}}


#: the built-in light kinds' emitters (lights/kinds.py kind name → (mi, light) → emitter dict); a kind
#: added outside the package brings its own (LightKind.mitsuba)
EMITTERS = {"spot": _spot_dict, "point": _point_dict, "directional": _directional_dict}


def light_dict(mi, light) -> dict:
    kind = light_kind(light)  # a SceneError for a light type no kind was registered for
    make = kind.mitsuba or EMITTERS.get(kind.name)
    if make is None:
        raise WgpuIlError(f"the reference has no Mitsuba emitter for light kind {kind.name!r}: "
                          "give its LightKind a `mitsuba` (examples/add_light_kind.py does)")
    return make(mi, light)


def mitsuba_scene(mi, scene: Scene, light=None, emitters: bool = False):
    """The Mitsuba scene of `scene` lit by `light` (default: scene.light, the one light our
    renderer uses), without a sensor: camera rays come from `camera_rays`. `emitters`: the
    emissive materials' meshes become `area` emitters (then the scene needs no light).

    Mitsuba's `area` emitter shines from the front face only, and ours from both faces of a
    double-sided material (seen from either side, and sampled once per face as VPLs): such a
    mesh gets a back copy with reversed normals and its own emitter, BACK_EMITTER_OFFSET of the
    scene's diagonal behind it, so that a ray from the back meets the copy (and its emission)
    before the front."""
    light = light or scene.light
    if light is None and not (emitters and any(m.emits for m in scene.materials)):
        raise WgpuIlError(f"scene {scene.name!r} has no light to render a reference with")
    bsdfs = [mi.load_dict(_bsdf(mi, m)) for m in scene.materials]
    desc = {"type": "scene"}
    if light is not None:
        desc["light"] = light_dict(mi, light)
    for i, mesh in enumerate(scene.meshes):
        if mesh.triangle_count:
            material = scene.materials[mesh.material]
            emitter = (mi.load_dict(emitter_dict(mi, material))
                       if emitters and material.emits else None)
            desc[mesh_id(i)] = _mesh(mi, mesh, i, bsdfs[mesh.material], emitter)
            if emitter is not None and material.double_sided:
                back = mi.load_dict(emitter_dict(mi, material))
                desc[mesh_id(i) + BACK_SUFFIX] = _mesh(mi, mesh, i, bsdfs[mesh.material], back,
                                                       back_offset=_back_offset(scene))
    return mi.load_dict(desc)


def _back_offset(scene: Scene) -> float:
    lo, hi = scene.bounds()
    return BACK_EMITTER_OFFSET * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))


def pixel_centre_directions(camera, width: int, height: int) -> np.ndarray:
    """H×W×3 unit world directions through the pixel centres, exactly the G-buffer's
    (gbuffer_unpack.wgsl `pixel_ray`: ndc = (2u − 1, 1 − 2v), u, v = (p + ½)/size)."""
    axes = np.asarray(camera.world_from_camera, np.float64)[:3, :3]
    aspect = width / height
    tan_y = math.tan(camera.yfov / 2)
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    ndc_x, ndc_y = np.meshgrid(2 * u - 1, 1 - 2 * v)
    d = (-axes[:, 2][None, None, :] + ndc_x[..., None] * (axes[:, 0] * tan_y * aspect)
         + ndc_y[..., None] * (axes[:, 1] * tan_y))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def camera_rays(mi, camera, width: int, height: int, repeat: int = 1):
    """Mitsuba rays through every pixel centre (row-major from the top-left), each pixel's ray
    `repeat` times in a row. They start on the near plane, where the rasteriser clips (view
    depth znear: along a ray, znear / cos(ray, forward)), and end on the far plane if any."""
    d = pixel_centre_directions(camera, width, height).reshape(-1, 3)
    forward = -np.asarray(camera.world_from_camera, np.float64)[:3, 2]
    forward /= np.linalg.norm(forward)
    cos_forward = d @ forward
    o = camera.position[None, :] + d * (camera.znear / cos_forward)[:, None]
    maxt = (np.full(len(d), 3.0e38) if camera.zfar is None
            else (camera.zfar - camera.znear) / cos_forward)
    if repeat > 1:
        d, o, maxt = (np.repeat(a, repeat, axis=0) for a in (d, o, maxt))
    ray = mi.Ray3f(mi.Point3f(*(mi.Float(o[:, k].astype(np.float32)) for k in range(3))),
                   mi.Vector3f(*(mi.Float(d[:, k].astype(np.float32)) for k in range(3))))
    ray.maxt = mi.Float(maxt.astype(np.float32))
    return ray
