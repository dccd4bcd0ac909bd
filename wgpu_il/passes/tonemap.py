"""Pass 9, tonemap: exposure, a display operator and sRGB encoding; the HDR input is kept."""

from __future__ import annotations

from .. import gpu as g
from ..bindings import StorageTexture, Texture, Uniform
from ..layouts import TONEMAP_CODES, TONEMAP_PARAMS
from .base import ComputePass, Output

OPERATORS = TONEMAP_CODES


class TonemapPass(ComputePass):
    name = "tonemap"
    shader = "tonemap.wgsl"
    uses_frame = False
    bindings = (Uniform("params", TONEMAP_PARAMS), Texture("hdr"),
                StorageTexture("display_out", "rgba8unorm"))
    outputs = (Output("display", "rgba8unorm", "full"),)

    def __init__(self, gpu, settings=None, light_kind=None):
        super().__init__(gpu, settings)
        self.params = g.uniform_buffer(self.device, TONEMAP_PARAMS, "tonemap params")

    def record(self, encoder, ctx):
        s, t = ctx.settings, ctx.textures
        g.write_uniform(self.device.queue, self.params, TONEMAP_PARAMS.pack(
            exposure=[2.0 ** s.exposure, OPERATORS[s.tonemap], 0, 0]))
        bg = self.bind(ctx.generation, {"params": self.params, "hdr": t["hdr"],
                                        "display_out": t["display"]})
        self.dispatch(encoder, ctx, bg, *ctx.full)
