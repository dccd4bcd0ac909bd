"""Pass 2c, the direct light's shadow map: depth only, rasterised from the light with the RSM's
projection but at its own size (`shadow_map_size`), so that direct shadows are sharp while the
RSM stays at the 256² the gather wants. With the RSM depth as the shadow map (256²) the Cornell
box's direct light was 0.108 rel. RMSE from the path tracer; a 1024² RSM gave 0.031.

Cost: one 4-byte depth write per covered texel and no fragment shader. The H100's raster output
costs ~0.05 ms per byte per pixel at 1.3 MP, i.e. ~0.04 ms/MB: a 2048² map (4.2 MP × 4 B ≈
17 MB if every texel is drawn once) is ~0.15 ms at worst, less where the light sees background.
"""

from __future__ import annotations

from ..gpu import resources as g
from ..gpu.render_passes import RenderPassDescriptors
from ..gpu.scene import LIGHT_VIEW, MATERIAL_GROUP
from .base import Output, Pass, scene_pipelines
from .rsm import SLOPE_BIAS

#: default side S of the shadow map: 1024, on a GPU and on a CPU adapter (lavapipe). Depth-only
#: raster output costs these GPUs ~0.05 ms per byte per pixel per 1.3 MP: 2048² took 0.566 ms on
#: an H200 (Cornell, 1280×1024; benchmarks/results/h200-fidelity.json), over the 0.15 ms budget,
#: and bought little: the Cornell box's direct light is 0.0290 rel. RMSE from the path tracer at
#: 1024² (with direct.wgsl's PCF floor of 0.35 texels; 0.0301 at half a texel), 0.0185 at 2048²
#: (target ≤ 0.03). The PCF radius, a fixed world size whatever S is, and
#: the normal offset are lights/kinds.py's (PCF_REFERENCE_SIZE, SHADOW_NORMAL_OFFSET).
DEFAULT_SIZE_GPU, DEFAULT_SIZE_CPU = 1024, 1024


def shadow_map_side(settings, cpu: bool) -> int:
    """S: the `shadow_map_size` setting, or the default for the adapter (CPU: lavapipe)."""
    if settings.shadow_map_size is not None:
        return settings.shadow_map_size
    return DEFAULT_SIZE_CPU if cpu else DEFAULT_SIZE_GPU


class ShadowMapPass(Pass):
    """Depth only, through the light's RSM projection (its `<light>` uniforms: one pipeline per
    light kind, as the RSM's)."""

    name = "shadow_map"
    light_dependent = True
    outputs = (Output("shadow_map.depth", "depth32float", "shadow_map", render_target=True),)

    def __init__(self, gpu, settings=None, light_kind=None):
        self.device = gpu.device
        self.render_passes = RenderPassDescriptors()  # the same every frame: built once
        #: the kind's views draw S / divisor per side, into the map's top left (lights.kinds.POINT)
        self.divisor = light_kind.shadow_map_divisor
        # The rasteriser's slope-scaled bias, in depth slopes per texel as the RSM's (rsm.py):
        # PCF taps in the receiver's tangent plane compare against texels up to ~1 texel off
        # their own (2×2 bilinear), where a sloped surface's depth differs by up to ~1 slope.
        # A fragment biased past the far plane is dropped and leaves depth 1 (lit): harmless
        # here, since only the farthest surface can be pushed there and nothing lies behind it.
        # Single-sided surfaces are drawn from behind too: they are opaque from both sides
        # (docs/FIDELITY.md "single-sided"; the traced direct shadows and Mitsuba agree). Culled
        # from behind, a directional light above the Cornell box shone through its ceiling's
        # back and lit 430 of 5120 pixels (80×64) where the trace lit 13. A closed mesh keeps
        # its nearest (front) faces in the map as before: the back faces lie behind them.
        self.pipelines = scene_pipelines(self.device, "shadow_map.wgsl", [],
                                         {0: LIGHT_VIEW, 1: MATERIAL_GROUP}, "shadow map",
                                         depth_bias_slope_scale=SLOPE_BIAS,
                                         includes={"light": light_kind.shader},
                                         cull_single_sided=False)

    def record(self, encoder, ctx):
        rp = self.render_passes.begin(
            encoder, label=g.pass_label(self.name), color_attachments=[],
            depth_stencil_attachment={"view": ctx.textures["shadow_map.depth"],
                                      "depth_clear_value": 1.0, "depth_load_op": "clear",
                                      "depth_store_op": "store"},
            timestamp_writes=ctx.timer.writes(self.name))
        if self.divisor > 1:  # the rest of the map stays cleared (1: lit, never looked up)
            side = max(1, ctx.sizes["shadow_map"][0] // self.divisor)
            rp.set_viewport(0, 0, side, side, 0.0, 1.0)
        ctx.gpu_scene.draw_bundled(rp, self.pipelines, ctx.light_view, [],
                                   view_offset=ctx.light_offset)
        rp.end()
