"""The hybrid gather's far field (`il="hybrid"`, the talk's "multi-resolution RSM" direction;
docs/VPL_FORM_FACTOR.md "2. Hybrid gather").

The near field is the smooth K×K kernel of the indirect pass, unchanged. The far field adds, at
every ¼-res pixel, all C×C coarse VPLs (the RSM merged into C² clusters over the whole light's
view, `far_vpls`), each with the flux the kernel does not gather: Φ_c·(1 − w̄_c), w̄_c the
flux-weighted mean of the kernel's weight over the cluster's fine texels. Near + far so counts
every fine texel once: the full gather's energy, at the cost of (K+1)² + C² VPLs per pixel
instead of R². The far field is smooth (its VPLs are far or already mostly gathered by the
kernel), so it runs at ¼ resolution and is bilaterally upsampled onto the near field.

Passes, in frame order after the indirect pass: `NearUpsamplePass` (the near field to full res,
il.near_upsampled), `FarVplMapPass` (the C×C coarse VPL map, from the RSM), `FarFieldPass` (the
far field at ¼ res), `FarUpsamplePass` (full-res IL = upsampled near field + upsampled far
field, into il.upsampled, which the composite reads in every mode).
"""

from __future__ import annotations

from ..bindings import Storage, StorageTexture, Texture, Uniform
from ..layouts import COARSE_VPL_RECORD, IL_PARAMS, UPSAMPLE_PARAMS
from .base import ComputePass, Output
from .indirect import receiver_step
from .upsample import DEPTH_SHARPNESS, MIN_WEIGHT, NORMAL_POWER, BilateralUpsamplePass

#: far-field resolution as a fraction of the output (it is smooth; ¼ as the blocked IL)
FAR_FIELD_SCALE = 0.25


def hybrid_on(settings) -> bool:
    return settings.il == "hybrid"


def far_field_size(width: int, height: int) -> tuple[int, int]:
    """Far-field (width, height): ceil(full/4), the rounding of RenderSettings.il_size."""
    step = round(1 / FAR_FIELD_SCALE)
    return (-(-width // step), -(-height // step))


def far_field_shape(settings) -> tuple[int, int]:
    """(C, q): coarse VPLs per side, and fine VPL-map texels per coarse VPL side."""
    return settings.far_size, settings.vpl_size // settings.far_size


#: the frame's storage buffer of the coarse VPLs' records (Textures.buffer): FarVplMapPass
#: writes them beside the coarse map, the far field and the blocked IL read them
COARSE_VPLS = "vplfar.records"


def coarse_vpl_records(ctx, far_size: int):
    """The frame's buffer of the 2C² coarse VPL records (layouts.COARSE_VPL_RECORD), C =
    `far_size`: the same buffer for the pass that writes them and those that read them."""
    return ctx.textures.buffer(COARSE_VPLS, 2 * far_size ** 2 * COARSE_VPL_RECORD.size)


#: how the passes that read the records declare them (wgsl/common/coarse_vpls.wgsl)
COARSE_VPLS_BINDING = Storage("coarse_vpls", f"array<{COARSE_VPL_RECORD.name}>")


def far_vpl_evaluations(settings) -> int:
    """Coarse VPLs the far field visits per frame: 2C² per ¼-res pixel (two orientation groups
    per cluster; an empty group B costs a texture load, not an evaluation)."""
    far = far_field_size(settings.width, settings.height)
    return far[0] * far[1] * 2 * settings.far_size ** 2


class NearUpsamplePass(BilateralUpsamplePass):
    """il="hybrid": the near field (the kernel's IL) upsampled as in the other modes, into
    il.near_upsampled; the far-field upsampler adds the far field into il.upsampled. Timed as
    "upsample", as the IL upsampling of the other modes."""

    source, target = "il.lowres", "il.near_upsampled"
    outputs = (Output(target, "rgba32float", "full"),)


class FarVplMapPass(ComputePass):
    """The coarse VPL map, 2C×C: each cluster of q×q texels of the fine VPL map (the one the
    kernel gathers, ctx.vpls) as up to two VPLs, one per orientation group of its texels'
    normals (far_vpl_split.wgsl says how and why): summed flux and area, flux-weighted normal,
    the position snapped to the group's texel nearest its flux-weighted mean. The same VPLs go
    to their records (COARSE_VPLS), which the far field and the blocked IL read."""

    name = "far_vpl_map"
    shader = "far_vpl_split.wgsl"
    uses_frame = False
    bindings = (Texture("fine_position"), Texture("fine_normal"), Texture("fine_flux"),
                StorageTexture("vpl_position"), StorageTexture("vpl_normal"),
                StorageTexture("vpl_flux"),
                Storage("coarse_vpls", f"array<{COARSE_VPL_RECORD.name}>", rw=True))
    outputs = (
        Output("vplfar.position", "rgba32float", "far_vpl"),
        Output("vplfar.normal", "rgba32float", "far_vpl"),
        Output("vplfar.flux", "rgba32float", "far_vpl"),
    )

    @staticmethod
    def key(settings):
        return far_field_shape(settings)

    def constants(self, settings):
        far_size, cluster = far_field_shape(settings)
        return {"FAR_SIZE": far_size, "CLUSTER": cluster}

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.far_size = settings.far_size

    def record(self, encoder, ctx):
        t = ctx.textures
        prefix, _ = ctx.vpls
        bg = self.bind((ctx.generation, prefix), {
            "fine_position": t[f"{prefix}.position"], "fine_normal": t[f"{prefix}.normal"],
            "fine_flux": t[f"{prefix}.flux"], "vpl_position": t["vplfar.position"],
            "vpl_normal": t["vplfar.normal"], "vpl_flux": t["vplfar.flux"],
            "coarse_vpls": coarse_vpl_records(ctx, self.far_size)})
        far_size = ctx.sizes["far_vpl"][1]
        self.dispatch(encoder, ctx, bg, far_size, far_size)


class FarFieldPass(ComputePass):
    name = "far_field"
    shader = "far_field.wgsl"
    # params.size: far-field w, h, full w, h; params.scale: full-res pixels per far-field pixel,
    # d_min², the fine VPL map's side (the one the near-field kernel gathers)
    bindings = (Uniform("params", IL_PARAMS, dynamic=True), Texture("fine_flux"),
                Texture("fine_normal"), COARSE_VPLS_BINDING, StorageTexture("far_out"))
    outputs = (Output("il.far_lowres", "rgba32float", "far_il"),)

    @staticmethod
    def key(settings):
        return (settings.kernel, *far_field_shape(settings))

    def constants(self, settings):
        far_size, cluster = far_field_shape(settings)
        return {"KERNEL_SIZE": settings.kernel, "FAR_SIZE": far_size, "CLUSTER": cluster}

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.far_size = settings.far_size

    def record(self, encoder, ctx):
        """Weighs the coarse VPLs by the fine VPLs of ctx.vpls, the map the kernel gathers."""
        t, full_size = ctx.textures, ctx.full
        low_size = ctx.sizes["far_il"]
        prefix, side = ctx.vpls
        d_min = ctx.settings.d_min
        params = self.param_slot(ctx, (low_size, full_size, d_min, side), lambda: IL_PARAMS.pack(
            size=[*low_size, *full_size],
            scale=[*receiver_step(low_size, full_size), d_min ** 2, side], rows=[0, 0, 1, 1]))
        bg = self.bind((ctx.generation, prefix), {
            "params": ctx.uniforms, "fine_flux": t[f"{prefix}.flux"],
            "fine_normal": t[f"{prefix}.normal"],
            "coarse_vpls": coarse_vpl_records(ctx, self.far_size), "far_out": t["il.far_lowres"]})
        self.dispatch(encoder, ctx, bg, *low_size, (params,))


class FarUpsamplePass(ComputePass):
    """il.upsampled = il.near_upsampled + bilateral upsampling of il.far_lowres (the same
    weights as the IL upsampler, passes/upsample.py)."""

    name = "far_upsample"
    shader = "far_upsample.wgsl"
    bindings = (Uniform("params", UPSAMPLE_PARAMS, dynamic=True), Texture("lowres"),
                Texture("near_field"),
                StorageTexture("upsampled_out"))
    outputs = (Output("il.upsampled", "rgba32float", "full"),)

    def record(self, encoder, ctx):
        t, low, full = ctx.textures, ctx.sizes["far_il"], ctx.full
        params = self.param_slot(ctx, (low, full), lambda: UPSAMPLE_PARAMS.pack(
            size=[*low, *full], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, 0]))
        bg = self.bind(ctx.generation, {"params": ctx.uniforms, "lowres": t["il.far_lowres"],
                                        "near_field": t["il.near_upsampled"],
                                        "upsampled_out": t["il.upsampled"]})
        self.dispatch(encoder, ctx, bg, *full, (params,))
