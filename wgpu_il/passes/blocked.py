"""Pass 6, blocked indirect light: for each low-res pixel, Σ of the contributions of the kernel's
VPLs whose segment to the receiver hits a blocker triangle — through the grid of pass 5, or (the
reference, `shadows="brute"`) against every blocker triangle. Same receiver, kernel anchor and
per-VPL weights as the IL pass (pass 3), so IL − blocked is the visibility-weighted sum.

The output `shadow.blocked_lowres` holds the blocked irradiance in rgb and the number of segments
traced for the pixel in alpha (VPLs with a non-zero contribution); Frame.stats["segments_traced"]
is their sum, read from a 64-bit counter.
"""

from __future__ import annotations

import numpy as np
import wgpu

from .. import gpu as g
from ..errors import DeviceLimitError
from ..layouts import BLOCKED_PARAMS, IL_PARAMS, LIGHTMAP_PARAMS
from .base import Output
from .grid import (
    LIST_CHUNK,
    dispatch_2d,
    entry_pipelines,
    explicit_layout,
    layout_bind_group,
)
from .grid import WORKGROUP as LINEAR_WORKGROUP
from .indirect import receiver_step

#: naive4's per-texel weights (four bilinearly blended K×K kernels) sum to the nine-block ones,
#: so the blocked pass weighs both the same way
IL_MODES = {"kernel": 0, "naive4": 0, "full": 2}
#: 8×8 pixels per workgroup, as the other image passes
WORKGROUP = 8
#: VPLs one invocation traces (the dispatch's z spreads a pixel's VPLs over several invocations).
#: 64 segments × (≤ 3N DDA steps + the triangles listed along the way) stays inside lavapipe's
#: 65,535 loop iterations per invocation for grids up to N = 64 with lists of ~900 nodes per
#: segment, and at K = 15 gives a GPU four invocations per pixel to hide memory latency with.
#: When an invocation is cut short anyway the renderer retraces with a quarter of this.
VPL_CHUNK = 64
#: hits closer than this to a segment's ends (as a fraction of the segment) are ignored: the ends
#: are lifted off their surfaces along the normals already (GridParams origin.w); this only
#: rejects the surfaces themselves where the lift is lost to rounding (0.1 mm on a 1 m segment)
EPS_T = 1e-4
#: the trace each shadow mode runs (blocked_il.wgsl's STRUCTURE); "lightmap-buckets" is the light
#: map with B > 1 (a uniform, not a pipeline constant)
STRUCTURES = {"grid": 0, "brute": 1, "lightmap": 2, "lightmap-buckets": 2, "occupancy": 3,
              "bvh": 4}


class BlockedLightPass:
    name = "blocked"
    outputs = (Output("shadow.blocked_lowres", "rgba32float", "shadow"),)

    def __init__(self, gpu, il_mode: str, kernel_size: int, structure: str):
        if structure not in STRUCTURES:
            raise ValueError(f"blocked IL structure must be one of {list(STRUCTURES)}, "
                             f"got {structure!r}")
        self.gpu = gpu
        self.device = d = gpu.device
        self.mode, self.kernel_size, self.structure = il_mode, kernel_size, structure
        self.layout = explicit_layout(d, ["uniform"] * 4 + ["texture"] * 5 + ["read"] * 5
                                      + ["rw", "rw", "storage-rgba32float", "read", "uniform"])
        self.pipelines = entry_pipelines(
            d, "blocked_il.wgsl", self.layout, ["trace", "resolve"], WORKGROUP=WORKGROUP,
            IL_MODE=IL_MODES[il_mode], KERNEL_SIZE=kernel_size, STRUCTURE=STRUCTURES[structure],
            LIST_CHUNK=LIST_CHUNK, EPS_T=EPS_T)
        self.il_params = g.uniform_buffer(d, IL_PARAMS, "blocked IL params")
        self.params = g.uniform_buffer(d, BLOCKED_PARAMS, "blocked params")
        #: bound as the light-map parameters for structures that have none (grid, brute)
        self._no_map_params = g.uniform_buffer(d, LIGHTMAP_PARAMS, "blocked (no light map)")
        self.stats = d.create_buffer(label="blocked stats", size=48, usage=wgpu.BufferUsage.STORAGE
                                     | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST)
        self.storage_limit = gpu.limit("max-storage-buffer-binding-size")
        self.chunk = VPL_CHUNK
        self.retraces = 0
        self.partial = None
        self._bind_group = None
        self._bind_key = None
        self._chunks = 1
        self._used_chunk = VPL_CHUNK  # VPLs per invocation in the last record (memory may force more)

    def vpls_per_pixel(self, map_size: int) -> tuple[int, int]:
        """(VPLs per pixel, their row length): the (K+1)² union of the kernels, or every texel
        of the VPL map (`full`: the RSM)."""
        if self.mode == "full":
            return map_size * map_size, map_size
        return (self.kernel_size + 1) ** 2, self.kernel_size + 1

    def _layout_chunks(self, count: int, pixels: int) -> tuple[int, int]:
        chunk = min(self.chunk, count)
        per_chunk_bytes = 16 * pixels
        max_chunks = max(1, min(65535, self.storage_limit // per_chunk_bytes))
        chunk = max(chunk, -(-count // max_chunks))  # the partial sums must fit one binding
        return chunk, -(-count // chunk)

    def record(self, encoder, timer, t, light_buffer, grid_pass, low_size, full_size, d_min, vpls):
        """`vpls`: (prefix, side) of the VPL textures, as the IL pass gets them from
        Renderer.vpl_source(): ("rsm", R) or ("vpl", R / 2^L)."""
        d = self.device
        prefix, side = vpls
        step = receiver_step(low_size, full_size)  # the same receivers as the IL pass
        d.queue.write_buffer(self.il_params, 0, IL_PARAMS.pack(
            size=[*low_size, *full_size], scale=[*step, d_min ** 2, side], rows=[0, 0, 1, 1]))
        count, row = self.vpls_per_pixel(side)
        pixels = low_size[0] * low_size[1]
        chunk, chunks = self._layout_chunks(count, pixels)
        self._chunks, self._used_chunk = chunks, chunk
        d.queue.write_buffer(self.params, 0, BLOCKED_PARAMS.pack(vpls=[count, chunk, chunks, row]))
        size = 16 * pixels * chunks
        if self.partial is None or self.partial.size < size:
            if self.partial is not None:
                self.partial.destroy()
            self.partial = d.create_buffer(label="blocked partial sums", size=size,
                                           usage=wgpu.BufferUsage.STORAGE)
        grid_pass.write_params()
        map_params = getattr(grid_pass, "map_params", self._no_map_params)
        key = (t.generation(), grid_pass.generation, id(self.partial), prefix, id(map_params))
        if key != self._bind_key:
            self._bind_group = layout_bind_group(d, self.layout, [
                light_buffer, self.il_params, self.params, grid_pass.params,
                t["gbuffer.position"], t["gbuffer.normal"],
                t[f"{prefix}.position"], t[f"{prefix}.normal"], t[f"{prefix}.flux"],
                *grid_pass._geometry, grid_pass.head, grid_pass.nodes, grid_pass.ranges,
                self.partial, self.stats, t["shadow.blocked_lowres"], grid_pass.packed,
                map_params])
            self._bind_key = key
        encoder.clear_buffer(self.stats, 0, self.stats.size)
        gx = g.workgroups(self.gpu, low_size[0], WORKGROUP)
        gy = g.workgroups(self.gpu, low_size[1], WORKGROUP)
        cp = encoder.begin_compute_pass(label=self.name, timestamp_writes=timer.writes(self.name))
        cp.set_bind_group(0, self._bind_group)
        cp.set_pipeline(self.pipelines["trace"])
        cp.dispatch_workgroups(gx, gy, chunks)
        cp.set_pipeline(self.pipelines["resolve"])
        cp.dispatch_workgroups(gx, gy, 1)
        cp.end()

    def read_stats(self) -> dict:
        w = [int(x) for x in g.read_buffer(self.device, self.stats)]
        return {"segments": w[0] + (w[1] << 32), "max_steps": w[2], "max_visits": w[3],
                "truncated": w[4], "steps": w[5] + (w[6] << 32), "visits": w[7] + (w[8] << 32)}

    def check(self, stats: dict) -> bool:
        """True when every invocation's loops ran to a real exit. Otherwise (a driver limit on
        loop iterations, e.g. lavapipe's 65,535 per invocation) fewer VPLs go to each invocation
        and the caller retraces; one VPL per invocation and still cut short: DeviceLimitError."""
        if not stats["truncated"]:
            return True
        if self._used_chunk > self.chunk:
            raise DeviceLimitError(
                f"blocked IL ({self.structure}): {stats['truncated']} invocations were cut short "
                f"by the GPU driver's loop-iteration limit, and {self._used_chunk} VPLs per "
                f"invocation is the fewest for which {self._chunks} partial sums per pixel fit the "
                f"{self.storage_limit >> 20} MiB storage binding limit: lower shadow_scale or the "
                "VPL count (il='kernel', smaller rsm_size)")
        if self.chunk == 1:
            raise DeviceLimitError(
                f"blocked IL ({self.structure}): {stats['truncated']} invocations were cut short "
                f"by the GPU driver's loop-iteration limit even with one VPL each (a segment "
                f"tested up to {stats['max_visits']} triangles in {stats['max_steps']} cells). "
                + {"brute": "Use shadows='grid' rather than 'brute', or fewer shadow_blockers",
                   "lightmap": "Use a finer lightmap_size, shadows='lightmap-buckets' or 'grid', "
                               "or fewer shadow_blockers",
                   "lightmap-buckets": "Use a finer lightmap_size, more lightmap_buckets, or "
                                       "shadows='grid', or fewer shadow_blockers",
                   "bvh": "Use shadows='grid', or fewer shadow_blockers"}.get(
                    self.structure, "Use a finer `grid`, or fewer shadow_blockers"))
        self.chunk = max(1, self.chunk // 4)
        self.retraces += 1
        return False


def trace_segments(structure, p0, p1) -> dict:
    """Debug/test entry (wgsl/structure_trace_test.wgsl): trace segments p0 → p1 (S, 3) through
    a built GridPass, LightmapPass or OccupancyPass and against every blocker triangle, with the
    blocked-IL pass's own trace code. Returns per segment: `structure` / `brute` (blocked),
    `structure_complete` / `brute_complete` (every loop reached a real exit), `steps` (cells or
    texels walked) and `visits` (triangles the structure's walk tested)."""
    d = structure.device
    layout = explicit_layout(d, ["uniform"] + ["read"] * 6 + ["rw", "read", "uniform"])
    pipeline = entry_pipelines(d, "structure_trace_test.wgsl", layout, ["main"],
                               WORKGROUP=LINEAR_WORKGROUP, LIST_CHUNK=LIST_CHUNK, EPS_T=EPS_T,
                               STRUCTURE=STRUCTURES[structure.label])["main"]
    segments = np.zeros((len(p0), 2, 4), np.float32)
    segments[:, 0, :3], segments[:, 1, :3] = p0, p1
    seg_buf = d.create_buffer_with_data(data=segments, usage=wgpu.BufferUsage.STORAGE)
    results = d.create_buffer(size=16 * len(p0),
                              usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    structure.write_params()
    map_params = getattr(structure, "map_params", None)
    if map_params is None:
        map_params = g.uniform_buffer(d, LIGHTMAP_PARAMS, "trace test (no light map)")
    bg = layout_bind_group(d, layout, [structure.params, *structure._geometry, structure.head,
                                       structure.nodes, structure.ranges, seg_buf, results,
                                       structure.packed, map_params])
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
