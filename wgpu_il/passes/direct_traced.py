"""Pass 8a with direct_shadows="traced": direct light whose visibility is one segment per pixel
to the light, traced through the BVH of passes/bvh.py (wgsl/direct_traced.wgsl) instead of the
shadow-map lookup: hard, exact shadows (the same triangle test and endpoint lift as the indirect
shadows), no resolution, bias or acne. The shadow casters are the `shadow_blockers` (None: every
mesh), the same BVH the indirect shadows use when shadows="bvh" (built once per frame).

A trace cut short by a driver's loop-iteration limit is counted on the GPU and raised after the
frame (`check`): never a silently lit pixel.
"""

from __future__ import annotations

import numpy as np
import wgpu

from .. import gpu as g
from ..errors import DeviceLimitError
from .base import Output
from .blocked import EPS_T
from .grid import LIST_CHUNK, entry_pipelines, explicit_layout, layout_bind_group

#: 8×8 pixels per workgroup, as the shadow-mapped direct pass
WORKGROUP = 8


class DirectTracedPass:
    name = "direct"
    outputs = (Output("direct", "rgba32float", "full"),)

    def __init__(self, gpu):
        self.gpu = gpu
        self.device = d = gpu.device
        self.layout = explicit_layout(d, ["uniform", "texture", "texture", "texture",
                                          "storage-rgba32float", "uniform"] + ["read"] * 6
                                      + ["rw", "uniform"])
        self.pipeline = entry_pipelines(d, "direct_traced.wgsl", self.layout, ["main"],
                                        WORKGROUP=WORKGROUP, LIST_CHUNK=LIST_CHUNK,
                                        EPS_T=EPS_T)["main"]
        self.stats = d.create_buffer(label="direct traced stats", size=16,
                                     usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC
                                     | wgpu.BufferUsage.COPY_DST)
        self.centre_far = d.create_buffer(label="direct traced extent", size=16,
                                          usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self._bind_key = None
        self._bind_group = None

    def record(self, encoder, timer, t, light_buffer, size, bvh):
        """`bvh`: a BvhPass built (recorded) earlier in this frame."""
        s = bvh.setup
        centre = (s.lo + s.hi) / 2
        self.device.queue.write_buffer(self.centre_far, 0, np.array(
            [*centre, 2.0 * float(np.linalg.norm(s.hi - s.lo)) + 1.0], np.float32))
        bvh.write_params()
        key = (t.generation(), bvh.generation, id(light_buffer))
        if key != self._bind_key:
            self._bind_group = layout_bind_group(self.device, self.layout, [
                light_buffer, t["gbuffer.position"], t["gbuffer.normal"], t["gbuffer.albedo"],
                t["direct"], bvh.params, *bvh.geometry, bvh.head, bvh.nodes, bvh.ranges,
                bvh.packed, self.stats, self.centre_far])
            self._bind_key = key
        encoder.clear_buffer(self.stats, 0, self.stats.size)
        cp = encoder.begin_compute_pass(label=self.name, timestamp_writes=timer.writes(self.name))
        cp.set_pipeline(self.pipeline)
        cp.set_bind_group(0, self._bind_group)
        cp.dispatch_workgroups(g.workgroups(self.gpu, size[0], WORKGROUP),
                               g.workgroups(self.gpu, size[1], WORKGROUP), 1)
        cp.end()

    def check(self):
        """After the frame: raise when any pixel's trace was cut short."""
        cut = int(g.read_buffer(self.device, self.stats)[0])
        if cut:
            raise DeviceLimitError(
                f"direct_shadows='traced': {cut} pixels' shadow segments were cut short by the GPU "
                "driver's loop-iteration limit: use direct_shadows='map' or fewer shadow_blockers")
