"""Render settings: every option a user can set, its default, its range, and why.

Each setting is typed once, here: `setting(default, help=..., flag=..., choices=..., metavar=...)`
puts its command-line help, flag and allowed values on the dataclass field, and the command line
(wgpu_il/cli/options.py), the viewer's settings panel and the benchmark's sweeps read them from
there (`fields()`, `choices()`). A field without `flag` is not a command-line option.
"""

from __future__ import annotations

import dataclasses
import difflib
import numbers
from dataclasses import dataclass

from .errors import SettingsError
from .frame.gathers import GATHERS, Gather
from .lights.trace_budget import TRACE_BUDGETS
from .passes.structures import mode_names

#: the largest VPL distance clamp d_min, metres (the command line's --d-min range too)
MAX_D_MIN = 1e3
#: bounces=2: the most pixels a screen tile may hold. Each lane of bounce2_vpls.wgsl's 64 runs
#: 4 loops of ⌈tile/64⌉ iterations and 4 reductions of 6, and lavapipe ends an invocation's
#: loops after 65,535 iterations in all: 4·⌈tile/64⌉ + 24 ≤ 65,535 (2^20 pixels would be 65,560,
#: and their VPLs came out misplaced, without an error)
BOUNCE2_MAX_TILE = 64 * ((65535 - 24) // 4)


def shadow_modes() -> tuple[str, ...]:
    """"off" and every registered indirect-shadow structure (passes/structures: "grid", a
    world-space 3D grid of triangle lists; "lightmap", a 2D map of triangle lists in the light's
    projection; "lightmap-buckets", the same split into light-space depth buckets; "occupancy",
    one bit per grid cell, approximate; "bvh", a linear BVH built on the GPU (when the
    blockers change: structure_builds); "brute", every segment against every blocker
    triangle: the reference), then the aliases that choose one per frame ("auto": grid or BVH
    by the blocker triangle count).
    docs/SHADOW_STRUCTURES.md compares them."""
    return ("off", *mode_names())


def __getattr__(name):
    # SHADOW_MODES is read from the structure registry each time, so a structure registered
    # later (examples/add_shadow_structure.py) is a valid setting and a CLI/viewer choice
    if name == "SHADOW_MODES":
        return shadow_modes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def setting(default, *, help: str | None = None, flag: str | None = None, choices=None,
            metavar: str | None = None, parse=None):
    """A RenderSettings field with its command-line metadata: `help` (argparse help, may use
    %(default)s), `flag` (e.g. "--kernel"; None: not on the command line), `choices` (the
    allowed values, also checked by validate; a function returning them when they are only
    known at run time, e.g. from a registry), `metavar`, and `parse` (text → value, when the
    field's type is not int, float or str)."""
    if choices is not None and not callable(choices):
        choices = tuple(choices)
    metadata = {"help": help, "flag": flag, "choices": choices, "metavar": metavar, "parse": parse}
    return dataclasses.field(default=default, metadata=metadata)


def _names(text: str) -> list[str]:
    return text.split(",")

#: the `il` choices: the gather registry's modes (frame/gathers.py), the default first
IL_MODES = tuple(GATHERS)
IL_SCALES = (1.0, 0.5, 0.25)
TONEMAPS = ("aces", "reinhard", "clamp")
SHADOW_SCALES = (1.0, 0.5, 0.25)
#: direct-light visibility: "map" (the RSM's depth as a PCF-filtered shadow map), "traced" (one
#: segment per pixel to the light through the BVH of shadows="bvh": hard, exact shadows) or
#: "auto": traced when the indirect shadows go through the BVH anyway, else the map
DIRECT_SHADOW_MODES = ("auto", "map", "traced")
#: when a world-space shadow structure is built (the `structure_builds` setting)
STRUCTURE_BUILDS = ("on-change", "every-frame")
#: how the kernel's VPLs are traced (the `near_shadows` setting; passes/blocked.py
#: NEAR_SHADOW_UNITS gives each its group side G and stride S)
NEAR_SHADOWS = ("all", "merge2", "merge4", "stride2", "stride4", "stride8", "stride16",
                "merge2-stride2", "merge2-stride4", "merge2-split25", "merge2-split50")
#: shadows="proxies": the fitted primitive per blocker mesh
PROXY_KINDS = ("boxes", "ellipsoids")


@dataclass
class RenderSettings:
    width: int = setting(640, flag="--width", help="image width in pixels (default %(default)s)")
    height: int = setting(512, flag="--height", help="image height in pixels (default %(default)s)")
    #: exposure in stops (EV): the linear image is scaled by 2^exposure before tonemapping
    exposure: float = setting(
        0.0, flag="--exposure",
        help="exposure in stops: the linear image is scaled by 2^EV before tonemapping (default %(default)s)")
    tonemap: str = setting("aces", flag="--tonemap", choices=TONEMAPS,
                          help="display operator (default %(default)s)")
    #: RSM resolution R (R×R texels); 256 as in the talk
    rsm_size: int = setting(256, flag="--rsm-size", help="RSM resolution R (R×R texels, default %(default)s)")
    #: PCF radius r: (2r+1)² bilinear comparison taps in the direct-light shadow lookup, spread
    #: over a fixed radius in metres on the receiver (passes/shadow_map.py)
    pcf_radius: int = setting(
        1, flag="--pcf", help="PCF radius r for direct shadows: (2r+1)² taps (default %(default)s)")
    #: side S of the direct light's shadow map (depth only, S×S, independent of the RSM); None:
    #: 1024 (passes/shadow_map.py says why not 2048 on a GPU). The RSM's 256² as the shadow map gave the
    #: Cornell box's direct light 0.108 rel. RMSE from the path tracer, 1024² 0.031
    shadow_map_size: int | None = setting(
        None, flag="--shadow-map-size", metavar="S",
        help="direct light's shadow map side S (S×S depth; default: 1024)")
    #: indirect light: "hybrid" (the kernel as near field + every coarse VPL as far field,
    #: passes/far_field.py), "kernel" (nine-block smooth K×K), "naive4", "full" (every RSM
    #: texel), "off". The kernel alone reaches only texels near the receiver's projection into
    #: the light's view; hybrid counts every texel once, so it has the full gather's energy
    il: str = setting("hybrid", flag="--il", choices=IL_MODES,
                      help="indirect light: the kernel as near field plus every coarse VPL as far "
                           "field, the nine-block smooth kernel alone, the naive four-kernel "
                           "blend, every RSM texel, or none (default %(default)s)")
    #: K, the kernel's side in RSM texels (odd); the talk's 15×15
    kernel: int = setting(15, flag="--kernel", help="kernel side K in RSM texels, odd (default %(default)s)")
    #: RSM level the kernel gathers from: each VPL merges 2^L×2^L RSM texels (flux summed).
    #: At L = 2 a 256² RSM gives a 64² VPL map, so the 15×15 kernel spans a quarter of the
    #: light's view and walls, boxes and floor exchange light; L = 0 gathers raw RSM texels,
    #: which at R = 256 reaches only ~6% of the view (light barely leaves its own surface).
    #: L = 3 reaches further but its 64×-flux VPLs show as blotches near receivers.
    #: None: 2, and 1 for il="hybrid" with an RSM of ≥ 256² (`vpl_map_level`), whose far field
    #: reaches what the kernel does not: at L = 2 its 4×4-texel VPLs merge a floor and a wall at
    #: their junction into one normal facing neither (against the path tracer, hybrid + grid
    #: shadows: Cornell bottom third 89 % at L = 2, 94 % at L = 1; occluder top third 90 % and
    #: 99 %). Smaller RSMs keep 2: at 64², L = 1 left the kernel half a 32² map and the floor of
    #: a point-lit box a 6.4 % step at a cube seam (13.6 % from the full gather) against 2.9 %
    #: (6.0 %) at L = 2 (tests/test_point_light.py)
    vpl_level: int | None = None
    #: il="hybrid": coarse VPLs per side C of the far field (C² clusters over the whole light's
    #: view, each R/C RSM texels on a side). 16: 256 VPLs per ¼-res pixel. At 32 the far field
    #: took 0.42 ms on an H200 at 1280×1024 (IL + upsampling 0.74 ms, over the 0.6 ms budget) and
    #: its traced segments made the grid-shadowed frame 2.9× the kernel's; 16 costs a quarter of
    #: that. Each cluster is up to two VPLs, one per orientation group (far_vpl_split.wgsl).
    #: Against the path tracer (Cornell, 256², VPL level 1, split clusters) 16 gives indirect
    #: rel. RMSE 0.147 without indirect shadows and 0.078 with the default ones, every third
    #: keeping ≥ 112 % (≥ 93 % shadowed) of the reference's energy; 32 gained nothing shadowed
    #: (level 2: bottom third 89.3 % at 16, 88.8 % at 32). A VPL map smaller than C is used as
    #: it is (far_size)
    far_vpls: int = setting(
        16, flag="--far-vpls", metavar="C",
        help="--il hybrid: coarse VPLs per side of the far field (C×C, power of two, default "
             "%(default)s)")
    #: indirect-light resolution as a fraction of the output (the talk: ½)
    il_scale: float = setting(0.5, flag="--il-scale", choices=IL_SCALES,
                              help="indirect-light resolution as a fraction of the image (default %(default)s)")
    #: optional VPL clamp in metres: E_j uses max(d² + R_j², d_min²). Each VPL is the disk of
    #: the patch it stands for (R_j² = A_j/π, docs/VPL_FORM_FACTOR.md), which is already
    #: bounded as d → 0, so no clamp is needed: 0. (The old point form needed 5 cm.)
    d_min: float = setting(0.0, flag="--d-min", help="VPL distance clamp in metres (default %(default)s)")
    #: indirect shadows: "off", a registered structure (shadow_modes(); "brute": the reference)
    #: or "auto" (the grid below AUTO_BVH_MIN_TRIANGLES blocker triangles, the BVH from there,
    #: passes/structures/bvh.py). "auto" by default: without indirect shadows light leaks
    #: behind blockers (against the path tracer the occluder's bottom third got 172 % of the
    #: bounced light and indirect rel. RMSE 0.52; with them 100 % and 0.083, docs/FIDELITY.md)
    shadows: str = setting(
        "auto", flag="--shadows", choices=shadow_modes,
        help="indirect shadows: grid (a 3D grid of triangle lists), lightmap and lightmap-buckets "
             "(a light-space 2D map of triangle lists, plain or depth-bucketed), occupancy (a flag "
             "per grid cell, approximate), bvh (a BVH built on the GPU), proxies (each mesh's "
             "fitted box or ellipsoid, approximate), brute (every triangle per segment, the "
             "reference), auto (grid or bvh by the blocker triangle count) or off (default "
             "%(default)s; docs/SHADOW_STRUCTURES.md compares them)")
    #: il="hybrid" with indirect shadows: the far field's weak coarse VPLs (below twice the mean
    #: far contribution of their chunk, passes/blocked.py FAR_IMPORTANCE) are traced one in S,
    #: interleaved over the coarse map and the pixels (the 5×5 blur mixes neighbours' subsets),
    #: and the untraced ones are blocked in the ratio of the traced weak ones; 1 traces every
    #: one. Far segments are long (7–8 grid steps each against the kernel's 3–4) and were two
    #: thirds of the hybrid's. Cornell / occluder at 256², grid: S = 4 traces 48 % / 42 % of the
    #: segments of S = 1 at indirect rel. RMSE 0.078 / 0.083 (S = 1: 0.077 / 0.083; S = 8:
    #: 0.081 / 0.089)
    far_shadow_stride: int = setting(
        4, flag="--far-shadow-stride", metavar="S",
        help="--il hybrid with indirect shadows: trace one in S of the far field's weak VPLs, the "
             "rest blocked in their ratio (1: all; default %(default)s)")
    #: il="hybrid" with indirect shadows: how the kernel's (K+1)² = 256 VPLs are traced
    #: (passes/blocked.py NEAR_SHADOW_UNITS): "all" one segment each; "mergeG" the union's
    #: texels in G×G groups, one segment per group to its contribution-weighted centroid
    #: carrying the group's summed contribution (deterministic, superposition exact);
    #: "-splitP": a group whose VPLs span more than P % of the distance to it (a depth step of
    #: the light's view: the centroid floats off every surface) is traced texel by texel;
    #: "strideS" one in S per pixel, interleaved, the rest blocked in the traced ones' ratio.
    #: The kernel's segments are a third of the traced ones at most (Cornell 256², grid: 24 of
    #: 75 a ¼-res pixel, most kernel texels being coplanar with the receiver; occluder 5 %).
    #: merge2-split50 traces 34 % of them (Cornell; all segments 79 %, occluder 96.5 %) at
    #: indirect rel. RMSE 0.0783 → 0.0783 and 0.0830 → 0.0830, thirds within 0.05 %, the
    #: indirect image within 0.06 % of tracing every one; cornell4 (128², RSM 128) 69 % of
    #: the segments, image within 0.54 %, no seam at the cube faces. Plain merge2 (65 %) put
    #: 3.8 % of cornell4's indirect light in false shadows (up to half the mean on the tall
    #: box: groups across a depth step), split at 100 % 2.5 %. The strides were as exact
    #: (stride4: 0.03 %) but a SIMD group paid for a unit where any of its lanes traced it, and
    #: neighbouring pixels trace different ones (far_shadow_stride 4 halved the far segments
    #: and no H100 frame time, rev 2bc4562); merging cuts every lane's units. Since then the
    #: strided units are traced after each window of 64 from a per-lane mask, every lane its
    #: own next unit in step (blocked_il.wgsl DEFER_WINDOW), which should make a stride's
    #: segments cost what they count: unmeasured on a GPU. Lavapipe's blocked ms (load
    #: 3–5) could not rank the options: the H100 must time merge2-split50 against merge2 and
    #: all. benchmarks/results/near-shadow-lavapipe-2026-12-17.md
    near_shadows: str = setting(
        "merge2-split50", flag="--near-shadows", choices=NEAR_SHADOWS,
        help="--il hybrid with indirect shadows: trace each of the kernel's VPLs (all), one "
             "segment per G×G group of them (mergeG; -splitP: texel by texel where a group "
             "spans more than P %% of its distance) or one in S (strideS) (default %(default)s)")
    #: grid cells per axis N (N³ cells); None: automatic. The triangle-list grid takes
    #: N ≈ 1.5·∛(blocker triangles), 8…128 (8…32 on a CPU adapter such as lavapipe), where a
    #: segment's cell steps and triangle tests cost about the same (passes/structures/base.py,
    #: auto_grid_size); the occupancy grid takes 64 on a GPU, 32 on a CPU adapter
    grid: int | None = setting(
        None, flag="--grid", metavar="N",
        help="indirect-shadow grid cells per axis (default: automatic, 1.5·∛(blocker triangles) within "
             "8…128, 8…32 on lavapipe; occupancy: 64, 32 on lavapipe)")
    #: blocked-IL resolution as a fraction of the output: ¼ as in the talk (the blocked IL is
    #: smooth, and segments are the frame's dominant cost)
    shadow_scale: float = setting(
        0.25, flag="--shadow-scale", choices=SHADOW_SCALES,
        help="blocked-IL resolution as a fraction of the image (default %(default)s)")
    #: node pool size of the grid's or the light map's lists to start from; None sizes it from
    #: the triangles' bounding boxes. It grows on overflow either way (tests force a tiny pool)
    node_capacity: int | None = None
    #: light map texels per side S (S×S, over the light's projection) for shadows="lightmap" and
    #: "lightmap-buckets"; None: 256 on a GPU (the RSM's default size), 128 on a CPU adapter
    lightmap_size: int | None = setting(
        None, flag="--lightmap-size", metavar="S",
        help="light-map texels per side for --shadows lightmap[-buckets] (default: 256 on a GPU, "
             "128 on lavapipe)")
    #: light-space depth buckets per light-map texel for shadows="lightmap-buckets" (1..16)
    lightmap_buckets: int = setting(
        4, flag="--lightmap-buckets", metavar="B",
        help="depth buckets per light-map texel for --shadows lightmap-buckets (default %(default)s)")
    #: shadows="occupancy": cells ignored at each end of a segment that starts (ends) inside the
    #: grid, so that the receiver's and the VPL's own surfaces do not block it (0 blocks nearly
    #: everything: the first cell always holds the receiver's surface)
    occupancy_skip: int = setting(
        1, flag="--occupancy-skip", metavar="K",
        help="--shadows occupancy: grid cells ignored at each end of a segment (default %(default)s)")
    #: shadows="bvh": refit the boxes on the last full build's hierarchy while the triangle set is
    #: unchanged (meshes only move), instead of rebuilding every frame (cheaper; the tree then
    #: fits moved geometry less tightly, so the trace may slow down)
    bvh_refit: bool = setting(
        False, flag="--bvh-refit",
        help="--shadows bvh: refit the last build's boxes while only transforms change, instead "
             "of rebuilding (default %(default)s)")
    #: world-space shadow structures (the grid, the BVH): "on-change" builds one only when the
    #: blocker geometry changed since the last build recorded (a mesh moved, the mesh list, the
    #: blockers or the grid changed, the pool grew), else the frame traces the last one; "every-
    #: frame" builds each frame (benchmarks of the build). On the H100 a static frame spent
    #: 0.19–0.29 ms (Cornell, grid) and 1.31 ms (atrium@1M, BVH) rebuilding what it had.
    #: Light-space maps follow their light and are built every frame either way
    structure_builds: str = setting(
        "on-change", flag="--structure-builds", choices=STRUCTURE_BUILDS,
        help="world-space shadow structures: build only when the blocker geometry changed, or "
             "every frame (default %(default)s)")
    #: direct-light shadows: "auto", "map" or "traced" (DIRECT_SHADOW_MODES); traced shadows are cast by
    #: the shadow_blockers (None: every mesh), through the same BVH as shadows="bvh" (built once
    #: per frame when both are on)
    direct_shadows: str = setting(
        "auto", flag="--direct-shadows", choices=DIRECT_SHADOW_MODES,
        help="direct-light shadows: one segment per pixel to the light through the BVH (exact, "
             "hard) when the indirect shadows use it, else the RSM depth as a PCF shadow map "
             "(auto); always the map; always traced (default %(default)s)")
    #: shadows="proxies": the primitive each blocker mesh casts its indirect shadow through,
    #: "boxes" (oriented bounding boxes) or "ellipsoids" (fitted to the vertices' second moments)
    shadow_proxies: str = setting(
        "boxes", flag="--shadow-proxies", choices=PROXY_KINDS,
        help="--shadows proxies: each mesh shadows through its fitted oriented box or ellipsoid "
             "(default %(default)s)")
    #: names of the meshes that cast indirect shadows (only they are inserted and traced, and the
    #: grid box fits them); None: every mesh
    shadow_blockers: tuple[str, ...] | None = setting(
        None, flag="--shadow-blockers", metavar="MESH[,MESH...]", parse=_names,
        help="only these meshes cast indirect shadows (default: all)")
    #: weight α of the reprojected history in the net indirect irradiance, 0 = off. The kernel
    #: gather flickers as the light moves; α = 0.8 lowers that noise to ~47 % at the price of
    #: lag (old light fades as α^frames). History resets when settings, size or scene change.
    temporal: float = setting(
        0.0, flag="--temporal", metavar="ALPHA",
        help="weight of the reprojected history in the indirect light, 0 = off; 0.8 cuts the "
             "kernel's flicker under a moving light (default %(default)s)")
    #: the light budget: how many of the frame's lights (in scene order; a point light counts
    #: once for its six faces; the emissive meshes once, last) cast indirect light (RSM, VPLs,
    #: IL, blocked IL); the others are lit directly only (emissive meshes beyond it are seen
    #: but light nothing), and the renderer warns once naming them. None: every light. Each
    #: IL light costs about one single-light frame above the G-buffer.
    max_il_lights: int | None = setting(
        None, flag="--max-il-lights", metavar="N",
        help="at most N lights cast indirect light (the emissive meshes count as the last "
             "light); the others are lit directly only (default: every light)")
    #: the shadow budget: how many of the frame's lights (in scene order; a point light counts
    #: once for its six faces; the emissive meshes once, last) have a direct shadow map (or
    #: traced direct shadows) and indirect shadows; the others are lit directly without a
    #: shadow, and their indirect light (within max_il_lights) is not shadowed. Their shadow
    #: map is never rasterised (depth-only raster: ~0.15 ms a 1024² map on the H100 at worst,
    #: six for a point light) and their blocked IL never traced. At least 1: the first light
    #: always gets everything. None: every light.
    max_shadowed_lights: int | None = setting(
        None, flag="--max-shadowed-lights", metavar="N",
        help="at most N lights have direct shadows and indirect shadows (the emissive meshes "
             "count as the last light); the others are lit without shadows (default: every "
             "light)")
    #: several lights, il="hybrid" with indirect shadows: "shared" traces about one light's
    #: segments for the whole frame, each light view thinning its weak far VPLs and kernel
    #: units by the inverse of its share of the lights' power (lights/trace_budget.py); "per-light"
    #: traces each view as if it were alone. Lavapipe 128², grid, against every VPL traced:
    #: cornell4 114,793 segments (0.37× per-light's) at indirect rel. RMSE 0.0205 (per-light
    #: 0.0073), a point light alone 0.46× at 0.0128 (0.0028); the time saved is a GPU's to say
    #: (benchmarks/light_cost.py --trace-budget shared,per-light)
    trace_budget: str = setting(
        "shared", flag="--trace-budget", choices=TRACE_BUDGETS,
        help="several lights with --il hybrid and indirect shadows: share one light's trace "
             "among the light views by their power (shared), or trace each as if alone "
             "(per-light) (default %(default)s)")
    #: VPLs sampled on the emissive meshes (area-weighted, stratified, fixed seed), which light
    #: the scene as one more light view: every VPL gathered for every receiver and traced for
    #: indirect shadows (lights/emissive.py); 0 = emitters are only seen, not lit from. 256 (16², the
    #: far field's count): under a 0.6 m square lamp 0.6 m up (tests/test_emissive_vpls.py)
    #: the VPL sum's rel. RMSE against the form-factor integral is 2.2 % at 16, 0.7 % at 64,
    #: 0.16 % at 256, 0.04 % at 1024; the frame's floor, upsampling included, 1.2 % at 256.
    #: Each VPL costs every IL pixel one evaluation (and one traced segment with shadows on)
    emissive_vpls: int = setting(
        256, flag="--emissive-vpls", metavar="N",
        help="VPLs on the emissive meshes, which light the scene (0: emitters only seen; "
             "default %(default)s)")
    #: indirect bounces: 1 (the RSM's one bounce) or 2, which adds a second bounce gathered
    #: from the camera's own view (passes/bounce2.py, docs/PIPELINE.md "A second bounce"): the
    #: visible surfaces re-emit their shadowed first-bounce light as secondary VPLs. 1 by default:
    #: the images stay bit-identical to before, and the second bounce misses what the camera
    #: does not see (docs/FIDELITY.md measures both against the path tracer's two bounces)
    bounces: int = setting(1, flag="--bounces", metavar="N",
                           help="indirect bounces, 1 or 2: 2 adds a second bounce from the "
                                "surfaces the camera sees (default %(default)s)")
    #: bounces=2: the screen is cut into G×G tiles, each up to two secondary VPLs (one per
    #: orientation group of its pixels, as the far field's clusters), gathered at every
    #: ¼-res pixel: 2G² VPLs. 32: Cornell two-bounce figures in docs/FIDELITY.md
    bounce2_grid: int = setting(
        32, flag="--bounce2-grid", metavar="G",
        help="--bounces 2: screen tiles per side G, each up to two secondary VPLs (default "
             "%(default)s)")
    #: the emissive view's blocked-IL resolution, as shadow_scale for the lights' (None: the
    #: same). The emitters' light is direct light of area lights, whose shadows are sharper
    #: than the IL's: in cornell_lamp against Mitsuba (docs/FIDELITY.md) ¼ leaves a rel. RMSE of
    #: 0.0425, ½ 0.0203, 1 0.0088, at 4× and 16× the ¼ trace's segments (emissive_vpls a pixel)
    emissive_shadow_scale: float | None = setting(
        None, flag="--emissive-shadow-scale", choices=SHADOW_SCALES,
        help="the emissive meshes' blocked-IL resolution as a fraction of the image; their "
             "shadows are sharper than the IL's (default: --shadow-scale's)")
    #: fill every compute output with NaN before each frame, so unwritten texels show up (tests)
    poison: bool = False

    def __post_init__(self):
        self._plain_numbers()
        self.validate()

    def __setattr__(self, name, value):
        """Settings are read-only once made and validated: a renderer keeps what it built from
        them (passes, pipelines, textures) by the settings object, so `renderer.settings.kernel
        = 5` went unvalidated and unseen (a KeyError from the pass cache; rsm_size = 5000000
        a wgpu validation error; exposure = nan a black image without a word). __init__ sets
        each field once; a field set already, or a name that is no field, is refused (no flag
        of our own in the instance's __dict__: vars(settings) stays the settings)."""
        if name in self.__dict__ or name not in self.__dataclass_fields__:
            raise SettingsError(
                f"RenderSettings are read-only: renderer.configure({name}={value!r}) changes a "
                f"renderer's settings (settings.replace({name}=...) makes new ones)")
        object.__setattr__(self, name, value)

    def _plain_numbers(self):
        """numpy scalars as Python ints and floats: sizes taken from an array's shape are
        np.int64, and "width must be an integer, got np.int64(32)" refused an integer (bools
        stay what they are, for validate to refuse where a number is wanted). A float setting
        given an integer is that float: exposure=1 and exposure=1.0 are one setting, and a
        batch spec's `"exposure": 1` gave its jobs other keys than `1.0` (another spec's)."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None or isinstance(v, (bool, str)) or type(v) is float:
                continue
            if f.name in FLOAT_SETTINGS and isinstance(v, numbers.Integral) and abs(int(v)) < 10 ** 308:
                object.__setattr__(self, f.name, float(v))  # (beyond: validate refuses it)
            elif type(v) is int:
                continue
            elif isinstance(v, numbers.Integral):
                object.__setattr__(self, f.name, int(v))  # (past the read-only __setattr__)
            elif isinstance(v, numbers.Real) and f.name not in _BOOLS:
                object.__setattr__(self, f.name, float(v))

    @classmethod
    def create(cls, **values) -> RenderSettings:
        """RenderSettings(**values), an unknown name a SettingsError as in replace() (the
        dataclass's own TypeError named neither the known settings nor a near one)."""
        unknown_settings(values)
        return cls(**values)

    def replace(self, **changes) -> RenderSettings:
        unknown_settings(changes)
        return dataclasses.replace(self, **changes)

    def validate(self):
        def choice(name, options):
            value = getattr(self, name)
            # True == 1.0: shadow_scale=True passed as the choice 1.0 (bools are no numbers here)
            if value not in options or isinstance(value, bool) and bool not in map(type, options):
                # the command line's choices say "did you mean", so does Renderer(il="kernal")
                texts = {str(o): o for o in options}
                near = (difflib.get_close_matches(value.lower(), list(texts), n=1, cutoff=0.7)
                        if isinstance(value, str) else [])
                # il_scale="0.5": the choice is the number (it said "did you mean '0.5'?")
                hint = ("" if not near else f" (did you mean {near[0]!r}?)"
                        if isinstance(texts[near[0]], str) else f" (give the number {texts[near[0]]!r}, not the text)")
                raise SettingsError(f"{name} must be one of {list(options)}, got {value!r}{hint}")

        for name in ("width", "height", "rsm_size", "kernel", "pcf_radius", "vpl_level",
                     "far_vpls", "emissive_vpls", "far_shadow_stride", "bounces", "bounce2_grid"):
            v = getattr(self, name)
            if name == "vpl_level" and v is None:
                continue
            if not isinstance(v, int) or isinstance(v, bool):
                raise SettingsError(f"{name} must be an integer, got {v!r}")
        for name in ("exposure", "d_min"):  # a string met the range checks' `<=` that follow
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                raise SettingsError(f"{name} must be a number, got {v!r}")
        if self.width < 1 or self.height < 1:
            raise SettingsError(f"image size must be at least 1×1, got {self.width}×{self.height}")
        for f in dataclasses.fields(self):  # every setting declared with its choices
            optional = f.default is None and getattr(self, f.name) is None  # None: "the same as"
            if f.metadata.get("choices") is not None and not optional:
                choice(f.name, choices(f.name))
        if self.rsm_size < 8:
            raise SettingsError(f"rsm_size must be at least 8, got {self.rsm_size}")
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise SettingsError(f"kernel size K must be odd and ≥ 1, got {self.kernel}")
        if self.kernel > self.rsm_size:
            raise SettingsError(f"kernel size K={self.kernel} exceeds the RSM size {self.rsm_size}")
        if self.vpl_map_level < 0 or self.rsm_size % (1 << self.vpl_map_level):
            if self.vpl_level is None:  # the default level: name rsm_size, which the user set
                raise SettingsError(f"rsm_size {self.rsm_size} must be a multiple of "
                                    f"{1 << self.vpl_map_level} (the VPL map merges "
                                    f"{1 << self.vpl_map_level}² RSM texels at vpl_level "
                                    f"{self.vpl_map_level}, its default here)")
            raise SettingsError(f"vpl_level {self.vpl_map_level} must be ≥ 0 and 2^level must divide "
                                f"rsm_size {self.rsm_size}")
        if self.gather.kernel_based and self.kernel > self.vpl_size:
            raise SettingsError(
                f"kernel size K={self.kernel} exceeds the VPL map ({self.vpl_size}² texels = "
                f"rsm_size {self.rsm_size} / 2^vpl_level {self.vpl_map_level}); lower vpl_level or K")
        if self.bounces not in (1, 2) or isinstance(self.bounces, bool):
            raise SettingsError(f"bounces must be 1 or 2 (2 adds a second indirect bounce from "
                                f"the camera's view), got {self.bounces!r}")
        if not 1 <= self.bounce2_grid <= 64:
            raise SettingsError(f"bounce2_grid must be in 1..64 (screen tiles per side), got "
                                f"{self.bounce2_grid}")
        tile = -(-self.width // self.bounce2_grid) * -(-self.height // self.bounce2_grid)
        if self.bounces == 2 and self.gather.gathers and tile > BOUNCE2_MAX_TILE:
            raise SettingsError(f"bounce2_grid {self.bounce2_grid} makes {tile}-pixel tiles of a "
                                f"{self.width}×{self.height} image (at most "
                                f"{BOUNCE2_MAX_TILE}): raise it")
        if not 1 <= self.far_shadow_stride <= 64:
            raise SettingsError(f"far_shadow_stride must be in 1..64, got {self.far_shadow_stride}")
        if not 1 <= self.far_vpls <= 128 or self.far_vpls & (self.far_vpls - 1):
            raise SettingsError(f"far_vpls must be a power of two in 1..128, got {self.far_vpls}")
        if not 0 <= self.emissive_vpls <= 16384:
            raise SettingsError(f"emissive_vpls must be in 0..16384 (128²), got {self.emissive_vpls}")
        if not 0 <= self.pcf_radius <= 4:
            raise SettingsError(f"pcf_radius must be in 0..4, got {self.pcf_radius}")
        if not 0 <= self.d_min <= MAX_D_MIN:  # (NaN too; 1000 was "must be ≥ 0 metres")
            raise SettingsError(f"d_min must be in [0, {MAX_D_MIN:g}] metres, got {self.d_min}")
        if not (isinstance(self.temporal, (int, float)) and 0 <= self.temporal < 1):
            raise SettingsError(f"temporal (history weight) must be in [0, 1), got {self.temporal!r}")
        for name, why in (("max_il_lights", "il='off' for none"),
                          ("max_shadowed_lights", "the first light is always shadowed")):
            v = getattr(self, name)  # the light budgets: None (every light) or a count ≥ 1
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 1):
                raise SettingsError(f"{name} must be an integer ≥ 1 ({why}), got {v!r}")
        if not -40 <= self.exposure <= 40:
            raise SettingsError(f"exposure must be within ±40 EV, got {self.exposure}")
        for name, low, high in (("grid", 1, 1024), ("node_capacity", 1, 1 << 32),
                                ("lightmap_size", 8, 2048), ("shadow_map_size", 16, 16384)):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or not low <= v <= high):
                raise SettingsError(f"{name} must be None or an integer in {low}..{high}, got {v!r}")
        for name, low, high in (("lightmap_buckets", 1, 16), ("occupancy_skip", 0, 16)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not low <= v <= high:
                raise SettingsError(f"{name} must be an integer in {low}..{high}, got {v!r}")
        for name in sorted(_BOOLS):
            if not isinstance(getattr(self, name), bool):
                raise SettingsError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.shadow_blockers is not None and (
                isinstance(self.shadow_blockers, str) or not self.shadow_blockers
                or not all(isinstance(b, str) for b in self.shadow_blockers)):
            raise SettingsError("shadow_blockers must be None or a non-empty list of mesh names, "
                                f"got {self.shadow_blockers!r}")
        if self.shadow_blockers is not None and not all(self.shadow_blockers):
            # --shadow-blockers floor, (a stray comma) was "shadow_blockers ['floor', ''] are not
            # meshes of scene ...", after the scene was loaded: no mesh is named ""
            raise SettingsError(f"shadow_blockers has an empty mesh name, {self.shadow_blockers!r}: "
                                "name each mesh (--shadow-blockers A,B: no stray comma)")

    @property
    def shadow_size(self) -> tuple[int, int]:
        """Blocked-IL resolution (the same rounding as il_size)."""
        step = round(1 / self.shadow_scale)
        return (-(-self.width // step), -(-self.height // step))

    @property
    def emissive_shadow_size(self) -> tuple[int, int]:
        """The emissive view's blocked-IL resolution (emissive_shadow_scale, else shadow_size)."""
        if self.emissive_shadow_scale is None:
            return self.shadow_size
        step = round(1 / self.emissive_shadow_scale)
        return (-(-self.width // step), -(-self.height // step))

    @property
    def gather(self) -> Gather:
        """The `il` mode's entry in the gather registry (frame/gathers.py): what it gathers."""
        return GATHERS[self.il]

    @property
    def far_size(self) -> int:
        """il="hybrid": the far field's coarse VPLs per side, far_vpls or the VPL map's side."""
        return min(self.far_vpls, self.vpl_size)

    @property
    def vpl_map_level(self) -> int:
        """L of the VPL map the kernel gathers: vpl_level, or by default 1 for il="hybrid" with
        rsm_size ≥ 256 and 2 otherwise (vpl_level says why)."""
        if self.vpl_level is not None:
            return self.vpl_level
        return 1 if self.gather.far_field and self.rsm_size >= 256 else 2

    @property
    def vpl_size(self) -> int:
        return self.rsm_size >> self.vpl_map_level

    @property
    def il_size(self) -> tuple[int, int]:
        step = round(1 / self.il_scale)
        return (-(-self.width // step), -(-self.height // step))


#: the settings that are True or False
_BOOLS = frozenset({"bvh_refit", "poison"})
#: the settings that are floats (or None): an integer given is made that float
FLOAT_SETTINGS = frozenset(f.name for f in dataclasses.fields(RenderSettings)
                    if str(f.type).split(" |")[0] == "float")


def unknown_settings(names) -> None:
    """A SettingsError naming the names that are no setting, a near one of each, and the known."""
    known = [f.name for f in fields()]
    unknown = sorted(set(names) - set(known))
    if unknown:
        near = {n: difflib.get_close_matches(n, known, n=1) for n in unknown}
        hint = "".join(f" ({n!r}: did you mean {m[0]!r}?)" for n, m in near.items() if m)
        raise SettingsError(f"unknown setting(s) {unknown}{hint}; known: {known}")


def fields() -> tuple[dataclasses.Field, ...]:
    """RenderSettings' fields, each with its metadata (help, flag, choices, metavar, parse)."""
    return dataclasses.fields(RenderSettings)


def field(name: str) -> dataclasses.Field:
    """The RenderSettings field `name` (SettingsError naming the known ones if there is none)."""
    for f in fields():
        if f.name == name:
            return f
    raise SettingsError(f"unknown setting {name!r}; known: {[f.name for f in fields()]}")


def choices(name: str) -> tuple | None:
    """The values setting `name` allows (now, for choices given as a function), or None if it is
    not a choice among fixed values."""
    allowed = field(name).metadata.get("choices")
    return tuple(allowed()) if callable(allowed) else allowed


def checked_settings() -> property:
    """A renderer's `settings` attribute, whose assignment (`renderer.settings = s.replace(...)`,
    as natural as configure()) goes through the owner's `_check_limits`, as configure() and
    resize() do: assigned, a RenderSettings skipped the GPU's limits and the memory budget
    (a 20000² frame went on to allocate), and anything else (None, a dict) failed deep in the
    next frame. The same object again costs no check (a frame loop's re-render sets and
    restores it); assigned between another thread's frames, as configure() is. Read through
    a C getter (operator.attrgetter): a frame reads it ~16 times, and a Python-level getter
    cost ~1 µs a read on the lavapipe machine."""
    import contextlib
    import operator

    def assign(obj, value):
        if not isinstance(value, RenderSettings):
            raise SettingsError(f"settings must be a RenderSettings, got {type(value).__name__}: "
                                "change them with renderer.configure(name=value, ...) or "
                                "renderer.resize(width, height)")
        with obj.__dict__.get("lock") or contextlib.nullcontext():  # (core.threads.serialized)
            if value is not obj.__dict__.get("_settings"):
                obj._check_limits(value)
            obj._settings = value

    return property(operator.attrgetter("_settings"), assign,
                    doc="The renderer's RenderSettings (frozen; assigned: checked)")
