"""Pass 9, tonemap: exposure, a display operator and sRGB encoding; the HDR input is kept."""

from __future__ import annotations

from .. import gpu as g
from ..layouts import TONEMAP_PARAMS
from .base import ComputePass, Output

OPERATORS = {"aces": 0, "reinhard": 1, "clamp": 2}


class TonemapPass(ComputePass):
    name = "tonemap"
    shader = "tonemap.wgsl"
    outputs = (Output("display", "rgba8unorm", "full"),)

    def __init__(self, gpu):
        super().__init__(gpu)
        self.params = g.uniform_buffer(self.device, TONEMAP_PARAMS, "tonemap params")

    def record(self, encoder, timer, t, size, exposure_ev: float, operator: str):
        self.device.queue.write_buffer(self.params, 0, TONEMAP_PARAMS.pack(
            exposure=[2.0 ** exposure_ev, OPERATORS[operator], 0, 0]))
        bg = self.bind(t.generation(), [self.params, t["hdr"], t["display"]])
        self.dispatch(encoder, timer, bg, *size)
