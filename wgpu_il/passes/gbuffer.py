"""Pass 1, G-buffer: rasterise the scene from the camera into position, normal, albedo, depth.

Two steps: the raster writes depth and one packed rgba32uint texel per pixel (ray distance,
octahedral normal, 16-bit albedo: common/gbuffer_packing.wgsl), then a compute pass unpacks it
into the three rgba32float textures every later pass reads (the shared FRAME group). On the
H100/H200, whose few graphics units made three float render targets cost ~1.8 ns a pixel, that
is cheaper than rasterising them directly (benchmarks/raster_probe.py has the figures)."""

from __future__ import annotations

from .. import gpu as g
from ..bindings import StorageTexture, Texture, Uniform
from ..gpu_scene import CAMERA_VIEW, MATERIAL_GROUP
from ..layouts import CAMERA
from .base import ComputePass, Output, Pass, scene_pipelines


class GBufferUnpackPass(ComputePass):
    name = "gbuffer_unpack"
    shader = "gbuffer_unpack.wgsl"
    uses_frame = False  # it writes the G-buffer the FRAME group binds
    bindings = (Uniform("camera", CAMERA, dynamic=True), Texture("packed", "uint"), Texture("depth", "float"),
                StorageTexture("position_out"), StorageTexture("normal_out"),
                StorageTexture("albedo_out"))
    outputs = (
        Output("gbuffer.position", "rgba32float", "full"),  # w = 1 on a surface, 0 elsewhere
        Output("gbuffer.normal", "rgba32float", "full"),
        Output("gbuffer.albedo", "rgba32float", "full"),
    )

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {
            "camera": ctx.uniforms, "packed": t["gbuffer.packed"], "depth": t["gbuffer.depth"],
            "position_out": t["gbuffer.position"], "normal_out": t["gbuffer.normal"],
            "albedo_out": t["gbuffer.albedo"]})
        self.dispatch(encoder, ctx, bg, *ctx.full, (ctx.camera_offset,))


class GBufferPass(Pass):
    name = "gbuffer"
    outputs = (
        # stale where nothing is drawn (it is not cleared): scratch, not a frame buffer
        Output("gbuffer.packed", "rgba32uint", "full", render_target=True, scratch=True,
               loaded=True),
        Output("gbuffer.depth", "depth32float", "full", render_target=True),
        *GBufferUnpackPass.outputs,
    )

    def __init__(self, gpu, settings=None, light_kind=None):
        self.device = gpu.device
        self.pipelines = scene_pipelines(self.device, "gbuffer.wgsl", ["rgba32uint"],
                                         {0: CAMERA_VIEW, 1: MATERIAL_GROUP}, "gbuffer")
        self.unpack = GBufferUnpackPass(gpu)

    def record(self, encoder, ctx):
        textures = ctx.textures
        # The packed target is loaded, not cleared: on the H100 a clear of it took as long as
        # drawing it (raster_probe.py). The unpack pass takes "no surface" from the depth
        # buffer, which is cleared, and ignores the stale texels there.
        rp = encoder.begin_render_pass(
            label=g.pass_label(self.name),
            color_attachments=[{"view": textures["gbuffer.packed"], "load_op": "load",
                                "store_op": "store"}],
            depth_stencil_attachment={"view": textures["gbuffer.depth"], "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=ctx.timer.writes(self.name))
        ctx.gpu_scene.draw_bundled(rp, self.pipelines, ctx.camera_view, ["rgba32uint"],
                                   view_offset=ctx.camera_offset)
        rp.end()
        self.unpack.record(encoder, ctx)
