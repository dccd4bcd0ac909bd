"""Direct light with direct_shadows="traced" (in FRAME_PASSES in place of DirectLightPass):
visibility is one segment per pixel to the light, traced through the BVH
(passes/structures/bvh.py; wgsl/direct_traced.wgsl includes its trace_segment) instead of the
shadow-map lookup: hard, exact shadows (the same triangle test and endpoint lift as the indirect
shadows), no resolution, bias or acne. The shadow casters are the `shadow_blockers` (None: every
mesh). The BVH is the renderer's one instance (`FrameContext.direct_bvh`): with shadows="bvh" it is
the structure the indirect shadows trace too, built once per frame (BvhStructure.record_frame).

A trace cut short by a driver's loop-iteration limit is counted on the GPU and raised after the
frame (`check`): never a silently lit pixel.
"""

from __future__ import annotations

import numpy as np
import wgpu

from ..errors import DeviceLimitError
from ..frame.counters import DIRECT_STATS_BYTES, STATE_BYTES, Counter, state_key
from ..gpu import resources as g
from ..gpu.bindings import FRAME, FRAME_GROUP, Group, Storage, StorageTexture, Uniform, compute_pipelines
from ..gpu.layouts import DIRECT_TRACED_PARAMS
from ..gpu.uniforms import Packed
from ..lights.kinds import UNIFORM_BYTES
from .base import Output, Pass, shadows_on
from .blocked import EPS_T
from .structures.base import LIST_CHUNK
from .structures.bvh import BvhStructure

#: 8×8 pixels per workgroup, as the shadow-mapped direct pass
WORKGROUP = 8
#: group 2: the BVH's trace bindings, as the blocked-IL pass binds a structure
TRACE_GROUP = 2
BINDINGS = Group((Uniform("light", "LightUniforms", dynamic=True, size=UNIFORM_BYTES),
                  Uniform("traced", DIRECT_TRACED_PARAMS, dynamic=True),
                  StorageTexture("direct_out"),
                  # [0] pixels whose trace was cut short (driver iteration limit); [1..3] unused
                  Storage("stats", "array<atomic<u32>, 4>", rw=True)), "direct traced")


def direct_traced_on(settings) -> bool:
    """The direct light's shadows are traced: "traced", or "auto" (the default) with the
    frame's indirect shadows through the BVH (its one build a frame serves both; the frame's
    settings, a `shadows` alias resolved). Traced shadows are exact and hard, as a punctual
    light's are (the path tracer's); on the H100 at atrium@1M the shadow map's raster took
    1.7 ms a frame, and the frame went 88 -> 108 FPS with traced direct shadows (and refit)."""
    mode = settings.direct_shadows  # DIRECT_SHADOW_MODES
    return mode == "traced" or (mode == "auto" and settings.shadows == "bvh"
                                and shadows_on(settings))


def direct_map_on(settings) -> bool:
    return not direct_traced_on(settings)


class DirectTracedPass(Pass):
    name = "direct"
    light_dependent = True
    outputs = (Output("direct", "rgba32float", "full"),)

    def __init__(self, gpu, settings=None, light_kind=None):
        self.gpu = gpu
        self.device = d = gpu.device
        #: one instance per light kind (its shader includes the kind's): each counts the cut
        #: traces of its own kind's light views, into its own `stats`
        self.light_kind_key = light_kind.key
        self.pipeline = compute_pipelines(
            d, "direct_traced.wgsl",
            {0: BINDINGS, FRAME_GROUP: FRAME, TRACE_GROUP: BvhStructure.trace_group()},
            includes={"light": light_kind.shader, "structure": BvhStructure.trace_shader},
            WORKGROUP=WORKGROUP, LIST_CHUNK=LIST_CHUNK, EPS_T=EPS_T)["main"]
        self.params = Packed()
        self.stats = d.create_buffer(label="direct traced stats", size=DIRECT_STATS_BYTES,
                                     usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC
                                     | wgpu.BufferUsage.COPY_DST)
        self._bind_key = self._bind_group = None
        self._trace_key = self._trace_bind_group = None

    def record(self, encoder, ctx):
        bvh = ctx.direct_bvh
        bvh.record_frame(encoder, ctx)  # shared with the indirect shadows' build of this frame
        s = bvh.setup
        params = ctx.uniforms.add(self.params(
            (s.lo.tobytes(), s.hi.tobytes(), s.offset), lambda: DIRECT_TRACED_PARAMS.pack(
                extent=[*((s.lo + s.hi) / 2), s.offset],
                beyond=[2.0 * float(np.linalg.norm(s.hi - s.lo)) + 1.0, 0.0, 0.0, 0.0])))
        key = ctx.generation
        if key != self._bind_key:
            self._bind_group = BINDINGS.bind_group(self.device, {
                "light": ctx.uniforms, "traced": ctx.uniforms,
                "direct_out": ctx.textures["direct"], "stats": self.stats})
            self._bind_key = key
        trace_key = (id(bvh), bvh.trace_generation)
        if trace_key != self._trace_key:
            self._trace_bind_group = BvhStructure.trace_group().bind_group(
                self.device, bvh.trace_resources())
            self._trace_key = trace_key
        if self._first_view_traced(ctx):  # then every later view's of the kind is counted
            encoder.clear_buffer(self.stats, 0, self.stats.size)
        cp = encoder.begin_compute_pass(label=g.pass_label(self.name),
                                        timestamp_writes=ctx.timer.writes(self.name))
        cp.set_pipeline(self.pipeline)
        cp.set_bind_group(0, self._bind_group, (ctx.light_offset, params))
        cp.set_bind_group(FRAME_GROUP, ctx.frame_group, ctx.frame_offsets)
        cp.set_bind_group(TRACE_GROUP, self._trace_bind_group)
        cp.dispatch_workgroups(g.workgroups(self.gpu, ctx.full[0], WORKGROUP),
                               g.workgroups(self.gpu, ctx.full[1], WORKGROUP), 1)
        cp.end()

    def _first_view_traced(self, ctx) -> bool:
        """`ctx` is the first light view of the frame this instance traces: no view before it
        of the same light kind has shadowed direct light (a spot and a point light: the point
        light's instance starts at the point light's first face, not at view 0)."""
        return not any(c.light_index < ctx.light_index and c.light_shadowed
                       and not c.emissive_view and c.light_kind.key == self.light_kind_key
                       for c in ctx.light_views)

    @property
    def stats_key(self) -> tuple:
        """The key of this instance's cut-trace counter among the frame's counters."""
        return ("direct", self.light_kind_key)

    def frame_counters(self, ctx):
        """The cut-trace counter and the BVH's state block (the one the indirect shadows carry
        when they trace the same BVH), read after the frame by `check`."""
        bvh = ctx.direct_bvh
        return (Counter(self.stats_key, self.stats, DIRECT_STATS_BYTES),
                Counter(state_key(bvh), bvh.state, STATE_BYTES))

    def check(self, ctx, stats_words=None) -> None:
        """After the frame: the BVH build's check, and raise when any pixel's trace was cut
        short. `stats_words`: a frame in flight's copy of `stats` (frame/loop.py; the BVH's
        late_state set likewise), None to read the buffer now."""
        ctx.direct_bvh.check()
        words = g.read_buffer(self.device, self.stats) if stats_words is None else stats_words
        cut = int(words[0])
        if cut:
            raise DeviceLimitError(
                f"direct_shadows='traced': {cut} pixels' shadow segments were cut short by the GPU "
                "driver's loop-iteration limit: use direct_shadows='map' or fewer shadow_blockers")
