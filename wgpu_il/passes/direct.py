"""Pass 8a, direct light: the light's shadow-mapped radiance at every G-buffer pixel, from the
direct light's own shadow map (passes/shadow_map.py) with PCF taps over a world-size radius in
the receiver's tangent plane. Its radiometry is the light kind's (`<light>`, lights.py): one
pipeline per kind and PCF radius."""

from __future__ import annotations

from ..bindings import Sampler, StorageTexture, Texture, Uniform
from ..lights import UNIFORM_BYTES
from .base import ComputePass, Output


class DirectLightPass(ComputePass):
    name = "direct"
    shader = "direct.wgsl"
    light_dependent = True
    bindings = (Uniform("light", "LightUniforms", dynamic=True, size=UNIFORM_BYTES), Texture("shadow_map", "depth"),
                Sampler("shadow_sampler", comparison=True), StorageTexture("direct_out"))
    outputs = (Output("direct", "rgba32float", "full"),)

    @staticmethod
    def key(settings):
        return settings.pcf_radius

    def constants(self, settings):
        return {"PCF_RADIUS": settings.pcf_radius}

    def __init__(self, gpu, settings, light_kind):
        super().__init__(gpu, settings, light_kind)
        # Linear filtering on a comparison sampler gives 2×2 bilinear PCF per tap.
        self.sampler = self.device.create_sampler(
            mag_filter="linear", min_filter="linear", compare="less-equal",
            address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge")

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {"light": ctx.uniforms, "shadow_map": t["shadow_map.depth"],
                                        "shadow_sampler": self.sampler, "direct_out": t["direct"]})
        self.dispatch(encoder, ctx, bg, *ctx.full, (ctx.light_offset,))
