"""A second indirect bounce (`bounces=2`, issue 13 item 5; docs/PIPELINE.md "A second bounce").

After the first bounce of every light is summed and upsampled, the surfaces the camera sees
re-emit it: the G-buffer is cut into G×G screen tiles, and each tile's pixels (albedo ρ,
shadowed first-bounce irradiance E1 = il.upsampled − shadow.blocked, world footprint A) become
up to two secondary VPLs of flux Σ ρ·E1·A, one per orientation group, as the far field's
clusters (`Bounce2VplPass`, bounce2_vpls.wgsl). Every ¼-res pixel gathers all 2G² of them with
the VPL disk form factor of the other gathers (`Bounce2GatherPass`, bounce2_gather.wgsl), and
the result, bilaterally upsampled with the far field's upsampler, is added into il.upsampled
(`Bounce2UpsamplePass`): the composite, the temporal filter and the light sums see E1 + E2
without a change, and shade it ρ/π·(E1 + E2 − blocked).

Missed: light re-emitted by surfaces the camera does not see (off-screen, hidden behind other
surfaces, back faces), and the second bounce's own shadows (it is gathered unoccluded).
"""

from __future__ import annotations

from ..bindings import StorageTexture, Texture, Uniform
from ..layouts import IL_PARAMS, UPSAMPLE_PARAMS
from .base import ComputePass, Output, shadows_on
from .far_field import FarUpsamplePass
from .indirect import receiver_step
from .upsample import DEPTH_SHARPNESS, MIN_WEIGHT, NORMAL_POWER

#: the secondary VPL map: 2G×G (group A of tile t at t, group B at t + (G, 0)), size "bounce2_vpl"
VPL_OUTPUTS = tuple(Output(f"bounce2.{name}", "rgba32float", "bounce2_vpl")
                    for name in ("position", "normal", "flux"))


def bounce2_on(settings) -> bool:
    """The second bounce runs: bounces=2 and an indirect light to bounce."""
    return settings.bounces == 2 and settings.il != "off"


def bounce2_vpl_size(settings) -> tuple[int, int]:
    return (2 * settings.bounce2_grid, settings.bounce2_grid)


#: the gather's resolution: one receiver per BOUNCE2_STEP² full-res pixels, as the far field.
#: The second bounce is smooth: against a ½-res gather (256², bounce 2 alone) ¼ res is 7.1 %
#: rel. RMSE on the Cornell box and 12.5 % on the occluder, ⅛ res 14.5 % and 21.3 %, each
#: within 1.2 % in energy; ⅛ would make the gather 4× cheaper
BOUNCE2_STEP = 4


def bounce2_gather_size(settings) -> tuple[int, int]:
    """The gather's (width, height): ceil(full / BOUNCE2_STEP), the rounding of il_size."""
    return (-(-settings.width // BOUNCE2_STEP), -(-settings.height // BOUNCE2_STEP))


def bounce2_evaluations(settings) -> int:
    """VPL slots the gather visits per frame: 2G² per ¼-res pixel (an empty one costs a texture
    load, not an evaluation)."""
    low = bounce2_gather_size(settings)
    return low[0] * low[1] * 2 * settings.bounce2_grid ** 2


class Bounce2VplPass(ComputePass):
    """The secondary VPLs from the G-buffer and the first bounce: one 64-lane workgroup per tile."""

    name = "bounce2_vpls"
    shader = "bounce2_vpls.wgsl"
    workgroup = 8  # 8×8 = the shader's LANES
    bindings = (Texture("il_irradiance"), Texture("blocked_irradiance"),
                StorageTexture("vpl_position"), StorageTexture("vpl_normal"),
                StorageTexture("vpl_flux"))
    outputs = VPL_OUTPUTS

    @staticmethod
    def key(settings):
        return (settings.bounce2_grid, shadows_on(settings))

    def constants(self, settings):
        return {"GRID": settings.bounce2_grid, "SUBTRACT_BLOCKED": shadows_on(settings)}

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {
            "il_irradiance": t["il.upsampled"], "blocked_irradiance": t["shadow.blocked"],
            "vpl_position": t["bounce2.position"], "vpl_normal": t["bounce2.normal"],
            "vpl_flux": t["bounce2.flux"]})
        grid = ctx.settings.bounce2_grid
        # G×G workgroups of 8×8: one per tile
        self.dispatch(encoder, ctx, bg, grid * self.workgroup, grid * self.workgroup)


class Bounce2GatherPass(ComputePass):
    """E2 at ¼ res: every secondary VPL at every receiver (params as the far field's)."""

    name = "bounce2_gather"
    shader = "bounce2_gather.wgsl"
    bindings = (Uniform("params", IL_PARAMS, dynamic=True), Texture("vpl_position"),
                Texture("vpl_normal"), Texture("vpl_flux"), StorageTexture("bounce_out"))
    outputs = (Output("bounce2.lowres", "rgba32float", "bounce2_il"),)

    @staticmethod
    def key(settings):
        return settings.bounce2_grid

    def constants(self, settings):
        return {"GRID": settings.bounce2_grid}

    def record(self, encoder, ctx):
        t, full = ctx.textures, ctx.full
        low = ctx.sizes["bounce2_il"]
        d_min, grid = ctx.settings.d_min, ctx.settings.bounce2_grid
        params = self.param_slot(ctx, (low, full, d_min, grid), lambda: IL_PARAMS.pack(
            size=[*low, *full], scale=[*receiver_step(low, full), d_min ** 2, 2 * grid],
            rows=[0, 0, 1, 1]))
        bg = self.bind(ctx.generation, {
            "params": ctx.uniforms, "vpl_position": t["bounce2.position"],
            "vpl_normal": t["bounce2.normal"], "vpl_flux": t["bounce2.flux"],
            "bounce_out": t["bounce2.lowres"]})
        self.dispatch(encoder, ctx, bg, *low, (params,))


class Bounce2UpsamplePass(FarUpsamplePass):
    """il.upsampled = the first bounce (copied aside: the pass reads and writes il.upsampled) +
    the bilateral upsampling of bounce2.lowres: far_upsample.wgsl, the far field's own."""

    name = "bounce2_upsample"
    outputs = (Output("bounce2.first", "rgba32float", "full"),  # the first bounce alone
               Output("il.upsampled", "rgba32float", "full"))

    def record(self, encoder, ctx):
        t, low, full = ctx.textures, ctx.sizes["bounce2_il"], ctx.full
        # a compute-side copy: at 1280×1024, 21 MB read and written
        encoder.copy_texture_to_texture({"texture": t.texture("il.upsampled")},
                                        {"texture": t.texture("bounce2.first")},
                                        (full[0], full[1], 1))
        params = self.param_slot(ctx, (low, full), lambda: UPSAMPLE_PARAMS.pack(
            size=[*low, *full], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, 0]))
        bg = self.bind(ctx.generation, {"params": ctx.uniforms, "lowres": t["bounce2.lowres"],
                                        "near_field": t["bounce2.first"],
                                        "upsampled_out": t["il.upsampled"]})
        self.dispatch(encoder, ctx, bg, *full, (params,))


#: the second bounce's passes, in frame order (renderer.FRAME_PASSES, after the blocked IL's
#: blur; recorded once per frame after the light loop)
BOUNCE2_PASSES = (Bounce2VplPass, Bounce2GatherPass, Bounce2UpsamplePass)
