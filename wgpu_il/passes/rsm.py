"""Pass 2, reflective shadow map: rasterise from the light into position, normal, reflected flux
and depth (the direct light has its own shadow map, passes/shadow_map.py). The flux depends on the light kind
(its `<light>` include, lights.py): one pipeline per kind."""

from __future__ import annotations

from .. import gpu as g
from ..gpu_scene import LIGHT_VIEW, MATERIAL_GROUP
from ..render_passes import RenderPassDescriptors
from .base import Output, Pass, scene_pipelines

#: Slope-scaled depth bias of the shadow map, in depth slopes per texel: PCF compares a receiver
#: against texels up to ~2 texels away (3×3 taps of 2×2 bilinear), where a sloped surface's own
#: depth differs by up to ~2 slopes; without it, walls lit at grazing angles show acne stripes.
#: rsm.wgsl adds it to the fragment depth itself (not the rasteriser's depth bias) so that it can
#: stop short of the far plane: the light's far plane hugs the scene, and a bias pushed past
#: depth 1 makes the depth test drop the far ends of sloped surfaces, VPL flux and all.
SLOPE_BIAS = 2.5


class RsmPass(Pass):
    name = "rsm"
    light_dependent = True

    def __init__(self, gpu, settings=None, light_kind=None):
        self.device = gpu.device
        self.render_passes = RenderPassDescriptors()  # the same every frame: built once
        # rgba32float, or rgba16float where the device cannot render to it (wgpu's GL backend on
        # llvmpipe: Gpu.float_target_format, probed in backend_probe.py)
        fmt = gpu.float_target_format
        self.outputs = (
            Output("rsm.position", fmt, "rsm", render_target=True),
            Output("rsm.normal", fmt, "rsm", render_target=True),
            Output("rsm.flux", fmt, "rsm", render_target=True),
            Output("rsm.depth", "depth32float", "rsm", render_target=True),
        )
        # Single-sided surfaces are drawn from behind too, as in the shadow map: they block the
        # light (docs/FIDELITY.md "single-sided"), so what lies behind them gets no VPLs; their
        # back faces reflect nothing (rsm.wgsl DOUBLE_SIDED: flux and patch area 0). Culled, a
        # spot above the Cornell box put its VPLs on the floor through the ceiling and lit the
        # box's inside with IL from a light that cannot reach it (tests/test_single_sided_shadows.py).
        self.pipelines = scene_pipelines(self.device, "rsm.wgsl", [fmt] * 3,
                                         {0: LIGHT_VIEW, 1: MATERIAL_GROUP}, "rsm",
                                         constants={"SLOPE_BIAS": SLOPE_BIAS},
                                         includes={"light": light_kind.shader},
                                         cull_single_sided=False, sided_constant="DOUBLE_SIDED")

    def record(self, encoder, ctx):
        textures = ctx.textures
        colour = [{"view": textures[o.name], "load_op": "clear", "store_op": "store",
                   "clear_value": (0, 0, 0, 0)} for o in self.outputs[:3]]
        rp = self.render_passes.begin(
            encoder, label=g.pass_label(self.name), color_attachments=colour,
            depth_stencil_attachment={"view": textures["rsm.depth"], "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=ctx.timer.writes(self.name))
        ctx.gpu_scene.draw_bundled(rp, self.pipelines, ctx.light_view,
                                   [o.format for o in self.outputs[:3]],
                                   view_offset=ctx.light_offset)
        rp.end()
