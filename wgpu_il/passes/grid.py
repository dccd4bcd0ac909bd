"""Pass 5, grid build: the world-space N³ grid of per-cell triangle linked lists the blocked-IL
pass traces segments through (PIPELINE.md "Indirect shadows: 3D grid of triangle lists").

Rebuilt every frame on the GPU, so moving objects just work. Buffers: `head` (N³ atomic u32,
cleared to END = 0xffffffff), `nodes` ({triangle, next} pairs), a `state` block (node counter,
overflow bits, big-triangle count) and a queue of big triangles that are inserted one cell row
per invocation (see grid_build.wgsl). Overflow is never silent: `check()` reads the counter after
the frame, grows the pool to 1.25× what was needed and asks the renderer to rebuild, or raises
PoolOverflowError when that would pass the device's storage-buffer binding limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import wgpu

from .. import gpu as g
from ..errors import DeviceLimitError, PoolOverflowError, SceneError
from ..layouts import GRID_PARAMS

END = 0xFFFFFFFF
NODES_FULL, BIG_FULL = 1, 2  # state[1] bits, as in grid_build.wgsl
NODE_BYTES = 8  # {triangle, next}: two u32

#: workgroup size of the 1D build dispatches: 64 invocations fill a wave on every vendor
WORKGROUP = 64
#: triangles covering more cells than this are inserted one cell row per invocation: each
#: insertion is a chain of two dependent atomics, so no thread may insert thousands of nodes
#: (a Cornell floor took 14 ms in one H100 thread at 4096); see grid_build.wgsl
BIG_CELLS = 64
#: big-triangle queue length: the indirect dispatch's y dimension, at most 65,535 workgroups
BIG_CAPACITY = 65535
#: inner length of the nested list walk (common/grid_trace.wgsl): below lavapipe's 65,535
LIST_CHUNK = 32768
#: grid box padding on each side, as a fraction of the box's largest extent: triangles on the
#: scene's boundary (a floor at the lowest y) then lie inside the box, not on its faces
BOX_PAD = 1e-3
#: endpoint lift along the normals against self-shadowing, as a fraction of the scene's bounding
#: diagonal: 5e-4 is 3 mm in the 5.9 m occluder scene and 0.5 mm in the Cornell box: far above
#: f32 rounding of positions (~1e-7 of the scene) and below any gap between real surfaces
SHADOW_OFFSET = 5e-4
#: automatic grid size N ≈ AUTO_GRID_PER_CBRT·∛T for T blocker triangles. A segment's cost is
#: about a·N cell steps plus b·T/N² triangle tests (surfaces fill ~N² of the N³ cells), which is
#: least at N ∝ ∛T. The factor is fitted on an H200 (1280×1024, K = 15): the atrium's 81k
#: triangles traced fastest at N = 64 of 8…128 (∛T = 43), the Cornell box (34) and the occluder
#: (26) at N = 8, the smallest tried (benchmarks/results/gpu-shadow-development.md)
AUTO_GRID_PER_CBRT = 1.5
AUTO_GRID_MIN = 8
#: CPU drivers (lavapipe) pay host memory and time per cell: 32 at most there
AUTO_GRID_MAX, AUTO_GRID_MAX_CPU = 128, 32
#: pool growth on overflow: 25% more than the nodes this frame needed, so a scene that changes
#: slightly does not overflow again on the next frame
GROWTH = 1.25
#: smallest pool allocated (64 KiB): avoids reallocating for tiny scenes
MIN_NODES = 8192
#: largest pool sized from the estimate alone (32 MiB): the bounding-box estimate can exceed the
#: real count many times over for big slanted triangles; beyond this the first frame's counter
#: sizes the pool (one rebuild) instead of allocating up to the binding limit up front
AUTO_MAX_NODES = 1 << 22

_UNSET = object()  # no node_capacity setting applied yet


def explicit_layout(device, kinds: list[str]):
    """A bind group layout from binding kinds, in binding order: "uniform", "read" (read-only
    storage), "rw" (storage), "texture" (unfilterable float 2D), "storage-rgba32float"."""
    entries = []
    for i, kind in enumerate(kinds):
        e = {"binding": i, "visibility": wgpu.ShaderStage.COMPUTE}
        if kind == "uniform":
            e["buffer"] = {"type": wgpu.BufferBindingType.uniform}
        elif kind == "read":
            e["buffer"] = {"type": wgpu.BufferBindingType.read_only_storage}
        elif kind == "rw":
            e["buffer"] = {"type": wgpu.BufferBindingType.storage}
        elif kind == "texture":
            e["texture"] = {"sample_type": wgpu.TextureSampleType.unfilterable_float,
                            "view_dimension": "2d"}
        elif kind.startswith("storage-"):
            e["storage_texture"] = {"access": wgpu.StorageTextureAccess.write_only,
                                    "format": kind.split("-", 1)[1], "view_dimension": "2d"}
        else:
            raise KeyError(kind)
        entries.append(e)
    return device.create_bind_group_layout(entries=entries)


def entry_pipelines(device, shader: str, layouts, entries, **constants):
    """One compute pipeline per entry point of `shader` on explicit layouts: `layouts` is one
    bind group layout (or list of them) for all, or a dict entry → list of layouts."""
    module = g.shader_module(device, shader)
    consts = {k: float(v) for k, v in constants.items()}
    pipelines = {}
    for e in entries:
        group_layouts = layouts.get(e) if isinstance(layouts, dict) else layouts
        if not isinstance(group_layouts, (list, tuple)):
            group_layouts = [group_layouts]
        pipelines[e] = device.create_compute_pipeline(
            label=f"{shader}:{e}",
            layout=device.create_pipeline_layout(bind_group_layouts=list(group_layouts)),
            compute={"module": module, "entry_point": e, "constants": consts})
    return pipelines


def layout_bind_group(device, layout, resources):
    entries = []
    for i, r in enumerate(resources):
        if isinstance(r, wgpu.GPUBuffer):
            r = {"buffer": r, "offset": 0, "size": r.size}
        entries.append({"binding": i, "resource": r})
    return device.create_bind_group(layout=layout, entries=entries)


def dispatch_2d(gpu, count: int, workgroup: int, max_groups: int | None = None):
    """Workgroups (x, y) covering `count` invocations; beyond the per-dimension limit the
    dispatch spreads over y and the shader rebuilds the linear index (x + y·groups_x·size)."""
    top = max_groups or gpu.limit("max-compute-workgroups-per-dimension")
    groups = max(1, -(-count // workgroup))
    x = min(groups, top)
    y = -(-groups // x)
    if y > top:
        raise DeviceLimitError(f"{count} invocations need {groups} workgroups of {workgroup}, "
                               f"beyond this GPU's {top}×{top} per dispatch")
    return x, y


#: what the structure builds' buffers are bound and read back as
STORAGE_RW = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST


class StructureBuild:
    """What the grid, light-map and occupancy builds share: one shader whose entry points
    clear, insert, prepare_big and insert_big are bound to one layout (a uniform, three
    read-only buffers, then read-write ones) and recorded by `record_build`; a state block
    [count, overflow bits, big triangles, big rows]; the big-triangle queue and its indirect
    dispatch; the blocker-range buffer."""

    name = ""   # the timed pass
    label = ""  # buffer labels
    count_name = "nodes"  # what state[0] counts

    def __init__(self, gpu, shader: str, read_write: int, storage_limit: int | None, **constants):
        self.gpu = gpu
        self.device = d = gpu.device
        #: the largest buffer a shader may bind; tests lower it to provoke PoolOverflowError
        self.storage_limit = storage_limit or gpu.limit("max-storage-buffer-binding-size")
        #: workgroups per dispatch dimension (tests lower it to exercise the 2D dispatch)
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        self.layout = explicit_layout(d, ["uniform", "read", "read", "read"] + ["rw"] * read_write)
        self.args_layout = explicit_layout(d, ["rw"])
        main, args = [self.layout], [self.layout, self.args_layout]
        self.pipelines = entry_pipelines(
            d, shader, {"clear": main, "insert": main, "prepare_big": args, "insert_big": main},
            ["clear", "insert", "prepare_big", "insert_big"], WORKGROUP=WORKGROUP, **constants)
        self.state = d.create_buffer(label=f"{self.label} state", size=16, usage=STORAGE_RW)
        self.big_args = d.create_buffer(label=f"{self.label} big dispatch", size=16,
                                        usage=STORAGE_RW | wgpu.BufferUsage.INDIRECT)
        self._args_group = layout_bind_group(d, self.args_layout, [self.big_args])
        self.big, self.big_capacity = None, 0
        self.head = self.ranges = None
        self.setup = None
        self.rebuilds = 0  # pool growths since this pass was made
        self.last_state: dict | None = None  # read_state() of the last check()
        self._geometry = None  # (positions, indices) buffers bound
        self._bind_group = None
        self._bind_key = None

    def _size_big_queue(self, capacity: int):
        """The big-triangle queue, `capacity` slots (1 … BIG_CAPACITY)."""
        capacity = max(1, min(BIG_CAPACITY, capacity))
        if capacity != self.big_capacity:
            if self.big is not None:
                self.big.destroy()
            self.big = self.device.create_buffer(label=f"{self.label} big triangles",
                                                 size=4 * capacity, usage=STORAGE_RW)
            self.big_capacity = capacity

    def _set_ranges(self, ranges: np.ndarray):
        if self.setup is None or not np.array_equal(self.setup.ranges, ranges):
            self.ranges = self.device.create_buffer_with_data(
                label=f"{self.label} blocker ranges", data=np.ascontiguousarray(ranges, np.uint32),
                usage=wgpu.BufferUsage.STORAGE)

    def _bind(self, key, resources):
        if key != self._bind_key:
            self._bind_group = layout_bind_group(self.device, self.layout, resources)
            self._bind_key = key

    def record_build(self, encoder, timer, clear_items: int, triangles: int):
        """Record the build as one timed compute pass of four stages: clear `clear_items` list
        heads or flag words, insert every blocker triangle, then queue the big triangles and
        insert them a row per invocation through an indirect dispatch."""
        p, gpu = self.pipelines, self.gpu
        cp = encoder.begin_compute_pass(label=self.name, timestamp_writes=timer.writes(self.name))
        cp.set_bind_group(0, self._bind_group)
        cp.set_pipeline(p["clear"])
        cp.dispatch_workgroups(*dispatch_2d(gpu, clear_items, WORKGROUP, self.max_groups), 1)
        cp.set_pipeline(p["insert"])
        cp.dispatch_workgroups(*dispatch_2d(gpu, triangles, WORKGROUP, self.max_groups), 1)
        cp.set_pipeline(p["prepare_big"])
        cp.set_bind_group(1, self._args_group)  # the indirect arguments, bound for this stage only
        cp.dispatch_workgroups(1, 1, 1)
        cp.set_pipeline(p["insert_big"])
        cp.dispatch_workgroups_indirect(self.big_args, 0)
        cp.end()

    def read_state(self) -> dict:
        count, overflow, big, rows = g.read_buffer(self.device, self.state)
        return {self.count_name: int(count), "overflow": int(overflow), "big": int(big),
                "big_rows": int(rows)}


class ListStructureBuild(StructureBuild):
    """A structure of triangle linked lists in a node pool (the grid, the light map): the pool,
    its sizing from an estimate or the `node_capacity` setting, its growth on overflow, the
    packed vertices the trace tests, and the lists walked on the CPU."""

    def __init__(self, gpu, shader: str, read_write: int, storage_limit: int | None, **constants):
        super().__init__(gpu, shader, read_write, storage_limit, **constants)
        self.nodes = self.packed = None
        self.capacity = 0
        self._requested = _UNSET  # node_capacity setting the pool was last started from

    def _set_packed(self, indices, too_big: str):
        """The packed vertices (3 vec4f per triangle of the index buffer) the build writes."""
        triangles = indices.size // 12
        packed_bytes = 48 * triangles
        if packed_bytes > self.storage_limit:
            raise DeviceLimitError(
                f"{self.label}: {triangles} triangles need a {packed_bytes >> 20} MiB packed vertex "
                f"buffer, beyond this GPU's {self.storage_limit >> 20} MiB storage binding limit: "
                + too_big)
        if self.packed is None or self.packed.size != max(packed_bytes, 48):
            self.packed = self.device.create_buffer(label=f"{self.label} packed vertices",
                                                    size=max(packed_bytes, 48), usage=STORAGE_RW)

    def _configured(self, positions, indices, setup):
        self._geometry = (positions, indices)
        self.setup = setup
        if self._requested is None or self._requested is _UNSET:  # auto: grow to the estimate
            self._allocate(max(self.capacity, self._auto_nodes()))

    def reserve(self, node_capacity: int | None):
        """Apply the `node_capacity` setting: an int (re)starts the pool at that size (it still
        grows on overflow); None sizes it from the estimate."""
        if self._requested is _UNSET or node_capacity != self._requested:
            self._requested = node_capacity
            self._allocate(self._auto_nodes() if node_capacity is None else node_capacity)

    def _auto_nodes(self) -> int:
        return max(MIN_NODES, min(self.setup.estimate, AUTO_MAX_NODES))

    def _allocate(self, nodes: int):
        # an estimate beyond the limit: try the limit
        nodes = min(max(1, int(nodes)), self.storage_limit // NODE_BYTES)
        if nodes != self.capacity:
            if self.nodes is not None:
                self.nodes.destroy()
            self.nodes = self.device.create_buffer(
                label=f"{self.label} nodes", size=NODE_BYTES * nodes,
                usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
            self.capacity = nodes

    def _grow_on_overflow(self, st: dict, too_big) -> bool:
        """check()'s pool step: True when the lists were complete; else grow the pool to
        GROWTH × what was needed (the caller rebuilds) and return False, or raise
        PoolOverflowError(too_big(needed, limit_nodes)) beyond the binding limit."""
        if not st["overflow"] & NODES_FULL:
            return True
        needed = st["nodes"]
        limit_nodes = self.storage_limit // NODE_BYTES
        if needed > limit_nodes:
            raise PoolOverflowError(too_big(needed, limit_nodes))
        self._allocate(min(math.ceil(needed * GROWTH), limit_nodes))
        self.rebuilds += 1
        return False

    def read_lists(self):
        """Every (list, triangle) pair, by walking the lists on the CPU: (lists, triangles)
        int64 arrays (the list index: the subclass's cell or texel numbering)."""
        head = g.read_buffer(self.device, self.head).astype(np.int64)
        nodes = g.read_buffer(self.device, self.nodes).reshape(-1, 2).astype(np.int64)
        used = min(self.read_state()["nodes"], self.capacity)
        lists = np.nonzero(head != END)[0]
        cur = head[lists]
        out_lists, out_tris = [], []
        for _ in range(used + 1):  # a list holds at most `used` nodes
            if cur.size == 0:
                break
            out_lists.append(lists)
            out_tris.append(nodes[cur, 0])
            nxt = nodes[cur, 1]
            keep = nxt != END
            lists, cur = lists[keep], nxt[keep]
        else:
            raise RuntimeError(f"{self.label} lists do not terminate: corrupted links")
        if not out_lists:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(out_lists), np.concatenate(out_tris)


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


def auto_grid_size(blocker_triangles: int, cpu: bool = False) -> int:
    """The grid's N when the `grid` setting is None (see AUTO_GRID_PER_CBRT)."""
    n = round(AUTO_GRID_PER_CBRT * max(blocker_triangles, 0) ** (1 / 3))
    return int(min(max(n, AUTO_GRID_MIN), AUTO_GRID_MAX_CPU if cpu else AUTO_GRID_MAX))


def blocker_ranges(scene, gpu_scene, blockers) -> np.ndarray:
    """Triangle index ranges (first, count) of the named meshes, merged; all triangles if None."""
    if blockers is None:
        return np.array([[0, gpu_scene.triangle_count]], np.uint32)
    names = [m.name for m in scene.meshes]
    unknown = [b for b in blockers if b not in names]
    if unknown:
        raise SceneError(f"shadow_blockers {unknown} are not meshes of scene {scene.name!r}; "
                         f"its meshes: {names}")
    ranges = []
    for mesh_index, draw in enumerate(gpu_scene.draws):  # one draw per mesh, in mesh order
        if names[mesh_index] in blockers and draw.index_count:
            first, count = draw.first_index // 3, draw.index_count // 3
            if ranges and ranges[-1][0] + ranges[-1][1] == first:
                ranges[-1][1] += count
            else:
                ranges.append([first, count])
    if not ranges:
        raise SceneError(f"shadow_blockers {list(blockers)} hold no triangles")
    if len(ranges) > 65535:
        raise SceneError(f"shadow_blockers select {len(ranges)} separate triangle ranges; at most "
                         "65,535 (adjacent meshes merge into one range)")
    return np.array(ranges, np.uint32)


def blocker_bounds(scene, gpu_scene, blockers, ranges) -> np.ndarray:
    """(2, 3) min/max corner of the chosen meshes' vertices: from their contiguous vertex ranges
    (GpuScene.ranges) when the scene has them, else by gathering the triangles' vertices."""
    points = gpu_scene.world_positions
    mesh_ranges = getattr(gpu_scene, "ranges", None)
    if mesh_ranges is not None and len(mesh_ranges) == len(scene.meshes):
        parts = [points[r.first_vertex:r.first_vertex + r.vertex_count]
                 for m, r in zip(scene.meshes, mesh_ranges) if m.name in blockers and r.vertex_count]
        boxes = np.array([(p.min(axis=0), p.max(axis=0)) for p in parts])
        return np.array([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    tris = np.concatenate([gpu_scene.world_triangles[f:f + c] for f, c in ranges])
    v = points[tris.reshape(-1)]
    return np.array([v.min(axis=0), v.max(axis=0)])


def grid_box(points: np.ndarray, n: int):
    """Padded grid box (origin, cell size) around `points`."""
    lo, hi = points.min(axis=0).astype(np.float64), points.max(axis=0).astype(np.float64)
    pad = BOX_PAD * max(float((hi - lo).max()), 1e-6)
    lo, hi = lo - pad, hi + pad
    return lo, (hi - lo) / n


def estimate_nodes(points: np.ndarray, triangles: np.ndarray, origin, cell, n: int) -> int:
    """Σ over triangles of the cells their bounding boxes touch: an upper bound on the nodes."""
    if len(triangles) == 0:
        return 0
    v = points[triangles].astype(np.float64)  # (T, 3, 3)
    a = np.clip(np.floor((v.min(axis=1) - origin) / cell - 1e-4), 0, n - 1)
    b = np.clip(np.floor((v.max(axis=1) - origin) / cell + 1e-4), 0, n - 1)
    return int(np.prod(b - a + 1, axis=1).sum())


class GridPass(ListStructureBuild):
    name = "grid_build"
    label = "grid"
    outputs = ()  # buffers, not textures: read through read_lists() / occupancy()

    def __init__(self, gpu, storage_limit: int | None = None, big_cells: int = BIG_CELLS):
        super().__init__(gpu, "grid_build.wgsl", 5, storage_limit, BIG_CELLS=big_cells)
        self.big_cells = big_cells
        self.params = g.uniform_buffer(self.device, GRID_PARAMS, "grid params")
        self._size_big_queue(BIG_CAPACITY)  # fixed: 256 KiB
        self._setup_key = None
        self._structure_key = None

    # -- configuration ---------------------------------------------------------------------------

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
        if blockers is None:
            box_points = np.array(gpu_scene.bounds)  # kept current by GpuScene
        else:
            box_points = blocker_bounds(scene, gpu_scene, chosen, ranges)
        origin, cell = grid_box(box_points, n)
        lo, hi = gpu_scene.bounds
        offset = SHADOW_OFFSET * float(np.linalg.norm(hi - lo))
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
        """Bind raw world-space geometry buffers (also used directly by the tests)."""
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

    def write_params(self):
        s = self.setup
        self.device.queue.write_buffer(self.params, 0, GRID_PARAMS.pack(
            origin=[*s.origin, s.offset], cell=[*s.cell, 0.0], inv_cell=[*(1.0 / s.cell), 0.0],
            dims=[s.n, self.capacity, s.triangles, 0],
            walk=[-(-self.capacity // LIST_CHUNK) + 1, len(s.ranges), self.big_capacity, 0]))

    # -- the build -------------------------------------------------------------------------------

    def record(self, encoder, timer):
        self.write_params()
        s = self.setup
        self._bind(self.generation + (id(self.state),), [
            self.params, *self._geometry, self.ranges, self.head, self.nodes, self.state,
            self.big, self.packed])
        self.record_build(encoder, timer, s.n ** 3, s.triangles)

    def check(self) -> bool:
        """After a frame: True when the grid was complete. On node overflow grows the pool (the
        caller must then rebuild); raises PoolOverflowError when it cannot grow."""
        st = self.last_state = self.read_state()
        s = self.setup
        if st["overflow"] & BIG_FULL:
            raise PoolOverflowError(
                f"grid build: {st['big']} triangles each cover more than {self.big_cells} cells of the "
                f"{s.n}³ grid; at most {BIG_CAPACITY} such triangles per frame: lower `grid` "
                f"(N={s.n}) or restrict `shadow_blockers`")
        return self._grow_on_overflow(st, lambda needed, limit_nodes: (
            f"grid build: {s.triangles} blocker triangles in a {s.n}³ grid need {needed} list "
            f"nodes ({needed * NODE_BYTES >> 20} MiB), beyond this GPU's storage binding limit "
            f"of {self.storage_limit} bytes ({limit_nodes} nodes; the pool held "
            f"{self.capacity}): lower `grid` (N={s.n}) or restrict `shadow_blockers`"))

    # -- read-back -------------------------------------------------------------------------------

    def occupancy(self) -> np.ndarray:
        """Triangles per cell, N×N×N uint32 indexed [z, y, x] (read_lists' list index is the
        cell, (z·N + y)·N + x)."""
        n = self.setup.n
        cells, _ = self.read_lists()
        return np.bincount(cells, minlength=n ** 3).astype(np.uint32).reshape(n, n, n)

