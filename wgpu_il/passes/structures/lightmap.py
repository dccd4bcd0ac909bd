"""Shadow structures "lightmap" and "lightmap-buckets" (pass 5): an S×S map over the light's
projection whose texels hold linked lists of every blocker triangle whose projection touches
them (docs/PIPELINE.md "Alternative structure: 2D light-space list map"), optionally split per texel
into B light-space depth buckets; the blocked-IL pass walks each segment's projection through it
(structures/lightmap.wgsl).

Buffers, as the grid's: `head` (S·S·B texel lists, then the near list; atomic u32 cleared to
LIST_END), `nodes` ({triangle, next}), a `state` block (node counter, overflow bits, big-triangle
count, rows), a big-triangle queue and the packed blocker vertices the trace reads. Overflow is
never silent: `check()` grows the pool to 1.25× what the frame needed (the renderer rebuilds)
or raises PoolOverflowError past the device's storage-buffer binding limit.

Geometry of the map (lightmap_build.wgsl has the details):

- texel (i, j) covers NDC x ∈ [2i/S − 1, 2(i+1)/S − 1], y ∈ [1 − 2(j+1)/S, 1 − 2j/S] of the
  light's clip_from_world (the RSM's projection); border texels extend to infinity outwards;
- a spot light's near region, clip w < `w_near` (NEAR_FRACTION of the scene's diagonal in front
  of the light's plane, and everything behind it), is not projected: triangles reaching into it
  are also put on one extra list that segments reaching into it test in full;
- depth for the buckets is clip w (spot: metres along the axis) or clip z (directional), both
  linear in world space; buckets split the blockers' depth range in front of the near region
  uniformly (LOG_BUCKETS). A triangle goes into the buckets of its plane's depth range over each
  texel it touches (not its whole range), so a floor seen from above sits in one bucket per
  texel and a segment passing above it skips it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import DeviceLimitError
from ...gpu import resources as g
from ...gpu.bindings import Storage, Uniform
from ...gpu.layouts import GRID_PARAMS, LIGHTMAP_PARAMS
from .base import (
    LIST_CHUNK,
    NODE_BYTES,
    STORAGE_RW,
    ListStructureBuild,
    blocker_bounds,
    blocker_ranges,
    scene_offset,
)
from .grid import TRACE_BINDINGS as GRID_TRACE_BINDINGS

#: triangles whose texel bounds hold more texels than this go one texel row per invocation
BIG_TEXELS = 64
#: the near region's depth (spot lights). Projection magnifies f32 rounding by 1/w near the
#: light: a point's clip coordinates carry an absolute error err_clip (f32 ulps of the scene's
#: coordinates), i.e. err_clip·S/w texels at depth w. The near region ends where that is
#: PAD_TARGET/PAD_ULPS texels, so the footprint padding is PAD_TARGET there and less beyond —
#: at most NEAR_FRACTION of the scene's diagonal (Cornell box, S = 128: 1.3 cm, holding only the
#: ceiling and the walls' top, which cross the light's plane and are on the near list anyway)
PAD_TARGET = 0.01
NEAR_FRACTION = 0.02
#: the near region's overlap margin, as a fraction of its depth: triangles within it of the
#: boundary are both on the near list and in the map, so rounding cannot lose a hit between them
NEAR_MARGIN = 1e-3
#: footprint padding: at least this many texels, and PAD_ULPS × the f32 rounding of a projected
#: point at the near region's depth (see LightmapSetup.texel_pad)
PAD_MIN = 1e-3
PAD_ULPS = 8.0
#: bucket-range padding in buckets (depths carry f32 rounding of ~1e-7 of the scene)
BUCKET_PAD = 1e-3
#: log-spaced buckets in w for spot lights (the GPU code supports both). Measured, mean triangle
#: tests per surface-to-surface segment at S = 128, B = 4 (tests/test_lightmap.surface_segments,
#: 20,000 segments): occluder 10.9 log / 11.4 uniform, Cornell 7.1 / 6.4, atrium:1 138 / 126;
#: B = 8: 10.6 / 10.5, 6.6 / 5.8, 74 / 66. Uniform is as good or better: the default
LOG_BUCKETS = False
F32_EPS = float(np.finfo(np.float32).eps)


@dataclass
class LightmapSetup:
    """What one light-map build covers; resolved by `LightmapPass.prepare` (or built directly)."""
    size: int                 # S, texels per side
    buckets: int              # B, depth buckets per texel (1: plain light map)
    clip: np.ndarray          # (4, 4) the light's clip_from_world, as the GPU sees it (f32)
    near_on: bool             # spot light: a near region exists
    w_near: float             # clip w where the near region ends (m)
    near_margin: float        # overlap margin of the near region (m)
    depth: np.ndarray         # (4,) depth(p) = depth[:3]·p + depth[3]
    depth0: float             # bucket coordinate 0: depth (log depth when log_buckets)
    bucket_scale: float       # buckets per depth unit (per unit of log depth)
    texel_pad: float          # footprint padding (texels)
    ranges: np.ndarray        # (R, 2) uint32 blocker triangle ranges
    offset: float             # endpoint lift in metres
    triangles: int            # blocker triangle count
    estimate: int = 0         # node count estimate
    log_buckets: bool = False  # buckets log-spaced in depth (spot lights)

    @property
    def lists(self) -> int:
        """Texel lists plus the near list."""
        return self.size * self.size * self.buckets + 1


def map_setup(clip, light_is_spot: bool, size: int, buckets: int, corners: np.ndarray,
              ranges: np.ndarray, offset: float, triangles: int) -> LightmapSetup:
    """The map's parameters for a light projection `clip` and the blockers' box `corners` (8, 3):
    near region, depth buckets over the blockers' depth range, and the texel padding."""
    clip = np.asarray(clip, np.float32).astype(np.float64)  # exactly what the GPU multiplies by
    corners = np.asarray(corners, np.float64)
    diagonal = float(np.linalg.norm(corners.max(0) - corners.min(0)))
    h = np.c_[corners, np.ones(len(corners))]
    # absolute f32 rounding scale of the clip coordinates x, y, w over the box
    err_clip = F32_EPS * float(np.abs(h[:, None, :] * clip[[0, 1, 3]][None]).sum(-1).max())
    if light_is_spot:
        w_near = min(PAD_ULPS * err_clip * size / PAD_TARGET, NEAR_FRACTION * diagonal)
        w_near = max(w_near, 1e-6 * diagonal, 1e-9)
        depth = clip[3].copy()  # clip w: metres along the light's axis
        w_ref = w_near
    else:
        w_near = 0.0
        depth = clip[2].copy()  # orthographic clip z: linear in depth
        w_ref = 1.0
    margin = NEAR_MARGIN * w_near
    texel_pad = max(PAD_MIN, PAD_ULPS * err_clip * size / w_ref)
    d = h @ depth
    lo, hi = float(d.min()), float(d.max())
    if light_is_spot:
        lo = max(lo, w_near - margin)  # the buckets cover only the part in front of the near region
    if light_is_spot and LOG_BUCKETS:  # log-spaced over [w0, w1]
        hi = max(hi, lo * (1 + 1e-6))
        depth0, scale = math.log(lo), buckets / math.log(hi / lo)
    else:
        span = max(hi - lo, 1e-6 * max(abs(hi), 1.0))
        depth0, scale = lo, buckets / span
    return LightmapSetup(size, buckets, clip, light_is_spot, w_near, margin, depth, depth0,
                         scale, texel_pad, ranges, offset, triangles,
                         log_buckets=light_is_spot and LOG_BUCKETS)


def clip_footprints(points: np.ndarray, triangles: np.ndarray, setup: LightmapSetup):
    """Projected footprints (numpy, float64), for the pool estimate: per triangle the polygon of
    its part with w ≥ w_near − margin in texel coordinates (T, 4, 2), its vertex count (T,)
    (0: wholly in the near region), near flags (T,) and depth ranges (T, 2)."""
    v = np.asarray(points, np.float64)[np.asarray(triangles)]  # (T, 3, 3)
    h = np.concatenate([v, np.ones(v.shape[:2] + (1,))], -1)
    c = h @ setup.clip.T  # (T, 3, 4)
    xyw = c[..., [0, 1, 3]]
    depth = h @ setup.depth  # (T, 3)
    t = len(v)
    poly = np.zeros((t, 4, 3))
    pdepth = np.zeros((t, 4))
    count = np.zeros(t, np.int64)
    if setup.near_on:
        w_clip = setup.w_near - setup.near_margin
        near = xyw[..., 2].min(1) < setup.w_near + setup.near_margin
        for k in range(3):
            a, b = xyw[:, k], xyw[:, (k + 1) % 3]
            da, db = depth[:, k], depth[:, (k + 1) % 3]
            a_in, b_in = a[:, 2] >= w_clip, b[:, 2] >= w_clip
            rows = np.nonzero(a_in)[0]
            poly[rows, count[rows]] = a[rows]
            pdepth[rows, count[rows]] = da[rows]
            count[rows] += 1
            rows = np.nonzero(a_in != b_in)[0]
            s = (w_clip - a[rows, 2]) / (b[rows, 2] - a[rows, 2])
            poly[rows, count[rows]] = a[rows] + s[:, None] * (b[rows] - a[rows])
            pdepth[rows, count[rows]] = da[rows] + s * (db[rows] - da[rows])
            count[rows] += 1
    else:
        near = np.zeros(t, bool)
        poly[:, :3], pdepth[:, :3], count[:] = xyw, depth, 3
    three = count == 3
    poly[three, 3], pdepth[three, 3] = poly[three, 0], pdepth[three, 0]
    w = np.where(count[:, None] > 0, poly[..., 2], 1.0)
    w = np.where(np.arange(4)[None] < np.maximum(count, 1)[:, None], w, w[:, :1])
    ndc = poly[..., :2] / w[..., None]
    uv = np.stack([ndc[..., 0] * 0.5 + 0.5, 0.5 - ndc[..., 1] * 0.5], -1) * setup.size
    valid = np.arange(4)[None] < count[:, None]
    d_lo = np.where(valid, pdepth, np.inf).min(1)
    d_hi = np.where(valid, pdepth, -np.inf).max(1)
    return uv, count, near, np.stack([d_lo, d_hi], -1)


def bucket_coord(setup: LightmapSetup, d):
    """Depth → bucket coordinate (bucket k covers [k, k + 1)), unclamped, unpadded."""
    d = np.asarray(d, np.float64)
    if setup.log_buckets:
        d = np.log(np.maximum(d, 1e-30))
    return (d - setup.depth0) * setup.bucket_scale


def bucket_range(setup: LightmapSetup, d_lo, d_hi):
    """Buckets of the depth range [d_lo, d_hi], padded and clamped as the GPU does."""
    top = setup.buckets - 1
    a = np.floor(bucket_coord(setup, d_lo) - BUCKET_PAD)
    b = np.floor(bucket_coord(setup, d_hi) + BUCKET_PAD)
    return np.clip(a, 0, top).astype(np.int64), np.clip(b, 0, top).astype(np.int64)


def estimate_nodes(points, triangles, setup: LightmapSetup) -> int:
    """Σ over triangles of (texels of the padded footprint bounds × buckets spanned), plus the
    near list: an upper bound on the nodes the build inserts."""
    if len(triangles) == 0:
        return 0
    uv, count, near, depth = clip_footprints(points, triangles, setup)
    s = setup.size
    inside = count > 0
    valid = np.arange(4)[None] < count[:, None]
    lo = np.where(valid[..., None], uv, np.inf).min(1)
    hi = np.where(valid[..., None], uv, -np.inf).max(1)
    lo = np.clip(np.floor(np.where(inside[:, None], lo, 0) - setup.texel_pad), 0, s - 1)
    hi = np.clip(np.floor(np.where(inside[:, None], hi, 0) + setup.texel_pad), 0, s - 1)
    texels = np.prod(hi - lo + 1, axis=1)
    b_lo, b_hi = bucket_range(setup, np.where(inside, depth[:, 0], 0), np.where(inside, depth[:, 1], 0))
    return int((texels * (b_hi - b_lo + 1) * inside).sum() + near.sum())


#: the build's bindings (lightmap_build.wgsl)
BUILD_BINDINGS = (Uniform("lightmap", LIGHTMAP_PARAMS), Storage("positions", "array<f32>"),
                  Storage("indices", "array<u32>"), Storage("blocker_ranges", "array<vec2u>"),
                  Storage("head", "array<atomic<u32>>", rw=True),
                  Storage("nodes", "array<vec2u>", rw=True),
                  Storage("state", "array<atomic<u32>, 4>", rw=True),
                  Storage("big", "array<u32>", rw=True), Storage("packed", "array<vec4f>", rw=True))
#: what the light map's trace reads (structures/lightmap.wgsl): the grid's list bindings
#: (grid_head etc. hold the map's lists) plus the map's parameters
TRACE_BINDINGS = GRID_TRACE_BINDINGS + (Uniform("lightmap", LIGHTMAP_PARAMS),)


class LightmapPass(ListStructureBuild):
    """shadows="lightmap": one list per texel (B = 1)."""

    mode = "lightmap"
    light_space = True
    name = "lightmap_build"
    label = "lightmap"
    trace_shader = "structures/lightmap.wgsl"
    trace_bindings = TRACE_BINDINGS
    build_bindings = BUILD_BINDINGS
    debug_buffer = "lightmap.occupancy"  # S×S [y, x] uint32: list entries per texel, all buckets
    loop_advice = ("Use a finer lightmap_size, shadows='lightmap-buckets' or 'grid', "
                   "or fewer shadow_blockers")

    def __init__(self, gpu, storage_limit: int | None = None, big_texels: int = BIG_TEXELS,
                 pipelines=None):
        super().__init__(gpu, "lightmap_build.wgsl", storage_limit, pipelines,
                         BIG_TEXELS=big_texels)
        self.big_texels = big_texels
        #: GridParams of the shared segment code (endpoint lift, blocker ranges, list-walk bound)
        self.params = g.uniform_buffer(self.device, GRID_PARAMS, "lightmap grid params")
        self.map_params = g.uniform_buffer(self.device, LIGHTMAP_PARAMS, "lightmap params")
        #: big-triangle queue: one slot per blocker triangle, at most BIG_CAPACITY (configure)
        self._size_big_queue(1)
        self._structure_key = None

    def for_another_view(self) -> LightmapPass:
        """The map of one more light view (a second light, a point light's next cube face): its
        own head, pool, state block and uniforms (each view's clip_from_world), these pipelines."""
        return type(self)(self.gpu, self.storage_limit, self.big_texels, self.pipelines)

    @staticmethod
    def stats_over_views(structures) -> dict:
        """View 0's stats; node counts, pool capacities and pool growths summed over the views
        (`lightmap_views` of them)."""
        stats = structures[0].stats()
        if len(structures) > 1:
            each = [s.stats() for s in structures]
            for key in ("lightmap_nodes", "lightmap_capacity", "lightmap_rebuilds"):
                stats[key] = sum(e[key] for e in each)
        stats["lightmap_views"] = len(structures)
        return stats

    # -- configuration ---------------------------------------------------------------------------

    @staticmethod
    def map_size(settings, cpu: bool) -> int:
        """S: the `lightmap_size` setting, or 256 on a GPU / 128 on a CPU adapter (lavapipe)."""
        if settings.lightmap_size is not None:
            return settings.lightmap_size
        return 128 if cpu else 256

    def buckets(self, settings) -> int:
        return 1

    def prepare_frame(self, ctx):
        s = ctx.settings
        self.prepare(ctx.scene, ctx.gpu_scene, self.map_size(s, ctx.cpu), self.buckets(s),
                     ctx.projection, ctx.projection.perspective, s.shadow_blockers,
                     s.node_capacity)

    def prepare(self, scene, gpu_scene, size: int, buckets: int, projection, light_is_spot: bool,
                blockers=None, node_capacity: int | None = None):
        """Resolve the map for this frame's light and geometry (the light may move every frame:
        the near region, buckets and padding follow it; the pool estimate follows the mesh list)."""
        chosen = None if blockers is None else tuple(blockers)
        ranges = blocker_ranges(scene, gpu_scene, blockers)
        box = blocker_bounds(scene, gpu_scene, chosen, ranges)
        corners = np.array([[x, y, z] for x in box[:, 0] for y in box[:, 1] for z in box[:, 2]])
        offset = scene_offset(gpu_scene)
        setup = map_setup(projection.clip_from_world, light_is_spot, size, buckets, corners,
                          ranges, offset, int(ranges[:, 1].sum()))
        structure = (id(gpu_scene), id(gpu_scene.indices), gpu_scene.triangle_count, size,
                     buckets, chosen, light_is_spot)
        if self.setup is not None and structure == self._structure_key:
            setup.estimate = self.setup.estimate
        else:
            tris = np.concatenate([gpu_scene.world_triangles[f:f + c] for f, c in ranges])
            setup.estimate = estimate_nodes(gpu_scene.world_positions, tris, setup)
        self.configure(gpu_scene.positions, gpu_scene.indices, setup)
        self._structure_key = structure
        self.reserve(node_capacity)

    def configure(self, positions, indices, setup: LightmapSetup):
        """Bind raw world-space geometry buffers (also used directly by the tests)."""
        s, b = setup.size, setup.buckets
        if not 1 <= s <= 2048 or not 1 <= b <= 16:
            raise DeviceLimitError(f"light map {s}² × {b} buckets out of range (S ≤ 2048, B ≤ 16)")
        # insert's loops: the blocker ranges, then ≤ BIG_TEXELS texels × (1 + B): below 65,535
        if len(setup.ranges) + self.big_texels * (1 + b) + 16 > 65535:
            raise DeviceLimitError(
                f"light map: {len(setup.ranges)} separate blocker ranges are too many for one "
                "build invocation's loop budget: name fewer, adjacent shadow_blockers")
        head_bytes = 4 * setup.lists
        if head_bytes > self.storage_limit:
            raise DeviceLimitError(
                f"light map {s}² × {b} buckets needs a {head_bytes >> 20} MiB head buffer, beyond "
                f"this GPU's {self.storage_limit >> 20} MiB storage binding limit: lower "
                "lightmap_size or lightmap_buckets")
        if self.head is None or self.head.size != head_bytes:
            self.head = self.device.create_buffer(label="lightmap head", size=head_bytes,
                                                  usage=STORAGE_RW)
        self._set_ranges(setup.ranges)
        self._set_packed(indices, "use fewer triangles or shadow_blockers")
        self._size_big_queue(setup.triangles)
        self._configured(positions, indices, setup)

    @property
    def generation(self):
        """Changes whenever a buffer the trace binds was replaced."""
        return (id(self.head), id(self.nodes), id(self.ranges), id(self.params), id(self.packed),
                id(self.map_params), *(id(b) for b in self._geometry))

    trace_generation = generation

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"grid": self.params, "lightmap": self.map_params, "grid_head": self.head,
                "grid_nodes": self.nodes, "grid_vertices": self.packed, "positions": positions,
                "indices": indices, "blocker_ranges": self.ranges}

    def write_params(self):
        s = self.setup
        outer = -(-self.capacity // LIST_CHUNK) + 1
        q = self.device.queue
        g.write_uniform(q, self.params, GRID_PARAMS.pack(
            origin=[0.0, 0.0, 0.0, s.offset], cell=[0.0] * 4, inv_cell=[0.0] * 4,
            dims=[0, self.capacity, s.triangles, 0], walk=[outer, len(s.ranges), self.big_capacity, 0]))
        g.write_uniform(q, self.map_params, LIGHTMAP_PARAMS.pack(
            clip_from_world=s.clip, dims=[s.size, s.buckets, self.capacity, s.triangles],
            walk=[outer, len(s.ranges), self.big_capacity, int(s.near_on)], depth=s.depth,
            buckets=[s.depth0, s.bucket_scale, BUCKET_PAD, float(s.log_buckets)],
            near=[s.w_near, s.near_margin, s.texel_pad, 0.0]))

    # -- the build -------------------------------------------------------------------------------

    def build_resources(self) -> dict:
        return {"lightmap": self.map_params, "head": self.head, "nodes": self.nodes,
                "packed": self.packed}

    @property
    def clear_items(self) -> int:
        return self.setup.lists  # the texel lists and the near list

    def check(self) -> bool:
        """After a frame: True when the map was complete. On node overflow grows the pool (the
        caller must then rebuild); raises PoolOverflowError when it cannot grow."""
        st = self.last_state = self.read_state()
        s = self.setup
        self._check_big_queue(st, "light map build",
                              f"{self.big_texels} texels of the {s.size}² map",
                              "lower lightmap_size or restrict `shadow_blockers`")
        return self._grow_on_overflow(st, lambda needed, limit_nodes: (
            f"light map build: {s.triangles} blocker triangles in a {s.size}² map with "
            f"{s.buckets} bucket(s) need {needed} list nodes ({needed * NODE_BYTES >> 20} MiB), "
            f"beyond this GPU's storage binding limit of {self.storage_limit} bytes "
            f"({limit_nodes} nodes; the pool held {self.capacity}): lower lightmap_size or "
            "lightmap_buckets, or restrict `shadow_blockers`"))

    # -- read-back -------------------------------------------------------------------------------

    def stats(self) -> dict:
        s = self.setup
        return dict(lightmap_nodes=self.last_state["nodes"], lightmap_capacity=self.capacity,
                    lightmap_rebuilds=self.rebuilds, lightmap_size=s.size,
                    lightmap_buckets=s.buckets, lightmap_texel_pad=s.texel_pad,
                    lightmap_near_depth=s.w_near)

    def debug_view(self) -> np.ndarray:
        return self.occupancy()

    def occupancy(self) -> np.ndarray:
        """`lightmap.occupancy`: list entries per texel (all buckets), S×S uint32 [y, x].
        read_lists' list index is (y·S + x)·B + bucket for the texel lists, S·S·B for the
        near list."""
        s = self.setup
        lists, _ = self.read_lists()
        texel = lists[lists < s.size * s.size * s.buckets] // s.buckets
        return np.bincount(texel, minlength=s.size * s.size).astype(np.uint32).reshape(s.size, s.size)

    def near_list(self) -> np.ndarray:
        s = self.setup
        lists, tris = self.read_lists()
        return np.sort(tris[lists == s.size * s.size * s.buckets])

    def memory_bytes(self) -> int:
        """Bytes of the buffers this structure owns (lists, pool, state, queue, packed vertices)."""
        return sum(int(b.size) for b in (self.head, self.nodes, self.state, self.big,
                                         self.big_args, self.packed, self.ranges, self.params,
                                         self.map_params) if b is not None)


class LightmapBucketsPass(LightmapPass):
    """shadows="lightmap-buckets": each texel's list split into `lightmap_buckets` light-space
    depth buckets."""

    mode = "lightmap-buckets"
    loop_advice = ("Use a finer lightmap_size, more lightmap_buckets, or shadows='grid', "
                   "or fewer shadow_blockers")

    def buckets(self, settings) -> int:
        return settings.lightmap_buckets
