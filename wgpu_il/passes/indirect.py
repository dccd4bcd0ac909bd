"""Pass 3, indirect light: one-bounce irradiance gathered from RSM texels (VPLs) at a fraction
of the output resolution, with the smooth nine-block kernel, the naive four-kernel blend, or
every texel (the reference)."""

from __future__ import annotations

import math

from .. import gpu as g
from ..layouts import IL_PARAMS
from .base import ComputePass, Output

IL_MODES = {"kernel": 0, "naive4": 1, "full": 2}


def receiver_step(low_size, full_size) -> tuple[int, int]:
    """Full-res pixels per low-res pixel, the integer ratio the low-res size came from, computed
    as upsample.wgsl computes it (ceil(full/low − 1e-4)), so that the IL pass samples exactly
    the pixels the upsampler assumes. (round() disagrees with it on small images: 17 px at
    ¼ scale gives 5 low-res pixels, round(3.4) = 3 but ceil = 4.)"""
    return tuple(math.ceil(f / lo - 1e-4) for f, lo in zip(full_size, low_size))


class IndirectLightPass(ComputePass):
    name = "indirect"
    shader = "indirect.wgsl"
    outputs = (Output("il.lowres", "rgba32float", "il"),)

    def __init__(self, gpu, mode: str, kernel_size: int):
        super().__init__(gpu, IL_MODE=IL_MODES[mode], KERNEL_SIZE=kernel_size)
        self.mode, self.kernel_size = mode, kernel_size
        self.params = g.uniform_buffer(self.device, IL_PARAMS, "indirect params")

    def vpl_evaluations_per_pixel(self, rsm_size: int) -> int:
        """VPLs evaluated per receiver (texels outside the map or empty are counted too)."""
        return {"kernel": (self.kernel_size + 1) ** 2, "naive4": 4 * self.kernel_size ** 2,
                "full": rsm_size ** 2}[self.mode]

    def record(self, encoder, timer, t, light_buffer, low_size, full_size, d_min, vpls):
        """`vpls`: (prefix, side) of the VPL source, ("rsm", R) or ("vpl", R / 2^L)."""
        prefix, side = vpls
        step = receiver_step(low_size, full_size)
        self.device.queue.write_buffer(self.params, 0, IL_PARAMS.pack(
            size=[*low_size, *full_size], scale=[*step, d_min ** 2, side]))
        bg = self.bind((t.generation(), prefix), [
            light_buffer, self.params, t["gbuffer.position"], t["gbuffer.normal"],
            t[f"{prefix}.position"], t[f"{prefix}.normal"], t[f"{prefix}.flux"], t["il.lowres"]])
        self.dispatch(encoder, timer, bg, *low_size)
