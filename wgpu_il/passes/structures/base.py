"""What every indirect-shadow structure shares (docs/PIPELINE.md "Indirect shadows"; the registry of
structures is `wgpu_il.passes.structures.STRUCTURES`).

`ShadowStructure` is the protocol the renderer and the blocked-IL pass talk to: it prepares
itself for a frame (`prepare_frame`), records its build (`record`), checks and grows itself after
the frame (`check`), reports `stats` and `memory_bytes`, offers a debug view, and names the WGSL
file that defines `trace_segment(p0, p1) -> Trace` together with the bindings that trace reads
(`trace_bindings`, bound from `trace_resources()`). The blocked-IL pipeline includes only the
chosen structure's trace.

`StructureBuild` and `ListStructureBuild` are the shared machinery of the GPU builds: the
four-stage build (clear, insert, queue big triangles, insert them a row per invocation), the
state block, the big-triangle queue, and for linked-list structures the node pool, its sizing
and its growth on overflow.
"""

from __future__ import annotations

import math

import numpy as np
import wgpu

from ...errors import DeviceLimitError, PoolOverflowError, SceneError
from ...gpu import resources as g
from ...gpu.bindings import Group, Storage, Uniform, compute_pipelines
from ...gpu.layouts import BIG_FULL, GRID_PARAMS, LIST_END, NODES_FULL

NODE_BYTES = 8  # {triangle, next}: two u32
#: workgroup size of the 1D build dispatches: 64 invocations fill a wave on every vendor
WORKGROUP = 64
#: big-triangle queue length: the indirect dispatch's y dimension, at most 65,535 workgroups
BIG_CAPACITY = 65535
#: inner length of the nested list walk (common/trace_core.wgsl): below lavapipe's 65,535
LIST_CHUNK = 32768
#: grid box padding on each side, as a fraction of the box's largest extent: triangles on the
#: scene's boundary (a floor at the lowest y) then lie inside the box, not on its faces
BOX_PAD = 1e-3
#: endpoint lift along the normals against self-shadowing, as a fraction of the scene's bounding
#: diagonal: 5e-4 is 3 mm in the 5.9 m occluder scene and 0.5 mm in the Cornell box: far above
#: f32 rounding of positions (~1e-7 of the scene) and below any gap between real surfaces
SHADOW_OFFSET = 5e-4
#: ... but at least this many float32 epsilons of the scene's largest coordinate: far from the
#: origin the G-buffer's positions round by more than that share of the diagonal (the Cornell box
#: 10 km away: positions step by 1 mm, the lift was 0.48 mm and 188 of 937 lit pixels shadowed
#: themselves with traced direct shadows). 2 removed that acne there, 4 leaves a margin for
#: other rasterisers' interpolation; it is inactive near the origin (a 10 m scene: 5 µm)
OFFSET_FLOAT32_STEPS = 4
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

#: what the structure builds' buffers are bound and read back as
STORAGE_RW = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST

#: the reference trace's bindings (common/brute_force.wgsl): every structure can bind them
#: (trace_resources), so a test traces any structure and brute force side by side
BRUTE_BINDINGS = (Uniform("grid", GRID_PARAMS), Storage("positions", "array<f32>"),
                  Storage("indices", "array<u32>"), Storage("blocker_ranges", "array<vec2u>"))
#: the group-1 binding of prepare_big: insert_big's indirect dispatch arguments
BIG_ARGS = Group((Storage("big_args", "array<u32, 4>", rw=True),), "big dispatch")


def auto_grid_size(blocker_triangles: int, cpu: bool = False) -> int:
    """The grid's N when the `grid` setting is None (see AUTO_GRID_PER_CBRT)."""
    n = round(AUTO_GRID_PER_CBRT * max(blocker_triangles, 0) ** (1 / 3))
    return int(min(max(n, AUTO_GRID_MIN), AUTO_GRID_MAX_CPU if cpu else AUTO_GRID_MAX))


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


def scene_offset(gpu_scene) -> float:
    """The endpoint lift in metres: SHADOW_OFFSET of the scene's bounding diagonal, at least
    OFFSET_FLOAT32_STEPS float32 steps of its largest coordinate."""
    lo, hi = np.asarray(gpu_scene.bounds[0], np.float64), np.asarray(gpu_scene.bounds[1], np.float64)
    largest = float(np.max(np.abs(np.concatenate([lo, hi]))))
    return max(SHADOW_OFFSET * float(np.linalg.norm(hi - lo)),
               OFFSET_FLOAT32_STEPS * float(np.finfo(np.float32).eps) * largest)


class ShadowStructure:
    """The protocol of an indirect-shadow structure (one entry of the STRUCTURES registry).

    Class attributes: `mode` (its `shadows` setting, the registry key), `name` (the timed
    build pass; None when there is nothing to build), `trace_shader` (the WGSL file that
    defines `fn trace_segment(p0: vec3f, p1: vec3f) -> Trace`; a path relative to wgsl/ or
    absolute), `trace_bindings` (what that trace reads, by WGSL name), `debug_buffer` (its
    Frame.buffers key, or None) and `loop_advice` (what to tell the user when its trace's loops
    were cut short by the driver). Every structure can bind BRUTE_BINDINGS (trace_resources: tests trace it beside brute
    force); its `offset` is the endpoint lift the blocked-IL pass writes into BlockedParams."""

    mode = ""
    name: str | None = None
    label = ""
    trace_shader = ""
    trace_bindings: tuple = ()
    debug_buffer: str | None = None
    loop_advice = "Use a finer structure, or fewer shadow_blockers"
    #: blocks exactly the segments brute force blocks (up to grazing hits); False for an
    #: approximation such as the occupancy grid (tests compare accordingly)
    exact = True
    #: an approximate structure blocks at least this share of the random segments brute force
    #: blocks in the Cornell box (tests/test_shadows.py): the occupancy grid over-blocks (0.9)
    min_blocked_share = 0.9

    @classmethod
    def grid_size(cls, settings, cpu: bool, blocker_triangles: int) -> int:
        """The grid N this structure would use (the `grid` setting, else automatic)."""
        if settings.grid is not None:
            return settings.grid
        return auto_grid_size(blocker_triangles, cpu)

    @classmethod
    def trace_group(cls) -> Group:
        """The trace's bind group declaration (made once per class)."""
        if cls.__dict__.get("_trace_group") is None:
            cls._trace_group = Group(cls.trace_bindings, f"{cls.mode} trace")
        return cls._trace_group

    #: built in the light's space (its projection): the renderer keeps one instance per light
    #: view (`for_another_view`), each built in the light loop before that view's blocked IL.
    #: World-space structures (grid, BVH, ...) are built once per frame and traced for every
    #: light's VPLs
    light_space = False
    #: what the frame's build was set up with (grid N and box, pool size, offset, ...), which
    #: the pipelined loop keeps per frame in flight for its late check (frame/loop.py); None
    #: for a structure that builds nothing on the GPU (proxies)
    setup = None

    def for_another_view(self) -> ShadowStructure:
        """A light-space structure's instance for one more light view of the frame: its own
        buffers (lists, pool, state block, uniforms: the views' builds are recorded into one
        encoder, after every queue write has landed), possibly sharing pipelines."""
        return type(self)(self.gpu)

    @staticmethod
    def stats_over_views(structures) -> dict:
        """Frame.stats of a frame's instances, view 0 first (one per light view for a
        light-space structure, else just the one)."""
        return structures[0].stats()

    def prepare_frame(self, ctx) -> None:
        """Resolve this frame's structure from `ctx` (a FrameContext: scene, gpu_scene,
        settings, light projection, adapter)."""
        raise NotImplementedError

    def record(self, encoder, timer) -> None:
        """Record the build (nothing for a structure without one)."""

    #: build_key() of the last build recorded; the frame (FrameEncoder.frame) last recorded and
    #: frame_state() before it; frames that traced the last build instead of recording one
    _built_key = None
    _frame = _before_frame = None
    kept = 0

    def record_frame(self, encoder, ctx) -> None:
        """Pass 5's call (StructureBuildPass): `record`, unless structure_builds="on-change"
        and what a build would be of (`build_key`) is what the last one recorded was of: then
        `keep` (the frame traces that build). A frame recorded again (frame.encoder.encode:
        the timer's query set grew) had its first recording dropped: what that one changed
        (`frame_state`) is restored first, so that it records what the dropped one would have."""
        frame = getattr(encoder, "frame", None)
        if frame is not None and frame is self._frame:
            self.restore_frame_state(self._before_frame)
        else:
            self._frame, self._before_frame = frame, self.frame_state()
        if self.keeps(ctx):
            self.keep()
        else:
            self.record(encoder, ctx.timer)
            self._built_key = self.build_key()  # what the recorded build is of

    def keeps(self, ctx) -> bool:
        """Whether the frame of `ctx` traces the last build (record_frame then keeps it): what a
        build would be of is what the last one recorded was of, with structure_builds
        "on-change" (frame/replay.py keys a replay on it too)."""
        key = self.build_key()
        return (ctx.settings.structure_builds == "on-change" and key is not None
                and key == self._built_key)

    def build_key(self):
        """What a build recorded now would be of (the geometry's version, the setup, every buffer
        it writes), or None: build every frame (a light-space structure: its light moves it)."""
        return None

    def keep(self) -> None:
        """A frame that traces the last build: nothing recorded."""
        self.kept += 1

    def frame_state(self):
        """What recording a frame changes here (restored when that recording is dropped)."""
        return self._built_key

    def restore_frame_state(self, state) -> None:
        self._built_key = state

    def check(self) -> bool:
        """After the frame's submit: True when the structure was complete; False after growing
        itself (the renderer re-records the frame); raises what cannot be fixed."""
        return True

    def stats(self) -> dict:
        return {}

    def memory_bytes(self) -> int:
        return 0

    def debug_view(self) -> np.ndarray:
        """The array behind `debug_buffer` (read back from the structure's buffers)."""
        raise NotImplementedError

    def write_params(self) -> None:
        """Write the uniforms the trace reads (done by `record` and `prepare_frame` too)."""

    def trace_resources(self) -> dict:
        """Binding name → buffer for `trace_bindings` and BRUTE_BINDINGS."""
        raise NotImplementedError

    @property
    def trace_generation(self) -> tuple:
        """Changes whenever a buffer the trace binds was replaced."""
        return tuple(id(b) for b in self.trace_resources().values())

    @property
    def offset(self) -> float:
        return self.setup.offset

    def _set_ranges(self, ranges: np.ndarray):
        """Upload the blocker ranges (BRUTE_BINDINGS' `blocker_ranges`) unless the last setup
        had the same ones: `configure` of a structure whose buffers hold `device`, `setup`."""
        if self.setup is None or not np.array_equal(self.setup.ranges, ranges):
            self.ranges = self.device.create_buffer_with_data(
                label=f"{self.label} blocker ranges", data=np.ascontiguousarray(ranges, np.uint32),
                usage=wgpu.BufferUsage.STORAGE)


class StructureBuild(ShadowStructure):
    """What the grid, light-map and occupancy builds share: one shader whose entry points
    clear, insert, prepare_big and insert_big bind the subclass's `build_bindings` (group 0;
    prepare_big also BIG_ARGS, group 1) and are recorded by `record_build`; a state block
    [count, overflow bits, big triangles, big rows]; the big-triangle queue and its indirect
    dispatch; the blocker-range buffer."""

    name = ""   # the timed pass
    label = ""  # buffer labels
    count_name = "nodes"  # what state[0] counts
    build_bindings: tuple = ()

    def __init__(self, gpu, shader: str, storage_limit: int | None, pipelines=None,
                 **constants):
        self.gpu = gpu
        self.device = d = gpu.device
        #: the largest buffer a shader may bind; tests lower it to provoke PoolOverflowError
        self.storage_limit = storage_limit or gpu.limit("max-storage-buffer-binding-size")
        #: workgroups per dispatch dimension (tests lower it to exercise the 2D dispatch)
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        cls = type(self)
        if cls.__dict__.get("_build_group") is None:
            cls._build_group = Group(cls.build_bindings, f"{self.label} build")
        self.build_group = cls._build_group
        main, args = [0], [0, 1]
        # `pipelines`: another instance's (light-space structures, one instance per light view:
        # the light map's four take ~100 ms to make on lavapipe)
        self.pipelines = pipelines or compute_pipelines(
            d, shader, {0: self.build_group, 1: BIG_ARGS},
            ["clear", "insert", "prepare_big", "insert_big"],
            entry_groups={"clear": main, "insert": main, "prepare_big": args, "insert_big": main},
            WORKGROUP=WORKGROUP, **constants)
        self.state = d.create_buffer(label=f"{self.label} state", size=16, usage=STORAGE_RW)
        self.big_args = d.create_buffer(label=f"{self.label} big dispatch", size=16,
                                        usage=STORAGE_RW | wgpu.BufferUsage.INDIRECT)
        self._args_group = BIG_ARGS.bind_group(d, {"big_args": self.big_args})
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

    def _bind(self, key, resources: dict):
        """The build's bind group from named resources, rebuilt only when `key` changes."""
        if key != self._bind_key:
            self._bind_group = self.build_group.bind_group(self.device, resources)
            self._bind_key = key

    def build_resources(self) -> dict:
        """Binding name → buffer for the build's own bindings: all of `build_bindings` but the
        geometry, the blocker ranges, the state block and the big-triangle queue (`record`)."""
        raise NotImplementedError

    #: list heads or flag words the clear stage empties (one invocation each)
    clear_items = 0


    def record(self, encoder, timer):
        """Write the uniforms, bind the geometry, the state block, the queue and the subclass's
        `build_resources()`, and record the four-stage build over `clear_items`."""
        self.write_params()
        positions, indices = self._geometry
        self._bind(self.generation + (id(self.state), id(self.big)), {
            **self.build_resources(), "positions": positions, "indices": indices,
            "blocker_ranges": self.ranges, "state": self.state, "big": self.big})
        self.record_build(encoder, timer, self.clear_items, self.setup.triangles)

    def _check_big_queue(self, st: dict, build: str, each_covers: str, fix: str):
        """check()'s queue step: PoolOverflowError when more big triangles (each covering more
        than `each_covers`) were queued than the queue holds."""
        if st["overflow"] & BIG_FULL:
            raise PoolOverflowError(
                f"{build}: {st['big']} triangles each cover more than {each_covers}; at most "
                f"{BIG_CAPACITY} such triangles per frame: {fix}")

    def record_build(self, encoder, timer, clear_items: int, triangles: int):
        """Record the build as one timed compute pass of four stages: clear `clear_items` list
        heads or flag words, insert every blocker triangle, then queue the big triangles and
        insert them a row per invocation through an indirect dispatch."""
        p, gpu = self.pipelines, self.gpu
        cp = encoder.begin_compute_pass(label=g.pass_label(self.name), timestamp_writes=timer.writes(self.name))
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
        """The state block; a frame loop sets `late_state` (the u32 words of a frame in flight's
        copy of it) to check that frame without waiting for the GPU."""
        words = getattr(self, "late_state", None)
        count, overflow, big, rows = g.read_buffer(self.device, self.state) if words is None else words
        return {self.count_name: int(count), "overflow": int(overflow), "big": int(big),
                "big_rows": int(rows)}



class ListStructureBuild(StructureBuild):
    """A structure of triangle linked lists in a node pool (the grid, the light map): the pool,
    its sizing from an estimate or the `node_capacity` setting, its growth on overflow, the
    packed vertices the trace tests, and the lists walked on the CPU."""

    def __init__(self, gpu, shader: str, storage_limit: int | None, pipelines=None,
                 **constants):
        super().__init__(gpu, shader, storage_limit, pipelines, **constants)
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
        GROWTH × what was needed, if larger (the caller rebuilds), and return False, or raise
        PoolOverflowError(too_big(needed, limit_nodes)) beyond the binding limit."""
        if not st["overflow"] & NODES_FULL:
            return True
        needed = st["nodes"]
        limit_nodes = self.storage_limit // NODE_BYTES
        if needed > limit_nodes:
            raise PoolOverflowError(too_big(needed, limit_nodes))
        # never smaller: with frames in flight, frames recorded before an earlier frame's check
        # grew the pool come back overflowed too (they are retraced, the pool grown once)
        grown = max(self.capacity, min(math.ceil(needed * GROWTH), limit_nodes))
        if grown > self.capacity:
            self._allocate(grown)
            self.rebuilds += 1
        return False

    def read_lists(self):
        """Every (list, triangle) pair, by walking the lists on the CPU: (lists, triangles)
        int64 arrays (the list index: the subclass's cell or texel numbering)."""
        head = g.read_buffer(self.device, self.head).astype(np.int64)
        nodes = g.read_buffer(self.device, self.nodes).reshape(-1, 2).astype(np.int64)
        used = min(self.read_state()["nodes"], self.capacity)
        lists = np.nonzero(head != LIST_END)[0]
        cur = head[lists]
        out_lists, out_tris = [], []
        for _ in range(used + 1):  # a list holds at most `used` nodes
            if cur.size == 0:
                break
            out_lists.append(lists)
            out_tris.append(nodes[cur, 0])
            nxt = nodes[cur, 1]
            keep = nxt != LIST_END
            lists, cur = lists[keep], nxt[keep]
        else:
            raise RuntimeError(f"{self.label} lists do not terminate: corrupted links")
        if not out_lists:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(out_lists), np.concatenate(out_tris)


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


def blocker_triangle_count(scene, gpu_scene, blockers) -> int:
    """The triangles of blocker_ranges: every one's without blockers, asked every frame (the
    automatic grid size), so without the ranges' numpy then (~15 µs a frame on lavapipe)."""
    if blockers is None:
        return int(gpu_scene.triangle_count)
    return int(blocker_ranges(scene, gpu_scene, blockers)[:, 1].sum())


def blocker_bounds(scene, gpu_scene, blockers, ranges) -> np.ndarray:
    """(2, 3) min/max corner of the chosen meshes' vertices (`blockers` None: every mesh, the
    scene's bounds, float64; GpuScene keeps them current): from their contiguous vertex ranges
    (GpuScene.ranges) when the scene has them, else by gathering the triangles' vertices."""
    if blockers is None:
        return np.array(gpu_scene.bounds, np.float64)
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


