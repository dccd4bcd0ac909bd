"""Pass 7, blocked IL blur + upsampling: a bilateral (depth + normal weighted) Gaussian blur of the
low-res blocked irradiance, evaluated directly at full resolution (`shadow.blocked`), which the
composite subtracts from the upsampled IL."""

from __future__ import annotations

from ..gpu.bindings import StorageTexture, Texture, Uniform
from ..gpu.layouts import BLUR_PARAMS
from .base import ComputePass, Output
from .upsample import DEPTH_SHARPNESS, MIN_WEIGHT, NORMAL_POWER

#: window radius in low-res samples (5×5 taps): covers ±2σ of the Gaussian below
RADIUS = 2
#: spatial σ in low-res samples: one sample smooths the VPL-by-VPL steps of the blocked sum while
#: keeping the shadow's extent (at ¼ resolution σ is 4 output pixels)
SIGMA = 1.0


class BlockedBlurPass(ComputePass):
    name = "blocked_blur"
    shader = "blocked_blur.wgsl"
    bindings = (Uniform("params", BLUR_PARAMS, dynamic=True), Texture("lowres"), StorageTexture("blurred_out"))
    outputs = (Output("shadow.blocked", "rgba32float", "full"),)
    #: what it blurs: BlockedLightPass's texture and its size's name (the emissive view's own)
    lowres, lowres_size = "shadow.blocked_lowres", "shadow"

    def constants(self, settings):
        return {"RADIUS": RADIUS}

    def record(self, encoder, ctx):
        t, low, full = ctx.textures, ctx.sizes[self.lowres_size], ctx.full
        # Same depth/normal weights as the IL upsampling, so both stop at the same edges.
        params = self.param_slot(ctx, (low, full), lambda: BLUR_PARAMS.pack(
            size=[*low, *full], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, SIGMA]))
        bg = self.bind(ctx.generation, {"params": ctx.uniforms,
                                        "lowres": t[self.lowres],
                                        "blurred_out": t["shadow.blocked"]})
        self.dispatch(encoder, ctx, bg, *full, (params,))
