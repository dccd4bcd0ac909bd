"""Shadow structure "brute": no structure at all. Every segment is tested against every blocker
triangle (common/brute_force.wgsl): the deliberately naive reference the other structures are
checked against (docs/PIPELINE.md "Indirect shadows"). It owns only the trace's uniforms and the
blocker ranges."""

from __future__ import annotations

import numpy as np

from ...gpu import resources as g
from ...gpu.layouts import GRID_PARAMS
from .base import BRUTE_BINDINGS, ShadowStructure, blocker_ranges, scene_offset


class BruteSetup:
    def __init__(self, ranges: np.ndarray, offset: float, triangles: int):
        self.ranges, self.offset, self.triangles = ranges, offset, triangles


class BrutePass(ShadowStructure):
    mode = "brute"
    name = None  # nothing to build
    label = "brute"
    trace_shader = "structures/brute.wgsl"
    trace_bindings = BRUTE_BINDINGS
    loop_advice = "Use shadows='grid' rather than 'brute', or fewer shadow_blockers"

    def __init__(self, gpu, storage_limit: int | None = None):
        self.gpu = gpu
        self.device = gpu.device
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        self.params = g.uniform_buffer(self.device, GRID_PARAMS, "brute params")
        self.ranges = None
        self.setup: BruteSetup | None = None
        self._geometry = None

    def prepare_frame(self, ctx):
        self.prepare(ctx.scene, ctx.gpu_scene, ctx.settings.shadow_blockers)

    def prepare(self, scene, gpu_scene, blockers=None):
        ranges = blocker_ranges(scene, gpu_scene, blockers)
        self.configure(gpu_scene.positions, gpu_scene.indices,
                       BruteSetup(ranges, scene_offset(gpu_scene), int(ranges[:, 1].sum())))

    def configure(self, positions, indices, setup: BruteSetup):
        self._set_ranges(setup.ranges)
        self._geometry = (positions, indices)
        self.setup = setup
        self.write_params()

    def write_params(self):
        s = self.setup
        # the brute-force loop reads the range count (walk.y) and the triangle count (dims.z);
        # origin.w is the endpoint lift every trace shares
        g.write_uniform(self.device.queue, self.params, GRID_PARAMS.pack(
            origin=[0.0, 0.0, 0.0, s.offset], cell=[0.0] * 4, inv_cell=[0.0] * 4,
            dims=[0, 0, s.triangles, 0], walk=[0, len(s.ranges), 0, 0]))

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"grid": self.params, "positions": positions, "indices": indices,
                "blocker_ranges": self.ranges}

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in (self.params, self.ranges) if b is not None)
