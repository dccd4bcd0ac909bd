"""Pass 4, bilateral upsampling of the low-res indirect irradiance (after Sloan et al. 2007)."""

from __future__ import annotations

from .. import gpu as g
from ..layouts import UPSAMPLE_PARAMS
from .base import ComputePass, Output

#: exponent on n·n_i: at 16 a 20° normal difference keeps 38% of the weight, 45° keeps 0.4%
NORMAL_POWER = 16.0
#: relative depth difference at which a neighbour's weight reaches 0: 1/10 = 10% of the depth
DEPTH_SHARPNESS = 10.0
#: below this total weight no bilinear neighbour is trusted and the fallback decides
MIN_WEIGHT = 1e-3


class BilateralUpsamplePass(ComputePass):
    shader = "upsample.wgsl"

    def __init__(self, gpu, name: str, source: str, target: str):
        super().__init__(gpu)
        self.name, self.source, self.target = name, source, target
        self.outputs = (Output(target, "rgba32float", "full"),)
        self.params = g.uniform_buffer(self.device, UPSAMPLE_PARAMS, f"{name} params")

    def record(self, encoder, timer, t, camera_buffer, low_size, full_size):
        self.device.queue.write_buffer(self.params, 0, UPSAMPLE_PARAMS.pack(
            size=[*low_size, *full_size], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, 0]))
        bg = self.bind(t.generation(), [
            camera_buffer, self.params, t["gbuffer.position"], t["gbuffer.normal"],
            t[self.source], t[self.target]])
        self.dispatch(encoder, timer, bg, *full_size)
