"""Shadow structure "occupancy" (pass 5): the world-space N³ grid of the grid pass,
but one bit per cell — set when any blocker triangle overlaps the cell (the grid's exact,
conservative triangle/box test) — and no lists: the trace only walks cells
(structures/occupancy.wgsl) and calls a segment blocked when it crosses an occupied cell that
is not among the `occupancy_skip` cells at either end that lies inside the grid.

Approximate by design (docs/PIPELINE.md "Variants"; docs/SHADOW_STRUCTURES.md states the bias): it
over-blocks (a cell is occupied as soon as a triangle touches it, wherever the segment crosses
it) and under-blocks only where the blocker lies in an ignored end cell. No node pool, so no
pool overflow; only the big-triangle queue can overflow (PoolOverflowError, as for the grid).
"""

from __future__ import annotations

import numpy as np

from ...errors import DeviceLimitError
from ...gpu import resources as g
from ...gpu.bindings import Storage, Uniform
from ...gpu.layouts import GRID_PARAMS
from .base import (
    STORAGE_RW,
    StructureBuild,
    blocker_bounds,
    blocker_ranges,
    grid_box,
    scene_offset,
)
from .grid import BIG_CELLS, GridSetup

#: the build's bindings (occupancy_build.wgsl)
BUILD_BINDINGS = (Uniform("grid", GRID_PARAMS), Storage("positions", "array<f32>"),
                  Storage("indices", "array<u32>"), Storage("blocker_ranges", "array<vec2u>"),
                  Storage("bits", "array<atomic<u32>>", rw=True),
                  Storage("state", "array<atomic<u32>, 4>", rw=True),
                  Storage("big", "array<u32>", rw=True))
#: what the occupancy trace reads (structures/occupancy.wgsl): the bits, as `grid_head`
TRACE_BINDINGS = (Uniform("grid", GRID_PARAMS), Storage("grid_head", "array<u32>"))


class OccupancyPass(StructureBuild):
    mode = "occupancy"
    name = "occupancy_build"
    label = "occupancy"
    count_name = "occupied"  # cells newly flagged
    trace_shader = "structures/occupancy.wgsl"
    trace_bindings = TRACE_BINDINGS
    build_bindings = BUILD_BINDINGS
    debug_buffer = "grid.occupancy"  # N×N×N [z, y, x] uint32: 0/1 per cell
    exact = False  # over-blocks by design (docs/SHADOW_STRUCTURES.md)

    def __init__(self, gpu, storage_limit: int | None = None, big_cells: int = BIG_CELLS):
        super().__init__(gpu, "occupancy_build.wgsl", storage_limit, BIG_CELLS=big_cells)
        self.big_cells = big_cells
        self.params = g.uniform_buffer(self.device, GRID_PARAMS, "occupancy params")
        #: big-triangle queue: one slot per blocker triangle, at most BIG_CAPACITY (configure)
        self._size_big_queue(1)
        self.skip = 1
        self.capacity = 0

    @classmethod
    def grid_size(cls, settings, cpu: bool, blocker_triangles: int) -> int:
        """N: the `grid` setting, else 64 on a GPU / 32 on a CPU adapter (lavapipe): the
        answer is only as fine as the cells, so N sets the accuracy, not the speed."""
        if settings.grid is not None:
            return settings.grid
        return 32 if cpu else 64

    def prepare_frame(self, ctx):
        s = ctx.settings
        self.prepare(ctx.scene, ctx.gpu_scene, self.grid_size(s, ctx.cpu, 0), s.shadow_blockers,
                     s.occupancy_skip)

    def prepare(self, scene, gpu_scene, n: int, blockers=None, skip: int = 1):
        """Resolve the grid box (the grid pass's: the blockers' padded bounds) for this frame."""
        chosen = None if blockers is None else tuple(blockers)
        ranges = blocker_ranges(scene, gpu_scene, blockers)
        box_points = blocker_bounds(scene, gpu_scene, chosen, ranges)
        origin, cell = grid_box(box_points, n)
        offset = scene_offset(gpu_scene)
        self.configure(gpu_scene.positions, gpu_scene.indices,
                       GridSetup(n, origin, cell, ranges, offset, int(ranges[:, 1].sum()), 0),
                       skip)

    def configure(self, positions, indices, setup: GridSetup, skip: int = 1):
        n = setup.n
        if not 1 <= n <= 1024:
            raise DeviceLimitError(f"grid N={n} out of range 1..1024")
        bits_bytes = 4 * -(-n ** 3 // 32)
        if bits_bytes > self.storage_limit:
            raise DeviceLimitError(
                f"occupancy grid N={n} needs {bits_bytes >> 20} MiB of bits, beyond this GPU's "
                f"{self.storage_limit >> 20} MiB storage binding limit: lower `grid`")
        if self.head is None or self.head.size != bits_bytes:
            self.head = self.device.create_buffer(label="occupancy bits", size=bits_bytes,
                                                  usage=STORAGE_RW)
        self._set_ranges(setup.ranges)
        self._size_big_queue(setup.triangles)
        self._geometry = (positions, indices)
        self.setup = setup
        self.skip = int(skip)

    @property
    def generation(self):
        return (id(self.head), id(self.ranges), id(self.params), *(id(b) for b in self._geometry))

    trace_generation = generation

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"grid": self.params, "grid_head": self.head, "positions": positions,
                "indices": indices, "blocker_ranges": self.ranges}

    def write_params(self):
        s = self.setup
        g.write_uniform(self.device.queue, self.params, GRID_PARAMS.pack(
            origin=[*s.origin, s.offset], cell=[*s.cell, 0.0], inv_cell=[*(1.0 / s.cell), 0.0],
            dims=[s.n, 0, s.triangles, 0], walk=[1, len(s.ranges), self.big_capacity, self.skip]))

    def build_resources(self) -> dict:
        return {"grid": self.params, "bits": self.head}

    @property
    def clear_items(self) -> int:
        return -(-self.setup.n ** 3 // 32)  # one 32-bit word of cell flags each

    def check(self) -> bool:
        """After a frame: True (no pool to grow); PoolOverflowError when the big-triangle queue
        overflowed."""
        st = self.last_state = self.read_state()
        s = self.setup
        self._check_big_queue(st, "occupancy build", f"{self.big_cells} cells of the {s.n}³ grid",
                              f"lower `grid` (N={s.n}) or restrict `shadow_blockers`")
        return True

    def stats(self) -> dict:
        return dict(occupied_cells=self.last_state["occupied"], grid=self.setup.n,
                    occupancy_skip=self.skip)

    def debug_view(self) -> np.ndarray:
        return self.occupancy()

    def occupancy(self) -> np.ndarray:
        """`grid.occupancy` of the occupancy grid: 1 where a cell is occupied, N×N×N uint32
        [z, y, x]."""
        n = self.setup.n
        words = g.read_buffer(self.device, self.head)
        flags = (words[:, None] >> np.arange(32, dtype=np.uint32)[None]) & 1
        return flags.reshape(-1)[:n ** 3].astype(np.uint32).reshape(n, n, n)

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in (self.head, self.state, self.big, self.big_args,
                                         self.ranges, self.params) if b is not None)
