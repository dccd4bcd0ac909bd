"""Pass 3, indirect light: one-bounce irradiance gathered from RSM texels (VPLs) at a fraction
of the output resolution, with the smooth nine-block kernel, the naive four-kernel blend, or
every texel (the reference)."""

from __future__ import annotations

import math

import wgpu

from ..gpu.bindings import Storage, StorageTexture, Texture, Uniform
from ..gpu.layouts import IL_PARAMS
from .base import ComputePass, Output

#: VPLs one invocation of the full gather evaluates per dispatch: lavapipe stops an invocation's
#: loops after 65,535 iterations in all (counted across loops), so R² texels (65,536 at R = 256)
#: are summed over ceil(R² / chunk) dispatches, each a band of whole RSM rows. A quarter of the
#: limit leaves room for the loops around it; on GPUs the extra dispatches cost microseconds.
FULL_GATHER_CHUNK = 16384


def receiver_step(low_size, full_size) -> tuple[int, int]:
    """Full-res pixels per low-res pixel, the integer ratio the low-res size came from, computed
    as upsample.wgsl computes it (ceil(full/low − 1e-4)), so that the IL pass samples exactly
    the pixels the upsampler assumes. (round() disagrees with it on small images: 17 px at
    ¼ scale gives 5 low-res pixels, round(3.4) = 3 but ceil = 4.)"""
    return tuple(math.ceil(f / lo - 1e-4) for f, lo in zip(full_size, low_size))


class IndirectLightPass(ComputePass):
    name = "indirect"
    shader = "indirect.wgsl"
    bindings = (Uniform("params", IL_PARAMS, dynamic=True), Texture("rsm_position"), Texture("rsm_normal"),
                Texture("rsm_flux"), StorageTexture("il_out"),
                Storage("partial_sum", "array<vec4f>", rw=True))
    #: the low-res IL it writes (the emissive view's gather has its own, lights/emissive.py)
    target = "il.lowres"
    outputs = (Output(target, "rgba32float", "il"),)

    @staticmethod
    def key(settings):
        # the pass's own gather (frame/gathers.py `near`): "hybrid"'s near field is the kernel's
        # pipeline, shared with il="kernel" (passes/far_field.py adds the far field)
        return (settings.gather.near, settings.kernel)

    def constants(self, settings):
        return {"IL_MODE": settings.gather.shader_code, "KERNEL_SIZE": settings.kernel}

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.mode, self.kernel_size = settings.gather.near, settings.kernel
        self.partial_sum = None

    def row_chunks(self, side: int) -> list[tuple[int, int]]:
        if self.mode != "full":
            return [(0, 0)]
        rows = max(1, FULL_GATHER_CHUNK // side)
        return [(r, min(r + rows, side)) for r in range(0, side, rows)]

    def record(self, encoder, ctx):
        """Gathers the VPLs of ctx.vpls: (prefix, side), ("rsm", R) or ("vpl", R / 2^L)."""
        t, low_size, full_size = ctx.textures, ctx.low, ctx.full
        prefix, side = ctx.vpls
        step = receiver_step(low_size, full_size)
        chunks = self.row_chunks(side)
        pixels = low_size[0] * low_size[1]
        if self.partial_sum is None or self.partial_sum.size < 16 * pixels:
            self.partial_sum = self.device.create_buffer(
                label="indirect partial sum", size=16 * pixels, usage=wgpu.BufferUsage.STORAGE)
        d_min = ctx.settings.d_min
        last = len(chunks) - 1
        # one slot per chunk: the frame's dispatches run after its one uniform write, so each
        # chunk's rows need their own slot (the full gather's chunks; the kernel has one)
        slots = []
        for i, (begin, end) in enumerate(chunks):
            rows = (begin, end, int(i == 0), int(i == last))
            slots.append(self.param_slot(
                ctx, (low_size, full_size, d_min, side, rows),
                lambda rows=rows: IL_PARAMS.pack(size=[*low_size, *full_size],
                                                 scale=[*step, d_min ** 2, side], rows=rows),
                name=f"chunk{i}"))
        # after the slots (adding one may grow the uniform buffer: a new generation to bind)
        bg = self.bind((ctx.generation, prefix), {
            "params": ctx.uniforms, "rsm_position": t[f"{prefix}.position"],
            "rsm_normal": t[f"{prefix}.normal"], "rsm_flux": t[f"{prefix}.flux"],
            "il_out": t[self.target], "partial_sum": self.partial_sum})
        for params in slots:
            self.dispatch(encoder, ctx, bg, *low_size, (params,))
