"""Pass 1, G-buffer: rasterise the scene from the camera into position, normal, albedo, depth."""

from __future__ import annotations

from .base import Output, scene_pipelines


class GBufferPass:
    name = "gbuffer"
    outputs = (
        Output("gbuffer.position", "rgba32float", "full", render_target=True),
        Output("gbuffer.normal", "rgba32float", "full", render_target=True),
        Output("gbuffer.albedo", "rgba32float", "full", render_target=True),
        Output("gbuffer.depth", "depth32float", "full", render_target=True),
    )

    def __init__(self, gpu, frame_bgl, material_bgl):
        self.device = gpu.device
        self.pipelines = scene_pipelines(self.device, "gbuffer.wgsl", ["rgba32float"] * 3,
                                         [frame_bgl, material_bgl], "gbuffer")
        self.frame_bgl = frame_bgl

    def record(self, encoder, timer, textures, camera_bind_group, gpu_scene):
        # Cleared to 0: position.w = 0 marks "no surface", which every later pass checks.
        colour = [{"view": textures[o.name], "load_op": "clear", "store_op": "store",
                   "clear_value": (0, 0, 0, 0)} for o in self.outputs[:3]]
        rp = encoder.begin_render_pass(
            label=self.name, color_attachments=colour,
            depth_stencil_attachment={"view": textures["gbuffer.depth"], "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=timer.writes(self.name))
        rp.set_bind_group(0, camera_bind_group)
        gpu_scene.draw(rp, self.pipelines)
        rp.end()
