"""Shadow structure "grid" (pass 5): the world-space N³ grid of per-cell triangle linked lists the
blocked-IL pass traces segments through (docs/PIPELINE.md "Indirect shadows: 3D grid of
triangle lists"; its trace is wgsl/structures/grid.wgsl).

Rebuilt every frame on the GPU, so moving objects just work. Buffers: `head` (N³ atomic u32,
cleared to LIST_END = 0xffffffff), `nodes` ({triangle, next} pairs), a `state` block (node counter,
overflow bits, big-triangle count) and a queue of big triangles that are inserted one cell row
per invocation (see grid_build.wgsl). Overflow is never silent: `check()` reads the counter after
the frame, grows the pool to 1.25× what was needed and asks the renderer to rebuild, or raises
PoolOverflowError when that would pass the device's storage-buffer binding limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import DeviceLimitError
from ...gpu import resources as g
from ...gpu.bindings import Storage, Uniform
from ...gpu.layouts import GRID_PARAMS
from ...gpu.uniforms import Packed
from .base import (
    BIG_CAPACITY,
    LIST_CHUNK,
    NODE_BYTES,
    STORAGE_RW,
    ListStructureBuild,
    blocker_bounds,
    blocker_ranges,
    blocker_triangle_count,
    grid_box,
    scene_offset,
)

#: triangles covering more cells than this are inserted one cell row per invocation: each
#: insertion is a chain of two dependent atomics, so no thread may insert thousands of nodes
#: (a Cornell floor took 14 ms in one H100 thread at 4096); see grid_build.wgsl
BIG_CELLS = 64

#: the build's bindings (grid_build.wgsl)
BUILD_BINDINGS = (Uniform("grid", GRID_PARAMS), Storage("positions", "array<f32>"),
                  Storage("indices", "array<u32>"), Storage("blocker_ranges", "array<vec2u>"),
                  Storage("head", "array<atomic<u32>>", rw=True),
                  Storage("nodes", "array<vec2u>", rw=True),
                  Storage("state", "array<atomic<u32>, 4>", rw=True),
                  Storage("big", "array<u32>", rw=True), Storage("packed", "array<vec4f>", rw=True))
#: what the grid's trace reads (structures/grid.wgsl)
TRACE_BINDINGS = (Uniform("grid", GRID_PARAMS), Storage("grid_head", "array<u32>"),
                  Storage("grid_nodes", "array<vec2u>"), Storage("grid_vertices", "array<vec4f>"))


@dataclass
class GridSetup:
    """What one build covers: resolved from the scene and settings by `GridPass.prepare`."""
    n: int
    origin: np.ndarray     # grid box min corner (3,)
    cell: np.ndarray       # cell size (3,)
    ranges: np.ndarray     # (R, 2) uint32: blocker triangles (first, count)
    offset: float          # endpoint lift in metres
    triangles: int         # blocker triangle count
    estimate: int          # node count estimate (upper bound from bounding boxes)



def estimate_nodes(points: np.ndarray, triangles: np.ndarray, origin, cell, n: int) -> int:
    """Σ over triangles of the cells their bounding boxes touch: an upper bound on the nodes."""
    if len(triangles) == 0:
        return 0
    v = points[triangles].astype(np.float64)  # (T, 3, 3)
    a = np.clip(np.floor((v.min(axis=1) - origin) / cell - 1e-4), 0, n - 1)
    b = np.clip(np.floor((v.max(axis=1) - origin) / cell + 1e-4), 0, n - 1)
    return int(np.prod(b - a + 1, axis=1).sum())


class GridPass(ListStructureBuild):
    mode = "grid"
    name = "grid_build"
    label = "grid"
    trace_shader = "structures/grid.wgsl"
    trace_bindings = TRACE_BINDINGS
    build_bindings = BUILD_BINDINGS
    debug_buffer = "grid.occupancy"  # N×N×N [z, y, x] uint32: triangles per cell
    loop_advice = "Use a finer `grid`, or fewer shadow_blockers"

    def __init__(self, gpu, storage_limit: int | None = None, big_cells: int = BIG_CELLS):
        super().__init__(gpu, "grid_build.wgsl", storage_limit, BIG_CELLS=big_cells)
        self.big_cells = big_cells
        self.params = g.uniform_buffer(self.device, GRID_PARAMS, "grid params")
        self._size_big_queue(BIG_CAPACITY)  # fixed: 256 KiB
        self._setup_key = None
        self._structure_key = None
        self._packed_params = Packed()

    # -- configuration ---------------------------------------------------------------------------

    def prepare_frame(self, ctx):
        s = ctx.settings
        triangles = blocker_triangle_count(ctx.scene, ctx.gpu_scene, s.shadow_blockers)
        self.prepare(ctx.scene, ctx.gpu_scene, self.grid_size(s, ctx.cpu, triangles),
                     s.shadow_blockers, s.node_capacity)

    def prepare(self, scene, gpu_scene, n: int, blockers=None, node_capacity: int | None = None):
        """Resolve the grid box, blocker ranges and pool size for this frame's geometry."""
        # GpuScene.version changes with every geometry upload (moved meshes are rewritten in
        # place, so buffer identity is not enough): the box follows the geometry every frame.
        chosen = None if blockers is None else tuple(blockers)
        key = (id(gpu_scene), gpu_scene.version, id(gpu_scene.positions), id(gpu_scene.indices),
               n, chosen)
        if key == self._setup_key:
            return self.reserve(node_capacity)
        # The triangle set (and so the pool estimate) changes only with the mesh list or N;
        # a moving mesh changes the box alone (the pool grows on overflow if it must).
        structure = (id(gpu_scene), id(gpu_scene.indices), gpu_scene.triangle_count, n, chosen)
        ranges = blocker_ranges(scene, gpu_scene, blockers)
        points = gpu_scene.world_positions
        box_points = blocker_bounds(scene, gpu_scene, chosen, ranges)
        origin, cell = grid_box(box_points, n)
        offset = scene_offset(gpu_scene)
        if self.setup is not None and structure == self._structure_key:
            estimate = self.setup.estimate
        else:
            tris = np.concatenate([gpu_scene.world_triangles[f:f + c] for f, c in ranges])
            estimate = estimate_nodes(points, tris, origin, cell, n)
        setup = GridSetup(n, origin, cell, ranges, offset, int(ranges[:, 1].sum()), estimate)
        self.configure(gpu_scene.positions, gpu_scene.indices, setup)
        self._setup_key, self._structure_key = key, structure
        self.reserve(node_capacity)

    def configure(self, positions, indices, setup: GridSetup):
        """Bind raw world-space geometry buffers (also used directly by the tests: then every
        frame builds, build_key None)."""
        self._setup_key = None  # prepare() sets it after
        n = setup.n
        if not 1 <= n <= 1024:
            raise DeviceLimitError(f"grid N={n} out of range 1..1024")
        head_bytes = 4 * n ** 3
        if head_bytes > self.storage_limit:
            raise DeviceLimitError(
                f"grid N={n} needs a {head_bytes >> 20} MiB head buffer ({n}³ cells × 4 bytes), "
                f"beyond this GPU's {self.storage_limit >> 20} MiB storage binding limit: "
                f"lower `grid` (N ≤ {int((self.storage_limit // 4) ** (1 / 3))})")
        if self.head is None or self.head.size != head_bytes:
            self.head = self.device.create_buffer(label="grid head", size=head_bytes,
                                                  usage=STORAGE_RW)
        self._set_ranges(setup.ranges)
        self._set_packed(indices, "use shadows='brute' or fewer triangles")
        self._configured(positions, indices, setup)

    @property
    def generation(self):
        """Changes whenever a buffer the trace binds was replaced."""
        return (id(self.head), id(self.nodes), id(self.ranges), id(self.params), id(self.packed),
                *(id(b) for b in self._geometry))

    trace_generation = generation

    def build_key(self):
        """The setup prepare() resolved (the geometry's version, N, the blockers; None after a
        direct configure), the pool and every buffer the build writes."""
        if self._setup_key is None:
            return None
        return (self._setup_key, self.generation, self.capacity, id(self.state), id(self.big),
                self.big_capacity)

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"grid": self.params, "grid_head": self.head, "grid_nodes": self.nodes,
                "grid_vertices": self.packed, "positions": positions, "indices": indices,
                "blocker_ranges": self.ranges}

    def write_params(self):
        s = self.setup
        # packed only when an input changed (every frame records the build: ~25 µs a pack)
        key = (np.asarray(s.origin).tobytes(), np.asarray(s.cell).tobytes(), s.offset, s.n,
               self.capacity, s.triangles, len(s.ranges), self.big_capacity)
        g.write_uniform(self.device.queue, self.params, self._packed_params(key, lambda: (
            GRID_PARAMS.pack(
                origin=[*s.origin, s.offset], cell=[*s.cell, 0.0], inv_cell=[*(1.0 / s.cell), 0.0],
                dims=[s.n, self.capacity, s.triangles, 0],
                walk=[-(-self.capacity // LIST_CHUNK) + 1, len(s.ranges), self.big_capacity, 0]))))

    # -- the build -------------------------------------------------------------------------------

    def build_resources(self) -> dict:
        return {"grid": self.params, "head": self.head, "nodes": self.nodes, "packed": self.packed}

    @property
    def clear_items(self) -> int:
        return self.setup.n ** 3  # one list head per cell

    def check(self) -> bool:
        """After a frame: True when the grid was complete. On node overflow grows the pool (the
        caller must then rebuild); raises PoolOverflowError when it cannot grow."""
        st = self.last_state = self.read_state()
        s = self.setup
        self._check_big_queue(st, "grid build", f"{self.big_cells} cells of the {s.n}³ grid",
                              f"lower `grid` (N={s.n}) or restrict `shadow_blockers`")
        return self._grow_on_overflow(st, lambda needed, limit_nodes: (
            f"grid build: {s.triangles} blocker triangles in a {s.n}³ grid need {needed} list "
            f"nodes ({needed * NODE_BYTES >> 20} MiB), beyond this GPU's storage binding limit "
            f"of {self.storage_limit} bytes ({limit_nodes} nodes; the pool held "
            f"{self.capacity}): lower `grid` (N={s.n}) or restrict `shadow_blockers`"))

    # -- read-back -------------------------------------------------------------------------------

    def stats(self) -> dict:
        return dict(grid_nodes=self.last_state["nodes"], grid_capacity=self.capacity,
                    grid_rebuilds=self.rebuilds, grid=self.setup.n)

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in (self.head, self.nodes, self.state, self.big,
                                         self.big_args, self.packed, self.ranges, self.params)
                   if b is not None)

    def debug_view(self) -> np.ndarray:
        return self.occupancy()

    def occupancy(self) -> np.ndarray:
        """Triangles per cell, N×N×N uint32 indexed [z, y, x] (read_lists' list index is the
        cell, (z·N + y)·N + x)."""
        n = self.setup.n
        cells, _ = self.read_lists()
        return np.bincount(cells, minlength=n ** 3).astype(np.uint32).reshape(n, n, n)

