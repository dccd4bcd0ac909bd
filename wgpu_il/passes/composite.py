"""Pass 8, composite: direct + ρ/π·(IL − blocked IL), clamped at 0, plus the emitted radiance
L_e of emissive surfaces, in linear HDR.

L_e is looked up here rather than carried in a G-buffer target: the packed G-buffer texel names
the emitting material (common/gbuffer_packing.wgsl), the materials' emissive × strength come from
a storage buffer (GpuScene.emission) and, for textured ones, the texel from the G-buffer's
`gbuffer.emissive_texel`. A compute read costs nothing like a raster write (COMMON.md)."""

from __future__ import annotations

from ..gpu.bindings import Storage, StorageTexture, Texture, Uniform
from ..gpu.layouts import COMPOSITE_PARAMS
from .base import ComputePass, Output, shadows_on, temporal_on

#: what the composite binds that no pass may have written this frame (indirect light or
#: indirect shadows off): allocated so that the bind group is complete, never read then
PLACEHOLDERS = (Output("il.upsampled", "rgba32float", "full"),
                Output("shadow.blocked", "rgba32float", "full"))


class CompositePass(ComputePass):
    name = "composite"
    shader = "composite.wgsl"
    bindings = (Uniform("params", COMPOSITE_PARAMS, dynamic=True), Texture("direct"),
                Texture("il_irradiance"), Texture("blocked_irradiance"),
                Texture("gbuffer_packed", "uint"), Texture("emissive_texel", "uint"),
                Storage("emission", "array<vec4f>"),
                StorageTexture("indirect_out"), StorageTexture("hdr_out"))
    outputs = (Output("indirect", "rgba32float", "full"), Output("hdr", "rgba32float", "full"))
    placeholders = PLACEHOLDERS

    def record(self, encoder, ctx):
        """With the temporal filter, shade with "il.temporal", which already has the blocked IL
        subtracted; else with the upsampled IL minus the blocked IL."""
        s, t = ctx.settings, ctx.textures
        temporal = temporal_on(s)
        irradiance = "il.temporal" if temporal else "il.upsampled"
        flags = (int(s.gather.gathers), int(shadows_on(s) and not temporal))
        params = self.param_slot(ctx, flags, lambda: COMPOSITE_PARAMS.pack(flags=[*flags, 0, 0]))
        bg = self.bind((ctx.generation, irradiance), {
            "params": ctx.uniforms, "direct": t["direct"], "il_irradiance": t[irradiance],
            "blocked_irradiance": t["shadow.blocked"], "gbuffer_packed": t["gbuffer.packed"],
            "emissive_texel": t["gbuffer.emissive_texel"], "emission": ctx.gpu_scene.emission,
            "indirect_out": t["indirect"], "hdr_out": t["hdr"]})
        self.dispatch(encoder, ctx, bg, *ctx.full, (params,))
