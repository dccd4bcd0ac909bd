"""Pass 4, bilateral upsampling of the low-res indirect irradiance (after Sloan et al. 2007)."""

from __future__ import annotations

from ..gpu.bindings import StorageTexture, Texture, Uniform
from ..gpu.layouts import UPSAMPLE_PARAMS
from .base import ComputePass, Output

#: exponent on n·n_i: at 16 a 20° normal difference keeps 38% of the weight, 45° keeps 0.4%
NORMAL_POWER = 16.0
#: relative depth difference at which a neighbour's weight reaches 0: 1/10 = 10% of the depth
DEPTH_SHARPNESS = 10.0
#: below this total weight no bilinear neighbour is trusted and the fallback decides
MIN_WEIGHT = 1e-3


class BilateralUpsamplePass(ComputePass):
    name = "upsample"
    shader = "upsample.wgsl"
    source, target = "il.lowres", "il.upsampled"
    bindings = (Uniform("params", UPSAMPLE_PARAMS, dynamic=True), Texture("lowres"),
                StorageTexture("upsampled_out"))
    outputs = (Output(target, "rgba32float", "full"),)

    def record(self, encoder, ctx):
        t, low, full = ctx.textures, ctx.low, ctx.full
        params = self.param_slot(ctx, (low, full), lambda: UPSAMPLE_PARAMS.pack(
            size=[*low, *full], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, 0]))
        bg = self.bind(ctx.generation, {"params": ctx.uniforms, "lowres": t[self.source],
                                        "upsampled_out": t[self.target]})
        self.dispatch(encoder, ctx, bg, *full, (params,))
