"""Shadow structure "bvh": a linear BVH over the blocker triangles, built on the GPU every frame
(Karras 2012), walked per segment by wgsl/structures/bvh.wgsl; and "auto", which picks the grid
or the BVH by the blocker triangle count (choose_structure, registered as an alias).

Why beside the grid: a uniform grid puts many triangles in the cells near detailed geometry
(issue 16, H100 1280×1024 K = 15: 4.9 triangle tests per segment in the 34-triangle Cornell box,
82 in the 81k-triangle atrium, 220 at 1M), while a BVH's cost grows with log T.

The build, in one compute pass (bvh_build.wgsl, radix_sort.wgsl through passes/radix_sort.py):
Morton codes of the triangle box centres over the blocker box → stable 6 × 5-bit radix sort of the
30-bit codes (18 dispatches; 8 × 4-bit, 24 dispatches, before: on lavapipe the build at
atrium@1M takes 0.82× the CPU time, benchmarks/results/radix-sort-lavapipe-2026-12-17.md) →
Karras' internal nodes → leaf boxes merged up the tree with atomics → the trace's nodes: per
internal node a 4-wide node of the boxes of up to 4 nodes below it (its children, the largest
opened twice), quantised to 8 bits per bound in one
64-byte line (CWBVH-style; wgsl/structures/bvh.wgsl says why, reference/bvh.py pack_wide is the
layout). The binary node (both child boxes, 64 bytes) fetched 42.8 nodes per segment on
atrium@100k; the 4-wide one 21.5 (lavapipe 320×256, K = 15; docs/SHADOW_STRUCTURES.md,
benchmarks/results/bvh-wide-lavapipe-2026-12-17.md). A **refit** (`bvh_refit=True`) keeps the
sort and hierarchy of the last full build while the triangle set stays the same (meshes only
moved: GpuScene rewrites positions in place) and redoes only the boxes, then packs again:
cheaper, but the tree fits the moved geometry less well;
once it measures REFIT_MAX_GROWTH times looser than its build (state[2], checked after the
frame), the next frame rebuilds.
Buffers are sized from the triangle count, exactly: no pool to overflow; past the storage-binding
limit `configure` raises DeviceLimitError, and the build's own depth check raises in `check()`.

The boxes go up **level by level** (the default): the full build also sorts the internal nodes
by height (heights_up, level_count, level_scan, level_scatter: the lists are kept with the
hierarchy for the refits), then the leaves' boxes are stored and each height is one dispatch,
bottom-up (dispatch_workgroups_indirect from GPU-written counts; each level's [start, count] in
its own 256-byte slice of level_info, bound alone, so that no branch depends on a uniform alone:
lavapipe's pipeline leak), every node the union of its children's; the narrow top of the tree
(levels of ≤ 256 nodes, as the last build read back) in one workgroup (refit_tail). Same boxes,
to the bit, as the atomic pass before it (ATOMIC_REFIT, WGPU_IL_ATOMIC_REFIT=1, for the A/B);
bvh_build.wgsl's header says why it is correct under WGSL's relaxed atomics and what it costs;
reference/bvh_levels.py is its numpy reference (tests/test_bvh_levels.py).

wgpu_il/reference/bvh.py is the same build in numpy (tests/test_bvh.py compares them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import wgpu

from ...core.limits import mib
from ...errors import DeviceLimitError, PoolOverflowError
from ...gpu import resources as g
from ...gpu.bindings import Group, Storage, Uniform, compute_pipelines
from ...gpu.layouts import BVH_PARAMS, GRID_PARAMS
from ...gpu.uniforms import Packed
from ...reference import bvh as reference
from ..radix_sort import RADIX_BITS, RadixSort, counts_bytes, sort_blocks
from .base import (
    LIST_CHUNK,
    STORAGE_RW,
    WORKGROUP,
    ShadowStructure,
    blocker_bounds,
    blocker_ranges,
    dispatch_2d,
    scene_offset,
)

#: box padding as a fraction of the blocker box's largest extent (bvh_build.wgsl node_box):
#: the box test may only err towards testing a triangle; 1e-5 of the 5.9 m occluder scene is
#: 0.06 mm, far above f32 rounding (~1e-7 of the scene) and far below any triangle's size
BOX_PAD = 1e-5
#: state[1] bit of bvh_build.wgsl: a leaf had more ancestors than MAX_DEPTH (never for a Karras
#: tree of 30-bit codes: reported rather than trusted)
DEPTH_FULL = 1
MAX_DEPTH = 64
#: the box pass: False (the default) level by level, one dispatch per tree height, plain loads
#: and stores (bvh_build.wgsl's header says why it is correct and what it costs); True (or
#: WGPU_IL_ATOMIC_REFIT=1, for the A/B) each leaf's box merged into its ancestors by atomics
ATOMIC_REFIT = os.environ.get("WGPU_IL_ATOMIC_REFIT", "") not in ("", "0")
#: heights the level lists hold (bvh_build.wgsl LEVELS: a deeper tree is DEPTH_FULL), each
#: level's [start, count] in its own LEVEL_SLICE bytes of level_info (WebGPU's largest storage
#: offset alignment: every level's slice can be bound alone), then the meta words
LEVELS = MAX_DEPTH
LEVEL_SLICE = 256
LEVEL_META = LEVELS * LEVEL_SLICE // 4
#: state[1] bits 8-15 (bvh_build.wgsl level_scan): the lowest level from which on every level
#: holds ≤ 256 nodes, which refit_tail takes in one workgroup instead of a dispatch each
TAIL_SHIFT = 8
#: shadows="auto": the grid below this many blocker triangles, the BVH from it on. The grid wins
#: in tiny scenes (cornell, 34 triangles: 4.9 tests and 4.4 cells per segment against the BVH's
#: 11 nodes); the BVH's walk grows with log T where the grid's lists grow with detail. Lavapipe
#: (320×256, K = 15, wall ms of the shadow work; grid N = 32, the CPU cap): cornell grid 586 /
#: BVH 1164, atrium 9.6k 2010 / 2460, atrium 81k 9777 / 2064, atrium 422k 36090 / 4002 (grid
#: 983 tests per segment, BVH 43 nodes + 1.3 tests): the curves cross near 15k triangles there.
#: H100 (2026-12-17, 1280×1024, K = 15, kernel; benchmarks/results/h100-2026-12-17.md): cornell
#: grid 2.128 / BVH 2.111 ms (even), atrium 10k 6.245 / 4.014 (the BVH 1.56× faster), 81k
#: 13.54 / 4.84: on the GPU the curves cross below 10k triangles (the smallest atrium has 9,580),
#: so 8192 stays until a scene between 34 and 10k triangles is measured. (These are the binary
#: nodes' figures; the 4-wide nodes trace atrium 9.6k and 81k faster still and cornell evenly on
#: lavapipe, benchmarks/results/bvh-wide-lavapipe-2026-12-17.md, which would move the crossovers
#: down, not up: the thresholds stay.)
#: bvh_refit: a refit whose tree measures more than this many times the last full build's
#: looseness (reference/bvh.py tree_area: the internal boxes' areas over the root's, ~ nodes a
#: random segment enters) has the next frame rebuild. Half of a 2000-triangle soup moved
#: across: 1/3 of the box's width, 1.42× the measure and 1.31× the nodes per segment of a
#: rebuild; its whole width, 2.4× and 2.3× (tests/test_bvh.py)
REFIT_MAX_GROWTH = 1.5
#: state[3] (BvhParams walk.z): the record's number (builds + refits so far, this one counted),
#: TREE_FULL set when it was a full build: a frame in flight's check and stats know which
#: record its own state block came from
TREE_FULL = 0x80000000
#: records remembered for the stats of frames in flight (far more than frames are in flight)
RECORDS_KEPT = 64
#: state[2] counts the looseness in these units
AREA_UNIT = 64
AUTO_BVH_MIN_TRIANGLES = 8192
AUTO_BVH_MIN_TRIANGLES_CPU = 16384
#: 4-wide trace node (64 bytes) per internal node + 3 vertices (vec4) per leaf
PACKED_BYTES_PER_TRIANGLE = 7 * 16

#: what bvh_build.wgsl binds (group 0 of every entry point)
BUILD_BINDINGS = Group((
    Uniform("bvh", BVH_PARAMS), Storage("positions", "array<f32>"), Storage("indices"),
    Storage("heights", "array<atomic<u32>>", rw=True), Storage("level_nodes", rw=True),
    Storage("level_info", "array<atomic<u32>>", rw=True), Storage("level_args", rw=True),
    Storage("blocker_ranges", "array<vec2u>"), Storage("keys", rw=True),
    Storage("values", rw=True), Storage("children", "array<vec2u>", rw=True),
    Storage("parents", rw=True), Storage("bounds", "array<atomic<u32>>", rw=True),
    Storage("packed", "array<vec4u>", rw=True), Storage("state", "array<atomic<u32>, 4>", rw=True),
), "bvh build")


def buffer_sizes(n: int) -> dict:
    """Bytes of each build buffer for n blocker triangles (each must fit one storage binding)."""
    return {"keys": 4 * n, "values": 4 * n, "keys_swap": 4 * n, "values_swap": 4 * n,
            "counts": counts_bytes(n, RADIX_BITS), "children": 8 * max(n - 1, 1),
            "parents": 4 * (2 * n - 1), "bounds": 32 * (2 * n - 1),
            "packed": max(16 * (4 * (n - 1) + 3 * n), 48),
            # the level box pass: per internal node its height (then rank), the nodes by height
            "heights": 4 * max(n - 1, 1), "level_nodes": 4 * max(n - 1, 1),
            "level_info": LEVEL_SLICE * (LEVELS + 1), "level_args": 12 * LEVELS}


def choose_structure(blocker_triangles: int, cpu: bool = False,
                     storage_limit: int | None = None) -> tuple[str, str]:
    """The indirect-shadow structure for shadows="auto": ("grid" or "bvh", why). `cpu`: the
    adapter is a CPU (lavapipe), whose crossover lies elsewhere (AUTO_BVH_MIN_TRIANGLES_CPU).
    `storage_limit`: the GPU's storage binding size; a BVH whose buffers exceed it is never
    picked (the grid's lists hold ~3× more triangles within the same limit)."""
    t = int(blocker_triangles)
    name = "AUTO_BVH_MIN_TRIANGLES_CPU" if cpu else "AUTO_BVH_MIN_TRIANGLES"
    least = AUTO_BVH_MIN_TRIANGLES_CPU if cpu else AUTO_BVH_MIN_TRIANGLES
    if t < least:
        return "grid", (f"{t} blocker triangles < {least} ({name}): the grid walks fewer steps "
                        "in small scenes")
    largest = max(buffer_sizes(max(t, 1)).values())
    if storage_limit is not None and largest > storage_limit:
        return "grid", (f"{t} blocker triangles: the BVH would need a {mib(largest)} buffer, "
                        f"beyond this GPU's {mib(storage_limit)} storage binding limit")
    return "bvh", (f"{t} blocker triangles ≥ {least} ({name}): the BVH's walk grows with log T, "
                   "the grid's lists with detail")


@dataclass
class BvhSetup:
    """What one build covers: resolved from the scene and settings by `BvhStructure.prepare`."""
    lo: np.ndarray         # blocker box min corner (3,): the Morton grid's origin
    hi: np.ndarray         # blocker box max corner (3,)
    ranges: np.ndarray     # (R, 2) uint32: blocker triangles (first, count)
    offset: float          # endpoint lift in metres (as every structure's)
    triangles: int         # blocker triangle count = leaves

    @property
    def scale(self) -> np.ndarray:
        return reference.quantise_scale(self.lo, self.hi)

    @property
    def pad(self) -> float:
        return BOX_PAD * max(float(np.max(self.hi - self.lo)), 1e-6)


class BvhStructure(ShadowStructure):
    mode = "bvh"
    name = "bvh_build"
    label = "bvh"
    trace_shader = "structures/bvh.wgsl"
    trace_bindings = (Uniform("bvh", BVH_PARAMS), Storage("bvh_nodes", "array<vec4u>"))
    loop_advice = "Use shadows='grid', or fewer shadow_blockers"

    def __init__(self, gpu, storage_limit: int | None = None, refit: bool = False,
                 atomic_refit: bool | None = None):
        self.gpu = gpu
        self.device = d = gpu.device
        self.storage_limit = storage_limit or gpu.limit("max-storage-buffer-binding-size")
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        #: refit instead of rebuilding while the triangle set is unchanged (the bvh_refit setting)
        self.refit = refit
        #: the advice of the binding-limit error (prepare_frame names the settings that apply)
        self.too_big_fix = "use shadows='grid' or restrict shadow_blockers"
        #: the box pass (ATOMIC_REFIT): atomics up the tree, or level by level
        self.atomic_refit = ATOMIC_REFIT if atomic_refit is None else bool(atomic_refit)
        entries = ["morton", "hierarchy", "clear", "refit", "pack"]
        if not self.atomic_refit:
            entries += ["heights_up", "level_count", "level_scan", "level_scatter", "refit_level",
                        "refit_tail"]
        self.pipelines = compute_pipelines(d, "bvh_build.wgsl", {0: BUILD_BINDINGS}, entries,
                                           WORKGROUP=WORKGROUP,
                                           REFIT_ATOMIC=int(self.atomic_refit))
        #: bound at level_args in the level dispatches (level_args itself is their indirect
        #: buffer there, which a writable binding of it would conflict with)
        self._no_args = d.create_buffer(label="bvh no level args", size=16, usage=STORAGE_RW)
        #: bind groups made as first used, (h, tail) → level_info at height h's slice
        #: (refit_level) or from it to the end (refit_tail); emptied when the buffers change
        self._level_groups: dict[tuple[int, bool], object] = {}
        self._level_resources = None
        #: (build number, tree height, tail's first level, leaves) of the last full build
        #: checked (check())
        self._height = None
        self.sort = RadixSort(gpu, key_bits=3 * reference.MORTON_BITS, bits=RADIX_BITS)
        self.params = g.uniform_buffer(d, BVH_PARAMS, "bvh params")
        #: brute force's uniform (trace_resources: tests trace the BVH beside brute force)
        self.brute_params = g.uniform_buffer(d, GRID_PARAMS, "bvh brute params")
        self.state = d.create_buffer(label="bvh state", size=16, usage=STORAGE_RW)
        self.setup: BvhSetup | None = None
        self.leaves = 0
        self.buffers: dict[str, wgpu.GPUBuffer] = {}
        self.ranges = None
        self._geometry = None
        self._bind_key = None
        self._bind_group = None
        self._topology = None      # what the hierarchy depends on (set by prepare/configure)
        self._built_for = None     # _topology of the last full build recorded
        #: the geometry's identity and version (prepare; None from configure: always built)
        self._version = None
        self._recorded_frame = None  # the encoder the build was last recorded into (shared builds)
        self.builds = self.refits = 0
        self.quality_rebuilds = 0  # rebuilds because a refit had grown loose (REFIT_MAX_GROWTH)
        self._tag = 0              # BvhParams walk.z of the last record: number | TREE_FULL
        self._prepared = None      # prepare's inputs when they last resolved the setup
        self._packed_params = (Packed(), Packed())  # BVH_PARAMS, the brute force's GRID_PARAMS
        self._last_build = 0       # the number of the last full build recorded
        self._build_area = None    # (record number, tree_area) of the last full build checked
        self._records: dict[int, tuple] = {}  # number → (builds, refits, "build"/"refit"/"kept")
        self.last_record = None    # "build", "refit" or "kept"
        self.last_state: dict | None = None

    # -- configuration ---------------------------------------------------------------------------

    def prepare_frame(self, ctx):
        self.refit = ctx.settings.bvh_refit
        # what to tell the user when the BVH cannot be bound: the settings that stop using it
        fixes = [f for f, uses in (("shadows='grid'", ctx.structure is self),
                                   ("direct_shadows='map'", ctx.direct_bvh is self)) if uses]
        if fixes:
            self.too_big_fix = f"use {' and '.join(fixes)} or restrict shadow_blockers"
        self.prepare(ctx.scene, ctx.gpu_scene, ctx.settings.shadow_blockers)

    def prepare(self, scene, gpu_scene, blockers=None):
        """Resolve the blocker box and ranges for this frame's geometry."""
        chosen = None if blockers is None else tuple(blockers)
        # as the grid's: nothing to resolve again while the geometry's version holds (every
        # frame prepares: the ranges, box and two packs took ~90 µs, atrium@100k on lavapipe)
        key = (id(gpu_scene), gpu_scene.version, id(gpu_scene.positions),
               id(gpu_scene.indices), chosen)
        if key == self._prepared:
            return
        ranges = blocker_ranges(scene, gpu_scene, blockers)
        box_points = blocker_bounds(scene, gpu_scene, chosen, ranges)
        setup = BvhSetup(np.asarray(box_points.min(axis=0), np.float64),
                         np.asarray(box_points.max(axis=0), np.float64), ranges,
                         scene_offset(gpu_scene), int(ranges[:, 1].sum()))
        self.configure(gpu_scene.positions, gpu_scene.indices, setup,
                       topology=(id(gpu_scene), id(gpu_scene.indices), gpu_scene.triangle_count,
                                 chosen, ranges.tobytes()))
        self._version = (id(gpu_scene), gpu_scene.version)
        self._prepared = key

    def configure(self, positions, indices, setup: BvhSetup, topology=None):
        """Bind world-space geometry buffers (also used directly by the tests). `topology`
        identifies the triangle set: a refit reuses the hierarchy only while it is unchanged
        (None: the buffers' identity and the ranges). It includes the ranges: a reordered mesh
        list of the same size keeps GpuScene's buffers but moves the blockers' triangles."""
        self._prepared = None  # (a caller's own setup: the next prepare resolves again)
        n = setup.triangles
        self._version = None  # prepare() sets it after: a direct configure is always built
        if n < 1:
            raise DeviceLimitError("bvh: no blocker triangles")
        if topology is None:
            topology = (id(positions), id(indices), setup.ranges.tobytes())
        sizes = buffer_sizes(n)
        too_big = {k: v for k, v in sizes.items() if v > self.storage_limit}
        if too_big:
            name, size = max(too_big.items(), key=lambda kv: kv[1])
            raise DeviceLimitError(
                f"bvh: {n} blocker triangles need a {mib(size)} {name} buffer, beyond this "
                f"GPU's {mib(self.storage_limit)} storage binding limit (about "
                f"{self.storage_limit // PACKED_BYTES_PER_TRIANGLE} triangles): "
                f"{self.too_big_fix}")
        blocks = sort_blocks(n)
        if blocks > self.max_groups:
            raise DeviceLimitError(f"bvh: {n} triangles need {blocks} radix-sort workgroups, "
                                   f"beyond this GPU's {self.max_groups} per dispatch")
        if n != self.leaves:
            for b in self.buffers.values():
                b.destroy()
            indirect = {"level_args": wgpu.BufferUsage.INDIRECT}
            self.buffers = {k: self.device.create_buffer(label=f"bvh {k}", size=v,
                                                         usage=STORAGE_RW | indirect.get(k, 0))
                            for k, v in sizes.items()}
            self.leaves = n
            self._built_for = None
        self._set_ranges(setup.ranges)
        self._geometry = (positions, indices)
        self.setup = setup
        if topology != self._topology:
            self._built_for = None
        self._topology = topology
        self.write_params()

    @property
    def packed(self):
        return self.buffers["packed"]

    @property
    def geometry(self):
        """(positions, indices) buffers the build reads and the trace's brute force binds."""
        return self._geometry

    @property
    def offset(self) -> float:
        return self.setup.offset

    def write_params(self):
        s, n = self.setup, self.leaves
        # skipped when unchanged (every frame writes them; most frames repeat them), packed
        # only when an input changed (~20 µs a pack; the key holds every input: scale and pad
        # follow from the box)
        bvh, brute = self._packed_params
        key = (np.asarray(s.lo).tobytes(), np.asarray(s.hi).tobytes(), s.offset, n, len(s.ranges))
        g.write_uniform(self.device.queue, self.params, bvh((*key, self._tag), lambda: (
            BVH_PARAMS.pack(origin=[*s.lo, s.offset], scale=[*s.scale, s.pad],
                            dims=[n, 4 * (n - 1), n, 0],
                            walk=[-(-n // LIST_CHUNK) + 1, len(s.ranges), self._tag, 0]))))
        g.write_uniform(self.device.queue, self.brute_params, brute(key, lambda: GRID_PARAMS.pack(
            origin=[0.0, 0.0, 0.0, s.offset], cell=[0.0] * 4, inv_cell=[0.0] * 4,
            dims=[0, 0, n, 0], walk=[0, len(s.ranges), 0, 0])))

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"bvh": self.params, "bvh_nodes": self.packed, "grid": self.brute_params,
                "positions": positions, "indices": indices, "blocker_ranges": self.ranges}

    # -- the build -------------------------------------------------------------------------------

    def _bind(self):
        b = self.buffers
        key = (id(b["keys"]), id(self.ranges), *(id(x) for x in self._geometry), self.max_groups)
        if key != self._bind_key:
            positions, indices = self._geometry
            resources = {"bvh": self.params, "positions": positions, "indices": indices,
                         "blocker_ranges": self.ranges, "state": self.state, **b}
            self._bind_group = BUILD_BINDINGS.bind_group(self.device, resources)
            if not self.atomic_refit:
                self._level_groups, self._level_resources = {}, resources
                # level_scan's per-dimension limit (its level dispatches spread over y past it)
                self.device.queue.write_buffer(b["level_info"], 4 * (LEVEL_META + 2),
                                               np.array([self.max_groups], np.uint32))
            self.sort.bind(self.leaves, b["keys"], b["values"], b["keys_swap"], b["values_swap"],
                           b["counts"])
            self._bind_key = key

    def record(self, encoder, timer):
        """Record the build: a full one, or with `refit` and an unchanged triangle set since the
        last full build, only the boxes."""
        self._bind()
        n = self.leaves
        full = not (self.refit and self._built_for == self._topology)
        number = self.builds + self.refits + self.kept + 1
        self._tag = number | (TREE_FULL if full else 0)
        self.write_params()
        leaves = dispatch_2d(self.gpu, n, WORKGROUP, self.max_groups)
        nodes = dispatch_2d(self.gpu, 2 * n - 1, WORKGROUP, self.max_groups)
        cp = encoder.begin_compute_pass(label=g.pass_label(self.name), timestamp_writes=timer.writes(self.name))
        p = self.pipelines
        if full:
            cp.set_bind_group(0, self._bind_group)
            cp.set_pipeline(p["morton"])
            cp.dispatch_workgroups(*leaves, 1)
            self.sort.record(cp)
            cp.set_bind_group(0, self._bind_group)
            cp.set_pipeline(p["hierarchy"])
            cp.dispatch_workgroups(*leaves, 1)
        cp.set_bind_group(0, self._bind_group)
        if self.atomic_refit:
            passes = (("clear", nodes), ("refit", leaves), ("pack", leaves))
        else:
            if full:  # the internal nodes by height (bvh_build.wgsl's header)
                for entry, size in (("heights_up", leaves), ("level_count", leaves),
                                    ("level_scan", (1, 1)), ("level_scatter", leaves)):
                    cp.set_pipeline(p[entry])
                    cp.dispatch_workgroups(*size, 1)
            cp.set_pipeline(p["refit"])
            cp.dispatch_workgroups(*leaves, 1)
            cp.set_pipeline(p["refit_level"])
            args = self.buffers["level_args"]
            apart, height = self._levels_to_record(full)
            for h in range(apart):
                cp.set_bind_group(0, self._level_group(h))
                cp.dispatch_workgroups_indirect(args, 12 * h)
            if apart < height:  # the narrow top: one workgroup, level after level
                cp.set_pipeline(p["refit_tail"])
                cp.set_bind_group(0, self._level_group(apart, tail=True))
                cp.dispatch_workgroups(1, 1, 1)
            cp.set_bind_group(0, self._bind_group)
            passes = (("pack", leaves),)
        for entry, size in passes:
            cp.set_pipeline(p[entry])
            cp.dispatch_workgroups(*size, 1)
        cp.end()
        if full:
            self._built_for = self._topology
            self._last_build = number
            self.builds += 1
        else:
            self.refits += 1
        self.last_record = "build" if full else "refit"
        self._records[number] = (self.builds, self.refits, self.last_record)
        self._records.pop(number - RECORDS_KEPT, None)

    def _level_group(self, h: int, tail: bool = False):
        """Group 0 with level_info bound at height h's slice alone (refit_level) or from it on
        (refit_tail), level_args at a stand-in (the dispatches' indirect buffer)."""
        key = (h, tail)
        if key not in self._level_groups:
            size = LEVEL_SLICE * (LEVELS + 1 - h if tail else 1)
            self._level_groups[key] = BUILD_BINDINGS.bind_group(self.device, {
                **self._level_resources, "level_args": self._no_args,
                "level_info": {"buffer": self.buffers["level_info"], "offset": LEVEL_SLICE * h,
                               "size": size}})
        return self._level_groups[key]

    def _levels_to_record(self, full: bool) -> tuple[int, int]:
        """(levels dispatched one by one, levels in all) of the box pass, refit_tail taking
        the rest: a refit of the build whose check read its shape back, its levels below the
        narrow top, then the tail up to its height; a full build, whose shape the GPU finds,
        as the last build of as many leaves read back (the tail takes any level above, however
        wide: correct whatever the new tree, but one workgroup: a scene of another size would
        pass its wide levels through it), or else a dispatch for every height a tree may have
        (LEVELS; empty dispatches above the root cost ~2 µs each on a GPU)."""
        if self._height is None or self._height[3] != self.leaves:
            return LEVELS, LEVELS
        number, height, tail, _ = self._height
        if not full and number == self._last_build:
            return min(tail, height), height
        return min(tail, LEVELS), LEVELS

    def build_key(self):
        """What a build or refit recorded now would be of: the triangle set, the geometry's
        version and the buffers it writes; None (record) after a direct configure, or while
        no valid hierarchy of this triangle set was built (a loose refit's next frame)."""
        if self._version is None or self._built_for != self._topology:
            return None
        return (self._topology, self._version, tuple(id(b) for b in self.buffers.values()))

    def keep(self):
        """A frame of the geometry the last record built: nothing recorded; its number goes
        into the state block (queued before this frame's commands, after the earlier frames'),
        so that its check and stats name it "kept"."""
        number = self.builds + self.refits + self.kept + 1
        self.device.queue.write_buffer(self.state, 12, np.array([number], np.uint32))
        self.kept += 1
        self.last_record = "kept"
        self._records[number] = (self.builds, self.refits, "kept")
        self._records.pop(number - RECORDS_KEPT, None)

    def record_frame(self, encoder, ctx):
        """Record the build (or keep the last: ShadowStructure.record_frame) unless this frame's
        encoder holds it already: the traced direct shadows (passes/direct_traced.py) and the
        indirect shadows share one build per frame."""
        if self._recorded_frame is encoder:
            return
        super().record_frame(encoder, ctx)
        self._recorded_frame = encoder

    def frame_state(self):
        """What recording a frame changes: a dropped recording's build or refit is recorded
        again, not a refit of a build that never ran."""
        return (self._built_key, self._built_for, self.builds, self.refits, self.kept,
                self._last_build)

    def restore_frame_state(self, state):
        (self._built_key, self._built_for, self.builds, self.refits, self.kept,
         self._last_build) = state

    def read_state(self) -> dict:
        """The state block; a frame loop sets `late_state` (the u32 words of a frame in flight's
        copy of it, as for StructureBuild) to check that frame without waiting for the GPU."""
        words = getattr(self, "late_state", None)
        walk, overflow, area, tag = g.read_buffer(self.device, self.state) if words is None else words
        # max_walk: the level pass's tree height (the atomic pass's longest walk, which stops
        # early); overflow bits 8-15: the level pass's first tail level (TAIL_SHIFT)
        return {"max_walk": int(walk), "overflow": int(overflow) & 0xFF,
                "tail_from": int(overflow) >> TAIL_SHIFT,
                "tree_area": int(area) / AREA_UNIT, "record": int(tag) & ~TREE_FULL,
                "full_build": bool(int(tag) & TREE_FULL)}

    def check(self) -> bool:
        """After a frame: True (no pool to grow); raises when a leaf's walk up the tree was cut
        short (the boxes would be wrong)."""
        st = self.last_state = self.read_state()
        if st["overflow"] & DEPTH_FULL:
            raise PoolOverflowError(
                f"bvh build: a leaf has more than {MAX_DEPTH} ancestors among the "
                f"{self.leaves} blocker triangles, which a Karras tree over 30-bit codes cannot: "
                "use shadows='grid' and report this scene")
        if st["full_build"] and not self.atomic_refit:
            # the level pass: the tree's height and where its narrow top begins
            self._height = (st["record"], st["max_walk"], st["tail_from"], self.leaves)
        self._check_looseness(st)
        return True

    def _check_looseness(self, st: dict):
        """Remember a full build's tree_area; after a refit of the latest build (recorded after
        it, no newer build since) that measures more than REFIT_MAX_GROWTH times it, have the
        next record rebuild (the frames in flight recorded before that stay refits)."""
        if st["full_build"]:
            self._build_area = (st["record"], st["tree_area"])
        elif (self._build_area is not None and self._build_area[0] == self._last_build
              and st["record"] > self._last_build and self._built_for is not None
              and st["tree_area"] > REFIT_MAX_GROWTH * self._build_area[1]):
            self._built_for = None
            self.quality_rebuilds += 1

    def stats(self) -> dict:
        """Frame.stats entries of the last frame checked: with frames in flight, its own record's
        (the state block names it) and setup, not the latest recorded."""
        st = self.last_state or {}
        builds, refits, update = self._records.get(st.get("record"),
                                                   (self.builds, self.refits, self.last_record))
        return {"bvh_leaves": self.setup.triangles if self.setup else self.leaves,
                "bvh_builds": builds, "bvh_refits": refits,
                "bvh_update": update, "bvh_max_walk": st.get("max_walk", 0),
                "bvh_tree_area": st.get("tree_area", 0.0),
                "bvh_quality_rebuilds": self.quality_rebuilds,
                "bvh_bytes": self.memory_bytes()}

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in (*self.buffers.values(), self.state, self.params,
                                         self.ranges) if b is not None) + self.sort.memory_bytes()


    # -- read-back (tests, debugging) ------------------------------------------------------------

    def read_build(self) -> dict:
        """The built structure in numpy, node ids as in reference/bvh.py: sorted codes,
        order (triangle per sorted leaf), children (n − 1, 2), parents (2n − 1),
        bounds (2n − 1, 2, 3) float32 (unpadded), packed leaf vertices (n, 3, 3), the 4-wide
        trace nodes (n − 1, 16) uint32 (reference.pack_wide's layout)."""
        d, b, n = self.device, self.buffers, self.leaves
        bits = g.read_buffer(d, b["bounds"]).reshape(-1, 8)[:, :6]
        neg = (bits & np.uint32(0x80000000)) == 0  # ordered bits of a negative float
        raw = np.where(neg, ~bits, bits & np.uint32(0x7FFFFFFF)).astype(np.uint32)
        words = g.read_buffer(d, b["packed"]).reshape(-1, 4)
        leaves = words[4 * (n - 1):4 * (n - 1) + 3 * n, :3].view(np.float32).reshape(n, 3, 3)
        return {"sorted_codes": g.read_buffer(d, b["keys"])[:n],
                "order": g.read_buffer(d, b["values"])[:n],
                "children": g.read_buffer(d, b["children"]).reshape(-1, 2)[:max(n - 1, 0)],
                "parents": g.read_buffer(d, b["parents"])[:2 * n - 1],
                "bounds": raw.view(np.float32).reshape(-1, 2, 3), "leaves": leaves,
                "nodes": words[:4 * (n - 1)].reshape(-1, reference.WIDE_WORDS)}

    def read_levels(self) -> dict:
        """The level box pass's lists (tests): per height 1 … LEVELS its nodes (arrays of
        internal node ids, in the order the GPU ranked them), the tree's height and overflow."""
        info = g.read_buffer(self.device, self.buffers["level_info"])
        nodes = g.read_buffer(self.device, self.buffers["level_nodes"])
        slices = info[:LEVEL_META].reshape(LEVELS, -1)
        return {"levels": [nodes[s:s + c] for s, c in slices[:, :2]],
                "height": int(info[LEVEL_META]), "overflow": int(info[LEVEL_META + 1]),
                "args": g.read_buffer(self.device, self.buffers["level_args"]).reshape(LEVELS, 3)}

    def depth(self) -> int:
        """The deepest leaf's depth (a CPU walk of the read-back hierarchy)."""
        r = self.read_build()
        return reference.check_hierarchy(r["children"], r["parents"], self.leaves)["depth"]
