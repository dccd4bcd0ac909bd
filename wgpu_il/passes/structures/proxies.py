"""Shadow structure "proxies" (issue 16's proxy blockers): each blocker mesh casts indirect
shadows through one fitted primitive instead of its triangles — an oriented box or an ellipsoid
(the `shadow_proxies` setting; fits in wgpu_il/reference/proxies.py), traced by
wgsl/structures/proxies.wgsl. Approximate (`exact = False`): the segment tests one primitive per
mesh, so its cost is the mesh count, not the triangle count, and no structure is built on the GPU.
What it gets wrong: a primitive covers more (boxes, ellipsoids around thin or concave meshes)
or less (ellipsoids at a box's corners) than its mesh, and a mesh never shadows its own surface
(segments with an end inside a primitive ignore it). docs/SHADOW_STRUCTURES.md gives the
measured error against exact tracing."""

from __future__ import annotations

import numpy as np
import wgpu

from ...errors import SceneError
from ...gpu import resources as g
from ...gpu.bindings import Storage
from ...gpu.layouts import GRID_PARAMS
from ...reference import proxies as reference
from .base import ShadowStructure, blocker_ranges, scene_offset


class ProxyStructure(ShadowStructure):
    mode = "proxies"
    name = None  # fitted on the CPU when the geometry changes: nothing to build per frame
    label = "proxies"
    trace_shader = "structures/proxies.wgsl"
    trace_bindings = (Storage("proxy_prims", "array<vec4f>"),)
    loop_advice = "Use fewer shadow_blockers (one primitive per mesh)"
    exact = False
    #: random segments with an end inside the Cornell box's tall or short box (inside its
    #: proxy) are blocked by the real box's faces but not by the proxy (it ignores primitives
    #: holding an end): boxes keep 1026 of brute force's 1440 blocked segments (0.71)
    min_blocked_share = 0.6

    def __init__(self, gpu, storage_limit: int | None = None):
        self.gpu = gpu
        self.device = gpu.device
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        self.brute_params = g.uniform_buffer(self.device, GRID_PARAMS, "proxies brute params")
        self.prims_buffer = self.ranges = None
        self.prims: list = []  # [(centre, A, kind)] of the last fit (the reference's form)
        self.offset_m = 0.0
        self._geometry = None
        self._key = None

    def prepare_frame(self, ctx):
        s = ctx.settings
        self.prepare(ctx.scene, ctx.gpu_scene, s.shadow_blockers, s.shadow_proxies)

    def prepare(self, scene, gpu_scene, blockers=None, proxies: str = "boxes"):
        key = (id(gpu_scene), gpu_scene.version, None if blockers is None else tuple(blockers),
               proxies)
        self._geometry = (gpu_scene.positions, gpu_scene.indices)
        self.offset_m = scene_offset(gpu_scene)
        if key == self._key:  # primitives follow the geometry (moved meshes change the version)
            return
        ranges = blocker_ranges(scene, gpu_scene, blockers)  # checks the names
        kind = reference.KINDS[proxies]
        lo, hi = (np.asarray(b, np.float64) for b in gpu_scene.bounds)
        min_half = reference.MIN_HALF * float(np.linalg.norm(hi - lo))
        names = [m.name for m in scene.meshes]
        prims = []
        for mesh_index, draw in enumerate(gpu_scene.draws):  # one draw per mesh
            if draw.index_count and (blockers is None or names[mesh_index] in blockers):
                first, count = draw.first_index // 3, draw.index_count // 3
                tris = gpu_scene.world_triangles[first:first + count]
                v = gpu_scene.world_positions[np.unique(tris)]
                centre, a = reference.fit(v, kind, min_half)
                prims.append((centre, a, kind))
        if not prims:
            raise SceneError("shadows='proxies': the shadow_blockers hold no triangles")
        data = np.zeros((len(prims), 4, 4), np.float32)
        for i, (centre, a, k) in enumerate(prims):
            data[i, 0] = [*centre, k]
            data[i, 1:, :3] = a
        self.prims = prims
        self.prims_buffer = self.device.create_buffer_with_data(
            label="proxy primitives", data=data, usage=wgpu.BufferUsage.STORAGE)
        self.ranges = self.device.create_buffer_with_data(
            label="proxies blocker ranges", data=ranges, usage=wgpu.BufferUsage.STORAGE)
        self.triangles = int(ranges[:, 1].sum())
        self.range_count = len(ranges)
        self._key = key
        self.write_params()

    @property
    def offset(self) -> float:
        return self.offset_m

    def write_params(self):
        g.write_uniform(self.device.queue, self.brute_params, GRID_PARAMS.pack(
            origin=[0.0, 0.0, 0.0, self.offset_m], cell=[0.0] * 4, inv_cell=[0.0] * 4,
            dims=[0, 0, self.triangles, 0], walk=[0, self.range_count, 0, 0]))

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"proxy_prims": self.prims_buffer, "grid": self.brute_params,
                "positions": positions, "indices": indices, "blocker_ranges": self.ranges}

    def stats(self) -> dict:
        return {"proxy_primitives": len(self.prims)}

    def memory_bytes(self) -> int:
        return int(self.prims_buffer.size)
