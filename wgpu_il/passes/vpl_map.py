"""Pass 2b, VPL map: the RSM merged into 2^L×2^L blocks (the talk's "multi-resolution RSM"
direction), so the K×K kernel covers a useful part of the light's view at R = 256. Level 0
skips this pass and the kernel gathers the RSM itself."""

from __future__ import annotations

from .base import ComputePass, Output


class VplMapPass(ComputePass):
    name = "vpl_map"
    shader = "vpl_downsample.wgsl"
    outputs = (
        Output("vpl.position", "rgba32float", "vpl"),
        Output("vpl.normal", "rgba32float", "vpl"),
        Output("vpl.flux", "rgba32float", "vpl"),
    )

    def __init__(self, gpu, level: int, **constants):
        super().__init__(gpu, LEVEL=level, **constants)
        self.level = level

    def record(self, encoder, timer, t, size):
        bg = self.bind(t.generation(), [
            t["rsm.position"], t["rsm.normal"], t["rsm.flux"],
            t["vpl.position"], t["vpl.normal"], t["vpl.flux"]])
        self.dispatch(encoder, timer, bg, *size)
