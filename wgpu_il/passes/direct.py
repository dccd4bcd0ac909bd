"""Pass 8a, direct light: the light's shadow-mapped radiance at every G-buffer pixel, from the
direct light's own shadow map (passes/shadow_map.py) with PCF taps over a world-size radius in
the receiver's tangent plane. Its radiometry is the light kind's (`<light>`, lights/kinds.py): one
pipeline per kind and PCF radius."""

from __future__ import annotations

from ..gpu.bindings import Sampler, StorageTexture, Texture, Uniform
from ..lights.kinds import UNIFORM_BYTES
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


class UnshadowedDirectPass(DirectLightPass):
    """The direct light of a light over the `max_shadowed_lights` budget (renderer.py): the same
    radiometry with visibility 1, so it needs no shadow map and none is rasterised for it (the
    raster output this saves is the expensive part on the H100: passes/shadow_map.py). Its
    pipeline is direct.wgsl with SHADOWED = false; the shadow-map binding gets a 1×1 depth
    stand-in of its own, so it works with direct_shadows="traced" too (no shadow map exists)."""

    @staticmethod
    def key(settings):
        return "unshadowed"

    def constants(self, settings):
        return {"PCF_RADIUS": 0, "SHADOWED": False}

    def __init__(self, gpu, settings, light_kind):
        super().__init__(gpu, settings, light_kind)
        import wgpu

        self.stand_in = self.device.create_texture(
            label="unshadowed stand-in", size=(1, 1, 1), format="depth32float",
            usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.RENDER_ATTACHMENT
        ).create_view()

    def record(self, encoder, ctx):
        bg = self.bind(ctx.generation, {"light": ctx.uniforms, "shadow_map": self.stand_in,
                                        "shadow_sampler": self.sampler,
                                        "direct_out": ctx.textures["direct"]})
        self.dispatch(encoder, ctx, bg, *ctx.full, (ctx.light_offset,))
