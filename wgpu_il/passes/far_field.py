"""The hybrid gather's far field (`il="hybrid"`, the talk's "multi-resolution RSM" direction;
PIPELINE.md "Hybrid gather: a partition of unity").

The near field is the smooth K×K kernel of the indirect pass, unchanged. The far field adds, at
every ¼-res pixel, all C×C coarse VPLs (the RSM merged into C² clusters over the whole light's
view, `far_vpls`), each with the flux the kernel does not gather: Φ_c·(1 − w̄_c), w̄_c the
flux-weighted mean of the kernel's weight over the cluster's fine texels. Near + far so counts
every fine texel once: the full gather's energy, at the cost of (K+1)² + C² VPLs per pixel
instead of R². The far field is smooth (its VPLs are far or already mostly gathered by the
kernel), so it runs at ¼ resolution and is bilaterally upsampled onto the near field.

Passes: `FarVplMapPass` (the C×C coarse VPL map, from the RSM), `FarFieldPass` (the far field at
¼ res), `FarUpsamplePass` (full-res IL = upsampled near field + upsampled far field).
"""

from __future__ import annotations

from .. import gpu as g
from ..layouts import IL_PARAMS, UPSAMPLE_PARAMS
from .base import ComputePass, Output
from .indirect import receiver_step
from .upsample import DEPTH_SHARPNESS, MIN_WEIGHT, NORMAL_POWER
from .vpl_map import VplMapPass

#: far-field resolution as a fraction of the output (it is smooth; ¼ as the blocked IL)
FAR_FIELD_SCALE = 0.25


def far_field_size(width: int, height: int) -> tuple[int, int]:
    """Far-field (width, height): ceil(full/4), the rounding of RenderSettings.il_size."""
    step = round(1 / FAR_FIELD_SCALE)
    return (-(-width // step), -(-height // step))


class FarVplMapPass(VplMapPass):
    """The coarse VPL map: 2^Lc×2^Lc RSM texels per VPL (Lc = log2(R / C)), summed flux and area,
    flux-weighted normal, the position snapped to the block's texel nearest the flux-weighted
    mean — vpl_downsample.wgsl at another level, as the kernel's VPL map (SNAP_TO_SURFACE)."""

    name = "far_vpl_map"
    outputs = (
        Output("vplfar.position", "rgba32float", "far_vpl"),
        Output("vplfar.normal", "rgba32float", "far_vpl"),
        Output("vplfar.flux", "rgba32float", "far_vpl"),
    )

    def __init__(self, gpu, level: int):
        super().__init__(gpu, level, SNAP_TO_SURFACE=True)

    def record(self, encoder, timer, t, size):
        bg = self.bind(t.generation(), [
            t["rsm.position"], t["rsm.normal"], t["rsm.flux"],
            t["vplfar.position"], t["vplfar.normal"], t["vplfar.flux"]])
        self.dispatch(encoder, timer, bg, *size)


class FarFieldPass(ComputePass):
    name = "far_field"
    shader = "far_field.wgsl"
    outputs = (Output("il.far_lowres", "rgba32float", "far_il"),)

    def __init__(self, gpu, kernel_size: int, far_size: int, cluster: int):
        super().__init__(gpu, KERNEL_SIZE=kernel_size, FAR_SIZE=far_size, CLUSTER=cluster)
        self.far_size = far_size
        self.params = g.uniform_buffer(self.device, IL_PARAMS, "far field params")

    def record(self, encoder, timer, t, light_buffer, low_size, full_size, d_min, fine):
        """`fine`: (prefix, side) of the VPL map the near-field kernel gathers."""
        prefix, side = fine
        step = receiver_step(low_size, full_size)
        self.device.queue.write_buffer(self.params, 0, IL_PARAMS.pack(
            size=[*low_size, *full_size], scale=[*step, d_min ** 2, side], rows=[0, 0, 1, 1]))
        bg = self.bind((t.generation(), prefix), [
            light_buffer, self.params, t["gbuffer.position"], t["gbuffer.normal"],
            t[f"{prefix}.flux"], t["vplfar.position"], t["vplfar.normal"], t["vplfar.flux"],
            t["il.far_lowres"]])
        self.dispatch(encoder, timer, bg, *low_size)


class FarUpsamplePass(ComputePass):
    """il.upsampled = il.near_upsampled + bilateral upsampling of il.far_lowres (the same
    weights as the IL upsampler, passes/upsample.py)."""

    name = "far_upsample"
    shader = "far_upsample.wgsl"
    outputs = (Output("il.upsampled", "rgba32float", "full"),)

    def __init__(self, gpu):
        super().__init__(gpu)
        self.params = g.uniform_buffer(self.device, UPSAMPLE_PARAMS, "far upsample params")

    def record(self, encoder, timer, t, camera_buffer, low_size, full_size):
        self.device.queue.write_buffer(self.params, 0, UPSAMPLE_PARAMS.pack(
            size=[*low_size, *full_size], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, 0]))
        bg = self.bind(t.generation(), [
            camera_buffer, self.params, t["gbuffer.position"], t["gbuffer.normal"],
            t["il.far_lowres"], t["il.near_upsampled"], t["il.upsampled"]])
        self.dispatch(encoder, timer, bg, *full_size)
