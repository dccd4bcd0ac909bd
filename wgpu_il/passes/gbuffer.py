"""Pass 1, G-buffer: rasterise the scene from the camera into position, normal, albedo, depth.

Two steps: the raster writes depth and one packed rgba32uint texel per pixel (ray distance,
octahedral normal, 16-bit albedo: common/gbuffer_packing.wgsl), then a compute pass unpacks it
into the three rgba32float textures every later pass reads. On the H100/H200, whose few
graphics units made three float render targets cost ~1.8 ns a pixel, that is cheaper than
rasterising them directly (benchmarks/raster_probe.py has the figures)."""

from __future__ import annotations

from .base import ComputePass, Output, scene_pipelines


class GBufferUnpackPass(ComputePass):
    name = "gbuffer_unpack"
    shader = "gbuffer_unpack.wgsl"
    outputs = (
        Output("gbuffer.position", "rgba32float", "full"),  # w = 1 on a surface, 0 elsewhere
        Output("gbuffer.normal", "rgba32float", "full"),
        Output("gbuffer.albedo", "rgba32float", "full"),
    )

    def record(self, encoder, timer, t, camera_buffer, size):
        bg = self.bind(t.generation(), [camera_buffer, t["gbuffer.packed"],
                                        *(t[o.name] for o in self.outputs), t["gbuffer.depth"]])
        self.dispatch(encoder, timer, bg, *size)


class GBufferPass:
    name = "gbuffer"
    outputs = (
        # stale where nothing is drawn (it is not cleared): scratch, not a frame buffer
        Output("gbuffer.packed", "rgba32uint", "full", render_target=True, scratch=True,
               loaded=True),
        Output("gbuffer.depth", "depth32float", "full", render_target=True),
        *GBufferUnpackPass.outputs,
    )

    def __init__(self, gpu, frame_bgl, material_bgl):
        self.device = gpu.device
        self.pipelines = scene_pipelines(self.device, "gbuffer.wgsl", ["rgba32uint"],
                                         [frame_bgl, material_bgl], "gbuffer")
        self.unpack = GBufferUnpackPass(gpu)

    def record(self, encoder, timer, textures, camera_bind_group, camera_buffer, gpu_scene, size):
        # The packed target is loaded, not cleared: on the H100 a clear of it took as long as
        # drawing it (raster_probe.py). The unpack pass takes "no surface" from the depth
        # buffer, which is cleared, and ignores the stale texels there.
        rp = encoder.begin_render_pass(
            label=self.name,
            color_attachments=[{"view": textures["gbuffer.packed"], "load_op": "load",
                                "store_op": "store"}],
            depth_stencil_attachment={"view": textures["gbuffer.depth"], "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=timer.writes(self.name))
        rp.set_bind_group(0, camera_bind_group)
        gpu_scene.draw(rp, self.pipelines)
        rp.end()
        self.unpack.record(encoder, timer, textures, camera_buffer, size)
