"""Emissive meshes as a light (issue 15, step 2): VPLs on the emitting triangles, gathered and
traced like a light's.

A frame whose scene has emitting materials (Material.emits) gets one more light view, after
the punctual lights: `emissive_vpls` VPLs sampled on the emitting triangles (area-weighted,
stratified, seeded: the same VPLs every frame while nothing moves), each carrying the radiant
flux of its share of the area. A Lambertian emitter of radiance L_e and area A emits
Φ = π·L_e·A from its front side (the counter-clockwise face, as glTF's front face; a
double-sided material as much again from its back face, sampled as a second face), so VPL j,
standing for A/N of the emitters' total area A, carries Φ_j = π·L_e(x_j)·A/N and the patch area
A/N of the VPL disk form (docs/VPL_FORM_FACTOR.md). E_j at a receiver is then the usual
Φ_j/π·cos θ_j·cos θ/(d² + A_j/π), which for A_j → 0 is the emitter's L_e·cos θ_j·cos θ/d²·A/N:
the VPL sum is a stratified Monte Carlo estimate of the emitters' irradiance (tests converge it
to the form-factor integral).

The view records the "full" gather over those VPLs (every VPL for every receiver, as
il="full"), its bilateral upsampling and, with indirect shadows on, the blocked-light trace of
the same segments through the frame's structure and its blur; LightSumPass then adds the IL and
blocked IL to the lights' sums (not `direct`: this view has none). The VPLs are made on the CPU
from GpuScene's world-space triangles (numpy: a few hundred points) and rebuilt whenever the
geometry changes (GpuScene.version: a mesh moved). Emitters light the scene only with the
indirect light on (il ≠ "off"): they go through its gather and textures.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..passes.base import Output
from ..passes.blocked import OWN_STATS_WORDS, BlockedLightPass
from ..passes.blocked_blur import BlockedBlurPass
from ..passes.indirect import IndirectLightPass
from ..passes.upsample import BilateralUpsamplePass
from ..scene import DirectionalLight

#: the VPLs' seed: a fixed stratified set, so that still frames are identical
SEED = 0x15E
#: the light of a scene lit by its emitters alone: the punctual passes run for it, at zero
#: intensity (an RSM and a shadow map of nothing: their cost stays, their light is 0)
UNLIT = DirectionalLight((0.0, -1.0, 0.0), intensity=0.0, name="none (emitters only)")


class EmissiveMeshes:
    """The emissive meshes as one member of the light budget (lights/budget.py): the frame's last
    light, one view, counted against `max_il_lights` (beyond it the emitters light nothing: the
    camera still sees their emission, the composite's) and `max_shadowed_lights` (beyond it
    their IL is gathered but its indirect shadows are not traced). It has no direct light."""
    name = "emissive meshes"
    direct_light = False  # beyond max_il_lights nothing of theirs is left to shadow
    over_il_budget = "seen, lighting nothing"
    over_shadow_budget = "their indirect light not shadowed"


EMISSIVE_MESHES = EmissiveMeshes()
#: the emissive VPL textures (size "emissive": S×S with S = ceil(√N); unused texels w = 0)
OUTPUTS = tuple(Output(f"emissive.{name}", "rgba32float", "emissive")
                for name in ("position", "normal", "flux"))


def vpl_side(count: int) -> int:
    return max(1, math.isqrt(max(count, 1) - 1) + 1)


# ----------------------------------------------------------------------------- the VPLs (numpy)


@dataclasses.dataclass
class EmissiveVpls:
    position: np.ndarray  # (N, 3) float64, on the emitting triangles
    normal: np.ndarray    # (N, 3) unit face normals: the emitting (front) side
    flux: np.ndarray      # (N, 3) W per RGB unit: π·L_e(x_j)·A/N
    area: np.ndarray      # (N,) m²: A/N each
    total_area: float     # A, the emitting faces' area (a double-sided triangle's counts twice)
    triangles: int        # emitting faces sampled (a double-sided triangle is two)

    def __len__(self):
        return len(self.position)


def emitting_triangles(scene, gpu_scene):
    """World-space corners (T, 3, 3), uvs (T, 3, 2) and material index (T,) of every emitting
    face, from the GPU copy's world-space geometry (winding as drawn): each triangle whose
    material emits, and for a double-sided material the same triangle again, wound the other
    way, for its back face (the camera sees both faces glow: glTF doubleSided shades the back
    face with its normal reversed, and Blender writes doubleSided for every material without
    backface culling, so its emission panels emit from both faces there too)."""
    corners, uvs, materials = [], [], []
    for mesh, r in zip(scene.meshes, gpu_scene.ranges):
        material = scene.materials[mesh.material]
        if not material.emits or r.triangle_count == 0:
            continue
        tri = gpu_scene.world_triangles[r.first_triangle:r.first_triangle + r.triangle_count]
        tri = tri.astype(np.int64)
        if material.double_sided:
            tri = np.concatenate([tri, tri[:, [0, 2, 1]]])
        corners.append(gpu_scene.world_positions[tri].astype(np.float64))
        uvs.append(mesh.uvs[tri - r.first_vertex].astype(np.float64))
        materials.append(np.full(len(tri), mesh.material))
    if not corners:
        return np.zeros((0, 3, 3)), np.zeros((0, 3, 2)), np.zeros(0, np.int64)
    return np.concatenate(corners), np.concatenate(uvs), np.concatenate(materials)


def srgb_to_linear(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def sample_texture(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear, repeat, sRGB-decoded texel (N, 3) at uvs (N, 2), texel centres at (i + ½)/size
    and glTF's top-left origin: as the GPU samples the emissive texture."""
    h, w = texture.shape[:2]
    linear = srgb_to_linear(texture[..., :3] / 255.0)
    x, y = uv[:, 0] * w - 0.5, uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def at(i, j):
        return linear[j % h, i % w]

    return ((1 - fx) * (1 - fy) * at(x0, y0) + fx * (1 - fy) * at(x0 + 1, y0)
            + (1 - fx) * fy * at(x0, y0 + 1) + fx * fy * at(x0 + 1, y0 + 1))


def sample_emissive_vpls(scene, gpu_scene, count: int, seed: int = SEED) -> EmissiveVpls | None:
    """`count` VPLs on the emitting triangles, area-weighted and stratified: VPL i takes the
    point u_i = (i + ξ_i)/N of the triangles' cumulative area, which picks its triangle and,
    within it, the first of the two coordinates of the uniform triangle map (√s); the second
    is a golden-ratio sequence. None when nothing emits or the emitters have no area."""
    corners, uvs, materials = emitting_triangles(scene, gpu_scene)
    if len(corners) == 0 or count <= 0:
        return None
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    cross = np.cross(b - a, c - a)
    double_area = np.linalg.norm(cross, axis=1)
    total = 0.5 * float(double_area.sum())
    if not total > 0:
        return None
    cdf = np.cumsum(double_area) / double_area.sum()
    rng = np.random.default_rng(seed)
    u = (np.arange(count) + rng.random(count)) / count
    index = np.minimum(np.searchsorted(cdf, u, side="right"), len(cdf) - 1)
    while np.any(double_area[index] == 0):  # a zero-area triangle's empty CDF interval
        index = np.where(double_area[index] == 0, index + 1, index)
    start = np.where(index > 0, cdf[np.maximum(index - 1, 0)], 0.0)
    s = np.clip((u - start) / np.maximum(cdf[index] - start, 1e-300), 0.0, 1.0)
    t = (np.arange(count) * 0.6180339887498949 + rng.random()) % 1.0
    root = np.sqrt(s)
    w0, w1, w2 = 1 - root, root * (1 - t), root * t  # uniform on the triangle (Turk 1990)
    bary = np.stack([w0, w1, w2], -1)[:, :, None]
    position = np.sum(bary * corners[index], axis=1)
    uv = np.sum(bary * uvs[index], axis=1)
    normal = cross[index] / double_area[index][:, None]
    radiance = np.zeros((count, 3))
    for m in np.unique(materials[index]):
        material = scene.materials[int(m)]
        chosen = materials[index] == m
        value = np.broadcast_to(material.emissive_radiance.astype(np.float64), (chosen.sum(), 3))
        if material.emissive_texture is not None:
            value = value * sample_texture(material.emissive_texture, uv[chosen])
        radiance[chosen] = value
    share = total / count
    return EmissiveVpls(position=position, normal=normal, flux=math.pi * radiance * share,
                        area=np.full(count, share), total_area=total,
                        triangles=int(np.count_nonzero(double_area)))


def emitters_have_area(scene) -> bool:
    """Some emitting triangle has area in the world: sample_emissive_vpls finds VPLs to place
    (the emissive view exists), told from the CPU scene before any upload, with the float32
    world positions the GPU copy holds (gpu.scene.world_attributes) and the same test."""
    from ..gpu.scene import world_attributes

    for mesh in scene.meshes:
        if not scene.materials[mesh.material].emits or mesh.triangle_count == 0:
            continue
        corners = world_attributes(mesh)[0][mesh.indices.astype(np.int64)].astype(np.float64)
        a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
        if np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() > 0:
            return True
    return False


def vpl_texels(vpls: EmissiveVpls, side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The S×S×4 float32 position (w = 1 for a VPL, 0 for an unused texel), normal and flux
    (w = area) textures the gather reads (row-major, VPL i at texel (i % S, i // S))."""
    position = np.zeros((side * side, 4), np.float32)
    normal = np.zeros_like(position)
    flux = np.zeros_like(position)
    n = len(vpls)
    position[:n, :3], position[:n, 3] = vpls.position, 1.0
    normal[:n, :3] = vpls.normal
    flux[:n, :3], flux[:n, 3] = vpls.flux, vpls.area
    return tuple(a.reshape(side, side, 4) for a in (position, normal, flux))


def emissive_irradiance(vpls: EmissiveVpls, x, n, d_min: float = 0.0) -> np.ndarray:
    """Σ_j E_j at receivers x (..., 3) with normals n: the gather's sum, in float64 (the
    brute-force reference of the emissive view's IL)."""
    from ..reference.indirect import vpl_irradiance

    total = np.zeros(np.shape(x))
    for j in range(len(vpls)):
        total += vpl_irradiance(x, n, vpls.position[j], vpls.normal[j], vpls.flux[j], d_min,
                                vpls.area[j])
    return total


def unlit_lights(scene, settings) -> list:
    """The lights of a frame whose scene has none: [UNLIT] when it emits (its emitters light it;
    the punctual passes need a light), with a warning when they cannot (il off or no emissive
    VPLs), at the user's call (core.messages.warn); else [] (the renderer's "no light" error)."""
    if not any(m.emits for m in scene.materials):
        return []
    if not EmissiveLight.wanted(settings, scene):
        from ..core.messages import warn

        warn(f"scene {scene.name!r} has no light, and with il='off' or emissive_vpls=0 "
             "its emitters light nothing: only they show")
    return [UNLIT]


# ----------------------------------------------------------------------------- the view's passes


class EmissiveIndirectPass(IndirectLightPass):
    """The full gather over the emissive VPLs. Its own instance: its chunk params (slots of the
    frame's uniforms, param_slot) are packed from this view's VPL count, so a light's gather of
    another count in the same frame does not re-pack them every view. Its own texture: the
    punctual views' il.lowres is their sum (passes/light_sum.py)."""
    name = "emissive_indirect"
    target = "emissive.il_lowres"
    outputs = (Output(target, "rgba32float", "il"),)


class EmissiveUpsamplePass(BilateralUpsamplePass):
    name = "emissive_upsample"
    source = EmissiveIndirectPass.target


class EmissiveBlockedPass(BlockedLightPass):
    """The emissive view's trace, at its own resolution (`emissive_shadow_scale`: the emitters'
    shadows are sharper than the IL's) into its own texture. It counts into the lights' trace's
    stats buffer (one copy per frame in flight), in its own words there: its own check splits
    its own VPL chunks, sized by its own pixels and VPL count, and names its own settings."""
    name = "emissive_blocked"
    lowres, lowres_size = "emissive.blocked_lowres", "emissive_shadow"
    outputs = (Output(lowres, "rgba32float", lowres_size),)
    own_stats = OWN_STATS_WORDS[1]
    label = "the emissive meshes' blocked IL"
    smaller_trace = "lower emissive_shadow_scale or emissive_vpls"
    stats_prefix = "emissive_"


class EmissiveBlurPass(BlockedBlurPass):
    name = "emissive_blocked_blur"
    lowres, lowres_size = EmissiveBlockedPass.lowres, EmissiveBlockedPass.lowres_size


def view_pass_classes(settings, shadowed: bool = True) -> list:
    """The emissive view's pass classes, in frame order, for its full-gather `settings`: the
    trace and its blur only with indirect shadows on and the view `shadowed`."""
    from ..passes.base import shadows_on

    chosen = [EmissiveIndirectPass, EmissiveUpsamplePass]
    if shadows_on(settings) and shadowed:
        chosen += [EmissiveBlockedPass, EmissiveBlurPass]
    return chosen


def full_gather_settings(settings):
    """The emissive view's settings: every VPL gathered ("full"), the rest as the frame's."""
    return dataclasses.replace(settings, il="full")


class EmissiveLight:
    """The renderer's emissive view: its VPLs (rebuilt when the geometry changes) and passes."""

    def __init__(self, gpu):
        self.gpu = gpu
        self.vpls: EmissiveVpls | None = None
        self._key = None
        self._passes: dict = {}
        self._full = None  # (frame settings, their full-gather copy)
        self._area = None  # (emitting meshes' key, emitters_have_area)

    def has_area(self, scene) -> bool:
        """emitters_have_area(scene), again only when an emitting mesh moved (its transform, as
        GpuScene.sync tells) or the emitting meshes changed: the viewer lists its buffers every
        draw (Renderer.buffer_names), and re-transforming the emitters costs ~0.2 ms a call."""
        key = (id(scene), tuple((i, mesh.material, id(mesh.positions), id(mesh.indices),
                                 np.asarray(mesh.transform).tobytes())
                                for i, mesh in enumerate(scene.meshes)
                                if scene.materials[mesh.material].emits))
        if self._area is None or self._area[0] != key:
            self._area = (key, emitters_have_area(scene))
        return self._area[1]

    @staticmethod
    def wanted(settings, scene) -> bool:
        return (settings.emissive_vpls > 0 and settings.gather.gathers
                and any(m.emits for m in scene.materials))

    def prepare(self, scene, gpu_scene, textures, count: int) -> EmissiveVpls | None:
        """The VPLs for this frame's geometry, written into the emissive.* textures when the
        geometry, the count or the textures changed. None: nothing emits (no view)."""
        key = (id(gpu_scene), gpu_scene.version, count, textures.generation())
        if key != self._key:
            self.vpls = sample_emissive_vpls(scene, gpu_scene, count)
            if self.vpls is not None:
                side = vpl_side(count)
                queue = self.gpu.device.queue
                for output, data in zip(OUTPUTS, vpl_texels(self.vpls, side)):
                    queue.write_texture({"texture": textures.texture(output.name)}, data,
                                        {"bytes_per_row": side * 16, "rows_per_image": side},
                                        (side, side, 1))
            self._key = key
        return self.vpls

    def outputs(self, settings) -> list:
        """The textures the view needs (allocated with the frame's, before it is recorded)."""
        return list(OUTPUTS) + [o for p in self.passes(settings) for o in p.outputs]

    def view(self, ctx, index: int, shadowed: bool = True):
        """The frame's emissive light view (light view `index`, after the punctual lights'), or
        None when no emitting triangle has area: ctx with the full-gather settings and the
        emissive VPLs as its VPL source; `shadowed`: within `max_shadowed_lights` (its
        indirect shadows traced when they are on)."""
        s = ctx.settings
        vpls = self.prepare(ctx.scene, ctx.gpu_scene, ctx.textures, s.emissive_vpls)
        if vpls is None:
            return None
        if self._full is None or self._full[0] is not s:
            self._full = (s, full_gather_settings(s))  # one object while the settings stand
        return ctx.replace(settings=self._full[1], vpls=("emissive", vpl_side(s.emissive_vpls)),
                           light_index=index, light_il=True, light_shadowed=shadowed,
                           emissive_view=True, trace_thinning=1)

    def _instance(self, cls, settings):
        key = (cls, cls.key(settings))
        if key not in self._passes:
            self._passes[key] = cls(self.gpu, settings)
        return self._passes[key]

    def passes(self, settings, shadowed: bool = True) -> list:
        """The view's passes, in frame order, for the frame's `settings` (full gather); the
        trace and its blur only with indirect shadows on and the view `shadowed` (within
        `max_shadowed_lights`)."""
        full = full_gather_settings(settings)
        return [self._instance(cls, full) for cls in view_pass_classes(full, shadowed)]

    def record(self, encoder, ctx, light_sum, frame_blocked=None):
        """The view: gather, upsample and (shadows on) trace and blur, then its IL and blocked
        IL into the lights' sums (`light_sum`, no direct light). `frame_blocked`: the frame's
        own BlockedLightPass, whose stats buffer the emissive trace counts into (its own
        words: each trace is checked, and its VPLs split, on its own; Renderer.trace_passes)."""
        for p in self.passes(ctx.settings, ctx.light_shadowed):
            if isinstance(p, EmissiveBlockedPass) and frame_blocked is not None:
                p.stats = frame_blocked.stats
            p.record(encoder, ctx)
        light_sum.add_light(encoder, ctx, direct=False, blocked=ctx.light_shadowed)

    def traced(self, ctx) -> list:
        """The view's trace pass, in a list, when frame `ctx` records it (an emissive view
        within max_shadowed_lights, indirect shadows on), else []: the checks after the frame
        ask it about its own invocations."""
        view = ctx.emissive_context
        if view is None or not view.light_shadowed:
            return []
        return [p for p in self.passes(ctx.settings) if isinstance(p, EmissiveBlockedPass)]

    def count(self, ctx) -> int:
        """Emissive VPLs of the frame of `ctx` (Frame.stats["emissive_vpls"]): its view's
        emissive_vpls (sample_emissive_vpls places exactly that many), 0 without the view.
        From the frame's own settings, not `vpls`: a frame in flight is collected after later
        frames sampled theirs."""
        view = ctx.emissive_context
        return 0 if view is None else view.settings.emissive_vpls
