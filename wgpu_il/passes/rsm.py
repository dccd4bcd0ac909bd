"""Pass 2, reflective shadow map: rasterise from the light, then unpack into position, normal and
reflected flux (the direct light has its own shadow map, passes/shadow_map.py).

Two steps, as the G-buffer (passes/gbuffer.py): the raster writes the biased depth and 24 packed
bytes a texel (world position, octahedral normal, 16-bit albedo and whether the surface reflects:
common/rsm_packing.wgsl), and a compute pass (RsmUnpackPass, after the frame's raster passes so
that it joins the frame's one compute pass) derives the flux from them and writes the three
rgba32float textures every later pass reads. The H100's raster output costs ~0.05 ms per byte per
pixel at 1.3 MP (the project brief, benchmarks/raster_probe.py): the 48 bytes of three float
targets took 0.114 ms a 256² view (rev 2bc4562, light-cost.json: 0.71 ms of a point light's six
faces), 24 bytes should take about half, and compute writes cost ~100× less. The flux depends on
the light kind (its `<light>` include, lights/kinds.py): one unpack pipeline per kind; the raster needs
only the light's view."""

from __future__ import annotations

from ..gpu import resources as g
from ..gpu.bindings import StorageTexture, Texture, Uniform
from ..gpu.render_passes import RenderPassDescriptors
from ..gpu.scene import LIGHT_VIEW, MATERIAL_GROUP
from ..lights.kinds import UNIFORM_BYTES
from .base import ComputePass, Output, Pass, scene_pipelines

#: the raster's packed targets (common/rsm_packing.wgsl)
PACKED_TARGETS = ["rgba32uint", "rg32uint"]

#: Slope-scaled depth bias of the shadow map, in depth slopes per texel: PCF compares a receiver
#: against texels up to ~2 texels away (3×3 taps of 2×2 bilinear), where a sloped surface's own
#: depth differs by up to ~2 slopes; without it, walls lit at grazing angles show acne stripes.
#: rsm.wgsl adds it to the fragment depth itself (not the rasteriser's depth bias) so that it can
#: stop short of the far plane: the light's far plane hugs the scene, and a bias pushed past
#: depth 1 makes the depth test drop the far ends of sloped surfaces, VPL flux and all.
SLOPE_BIAS = 2.5


class RsmUnpackPass(ComputePass):
    """The packed RSM texel → rsm.position (w = 1 on a surface, 0 elsewhere), rsm.normal and
    rsm.flux (rgb: Φ_j in W per unit RGB, w: the patch's area A_j in m²): rsm_unpack.wgsl."""

    name = "rsm_unpack"
    shader = "rsm_unpack.wgsl"
    light_dependent = True
    uses_frame = False
    bindings = (Uniform("light", "LightUniforms", dynamic=True, size=UNIFORM_BYTES),
                Texture("packed", "uint"), Texture("packed_albedo", "uint"),
                Texture("depth", "float"), StorageTexture("position_out"),
                StorageTexture("normal_out"), StorageTexture("flux_out"))
    outputs = (
        Output("rsm.position", "rgba32float", "rsm"),
        Output("rsm.normal", "rgba32float", "rsm"),
        Output("rsm.flux", "rgba32float", "rsm"),
    )

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {
            "light": ctx.uniforms, "packed": t["rsm.packed"], "packed_albedo": t["rsm.albedo_packed"],
            "depth": t["rsm.depth"], "position_out": t["rsm.position"],
            "normal_out": t["rsm.normal"], "flux_out": t["rsm.flux"]})
        self.dispatch(encoder, ctx, bg, *ctx.sizes["rsm"], (ctx.light_offset,))


class RsmPass(Pass):
    name = "rsm"
    light_dependent = True
    outputs = (
        # stale where nothing is drawn (loaded, not cleared: on the H100 a clear of the G-buffer's
        # packed target cost as much as drawing it); the depth, cleared, says where
        Output("rsm.packed", "rgba32uint", "rsm", render_target=True, scratch=True, loaded=True),
        Output("rsm.albedo_packed", "rg32uint", "rsm", render_target=True, scratch=True,
               loaded=True),
        Output("rsm.depth", "depth32float", "rsm", render_target=True),
    )

    def __init__(self, gpu, settings=None, light_kind=None):
        self.device = gpu.device
        self.render_passes = RenderPassDescriptors()  # the same every frame: built once
        # Single-sided surfaces are drawn from behind too, as in the shadow map: they block the
        # light (docs/FIDELITY.md "single-sided"), so what lies behind them gets no VPLs; their
        # back faces reflect nothing (rsm.wgsl DOUBLE_SIDED: flux and patch area 0). Culled, a
        # spot above the Cornell box put its VPLs on the floor through the ceiling and lit the
        # box's inside with IL from a light that cannot reach it (tests/test_single_sided_shadows.py).
        self.pipelines = scene_pipelines(self.device, "rsm.wgsl", PACKED_TARGETS,
                                         {0: LIGHT_VIEW, 1: MATERIAL_GROUP}, "rsm",
                                         constants={"SLOPE_BIAS": SLOPE_BIAS},
                                         includes={"light": light_kind.shader},
                                         cull_single_sided=False, sided_constant="DOUBLE_SIDED")

    def record(self, encoder, ctx):
        textures = ctx.textures
        colour = [{"view": textures[o.name], "load_op": "load", "store_op": "store"}
                  for o in self.outputs[:2]]
        rp = self.render_passes.begin(
            encoder, label=g.pass_label(self.name), color_attachments=colour,
            depth_stencil_attachment={"view": textures["rsm.depth"], "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=ctx.timer.writes(self.name))
        ctx.gpu_scene.draw_bundled(rp, self.pipelines, ctx.light_view, PACKED_TARGETS,
                                   view_offset=ctx.light_offset)
        rp.end()
