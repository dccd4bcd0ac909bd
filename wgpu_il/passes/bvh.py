"""Pass 5, BVH build (shadows="bvh"): a linear BVH over the blocker triangles, built on the GPU
every frame (Karras 2012), which the blocked-IL pass walks per segment (common/bvh_trace.wgsl).

Why beside the grid: a uniform grid puts many triangles in the cells near detailed geometry
(issue 16, H100 1280×1024 K = 15: 4.9 triangle tests per segment in the 34-triangle Cornell box,
82 in the 81k-triangle atrium, 220 at 1M), while a BVH's cost grows with log T.

The build, in one compute pass (bvh_build.wgsl, radix_sort.wgsl): Morton codes of the triangle
box centres over the blocker box → stable 8 × 4-bit radix sort → Karras' internal nodes →
leaf boxes merged up the tree with atomics → the trace's nodes (both child boxes per node). A
**refit** (`refit=True`) keeps the sort and hierarchy of the last full build while the
triangle set stays the same (meshes only moved: GpuScene rewrites positions in place) and
redoes only the boxes: cheaper, but the tree fits the moved geometry less well. Buffers are
sized from the triangle count, exactly: no pool to overflow; past the storage-binding limit
`configure` raises DeviceLimitError, and the build's own depth check raises in `check()`.

wgpu_il/reference/bvh.py is the same build in numpy (the tests compare them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import wgpu

from .. import gpu as g
from ..errors import DeviceLimitError, PoolOverflowError
from ..layouts import GRID_PARAMS
from ..reference import bvh as reference
from .grid import (
    LIST_CHUNK,
    SHADOW_OFFSET,
    STORAGE_RW,
    WORKGROUP,
    blocker_bounds,
    blocker_ranges,
    dispatch_2d,
    entry_pipelines,
    explicit_layout,
    layout_bind_group,
)

#: radix sort: 4-bit digits, 8 passes for 32-bit keys (the codes use 30), blocks of 2048 keys
#: (radix_sort.wgsl: 128 threads × 16 keys)
RADIX_BITS, RADIX_PASSES, RADIX_BLOCK = 4, 8, 2048
DIGITS = 1 << RADIX_BITS
#: box padding as a fraction of the blocker box's largest extent (bvh_build.wgsl node_box):
#: the box test may only err towards testing a triangle; 1e-5 of the 5.9 m occluder scene is
#: 0.06 mm, far above f32 rounding (~1e-7 of the scene) and far below any triangle's size
BOX_PAD = 1e-5
#: state[1] bit of bvh_build.wgsl: a leaf had more ancestors than MAX_DEPTH (never for a Karras
#: tree of 30-bit codes: reported rather than trusted)
DEPTH_FULL = 1
MAX_DEPTH = 64
#: shadows="auto": the grid below this many blocker triangles, the BVH from it on. The grid wins
#: in tiny scenes (cornell, 34 triangles: 4.9 tests and 4.4 cells per segment against the BVH's
#: 11 nodes); the BVH's walk grows with log T where the grid's lists grow with detail. Lavapipe
#: (320×256, K = 15, wall ms of the shadow work; grid N = 32, the CPU cap): cornell grid 586 /
#: BVH 1164, atrium 9.6k 2010 / 2460, atrium 81k 9777 / 2064, atrium 422k 36090 / 4002 (grid
#: 983 tests per segment, BVH 43 nodes + 1.3 tests): the curves cross near 15k triangles there.
#: The GPU value is PROVISIONAL, to be measured on the H100 (benchmarks/gpu_session.sh,
#: bvh-scaling step) and set where the two trace times cross.
AUTO_BVH_MIN_TRIANGLES = 8192
AUTO_BVH_MIN_TRIANGLES_CPU = 16384
#: trace node (4 vec4f) per internal node + 3 vec4f per leaf
PACKED_BYTES_PER_TRIANGLE = 7 * 16


def choose_structure(blocker_triangles: int, cpu: bool = False) -> tuple[str, str]:
    """The indirect-shadow structure for shadows="auto": ("grid" or "bvh", why). `cpu`: the
    adapter is a CPU (lavapipe), whose crossover lies elsewhere (AUTO_BVH_MIN_TRIANGLES_CPU)."""
    t = int(blocker_triangles)
    name = "AUTO_BVH_MIN_TRIANGLES_CPU" if cpu else "AUTO_BVH_MIN_TRIANGLES"
    least = AUTO_BVH_MIN_TRIANGLES_CPU if cpu else AUTO_BVH_MIN_TRIANGLES
    if t < least:
        return "grid", (f"{t} blocker triangles < {least} ({name}): the grid walks fewer steps "
                        "in small scenes")
    return "bvh", (f"{t} blocker triangles ≥ {least} ({name}): the BVH's walk grows with log T, "
                   "the grid's lists with detail")


@dataclass
class BvhSetup:
    """What one build covers: resolved from the scene and settings by `BvhPass.prepare`."""
    lo: np.ndarray         # blocker box min corner (3,): the Morton grid's origin
    hi: np.ndarray         # blocker box max corner (3,)
    ranges: np.ndarray     # (R, 2) uint32: blocker triangles (first, count)
    offset: float          # endpoint lift in metres (as the grid's)
    triangles: int         # blocker triangle count = leaves

    @property
    def scale(self) -> np.ndarray:
        return reference.quantise_scale(self.lo, self.hi)

    @property
    def pad(self) -> float:
        return BOX_PAD * max(float(np.max(self.hi - self.lo)), 1e-6)


class BvhPass:
    name = "bvh_build"
    label = "bvh"
    outputs = ()  # buffers, not textures

    def __init__(self, gpu, storage_limit: int | None = None, refit: bool = False):
        self.gpu = gpu
        self.device = d = gpu.device
        self.storage_limit = storage_limit or gpu.limit("max-storage-buffer-binding-size")
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        #: refit instead of rebuilding while the triangle set is unchanged
        self.refit = refit
        self.layout = explicit_layout(d, ["uniform", "read", "read", "read"] + ["rw"] * 7)
        self.pipelines = entry_pipelines(d, "bvh_build.wgsl", self.layout,
                                         ["morton", "hierarchy", "clear", "refit", "pack"],
                                         WORKGROUP=WORKGROUP)
        self.radix_layout = explicit_layout(d, ["uniform", "read", "read", "rw", "rw", "rw"])
        self.radix = entry_pipelines(d, "radix_sort.wgsl", self.radix_layout,
                                     ["count", "scan", "scatter"])
        self.params = g.uniform_buffer(d, GRID_PARAMS, "bvh params")
        self.state = d.create_buffer(label="bvh state", size=16, usage=STORAGE_RW)
        self.radix_params = [d.create_buffer(label=f"bvh radix pass {i}", size=16,
                                             usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
                             for i in range(RADIX_PASSES)]
        self.setup: BvhSetup | None = None
        self.leaves = 0
        self.buffers: dict[str, wgpu.GPUBuffer] = {}
        self.ranges = None
        self._geometry = None
        self._bind_key = None
        self._bind_group = None
        self._radix_groups = None
        self._topology = None      # what the hierarchy depends on (set by prepare/configure)
        self._built_for = None     # _topology of the last full build recorded
        self.builds = self.refits = 0
        self.last_record = None    # "build" or "refit"
        self.last_state: dict | None = None

    # -- configuration ---------------------------------------------------------------------------

    def prepare(self, scene, gpu_scene, blockers=None):
        """Resolve the blocker box and ranges for this frame's geometry (as GridPass.prepare)."""
        chosen = None if blockers is None else tuple(blockers)
        ranges = blocker_ranges(scene, gpu_scene, blockers)
        if blockers is None:
            box_points = np.array(gpu_scene.bounds)
        else:
            box_points = blocker_bounds(scene, gpu_scene, chosen, ranges)
        lo, hi = gpu_scene.bounds
        offset = SHADOW_OFFSET * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
        setup = BvhSetup(np.asarray(box_points.min(axis=0), np.float64),
                         np.asarray(box_points.max(axis=0), np.float64), ranges, offset,
                         int(ranges[:, 1].sum()))
        self.configure(gpu_scene.positions, gpu_scene.indices, setup,
                       topology=(id(gpu_scene), id(gpu_scene.indices), gpu_scene.triangle_count,
                                 chosen))

    def configure(self, positions, indices, setup: BvhSetup, topology=None):
        """Bind world-space geometry buffers (also used directly by the tests). `topology`
        identifies the triangle set: a refit reuses the hierarchy only while it is unchanged
        (None: the buffers' identity and the ranges)."""
        n = setup.triangles
        if n < 1:
            raise DeviceLimitError("bvh: no blocker triangles")
        if topology is None:
            topology = (id(positions), id(indices), setup.ranges.tobytes())
        sizes = {"keys": 4 * n, "values": 4 * n, "keys_swap": 4 * n, "values_swap": 4 * n,
                 "counts": 4 * DIGITS * -(-n // RADIX_BLOCK), "children": 8 * max(n - 1, 1),
                 "parents": 4 * (2 * n - 1), "bounds": 32 * (2 * n - 1),
                 "packed": max(16 * (4 * (n - 1) + 3 * n), 48)}
        too_big = {k: v for k, v in sizes.items() if v > self.storage_limit}
        if too_big:
            name, size = max(too_big.items(), key=lambda kv: kv[1])
            raise DeviceLimitError(
                f"bvh: {n} blocker triangles need a {size >> 20} MiB {name} buffer, beyond this "
                f"GPU's {self.storage_limit >> 20} MiB storage binding limit (about "
                f"{self.storage_limit // PACKED_BYTES_PER_TRIANGLE} triangles): use "
                "shadows='grid' or restrict shadow_blockers")
        blocks = -(-n // RADIX_BLOCK)
        if blocks > self.max_groups:
            raise DeviceLimitError(f"bvh: {n} triangles need {blocks} radix-sort workgroups, "
                                   f"beyond this GPU's {self.max_groups} per dispatch")
        if n != self.leaves:
            for b in self.buffers.values():
                b.destroy()
            self.buffers = {k: self.device.create_buffer(label=f"bvh {k}", size=v,
                                                         usage=STORAGE_RW)
                            for k, v in sizes.items()}
            for i, buf in enumerate(self.radix_params):
                self.device.queue.write_buffer(buf, 0, np.array(
                    [RADIX_BITS * i, n, blocks, 0], np.uint32))
            self.leaves = n
            self._built_for = None
        if self.setup is None or not np.array_equal(self.setup.ranges, setup.ranges):
            self.ranges = self.device.create_buffer_with_data(
                label="bvh blocker ranges", data=np.ascontiguousarray(setup.ranges, np.uint32),
                usage=wgpu.BufferUsage.STORAGE)
        self._geometry = (positions, indices)
        self.setup = setup
        if topology != self._topology:
            self._built_for = None
        self._topology = topology

    # what the blocked-IL pass binds in the grid's slots (only `packed` and `params` are read)
    @property
    def packed(self):
        return self.buffers["packed"]

    @property
    def head(self):
        return self.buffers["keys"]

    @property
    def nodes(self):
        return self.buffers["children"]

    @property
    def geometry(self):
        """(positions, indices) buffers the build reads and the trace's brute force binds."""
        return self._geometry

    @property
    def generation(self):
        """Changes whenever a buffer the trace binds was replaced."""
        return (id(self.packed), id(self.ranges), id(self.params), *(id(b) for b in self._geometry))

    def write_params(self):
        s, n = self.setup, self.leaves
        self.device.queue.write_buffer(self.params, 0, GRID_PARAMS.pack(
            origin=[*s.lo, s.offset], cell=[*s.scale, s.pad], inv_cell=[0.0] * 4,
            dims=[n, 4 * (n - 1), n, 0], walk=[-(-n // LIST_CHUNK) + 1, len(s.ranges), 0, 0]))

    # -- the build -------------------------------------------------------------------------------

    def _bind(self):
        b = self.buffers
        key = (self.generation, id(self.state), id(b["keys"]))
        if key != self._bind_key:
            self._bind_group = layout_bind_group(self.device, self.layout, [
                self.params, *self._geometry, self.ranges, b["keys"], b["values"], b["children"],
                b["parents"], b["bounds"], b["packed"], self.state])
            pairs = [(b["keys"], b["values"]), (b["keys_swap"], b["values_swap"])]
            self._radix_groups = [
                layout_bind_group(self.device, self.radix_layout, [
                    self.radix_params[i], *pairs[i % 2], *pairs[1 - i % 2], b["counts"]])
                for i in range(RADIX_PASSES)]
            self._bind_key = key

    def record(self, encoder, timer):
        """Record the build: a full one, or with `refit` and an unchanged triangle set since the
        last full build, only the boxes."""
        self.write_params()
        self._bind()
        n = self.leaves
        full = not (self.refit and self._built_for == self._topology)
        leaves = dispatch_2d(self.gpu, n, WORKGROUP, self.max_groups)
        nodes = dispatch_2d(self.gpu, 2 * n - 1, WORKGROUP, self.max_groups)
        blocks = -(-n // RADIX_BLOCK)
        cp = encoder.begin_compute_pass(label=self.name, timestamp_writes=timer.writes(self.name))
        p = self.pipelines
        if full:
            cp.set_bind_group(0, self._bind_group)
            cp.set_pipeline(p["morton"])
            cp.dispatch_workgroups(*leaves, 1)
            for group in self._radix_groups:  # an even count: the result is back in keys/values
                cp.set_bind_group(0, group)
                cp.set_pipeline(self.radix["count"])
                cp.dispatch_workgroups(blocks, 1, 1)
                cp.set_pipeline(self.radix["scan"])
                cp.dispatch_workgroups(1, 1, 1)
                cp.set_pipeline(self.radix["scatter"])
                cp.dispatch_workgroups(blocks, 1, 1)
            cp.set_bind_group(0, self._bind_group)
            cp.set_pipeline(p["hierarchy"])
            cp.dispatch_workgroups(*leaves, 1)
        cp.set_bind_group(0, self._bind_group)
        for entry, size in (("clear", nodes), ("refit", leaves), ("pack", leaves)):
            cp.set_pipeline(p[entry])
            cp.dispatch_workgroups(*size, 1)
        cp.end()
        if full:
            self._built_for = self._topology
            self.builds += 1
        else:
            self.refits += 1
        self.last_record = "build" if full else "refit"

    def read_state(self) -> dict:
        walk, overflow, _, _ = g.read_buffer(self.device, self.state)
        return {"max_walk": int(walk), "overflow": int(overflow)}

    def check(self) -> bool:
        """After a frame: True (no pool to grow); raises when a leaf's walk up the tree was cut
        short (the boxes would be wrong)."""
        st = self.last_state = self.read_state()
        if st["overflow"] & DEPTH_FULL:
            raise PoolOverflowError(
                f"bvh build: a leaf has more than {MAX_DEPTH} ancestors among the "
                f"{self.leaves} blocker triangles, which a Karras tree over 30-bit codes cannot: "
                "use shadows='grid' and report this scene")
        return True

    def stats(self) -> dict:
        """Frame.stats entries of the last frame."""
        st = self.last_state or {}
        return {"bvh_leaves": self.leaves, "bvh_builds": self.builds, "bvh_refits": self.refits,
                "bvh_update": self.last_record, "bvh_max_walk": st.get("max_walk", 0),
                "bvh_bytes": self.memory_bytes()}

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in (*self.buffers.values(), self.state, self.params,
                                         self.ranges, *self.radix_params) if b is not None)

    # -- read-back (tests, debugging) ------------------------------------------------------------

    def read_build(self) -> dict:
        """The built structure in numpy, node ids as in reference/bvh.py: sorted codes,
        order (triangle per sorted leaf), children (n − 1, 2), parents (2n − 1),
        bounds (2n − 1, 2, 3) float32 (unpadded), packed leaf vertices (n, 3, 3)."""
        d, b, n = self.device, self.buffers, self.leaves
        bits = g.read_buffer(d, b["bounds"]).reshape(-1, 8)[:, :6]
        neg = (bits & np.uint32(0x80000000)) == 0  # ordered bits of a negative float
        raw = np.where(neg, ~bits, bits & np.uint32(0x7FFFFFFF)).astype(np.uint32)
        packed = g.read_buffer(d, b["packed"], np.float32).reshape(-1, 4)
        leaves = packed[4 * (n - 1):4 * (n - 1) + 3 * n, :3].reshape(n, 3, 3)
        return {"sorted_codes": g.read_buffer(d, b["keys"])[:n],
                "order": g.read_buffer(d, b["values"])[:n],
                "children": g.read_buffer(d, b["children"]).reshape(-1, 2)[:max(n - 1, 0)],
                "parents": g.read_buffer(d, b["parents"])[:2 * n - 1],
                "bounds": raw.view(np.float32).reshape(-1, 2, 3), "leaves": leaves}

    def depth(self) -> int:
        """The deepest leaf's depth (a CPU walk of the read-back hierarchy)."""
        r = self.read_build()
        return reference.check_hierarchy(r["children"], r["parents"], self.leaves)["depth"]
