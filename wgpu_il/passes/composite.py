"""Pass 8, composite: direct + ρ/π·(IL − blocked IL), clamped at 0, in linear HDR."""

from __future__ import annotations

from .. import gpu as g
from ..layouts import COMPOSITE_PARAMS
from .base import ComputePass, Output


class CompositePass(ComputePass):
    name = "composite"
    shader = "composite.wgsl"
    outputs = (Output("indirect", "rgba32float", "full"), Output("hdr", "rgba32float", "full"))

    def __init__(self, gpu):
        super().__init__(gpu)
        self.params = g.uniform_buffer(self.device, COMPOSITE_PARAMS, "composite params")

    def record(self, encoder, timer, t, size, indirect_on: bool, shadows_on: bool,
               irradiance: str = "il.upsampled"):
        """`irradiance`: the IL buffer to shade with; "il.temporal" already has the blocked
        IL subtracted, so pass shadows_on=False with it."""
        self.device.queue.write_buffer(self.params, 0, COMPOSITE_PARAMS.pack(
            flags=[int(indirect_on), int(shadows_on), 0, 0]))
        bg = self.bind((t.generation(), irradiance), [
            self.params, t["gbuffer.albedo"], t["direct"], t[irradiance],
            t["shadow.blocked"], t["indirect"], t["hdr"]])
        self.dispatch(encoder, timer, bg, *size)
