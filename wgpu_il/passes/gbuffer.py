"""Pass 1, G-buffer: rasterise the scene from the camera into position, normal, albedo, depth.

Two steps: the raster writes depth and one packed rgba32uint texel per pixel (ray distance,
octahedral normal, 16-bit albedo: common/gbuffer_packing.wgsl), then a compute pass unpacks it
into the three rgba32float textures every later pass reads (the shared FRAME group). On the
H100/H200, whose few graphics units made three float render targets cost ~1.8 ns a pixel, that
is cheaper than rasterising them directly (benchmarks/raster_probe.py has the figures).

Emission adds no raster bytes to a scene without an emissive texture: the packed texel's spare
16 bits hold the emitting material (common/gbuffer_packing.wgsl), whose emissive × strength the
composite reads from a storage buffer. A scene with an emissive texture draws one more target,
`gbuffer.emissive_texel` (r32uint: 10-bit sRGB-encoded channels, 4 bytes a pixel: 20 B instead of 16, ~0.2 ms on an
H100 at 1.3 MP by COMMON.md's 0.05 ms per byte per pixel), because the texture's sample needs
the UVs, which the G-buffer does not keep (keeping them would cost 4-8 bytes too)."""

from __future__ import annotations

from ..gpu import resources as g
from ..gpu.bindings import StorageTexture, Texture, Uniform
from ..gpu.layouts import CAMERA
from ..gpu.render_passes import RenderPassDescriptors
from ..gpu.scene import CAMERA_VIEW, MATERIAL_GROUP
from .base import ComputePass, Output, Pass, scene_pipelines

#: the G-buffer's targets for a scene with an emissive texture (fs_emissive)
EMISSIVE_TARGETS = ["rgba32uint", "r32uint"]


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
        # drawn only for scenes with an emissive texture, read only where the packed texel's
        # material has one: loaded, never cleared (scratch: its texels elsewhere are stale)
        Output("gbuffer.emissive_texel", "r32uint", "full", render_target=True,
               scratch=True, loaded=True),
        Output("gbuffer.depth", "depth32float", "full", render_target=True),
        *GBufferUnpackPass.outputs,
    )

    def __init__(self, gpu, settings=None, light_kind=None):
        self.device = gpu.device
        self.render_passes = RenderPassDescriptors()  # the same every frame: built once
        self.pipelines = scene_pipelines(self.device, "gbuffer.wgsl", ["rgba32uint"],
                                         {0: CAMERA_VIEW, 1: MATERIAL_GROUP}, "gbuffer")
        self._emissive_pipelines = None  # made on the first scene with an emissive texture
        self.unpack = GBufferUnpackPass(gpu)

    def emissive_pipelines(self):
        if self._emissive_pipelines is None:
            self._emissive_pipelines = scene_pipelines(
                self.device, "gbuffer.wgsl", EMISSIVE_TARGETS, {0: CAMERA_VIEW, 1: MATERIAL_GROUP},
                "gbuffer (emissive texture)", fragment_entry="fs_emissive")
        return self._emissive_pipelines

    def record(self, encoder, ctx):
        textures = ctx.textures
        # The packed target is loaded, not cleared: on the H100 a clear of it took as long as
        # drawing it (raster_probe.py). The unpack pass takes "no surface" from the depth
        # buffer, which is cleared, and ignores the stale texels there.
        targets = ["gbuffer.packed"]
        pipelines, formats = self.pipelines, ["rgba32uint"]
        if ctx.gpu_scene.emissive_textured:
            targets.append("gbuffer.emissive_texel")
            pipelines, formats = self.emissive_pipelines(), EMISSIVE_TARGETS
        rp = self.render_passes.begin(
            encoder, label=g.pass_label(self.name),
            color_attachments=[{"view": textures[name], "load_op": "load", "store_op": "store"}
                               for name in targets],
            depth_stencil_attachment={"view": textures["gbuffer.depth"], "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=ctx.timer.writes(self.name))
        ctx.gpu_scene.draw_bundled(rp, pipelines, ctx.camera_view, formats,
                                   view_offset=ctx.camera_offset)
        rp.end()
        self.unpack.record(encoder, ctx)
