"""Pass 9, tonemap: exposure, a display operator and sRGB encoding; the HDR input is kept."""

from __future__ import annotations

from ..gpu.bindings import StorageTexture, Texture, Uniform
from ..gpu.layouts import TONEMAP_CODES, TONEMAP_PARAMS
from .base import ComputePass, Output

OPERATORS = TONEMAP_CODES


class TonemapPass(ComputePass):
    name = "tonemap"
    shader = "tonemap.wgsl"
    uses_frame = False
    bindings = (Uniform("params", TONEMAP_PARAMS, dynamic=True), Texture("hdr"),
                StorageTexture("display_out", "rgba8unorm"))
    outputs = (Output("display", "rgba8unorm", "full"),)

    def record(self, encoder, ctx):
        s, t = ctx.settings, ctx.textures
        key = (s.exposure, s.tonemap)
        params = self.param_slot(ctx, key, lambda: TONEMAP_PARAMS.pack(
            exposure=[2.0 ** s.exposure, OPERATORS[s.tonemap], 0, 0]))
        bg = self.bind(ctx.generation, {"params": ctx.uniforms, "hdr": t["hdr"],
                                        "display_out": t["display"]})
        self.dispatch(encoder, ctx, bg, *ctx.full, (params,))
