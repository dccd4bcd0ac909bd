"""Path-traced references: the direct light and the exact one-bounce diffuse indirect light of
a scene, at our renderer's pixel centres, from Mitsuba 3 (`mitsuba_scene`).

What is traced (Mitsuba's `path` integrator, driven with our own camera rays):

- direct = `max_depth` 2 (camera → surface → light). With a delta light and pixel-centre rays
  every sample of it is the same: one sample is the exact answer (`render_reference` checks
  that two differently seeded samples agree);
- indirect = `max_depth` 3 minus direct, sample by sample: exactly the paths
  camera → x1 → x2 → light, one diffuse bounce between the light and the camera (Russian
  roulette starts at depth 5, so it never cuts these paths).

The indirect estimate is the mean of two independent halves (even and odd sample chunks); their
difference measures the reference's own noise: `noise` = ‖A − B‖ / (2‖(A + B)/2‖) is the
relative RMSE of the full-spp estimate, since the difference of two halves has twice the
variance of one half and each half twice that of the whole.

A scene of several lights (every one of `scene.lights` is traced) gets each light's direct image
on its own (`direct_lights`; `direct` is their sum) and its indirect light summed over the lights,
each light traced in a Mitsuba scene of its own: with one delta light per scene the direct
light stays one deterministic sample, where one scene of N lights would pick a light at random
per sample. `indirect=False` (`wgpu-il reference --direct-only`) traces only the direct light.

A reference is stored as NAME.npz (float16 radiance, masks; compressed) + NAME.json (how it was
made: spp, seed, variant, versions, timings, noise, and a fingerprint of the scene so that a
reference of a scene that has since changed is refused rather than silently compared).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import WgpuIlError
from ..output.files import atomic_path
from ..scene import DirectionalLight, PointLight, Scene, SpotLight

SCHEMA = "wgpu_il.reference/1"
#: samples per pixel of the committed built-in references (see references/*.json for the time)
DEFAULT_SPP = 4096
DEFAULT_SIZE = (256, 256)
DEFAULT_SEED = 1
#: rays per wavefront: 4 M lanes of the path integrator take ~1 GB in the LLVM backend
WAVEFRONT_LANES = 1 << 23
#: the sampler of wavefront k of a reference is seeded seed·SEED_STRIDE + 1 + k: the wavefronts
#: of one seed (over all its lights) must stay below it, or they repeat the next seed's samples
SEED_STRIDE = 1_000_003
#: an edge pixel is one whose 3×3 neighbourhood sees another mesh, another plane (normals apart
#: by more than ~2.6°) or nothing: there the rasteriser's coverage and a pixel-centre ray may
#: disagree, and one pixel's error is not the renderer's fidelity
EDGE_NORMAL_COS = 0.999
#: a neighbour more than this fraction of the pixel's distance off the pixel's plane is a step
EDGE_PLANE_TOLERANCE = 0.01
NO_MESH = 255
#: the fewest rows and columns of a reference (`wgpu-il reference --size`): only edge-free pixels
#: are compared, and below 8 rows the built-in Cornell boxes have none, each pixel's 3×3
#: neighbourhood spanning a wall's edge (3×3 to 7×7: 0 pixels, 8×8: 8; the occluder 0 at 3×3,
#: 1 at 4×4). `--size 3x3` wrote a reference that only compare-reference then refused
MIN_REFERENCE_SIDE = 8
#: Mitsuba sampler: correlated multi-jittered stratifies each pixel's wavefront of samples in
#: every 2D dimension (the bounce direction above all). At 256 spp on the Cornell box it gives
#: the indirect light a relative noise of 0.072 where the independent sampler gives 0.148
SAMPLER = "multijitter"


class ReferenceDataError(WgpuIlError):
    """A reference file is missing, malformed or made for another scene or size."""


@dataclass
class Reference:
    """Ground truth at W×H pixel centres. Radiance in W/(sr·m²) per unit RGB."""

    direct: np.ndarray  # H×W×3 float32
    indirect: np.ndarray  # H×W×3 float32: exactly one diffuse bounce
    mesh: np.ndarray  # H×W uint8: index into scene.meshes of the surface seen, NO_MESH: none
    position: np.ndarray  # H×W×3 float32: world position seen (0 where nothing)
    valid: np.ndarray  # H×W bool: a surface, and no edge in the 3×3 neighbourhood
    info: dict = field(default_factory=dict)  # the JSON: settings, versions, noise, fingerprint
    #: L×H×W×3 float32: each light's direct light alone (scene.lights order); sums to `direct`
    direct_lights: np.ndarray | None = None

    @property
    def has_indirect(self) -> bool:
        """False for a direct-only reference (its `indirect` is zeros, not ground truth)."""
        return self.info.get("indirect_traced", True)

    @property
    def per_light_direct(self) -> np.ndarray:
        """L×H×W×3: `direct_lights`, or the one light's `direct`."""
        return self.direct_lights if self.direct_lights is not None else self.direct[None]

    @property
    def size(self) -> tuple[int, int]:
        return self.direct.shape[1], self.direct.shape[0]


# ----------------------------------------------------------------------------- scene identity


def scene_fingerprint(scene: Scene, light=None, camera=None) -> str:
    """SHA-256 over everything that changes the image: world-space geometry (positions,
    normals, uvs, triangles), materials, the lights (`light`, else every one of scene.lights)
    and the camera. Names do not count. (A spot or directional light without a range hashes
    as it did when references had one light, so the committed fingerprints still hold.)"""
    from ..gpu.scene import world_attributes

    h = hashlib.sha256()

    def add(a):
        h.update(np.ascontiguousarray(a).tobytes())

    for mesh in scene.meshes:
        p, n = world_attributes(mesh)
        add(np.round(p.astype(np.float64), 6))
        add(np.round(n.astype(np.float64), 6))
        add(mesh.uvs)
        add(mesh.indices)
        add(np.int64([mesh.material, mesh.flips_winding()]))
    for m in scene.materials:
        add(np.round(m.base_color.astype(np.float64), 6))
        add(np.int64([m.double_sided]))
        if m.texture is not None:
            add(m.texture)
        if m.emits:  # (a material that emits nothing hashes as before emission was read)
            add(np.round(m.emissive_radiance.astype(np.float64), 6))
            if m.emissive_texture is not None:
                add(m.emissive_texture)
    for each in [light] if light is not None else scene.lights:
        if isinstance(each, SpotLight):
            add(np.round(np.concatenate([each.position, each.direction, each.radiant_color,
                                         [each.inner_cone_angle, each.outer_cone_angle]]), 6))
        elif isinstance(each, PointLight):
            add(np.round(np.concatenate([[1.0], each.position, each.radiant_color]), 6))
        elif isinstance(each, DirectionalLight):
            add(np.round(np.concatenate([each.direction, each.radiant_color]), 6))
        else:  # a kind added outside the package (lights.kinds.register_light_kind): its class's name
            # and every number of its fields (the built-in kinds' above stay as the committed
            # references' fingerprints were made)
            h.update(type(each).__name__.encode())
            for _, value in sorted(vars(each).items()):
                if isinstance(value, (int, float, np.ndarray)) and not isinstance(value, bool):
                    add(np.round(np.asarray(value, np.float64).ravel(), 6))
        if getattr(each, "range", None) is not None:
            add(np.round(np.float64([each.range]), 6))
    camera = camera or scene.camera
    if camera is not None:
        add(np.round(np.concatenate([camera.world_from_camera.ravel(),
                                     [camera.yfov, camera.znear, camera.zfar or 0.0]]), 6))
    return h.hexdigest()


# ----------------------------------------------------------------------------- rendering


def edge_free(mesh: np.ndarray, normal: np.ndarray, position: np.ndarray,
              eye: np.ndarray) -> np.ndarray:
    """H×W bool: the pixel sees a surface, and so does each of its 8 neighbours (inside the
    image), on the same mesh and the same plane."""
    h, w = mesh.shape
    valid = mesh != NO_MESH
    distance = np.linalg.norm(position - eye, axis=-1)
    ok = valid.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            ys, yd = slice(max(dy, 0), h + min(dy, 0)), slice(max(-dy, 0), h + min(-dy, 0))
            xs, xd = slice(max(dx, 0), w + min(dx, 0)), slice(max(-dx, 0), w + min(-dx, 0))
            # neighbour (y + dy, x + dx) of the pixel (y, x), where both are inside the image
            same = ((mesh[ys, xs] == mesh[yd, xd])
                    & (np.einsum("ijk,ijk->ij", normal[ys, xs], normal[yd, xd]) > EDGE_NORMAL_COS))
            off_plane = np.abs(np.einsum("ijk,ijk->ij", position[ys, xs] - position[yd, xd],
                                         normal[yd, xd]))
            same &= off_plane < EDGE_PLANE_TOLERANCE * distance[yd, xd]
            ok[yd, xd] &= same & valid[ys, xs]
    return ok


def _edge_free_or_refuse(scene: Scene, mesh, normal, position, eye) -> np.ndarray:
    """edge_free(...), refused where no pixel is: before the tracing, not a reference written
    that compare-reference then refuses (a scene small in the picture at 8×8 and up)."""
    valid = edge_free(mesh, normal, position, eye)
    if not valid.any():
        h, w = mesh.shape
        raise ReferenceDataError(
            f"scene {scene.name!r} at {w}×{h} has no pixel to compare: each lies on a geometric "
            "edge or the background (edge_free); make the reference larger")
    return valid


def _to_numpy(value, n: int, channels: int) -> np.ndarray:
    return np.stack([np.asarray(value[k], np.float32) for k in range(channels)], -1).reshape(n, channels)


def _primary(mi, scene_mi, scene, camera, width, height):
    """Mesh index, geometric normal, position and back-face flag of each pixel-centre hit."""
    from .mitsuba_scene import BACK_SUFFIX, camera_rays, mesh_id

    ray = camera_rays(mi, camera, width, height)
    si = scene_mi.ray_intersect(ray)
    n = width * height
    hit = np.asarray(si.is_valid(), bool)
    index = np.full(n, NO_MESH, np.uint8)
    ids = {mesh_id(i) + suffix: i for i in range(len(scene.meshes)) for suffix in ("", BACK_SUFFIX)}
    for shape in scene_mi.shapes():
        mask = np.asarray(si.shape == mi.ShapePtr(shape), bool) & hit
        index[mask] = ids[shape.id()]
    normal = _to_numpy(si.n, n, 3)
    position = np.where(hit[:, None], _to_numpy(si.p, n, 3), 0.0).astype(np.float32)
    direction = _to_numpy(ray.d, n, 3)
    back = hit & (np.einsum("ij,ij->i", normal, direction) > 0)
    # the normal facing the camera, as the G-buffer's (for the edge test's planes)
    normal = np.where(back[:, None], -normal, normal) * hit[:, None]
    return (index.reshape(height, width), normal.reshape(height, width, 3),
            position.reshape(height, width, 3), back.reshape(height, width))


def wavefront_spp(spp: int, pixels: int) -> int:
    """Samples per pixel in one wavefront: a square (the multi-jittered sampler stratifies n×n),
    at most WAVEFRONT_LANES rays and half of spp."""
    n = max(1, math.isqrt(max(1, min(spp // 2, WAVEFRONT_LANES // pixels))))
    return n * n


def wavefront_halves(spp: int, pixels: int, lights: int = 1) -> tuple[int, int]:
    """(samples a pixel in one wavefront, wavefronts in each of the two halves) of a reference
    of `spp` samples a pixel (rounded up to 2·per_half·chunk), checked to fit over `lights`
    lights in one seed's SEED_STRIDE: `--spp 1000000000000` was taken, with an ETA of centuries
    and repeated samples."""
    chunk = wavefront_spp(spp, pixels)
    per_half = -(-spp // (2 * chunk))
    count = 2 * per_half * lights
    if count >= SEED_STRIDE:
        most = (SEED_STRIDE - 1) // (2 * lights) * 2 * chunk
        raise ReferenceDataError(f"spp {spp:,} at {pixels:,} pixels and {lights} light(s) is "
                                 f"{count:,} wavefronts, more than the {SEED_STRIDE - 1:,} the "
                                 f"seeds keep apart: give at most {most:,} spp")
    return chunk, per_half


def wavefront_count(spp: int, pixels: int, lights: int = 1) -> int:
    """The wavefronts a reference of `spp` samples a pixel traces over `lights` lights."""
    return 2 * wavefront_halves(spp, pixels, lights)[1] * lights


def _trace(mi, dr, scene_mi, camera, width, height, max_depth, spp, seed, hide_emitters=True):
    """Sum over `spp` samples per pixel of the path integrator's radiance (H×W×3 float64)."""
    from .mitsuba_scene import camera_rays

    integrator = mi.load_dict({"type": "path", "max_depth": max_depth,
                               "hide_emitters": hide_emitters})
    sampler = mi.load_dict({"type": SAMPLER, "sample_count": spp})
    if spp > 1:
        sampler.set_samples_per_wavefront(spp)  # each pixel's spp rays are one stratified set
    sampler.seed(seed, width * height * spp)
    ray = camera_rays(mi, camera, width, height, repeat=spp)
    radiance, _, _ = integrator.sample(scene_mi, sampler, mi.RayDifferential3f(ray), None, True)
    total = dr.block_sum(radiance, spp) if spp > 1 else radiance
    return _to_numpy(total, width * height, 3).astype(np.float64).reshape(height, width, 3)


def render_emission(scene: Scene, width: int, height: int, variant: str | None = None):
    """The emitted radiance the camera sees at each pixel centre (H×W×3 float32): Mitsuba's
    path integrator at max_depth 1 with the emissive materials as `area` emitters
    (mitsuba_scene.emitter_dict), and the mesh index of each pixel's hit. Deterministic: one
    ray per pixel centre, no light transport. `render_reference` leaves emission out."""
    from .mitsuba_scene import import_mitsuba, mitsuba_scene

    camera = scene.camera
    if camera is None:
        raise ReferenceDataError(f"scene {scene.name!r} needs a camera for a reference")
    mi = import_mitsuba(variant)
    import drjit as dr  # after import_mitsuba, whose ImportError names the extra
    scene_mi = mitsuba_scene(mi, scene, emitters=True)
    mesh, _, _, _ = _primary(mi, scene_mi, scene, camera, width, height)
    emitted = _trace(mi, dr, scene_mi, camera, width, height, 1, 1, DEFAULT_SEED,
                     hide_emitters=False)
    return emitted.astype(np.float32), mesh


def render_reference(scene: Scene, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1],
                     spp: int = DEFAULT_SPP, seed: int = DEFAULT_SEED, variant: str | None = None,
                     progress=None, indirect: bool = True) -> Reference:
    """Trace the reference of `scene` (its first camera, every one of its lights) at
    width×height pixel centres with `spp` indirect samples per pixel and light (none with
    `indirect=False`). `progress(done_spp, spp, seconds)` is called after each wavefront."""
    from .mitsuba_scene import import_mitsuba, mitsuba_scene

    if spp < 2:
        raise ReferenceDataError(f"spp must be ≥ 2 (two halves estimate the noise), got {spp}")
    if min(width, height) < MIN_REFERENCE_SIDE:
        raise ReferenceDataError(f"reference size must be at least {MIN_REFERENCE_SIDE}×"
                                 f"{MIN_REFERENCE_SIDE}, got {width}×{height}")
    camera, lights = scene.camera, list(scene.lights)
    if any(m.emits for m in scene.materials):
        if not lights and camera is not None:  # lit by its emitters alone (issue 15)
            if not indirect:
                raise ReferenceDataError(
                    f"scene {scene.name!r} is lit by its emitters alone: all of its light is "
                    "the traced one-bounce part, so a direct-only reference has none; leave "
                    "--direct-only out")
            return render_emitter_reference(scene, width, height, spp, seed, variant, progress)
        # the traced direct light assumes delta lights; emitters are area lights, traced only
        # in a scene without a punctual light (render_emitter_reference)
        raise ReferenceDataError(f"scene {scene.name!r} has emissive materials and punctual "
                                 "lights, which the path-traced references do not include "
                                 "together yet: use a scene without emission, or one lit by "
                                 "its emitters alone (the comparison would be wrong, not just "
                                 "noisy)")
    if camera is None or not lights:
        raise ReferenceDataError(f"scene {scene.name!r} needs a camera and a light for a reference")
    chunk, per_half = wavefront_halves(spp, width * height, len(lights))  # before Mitsuba
    mi = import_mitsuba(variant)
    import drjit as dr  # after import_mitsuba, whose ImportError names the extra
    t0 = time.perf_counter()
    scenes_mi = [mitsuba_scene(mi, scene, light) for light in lights]  # one light each
    mesh, normal, position, back = _primary(mi, scenes_mi[0], scene, camera, width, height)
    valid = _edge_free_or_refuse(scene, mesh, normal, position, camera.position)
    single_sided_back = int(sum(
        np.count_nonzero(back & (mesh == i)) for i, m in enumerate(scene.meshes)
        if not scene.materials[m.material].double_sided))

    direct_lights = []
    for scene_mi in scenes_mi:
        direct = _trace(mi, dr, scene_mi, camera, width, height, 2, 1, seed)
        check = _trace(mi, dr, scene_mi, camera, width, height, 2, 1, seed + 7919)
        spread = float(np.abs(direct - check).max())
        if spread > 1e-5 * max(float(direct.max()), 1e-30):
            raise ReferenceDataError(f"direct light differs between samples by {spread:.3g}: "
                                     "the reference assumes a delta light and pixel-centre rays")
        direct_lights.append(direct)
    direct = np.sum(direct_lights, axis=0)

    spp = 2 * per_half * chunk if indirect else 0  # spp rounded up to whole wavefronts
    halves = [np.zeros((height, width, 3)), np.zeros((height, width, 3))]
    wavefronts = 2 * per_half if indirect else 0
    for index, (scene_mi, light_direct) in enumerate(zip(scenes_mi, direct_lights)):
        for k in range(wavefronts):
            # alternate wavefronts fill half A and half B: two independent estimates (light 0
            # draws the seeds a one-light reference always drew)
            total = _trace(mi, dr, scene_mi, camera, width, height, 3, chunk,
                           seed * SEED_STRIDE + 1 + k + index * wavefronts)
            halves[k % 2] += total - chunk * light_direct
            if progress is not None:
                progress((index * wavefronts + k + 1) * chunk, spp * len(lights),
                         time.perf_counter() - t0)
    counts = (max(per_half * chunk, 1),) * 2 if indirect else (1, 1)
    a, b = (halves[i] / counts[i] for i in (0, 1))
    indirect_light = (a + b) / 2
    seconds = time.perf_counter() - t0

    noise = _relative(a - b, indirect_light, valid) / 2 if indirect else None
    info = {
        "schema": SCHEMA, "scene": scene.name, "fingerprint": scene_fingerprint(scene),
        "width": width, "height": height, "spp": spp, "seed": seed,
        "variant": mi.variant(), "mitsuba": mi.__version__, "drjit": dr.__version__,
        "integrator": "path: direct = max_depth 2 (1 sample: deterministic), "
                      + ("indirect = max_depth 3 minus direct" if indirect
                         else "indirect not traced (direct only)"),
        "sampler": (f"{SAMPLER}, {chunk} samples per pixel per wavefront" if indirect
                    else "none: one sample per pixel and light (the direct light only)"),
        "camera_rays": "pixel centres, no anti-aliasing",
        "spot_falloff": "glTF KHR_lights_punctual (Python emitter plugin gltf_spot)",
        "seconds": round(seconds, 1), "wavefront_spp": chunk if indirect else 1,
        "indirect_noise_rel_rmse": round(noise, 5) if indirect else None,
        "indirect_noise_rel_rmse_half_vs_half": round(2 * noise, 5) if indirect else None,
        "valid_pixels": int(valid.sum()),
        "single_sided_back_faces_seen": single_sided_back,
        "created": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    if len(lights) > 1 or not indirect:  # one-light references keep their old JSON
        info["indirect_traced"] = indirect
        info["lights"] = [_light_summary(light) for light in lights]
    return Reference(direct=direct.astype(np.float32), indirect=indirect_light.astype(np.float32),
                     mesh=mesh, position=position, valid=valid, info=info,
                     direct_lights=(np.stack(direct_lights).astype(np.float32)
                                    if len(lights) > 1 else None))


# The path-traced reference of a scene lit by its emissive meshes alone (issue 15): what our
# emissive light view (wgpu_il/lights/emissive.py) is measured against.
#
# Mitsuba's `path` integrator with the emissive materials as `area` emitters
# (mitsuba_scene.emitter_dict, front side only), driven with our pixel-centre camera rays:
#
# - `direct` = the emission the camera sees: `max_depth` 1 with the emitters shown (one
#   deterministic sample, as `render_emission`);
# - `indirect` = the emitters' light reflected once, camera → x → emitter: `max_depth` 2 with the
#   emitters hidden (emitter sampling and BSDF sampling, MIS-weighted). In path-tracer terms it is
#   the direct light of area lights; in ours it is the emissive view's gather (ρ/π·Σ_j E_j minus
#   its blocked part), which the composite adds to the `indirect` buffer, so `compare.measure`'s
#   indirect figures are those of the emitters' light. Our pipeline bounces the emitters' light
#   no further (the emissive view has no RSM), so no deeper path is part of the comparison.
#
# The estimate is the mean of two independent halves (even and odd wavefronts) and `noise` its
# relative RMSE, as in reference.py. Stored as any reference (save_reference, load_reference);
# its JSON says `"emitters": true`.


def render_emitter_reference(scene: Scene, width: int, height: int, spp: int, seed: int,
                             variant: str | None = None, progress=None):
    """The Reference of `scene` (emissive, no punctual light) at width×height pixel centres:
    emission seen (`direct`) and the emitters' light one bounce (`indirect`), `spp` samples a
    pixel (rounded up to whole wavefronts, two halves)."""
    from .mitsuba_scene import import_mitsuba, mitsuba_scene

    chunk, per_half = wavefront_halves(spp, width * height)  # before Mitsuba is imported
    mi = import_mitsuba(variant)
    import drjit as dr  # after import_mitsuba, whose ImportError names the extra
    t0 = time.perf_counter()
    camera = scene.camera
    scene_mi = mitsuba_scene(mi, scene, emitters=True)
    mesh, normal, position, _ = _primary(mi, scene_mi, scene, camera, width, height)
    valid = _edge_free_or_refuse(scene, mesh, normal, position, camera.position)
    seen = _trace(mi, dr, scene_mi, camera, width, height, 1, 1, seed, hide_emitters=False)
    spp = 2 * per_half * chunk
    halves = [np.zeros((height, width, 3)), np.zeros((height, width, 3))]
    for k in range(2 * per_half):
        halves[k % 2] += _trace(mi, dr, scene_mi, camera, width, height, 2, chunk,
                                seed * SEED_STRIDE + 1 + k, hide_emitters=True)
        if progress is not None:
            progress((k + 1) * chunk, spp, time.perf_counter() - t0)
    a, b = (half / (per_half * chunk) for half in halves)
    light = (a + b) / 2
    noise = _relative(a - b, light, valid) / 2
    info = {
        "schema": SCHEMA, "scene": scene.name, "fingerprint": scene_fingerprint(scene),
        "width": width, "height": height, "spp": spp, "seed": seed,
        "variant": mi.variant(), "mitsuba": mi.__version__, "drjit": dr.__version__,
        "emitters": True,
        "integrator": "path with the emissive meshes as area emitters: direct = the emission "
                      "seen (max_depth 1, emitters shown), indirect = the emitters' light one "
                      "bounce (max_depth 2, emitters hidden)",
        "sampler": f"{SAMPLER}, {chunk} samples per pixel per wavefront",
        "camera_rays": "pixel centres, no anti-aliasing",
        "seconds": round(time.perf_counter() - t0, 1), "wavefront_spp": chunk,
        "indirect_noise_rel_rmse": round(noise, 5),
        "indirect_noise_rel_rmse_half_vs_half": round(2 * noise, 5),
        "valid_pixels": int(valid.sum()),
        "created": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    return Reference(direct=seen.astype(np.float32), indirect=light.astype(np.float32),
                     mesh=mesh, position=position, valid=valid, info=info)


def _light_summary(light) -> dict:
    """What the JSON says of one light (for a reader; the fingerprint is what is checked)."""
    out = {"name": getattr(light, "name", ""), "kind": type(light).__name__,
           "radiant_color": [round(float(c), 6) for c in light.radiant_color]}
    for key in ("position", "direction"):
        if hasattr(light, key):
            out[key] = [round(float(c), 6) for c in getattr(light, key)]
    if isinstance(light, SpotLight):
        out["cone_angles"] = [round(light.inner_cone_angle, 6), round(light.outer_cone_angle, 6)]
    if getattr(light, "range", None) is not None:
        out["range"] = float(light.range)
    return out


def _relative(difference: np.ndarray, reference: np.ndarray, valid: np.ndarray) -> float:
    norm = float(np.sqrt(np.sum(reference[valid] ** 2)))
    return float(np.sqrt(np.sum(difference[valid] ** 2))) / norm if norm > 0 else 0.0


# ----------------------------------------------------------------------------- files

#: the arrays of NAME.npz and how they are stored (float16 radiance: 3 significant digits,
#: an order of magnitude below the references' own noise)
_STORED = {"direct": np.float16, "indirect": np.float16, "position": np.float16,
           "mesh": np.uint8, "valid": np.bool_}


def save_reference(ref: Reference, folder, name: str | None = None) -> tuple[Path, Path]:
    """Write folder/NAME.npz and folder/NAME.json (the pair whole or not at all)."""
    folder = Path(folder)
    name = name or ref.info.get("scene", "scene")
    npz, meta = folder / f"{name}.npz", folder / f"{name}.json"
    arrays = {k: getattr(ref, k).astype(t) for k, t in _STORED.items()}
    if ref.direct_lights is not None:
        arrays["direct_lights"] = ref.direct_lights.astype(np.float16)
    # the pair is staged together and the .npz renamed into place only once its .json is:
    # written one after the other, a .json that could not be written (a folder of its name,
    # a full disk) left the new .npz beside the old .json, a pair of two references
    with atomic_path(npz) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        with atomic_path(meta) as tmp_meta:
            tmp_meta.write_text(json.dumps(ref.info, indent=1) + "\n")
    return npz, meta


def builtin_reference_path(name: str):
    """The packaged reference NAME.npz (a Traversable; may not exist)."""
    return resources.files("wgpu_il.fidelity") / "references" / f"{name}.npz"


def load_reference(path_or_name) -> Reference:
    """A reference from NAME.npz (+ NAME.json beside it), or a built-in scene's by name."""
    text = str(path_or_name)
    if text.endswith(".npz") or "/" in text or Path(text).is_dir():
        path = Path(text)
        # NAME.json names its pair too; a path without either (ref/cornell) is ref/cornell.npz:
        # it was read as the folder ref/cornell/cornell.npz ("no reference ... cornell.json/
        # cornell.json.npz")
        npz = path.with_suffix(".npz") if path.suffix in (".npz", ".json") else Path(text + ".npz")
        if path.is_dir():
            raise ReferenceDataError(f"{path} is a folder: name the reference's .npz file in it")
        npz_file, json_file = npz, npz.with_suffix(".json")
    else:
        npz_file = builtin_reference_path(text)
        json_file = resources.files("wgpu_il.fidelity") / "references" / f"{text}.json"
    if npz_file.is_file() and not json_file.is_file():  # else "no reference", of a file that is there
        raise ReferenceDataError(
            f"reference {npz_file} has no {json_file.name} beside it (its scene, camera, lights "
            f"and sampling): `wgpu-il reference` writes the two together; put that .json next "
            f"to it, or make the reference again")
    if not npz_file.is_file() or not json_file.is_file():
        raise ReferenceDataError(
            f"no reference {path_or_name!r} ({npz_file} and its .json); make one with "
            f"`wgpu-il reference SCENE -o DIR` (needs the [reference] extra)")
    try:
        with npz_file.open("rb") as f, np.load(f) as data:
            arrays = {k: np.asarray(data[k]) for k in _STORED}
            per_light = (np.asarray(data["direct_lights"], np.float32)
                         if "direct_lights" in data.files else None)
        info = json.loads(json_file.read_text())
    except (OSError, ValueError, KeyError) as e:
        raise ReferenceDataError(f"reference {npz_file} is unreadable or incomplete: {e}") from None
    if info.get("schema") != SCHEMA:
        raise ReferenceDataError(f"reference {json_file}: schema {info.get('schema')!r}, expected {SCHEMA!r}")
    return Reference(direct=arrays["direct"].astype(np.float32),
                     indirect=arrays["indirect"].astype(np.float32), mesh=arrays["mesh"],
                     position=arrays["position"].astype(np.float32),
                     valid=arrays["valid"].astype(bool), info=info, direct_lights=per_light)


def check_reference_matches(ref: Reference, scene: Scene):
    """Raise ReferenceDataError unless `ref` was made of this very scene (geometry, materials,
    light, camera): a stale reference must not pass for ground truth."""
    if ref.info.get("fingerprint") != scene_fingerprint(scene):
        raise ReferenceDataError(
            f"reference {ref.info.get('scene')!r} was made of another version of scene "
            f"{scene.name!r} (geometry, materials, light or camera differ): regenerate it with "
            f"`wgpu-il reference {scene.name} -o DIR`")
    if not ref.valid.any():  # else "rel. RMSE 0.0000 over 0 pixels": a perfect score of nothing
        w, h = ref.size
        raise ReferenceDataError(
            f"reference {ref.info.get('scene')!r} ({w}×{h}) has no pixel to compare: each lies "
            "on a geometric edge or the background (edge_free); make it larger, e.g. "
            f"`wgpu-il reference {scene.name} --size 64x64 -o DIR`")


#: the tracing helpers under public names, for the two-bounce reference (bounce2.py)
trace_paths, primary_hits, relative_difference = _trace, _primary, _relative
