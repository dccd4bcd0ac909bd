"""Pass 6, blocked indirect light: for each low-res pixel, Σ of the contributions of the kernel's
VPLs whose segment to the receiver hits a blocker triangle — through the shadow structure of
pass 5 (passes/structures/: its trace_segment is the only trace the pipeline includes), or (the
reference, `shadows="brute"`) against every blocker triangle. Same receiver, kernel anchor and
per-VPL weights as the IL pass (pass 3), so IL − blocked is the visibility-weighted sum.

The output `shadow.blocked_lowres` holds the blocked irradiance in rgb and the number of segments
traced for the pixel in alpha (VPLs with a non-zero contribution); Frame.stats["segments_traced"]
is their sum, read from a 64-bit counter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import wgpu

from ..errors import DeviceLimitError
from ..frame.counters import BLOCKED_STATS_BYTES, STATE_BYTES, Counter, state_key
from ..frame.gathers import gather
from ..gpu import resources as g
from ..gpu.bindings import (
    FRAME,
    FRAME_GROUP,
    Group,
    Storage,
    StorageTexture,
    Texture,
    Uniform,
    compute_pipelines,
    merge,
)
from ..gpu.layouts import BLOCKED_PARAMS, COARSE_VPL_RECORD, IL_PARAMS
from ..gpu.uniforms import Packed
from ..lights.view_structures import frame_structures
from .base import Output, Pass
from .far_field import CoarseVplRecords, far_field_fused, far_field_shape, view_far_thinned
from .indirect import receiver_step
from .structures import structure_class
from .structures.base import BRUTE_BINDINGS, LIST_CHUNK, dispatch_2d
from .structures.base import WORKGROUP as LINEAR_WORKGROUP

#: 8×8 pixels per workgroup, as the other image passes
WORKGROUP = 8
#: VPLs one invocation traces (the dispatch's z spreads a pixel's VPLs over several invocations).
#: 64 segments × (≤ 3N DDA steps + the triangles listed along the way) stays inside lavapipe's
#: 65,535 loop iterations per invocation for grids up to N = 64 with lists of ~900 nodes per
#: segment, and at K = 15 gives a GPU four invocations per pixel to hide memory latency with.
#: When an invocation is cut short anyway the renderer retraces with a quarter of this. (The
#: near field's units: near_shadows "-split" traces a spread-out 2×2 group texel by texel, up
#: to four segments in one unit, which that retrace covers too.)
VPL_CHUNK = 64
#: the thinned units' blocked share is estimated per invocation, from the ones it traces: a
#: chunk split by the retraces (lavapipe's loop limit) down to a few VPLs has a thinned unit's
#: stratum with nothing traced, and its skipped units counted unblocked. With a light map on
#: the atrium (chunk 64 → 16 → 4 → 1) three quarters of the weak far VPLs lost their shadows:
#: the indirect light 4.3 % from the grid's, 5.7 % with no shadows at all (audit 10 #5). A chunk
#: split below 16 (the retraces go 64, 16, 4, 1) traces every unit instead, as far_shadow_stride
#: 1 would (exact); 16 VPLs still hold a few traced units of each stride (the near field's
#: strides match numpy there: tests/test_near_shadows.py). A GPU never splits
MIN_THINNED_CHUNK = 16
#: hits closer than this to a segment's ends (as a fraction of the segment) are ignored: the ends
#: are lifted off their surfaces along the normals already (BlockedParams lift.x, the structure's `offset`); this only
#: rejects the surfaces themselves where the lift is lost to rounding (0.1 mm on a 1 m segment)
EPS_T = 1e-4
#: il="hybrid", far_shadow_stride > 1: a far VPL is weak, and traced one in far_shadow_stride
#: (interleaved over the coarse map and the pixels, the rest blocked in the traced ones' ratio),
#: below this many times the mean far contribution of its chunk of VPLs. Cornell and occluder
#: at 256², grid, stride 4 (settings.py): 1.0 cut 44 % / 46 % of the segments, 2.0 52 % / 58 %,
#: with indirect rel. RMSE 0.077 → 0.078 and 0.083 → 0.083 either way
FAR_IMPORTANCE = 2.0
#: a view thinned m times by the shared trace budget (lights/trace_budget.py) traces one in m / this of
#: its strong far VPLs, in their own ratio: cornell4 at 128² (thinning 2, then 16) traced 0.37× the
#: per-light segments at indirect rel. RMSE 0.0205 (strong ones untouched: 0.56×, 0.0181; m / 2:
#: 0.33×, 0.0255; counted weak instead, their ratio the weak ones': 0.28×, 0.0449)
STRONG_SHARE = 4
#: il="hybrid": how the kernel's (K+1)² VPLs are traced (settings.py near_shadows, which says
#: why; its choices are settings.NEAR_SHADOWS): each → (G, S, split), the union's texels merged
#: in G×G groups, one segment per group to its contribution-weighted centroid carrying the
#: group's summed contribution, unless its VPLs' bounds span more than split × the distance to
#: that centroid (0: never; then each its own segment); and one in S of those units traced per
#: pixel (interleaved, the rest blocked in the traced ones' ratio)
NEAR_SHADOW_UNITS = {"all": (1, 1, 0.0), "merge2": (2, 1, 0.0), "merge4": (4, 1, 0.0),
                     "stride2": (1, 2, 0.0), "stride4": (1, 4, 0.0), "stride8": (1, 8, 0.0),
                     "stride16": (1, 16, 0.0), "merge2-stride2": (2, 2, 0.0),
                     "merge2-stride4": (2, 4, 0.0), "merge2-split25": (2, 1, 0.25),
                     "merge2-split50": (2, 1, 0.5)}
#: a split group keeps its texels' ends and contributions for the split (blocked_il.wgsl Unit):
#: four of them
assert all(g <= 2 for g, _, split in NEAR_SHADOW_UNITS.values() if split > 0)
#: the bind group of the trace's structure (its trace_bindings)
STRUCTURE_GROUP = 2
#: il="hybrid": the far field's coarse VPL records (passes/far_field.py CoarseVplRecords); other
#: modes bind a placeholder there and never read it
RECORDS_GROUP = 3
#: where each trace of a frame keeps its own three words of the shared `stats` block (its most DDA
#: steps of one segment, most triangles of one segment, invocations cut short): the lights'
#: trace at 2, the emissive view's (lights/emissive.py) at 9, so that each pass checks, splits and
#: names the fix of its own trace; the sums (segments, steps, visits) are shared
OWN_STATS_WORDS = (2, 9)
#: group 0 of blocked_il.wgsl
BINDINGS = Group((Uniform("params", IL_PARAMS, dynamic=True),
                  Uniform("blocked", BLOCKED_PARAMS, dynamic=True),
                  Texture("rsm_position"), Texture("rsm_normal"), Texture("rsm_flux"),
                  Storage("partial", "array<vec4f>", rw=True),
                  # [0] segments traced (low word), [1] high word, [2] most DDA steps of one
                  # segment, [3] most triangles tested for one segment, [4] invocations whose
                  # loops were cut short, [5] [6] DDA steps in all (low, high word), [7] [8]
                  # triangle tests in all (low, high word); [9] [10] [11] the emissive view's
                  # trace's [2] [3] [4] (OWN_STATS_WORDS)
                  Storage("stats", "array<atomic<u32>, 12>", rw=True),
                  StorageTexture("blocked_out"),
                  # FUSED_FAR: the far field il.far_lowres (passes/far_field.py far_field_fused);
                  # otherwise a 1×1 placeholder, never written
                  StorageTexture("far_out")),
                 "blocked")


@dataclass(frozen=True)
class TraceLayout:
    """How one record of a trace spread its VPLs: `requested` VPLs per invocation (the pass's
    `chunk` then), `used` (memory may force more), `chunks` partial sums per pixel, `pixels`
    receivers, `vpls` VPLs per receiver."""

    requested: int
    used: int
    chunks: int
    pixels: int
    vpls: int


class BlockedLightPass(Pass):
    name = "blocked"
    #: the blocked irradiance's texture and its size's name (the emissive view has its own)
    lowres, lowres_size = "shadow.blocked_lowres", "shadow"
    outputs = (Output(lowres, "rgba32float", lowres_size),)
    #: the first of this trace's own words of the stats block (OWN_STATS_WORDS)
    own_stats = OWN_STATS_WORDS[0]
    #: what its messages call this trace, and the settings that shrink it: when the partial sums
    #: of too many VPLs per invocation cannot fit the storage binding, fewer pixels or VPLs
    label = "blocked IL"
    smaller_trace = "lower shadow_scale or the VPL count (il='kernel', smaller rsm_size)"
    #: the prefix of its Frame.stats (chunk_stats)
    stats_prefix = ""

    @staticmethod
    def key(settings):
        """il="hybrid" adds the far field's C and q (coarse VPLs per side, fine texels per coarse
        VPL side), far_shadow_stride and near_shadows' (G, S, split): its segments are the kernel's
        ((K+1)/G)² units then the 2C²."""
        hybrid = settings.gather.far_field
        far = far_field_shape(settings) if hybrid else (1, 1)
        stride = settings.far_shadow_stride if hybrid else 1
        near = NEAR_SHADOW_UNITS[settings.near_shadows] if hybrid else (1, 1, 0.0)
        return (settings.il, settings.kernel, settings.shadows, *far, stride, *near)

    def __init__(self, gpu, settings, light_kind=None):
        il_mode, kernel_size, structure, far_size, cluster, stride, *near = self.key(settings)
        #: (G, S, split) of the kernel's VPLs (NEAR_SHADOW_UNITS)
        self.near_group, self.near_stride, self.near_split = near
        self.settings = settings
        self.cpu = gpu.info.get("adapter_type") == "CPU"
        self.gpu = gpu
        self.device = d = gpu.device
        self.mode, self.kernel_size, self.structure = il_mode, kernel_size, structure
        #: its gather (frame/gathers.py): naive4's per-texel weights (four bilinearly blended K×K
        #: kernels) sum to the nine-block ones, so its trace weighs both the same way
        #: (blocked_code); the hybrid's traces the kernel's (K+1)² VPLs, then the far field's 2C²
        #: coarse ones (two orientation groups per cluster, passes/far_field.py)
        self.gather = gather(il_mode)
        self.stride = stride
        self.loop_advice = structure_class(structure).loop_advice
        #: (C, q) of a light kind's far field (LightKind.far_divisor) → its coarse VPL records'
        #: binding (CoarseVplRecords) and the pipelines tracing it: one instance for every
        #: kind, so that the frame's traces share one stats block, one chunking and one check
        #: (trace_passes)
        self._records: dict[tuple, CoarseVplRecords] = {}
        self._pipelines: dict[tuple, dict] = {}
        self.chunk = VPL_CHUNK  # VPLs per invocation (check() splits it; thinned() reads it)
        self.records = self.records_for(light_kind)
        self.pipelines = self.pipelines_for(light_kind, far_field_fused(settings))
        self.il_params, self.params = Packed(), Packed()
        self.stats = d.create_buffer(label="blocked stats", size=BLOCKED_STATS_BYTES, usage=wgpu.BufferUsage.STORAGE
                                     | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST)
        self.storage_limit = gpu.limit("max-storage-buffer-binding-size")
        self.retraces = 0
        self.partial = None
        #: what the other modes bind as the coarse VPL records (C = 1: two, never read)
        self.no_coarse_vpls = None if self.gather.far_field else d.create_buffer(
            label="blocked: no coarse VPLs", size=self.records.count * COARSE_VPL_RECORD.size,
            usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.UNIFORM)
        #: far_out of the traces that do not write the far field (FUSED_FAR off)
        self.no_far_out = d.create_texture(
            label="blocked: no far field", size=(1, 1, 1), format=wgpu.TextureFormat.rgba32float,
            usage=wgpu.TextureUsage.STORAGE_BINDING).create_view()
        self._bind_group = None
        self._bind_key = None
        #: id(structure) → (its trace_generation, its trace bind group, it): one per structure
        #: instance traced (a light-space structure has one per light view of the frame)
        self._structure_groups: dict[int, tuple] = {}
        #: the last record's chunking (TraceLayout)
        self.recorded = TraceLayout(VPL_CHUNK, VPL_CHUNK, 1, 0, 0)

    def _far_shape(self, light_kind, thin: bool = False) -> tuple[int, int]:
        return (far_field_shape(self.settings, light_kind, thin) if self.gather.far_field
                else (1, 1))

    def records_for(self, light_kind, thin: bool = False) -> CoarseVplRecords:
        """How a view of `light_kind` reads its far field's coarse VPL records (`thin`: a
        thinned view's far field, passes/far_field.py view_far_thinned)."""
        far = self._far_shape(light_kind, thin)
        records = self._records.get(far)
        if records is None:
            records = self._records[far] = CoarseVplRecords(far[0], self.cpu)
        return records

    def thinned(self, far_size: int, thinning: int) -> tuple[int, int, int]:
        """(FAR_TRACE_STRIDE, NEAR_STRIDE, FAR_STRONG_STRIDE) of a view thinned `thinning` times
        (lights/trace_budget.py): its far and near strides times `thinning`, and one in
        thinning / STRONG_SHARE of its strong far VPLs traced. The strides interleave by
        diagonals, the far field's (c.x + c.y, 2C − 1 of them; the strong ones' c.x + 2c.y) and
        the near units' (2·row − 1), so each is capped at C and at the row: a larger one leaves
        some pixels' parity without a unit to trace, and their untraced units unblocked.
        Below MIN_THINNED_CHUNK VPLs an invocation nothing is thinned: see there."""
        if self.chunk < MIN_THINNED_CHUNK:
            return 1, 1, 1
        if thinning == 1:
            return self.stride, self.near_stride, 1
        row = -(-(self.kernel_size + 1) // self.near_group)
        return (max(self.stride, min(self.stride * thinning, far_size)),
                max(self.near_stride, min(self.near_stride * thinning, row)),
                max(1, min(thinning // STRONG_SHARE, far_size)))

    def pipelines_for(self, light_kind, fused: bool = False, thinning: int = 1,
                      thin: bool = False) -> dict:
        """The trace and resolve pipelines of a view of `light_kind`: its far field's (C, q);
        `fused`: they also write its far field (passes/far_field.py far_field_fused);
        `thinning`: its share of the frame's trace budget (FrameContext.trace_thinning);
        `thin`: its far field at half its kind's C (view_far_thinned)."""
        far = self._far_shape(light_kind, thin)
        far_stride, near_stride, strong = self.thinned(far[0], thinning)
        key = (*far, fused, far_stride, near_stride, strong)
        pipelines = self._pipelines.get(key)
        if pipelines is None:
            cls = structure_class(self.structure)
            records = self.records_for(light_kind, thin)
            pipelines = self._pipelines[key] = compute_pipelines(
                self.device, "blocked_il.wgsl",
                {0: BINDINGS, FRAME_GROUP: FRAME, STRUCTURE_GROUP: cls.trace_group(),
                 RECORDS_GROUP: records.group},
                ["clear_stats", "trace", "resolve"], includes={"structure": cls.trace_shader, **records.includes},
                WORKGROUP=WORKGROUP, IL_MODE=self.gather.blocked_code, KERNEL_SIZE=self.kernel_size,
                LIST_CHUNK=LIST_CHUNK, EPS_T=EPS_T, FAR_SIZE=far[0], CLUSTER=far[1],
                FAR_TRACE_STRIDE=far_stride, FAR_IMPORTANCE=FAR_IMPORTANCE, FAR_STRONG_STRIDE=strong,
                NEAR_GROUP=self.near_group, NEAR_STRIDE=near_stride, NEAR_SPLIT=self.near_split,
                OWN_STATS=self.own_stats, FUSED_FAR=fused)
        return pipelines

    def vpls_per_pixel(self, map_size: int, light_kind=None, thin: bool = False) -> tuple[int, int]:
        """(VPLs per pixel, their row length): the (K+1)² union of the kernels as ((K+1)/G)²
        units of G×G texels (G = 1 but in hybrid, NEAR_SHADOW_UNITS; hybrid: then the 2C² coarse
        VPLs of a view of `light_kind`), or every texel of the VPL map (`full`: the RSM)."""
        if self.gather.near == "full":
            return map_size * map_size, map_size
        row = -(-(self.kernel_size + 1) // self.near_group)
        if self.gather.far_field:
            far = self._far_shape(light_kind, thin)[0]
            return row * row + 2 * far ** 2, row
        return row * row, row

    def _layout_chunks(self, count: int, pixels: int, fused: bool = False) -> tuple[int, int]:
        chunk = min(self.chunk, count)
        per_chunk_bytes = 16 * pixels * (2 if fused else 1)  # fused: the far field's sums too
        max_chunks = max(1, min(65535, self.storage_limit // per_chunk_bytes))
        chunk = max(chunk, -(-count // max_chunks))  # the partial sums must fit one binding
        return chunk, -(-count // chunk)

    def record(self, encoder, ctx):
        """Traces ctx.structure for the VPLs of ctx.vpls: (prefix, side) of the VPL textures,
        as the IL pass gathers them, ("rsm", R) or ("vpl", R / 2^L). il="hybrid" also binds the
        coarse VPLs' records (passes/far_field.py COARSE_VPLS)."""
        d, t, structure = self.device, ctx.textures, ctx.structure
        low_size, full_size = ctx.sizes[self.lowres_size], ctx.full
        prefix, side = ctx.vpls
        d_min = ctx.settings.d_min
        il_params = ctx.uniforms.add(self.il_params(
            (low_size, full_size, d_min, side), lambda: IL_PARAMS.pack(
                size=[*low_size, *full_size],
                # the same receivers as the IL pass
                scale=[*receiver_step(low_size, full_size), d_min ** 2, side], rows=[0, 0, 1, 1])))
        thin = view_far_thinned(ctx)
        count, row = self.vpls_per_pixel(side, ctx.light_kind, thin)
        pixels = low_size[0] * low_size[1]
        fused = far_field_fused(ctx.settings, ctx.light_shadowed)
        chunk, chunks = self._layout_chunks(count, pixels, fused)
        # this record's chunking, for its check (a frame in flight keeps its own: frame/loop.py)
        self.recorded = TraceLayout(self.chunk, chunk, chunks, pixels, count)
        lift = structure.offset
        params = ctx.uniforms.add(self.params((count, chunk, chunks, row, lift), lambda: (
            BLOCKED_PARAMS.pack(vpls=[count, chunk, chunks, row], lift=[lift, 0.0, 0.0, 0.0]))))
        size = 16 * pixels * chunks * (2 if fused else 1)
        if self.partial is None or self.partial.size < size:
            # the old buffer is released, never destroyed: the frame's earlier light views (a
            # point light's faces, with half the far field's VPLs, before a spot) have recorded
            # dispatches that bind it, and a destroyed buffer fails the frame's submit (a panic
            # in wgpu-native that aborted the process); wgpu frees it once they are done
            # COPY_SRC: tests read the near field's chunks back (test_near_shadows.py)
            self.partial = d.create_buffer(label="blocked partial sums", size=size,
                                           usage=wgpu.BufferUsage.STORAGE
                                           | wgpu.BufferUsage.COPY_SRC)
        # the stats buffer too: the emissive view's trace binds the lights' (lights/emissive.py), which
        # another frame's settings may swap for another instance's
        key = (ctx.generation, id(self.partial), id(self.stats), prefix, fused)
        if key != self._bind_key:
            self._bind_group = BINDINGS.bind_group(d, {
                "params": ctx.uniforms, "blocked": ctx.uniforms,
                "rsm_position": t[f"{prefix}.position"], "rsm_normal": t[f"{prefix}.normal"],
                "rsm_flux": t[f"{prefix}.flux"], "partial": self.partial, "stats": self.stats,
                "blocked_out": t[self.lowres],
                "far_out": t["il.far_lowres"] if fused else self.no_far_out})
            self._bind_key = key
        structure_group = self._structure_group(structure)
        gx = g.workgroups(self.gpu, low_size[0], WORKGROUP)
        gy = g.workgroups(self.gpu, low_size[1], WORKGROUP)
        cp = encoder.begin_compute_pass(label=g.pass_label(self.name),
                                        timestamp_writes=ctx.timer.writes(self.name))
        cp.set_bind_group(0, self._bind_group, (il_params, params))
        cp.set_bind_group(FRAME_GROUP, ctx.frame_group, ctx.frame_offsets)
        cp.set_bind_group(STRUCTURE_GROUP, structure_group)
        records = self.records_for(ctx.light_kind, thin)
        cp.set_bind_group(RECORDS_GROUP, records.bind_group(d, ctx, self.no_coarse_vpls))
        pipelines = self.pipelines_for(ctx.light_kind, fused, ctx.trace_thinning, thin)
        if ctx.light_index == 0:
            # the stats zeroed by the frame's first trace (several lights: they accumulate over
            # every light's trace, so that the check after the frame sees each of them), by a
            # dispatch: an encoder.clear_buffer ended the frame's shared compute pass and began
            # another, ~30 µs of a replayed frame's native calls and its finish on lavapipe
            cp.set_pipeline(pipelines["clear_stats"])
            cp.dispatch_workgroups(1)
        cp.set_pipeline(pipelines["trace"])
        cp.dispatch_workgroups(gx, gy, chunks)
        cp.set_pipeline(pipelines["resolve"])
        cp.dispatch_workgroups(gx, gy, 1)
        cp.end()

    def _structure_group(self, structure):
        """The trace bind group of `structure` (group 2), rebuilt only when its buffers are."""
        generation = structure.trace_generation
        cached = self._structure_groups.get(id(structure))
        if cached is None or cached[0] != generation:
            # the structure itself is kept in the entry, so that its id is never reused
            cached = self._structure_groups[id(structure)] = (
                generation, type(structure).trace_group().bind_group(
                    self.device, structure.trace_resources()), structure)
        return cached[1]

    def frame_counters(self, ctx):
        """The trace's counters (`stats`), read after the frame by `read_stats` and `check`."""
        return (Counter("blocked", self.stats, BLOCKED_STATS_BYTES),)

    def read_stats(self, words=None) -> dict:
        """The trace's counters; `words`: the stats buffer's u32 words read back already (a
        frame in flight's copy), else read now (waits for the GPU). The frame's sums, the most
        and the cut-short count over every trace of it, and `own`: each trace's own words by
        their first (OWN_STATS_WORDS), as its check() reads them."""
        w = [int(x) for x in (g.read_buffer(self.device, self.stats) if words is None else words)]
        own = {at: {"max_steps": w[at], "max_visits": w[at + 1], "truncated": w[at + 2]}
               for at in OWN_STATS_WORDS}
        return {"segments": w[0] + (w[1] << 32), "steps": w[5] + (w[6] << 32),
                "visits": w[7] + (w[8] << 32),
                "max_steps": max(o["max_steps"] for o in own.values()),
                "max_visits": max(o["max_visits"] for o in own.values()),
                "truncated": sum(o["truncated"] for o in own.values()), "own": own}

    def chunk_stats(self) -> dict:
        """Frame.stats of its VPL chunks: VPLs per invocation now and the retraces that split
        them (`vpl_chunk`, `blocked_retraces`; the emissive view's `emissive_vpl_chunk`, ...)."""
        return {f"{self.stats_prefix}vpl_chunk": self.chunk,
                f"{self.stats_prefix}blocked_retraces": self.retraces}

    def check(self, stats: dict, recorded: TraceLayout | None = None) -> bool:
        """True when every invocation of THIS trace (its own words of `stats`) ran its loops to a
        real exit. Otherwise (a driver limit on loop iterations, e.g. lavapipe's 65,535 per
        invocation) fewer VPLs go to each of its invocations and the caller retraces; one VPL
        per invocation and still cut short, or memory forcing more VPLs per invocation than
        that: DeviceLimitError, naming this trace's own settings (`smaller_trace`).
        `recorded`: the chunking the checked frame was traced with (a frame in flight's, which
        an earlier frame's check may have split since: it retraces with that split, not
        another), else the last record's."""
        mine = stats["own"][self.own_stats]
        if not mine["truncated"]:
            return True
        recorded = recorded or self.recorded
        if recorded.requested > self.chunk:
            return False  # split already, after this frame was recorded: retrace with that
        what = f"{self.label} ({self.structure}): {mine['truncated']} invocations were cut short"
        if recorded.used > self.chunk:
            raise DeviceLimitError(
                f"{what} by the GPU driver's loop-iteration limit, and {recorded.used} VPLs per "
                f"invocation is the fewest for which {recorded.chunks} partial sums per pixel "
                f"({recorded.pixels} pixels, {recorded.vpls} VPLs each) fit the "
                f"{self.storage_limit / 2 ** 20:.3g} MiB storage binding limit: {self.smaller_trace}")
        if self.chunk == 1:
            raise DeviceLimitError(
                f"{what} by the GPU driver's loop-iteration limit even with one VPL each (a "
                f"segment tested up to {mine['max_visits']} triangles in {mine['max_steps']} "
                "cells). " + self.loop_advice)
        self.chunk = max(1, self.chunk // 4)
        self.retraces += 1
        return False


#: the trace test's own bindings (structure_trace_test.wgsl)
_TEST_BINDINGS = (Storage("segments", "array<vec4f>"),  # p0, p1 per segment (xyz)
                  # per segment: structure (bit 0 blocked, bit 1 complete), brute force (same
                  # bits), DDA steps, triangles tested by the structure's walk
                  Storage("results", "array<vec4u>", rw=True))


def trace_segments(structure, p0, p1) -> dict:
    """Debug/test entry (wgsl/structure_trace_test.wgsl): trace segments p0 → p1 (S, 3) through
    a built structure (any ShadowStructure: its own trace_segment) and against every blocker
    triangle, with the blocked-IL pass's own trace code. Returns per segment: `structure` /
    `brute` (blocked), `structure_complete` / `brute_complete` (every loop reached a real exit),
    `steps` (cells or texels walked) and `visits` (triangles the structure's walk tested)."""
    d = structure.device
    cls = type(structure)
    group = Group(merge(_TEST_BINDINGS, cls.trace_bindings, BRUTE_BINDINGS), "trace test")
    pipeline = compute_pipelines(d, "structure_trace_test.wgsl", {0: group},
                                 includes={"structure": cls.trace_shader},
                                 WORKGROUP=LINEAR_WORKGROUP, LIST_CHUNK=LIST_CHUNK,
                                 EPS_T=EPS_T)["main"]
    segments = np.zeros((len(p0), 2, 4), np.float32)
    segments[:, 0, :3], segments[:, 1, :3] = p0, p1
    seg_buf = d.create_buffer_with_data(data=segments, usage=wgpu.BufferUsage.STORAGE)
    results = d.create_buffer(size=16 * len(p0),
                              usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    structure.write_params()
    bg = group.bind_group(d, {**structure.trace_resources(), "segments": seg_buf,
                              "results": results})
    encoder = d.create_command_encoder(label="trace segments")
    cp = encoder.begin_compute_pass()
    cp.set_pipeline(pipeline)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups(*dispatch_2d(structure.gpu, len(p0), LINEAR_WORKGROUP,
                                        structure.max_groups), 1)
    cp.end()
    d.queue.submit([encoder.finish()])
    r = g.read_buffer(d, results).reshape(-1, 4)
    return {"structure": (r[:, 0] & 1) == 1, "structure_complete": (r[:, 0] & 2) == 2,
            "brute": (r[:, 1] & 1) == 1, "brute_complete": (r[:, 1] & 2) == 2,
            "steps": r[:, 2], "visits": r[:, 3]}


class StructureBuildPass(Pass):
    """Pass 5 of the frame: the traced structure's build (timed under the structure's own
    `name`, e.g. grid_build; nothing for brute force)."""

    name = "structure"

    def __init__(self, gpu, settings=None, light_kind=None):
        pass

    def record(self, encoder, ctx):
        ctx.structure.record_frame(encoder, ctx)

    def frame_counters(self, ctx):
        """The state block of every structure instance the frame builds (one per light view
        for a light-space structure), view 0's first; a structure without one is checked from
        its own buffers after the frame."""
        return tuple(Counter(state_key(each), each.state, STATE_BYTES)
                     for each in frame_structures(ctx)
                     if getattr(each, "state", None) is not None and hasattr(each, "read_state"))
