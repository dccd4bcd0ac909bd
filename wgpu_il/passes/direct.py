"""Pass 8a, direct light: the light's shadow-mapped radiance at every G-buffer pixel."""

from __future__ import annotations

from .base import ComputePass, Output


class DirectLightPass(ComputePass):
    name = "direct"
    shader = "direct.wgsl"
    outputs = (Output("direct", "rgba32float", "full"),)

    def __init__(self, gpu, pcf_radius: int):
        super().__init__(gpu, PCF_RADIUS=pcf_radius)
        # Linear filtering on a comparison sampler gives 2×2 bilinear PCF per tap.
        self.sampler = self.device.create_sampler(
            mag_filter="linear", min_filter="linear", compare="less-equal",
            address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge")

    def record(self, encoder, timer, t, light_buffer, size):
        bg = self.bind(t.generation(), [
            light_buffer, t["gbuffer.position"], t["gbuffer.normal"], t["gbuffer.albedo"],
            t["shadow_map.depth"], self.sampler, t["direct"]])
        self.dispatch(encoder, timer, bg, *size)
