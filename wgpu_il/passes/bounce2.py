"""A second indirect bounce (`bounces=2`, issue 13 item 5; docs/PIPELINE.md "A second bounce").

After the first bounce of every light is summed and upsampled, the surfaces the camera sees
re-emit it: the G-buffer is cut into G×G screen tiles, and each tile's pixels (albedo ρ,
shadowed first-bounce irradiance E1 = il.upsampled − shadow.blocked, world footprint A) become
up to two secondary VPLs of flux Σ ρ·E1·A, one per orientation group, as the far field's
clusters (`Bounce2VplPass`, bounce2_vpls.wgsl). The map's 2G² slots are about half empty
(a tile whose pixels face one way has no group B, a sky tile neither): the ones that hold a VPL
are packed into a dense list in slot order (`Bounce2CompactPass`, bounce2_compact.wgsl, a
stable one-workgroup compaction), and every ¼-res pixel gathers that list with the VPL disk
form factor of the other gathers (`Bounce2GatherPass`, bounce2_gather.wgsl). The result,
bilaterally upsampled with the far field's upsampler, is added into il.upsampled
(`Bounce2UpsamplePass`): the composite, the temporal filter and the light sums see E1 + E2
without a change, and shade it ρ/π·(E1 + E2 − blocked).

Missed: light re-emitted by surfaces the camera does not see (off-screen, hidden behind other
surfaces, back faces), and the second bounce's own shadows (it is gathered unoccluded).
"""

from __future__ import annotations

import numpy as np
import wgpu

from ..frame.counters import Counter
from ..gpu.bindings import Storage, StorageTexture, Texture, Uniform
from ..gpu.layouts import IL_PARAMS, UPSAMPLE_PARAMS
from .base import ComputePass, Output, shadows_on
from .far_field import FarUpsamplePass
from .indirect import receiver_step
from .upsample import DEPTH_SHARPNESS, MIN_WEIGHT, NORMAL_POWER

#: the secondary VPL map: 2G×G (group A of tile t at t, group B at t + (G, 0)), size "bounce2_vpl"
VPL_OUTPUTS = tuple(Output(f"bounce2.{name}", "rgba32float", "bounce2_vpl")
                    for name in ("position", "normal", "flux"))


def bounce2_on(settings) -> bool:
    """The second bounce runs: bounces=2 and an indirect light to bounce."""
    return settings.bounces == 2 and settings.gather.gathers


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


def bounce2_vpl_capacity(settings) -> int:
    """Slots of the secondary VPL map, 2G²: the most VPLs the list holds."""
    return 2 * settings.bounce2_grid ** 2


def bounce2_evaluations(settings, vpls: int | None = None) -> int:
    """VPLs the gather visits per frame: `vpls` (the list's count; default the map's 2G² slots,
    the most there can be) per ¼-res pixel."""
    low = bounce2_gather_size(settings)
    return low[0] * low[1] * (bounce2_vpl_capacity(settings) if vpls is None else vpls)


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


#: the dense VPL list (wgsl/common/bounce2_list.wgsl): VPL i at texel (i mod 2G, i div 2G) of
#: textures of the map's size, its count in a storage buffer (the gather's loop bound)
LIST_OUTPUTS = tuple(Output(f"bounce2.list_{name}", "rgba32float", "bounce2_vpl")
                     for name in ("position", "normal", "flux"))
COUNT_BYTES = 16  # the count, and room to grow


class Bounce2CompactPass(ComputePass):
    """The secondary VPL map's VPLs packed into the list textures in row-major slot order, the
    count into `vpl_count` (one workgroup, a prefix sum: bounce2_compact.wgsl). Recorded by
    Bounce2GatherPass, which reads the list and declares the count as the frame's counter
    (its Frame.stats: `Bounce2GatherPass.frame_counters`)."""

    name = "bounce2_compact"
    shader = "bounce2_compact.wgsl"
    workgroup = 16  # 16×16 = the shader's LANES
    uses_frame = False
    bindings = (Texture("vpl_position"), Texture("vpl_normal"), Texture("vpl_flux"),
                StorageTexture("list_position"), StorageTexture("list_normal"),
                StorageTexture("list_flux"), Storage("vpl_count", "array<u32, 4>", rw=True))

    @staticmethod
    def key(settings):
        return settings.bounce2_grid

    def constants(self, settings):
        return {"GRID": settings.bounce2_grid}

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.vpl_count = self.device.create_buffer(
            label="bounce2 VPL count", size=COUNT_BYTES, mapped_at_creation=bool(settings.poison),
            usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
        if settings.poison:
            # 2³² − 1 until the compaction writes it: a count never written has the gather read
            # every slot of the list textures, which poison mode fills with NaN
            self.vpl_count.write_mapped(np.full(COUNT_BYTES // 4, 0xFFFFFFFF, np.uint32).tobytes())
            self.vpl_count.unmap()

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {
            "vpl_position": t["bounce2.position"], "vpl_normal": t["bounce2.normal"],
            "vpl_flux": t["bounce2.flux"], "list_position": t["bounce2.list_position"],
            "list_normal": t["bounce2.list_normal"], "list_flux": t["bounce2.list_flux"],
            "vpl_count": self.vpl_count})
        self.dispatch(encoder, ctx, bg, self.workgroup, self.workgroup)  # one workgroup


class Bounce2GatherPass(ComputePass):
    """E2 at ¼ res: every VPL of the list at every receiver (params as the far field's). Records
    the compaction (`compact`, timed as bounce2_compact) first: it writes the list (declared
    here, in `outputs`) and owns the count the gather's loop runs to."""

    name = "bounce2_gather"
    shader = "bounce2_gather.wgsl"
    bindings = (Uniform("params", IL_PARAMS, dynamic=True), Texture("list_position"),
                Texture("list_normal"), Texture("list_flux"), Storage("vpl_count", "array<u32, 4>"),
                StorageTexture("bounce_out"))
    outputs = (*LIST_OUTPUTS, Output("bounce2.lowres", "rgba32float", "bounce2_il"))

    @staticmethod
    def key(settings):
        return (settings.bounce2_grid, settings.poison)

    def constants(self, settings):
        return {"GRID": settings.bounce2_grid}

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.compact = Bounce2CompactPass(gpu, settings)

    def frame_counters(self, ctx):
        """The list's count, read back with the frame (frame/counters.py: with frames in flight
        the count buffer holds a later frame's by the time this one is collected, so the frame
        carries its own copy) into its Frame.stats (`count_stats`)."""
        settings = ctx.settings
        return (Counter("bounce2_vpls", self.compact.vpl_count, COUNT_BYTES,
                        stats=lambda words: count_stats(settings, int(words[0]))),)

    def record(self, encoder, ctx):
        self.compact.record(encoder, ctx)
        t, full = ctx.textures, ctx.full
        low = ctx.sizes["bounce2_il"]
        d_min, grid = ctx.settings.d_min, ctx.settings.bounce2_grid
        params = self.param_slot(ctx, (low, full, d_min, grid), lambda: IL_PARAMS.pack(
            size=[*low, *full], scale=[*receiver_step(low, full), d_min ** 2, 2 * grid],
            rows=[0, 0, 1, 1]))
        bg = self.bind(ctx.generation, {
            "params": ctx.uniforms, "list_position": t["bounce2.list_position"],
            "list_normal": t["bounce2.list_normal"], "list_flux": t["bounce2.list_flux"],
            "vpl_count": self.compact.vpl_count, "bounce_out": t["bounce2.lowres"]})
        self.dispatch(encoder, ctx, bg, *low, (params,))


def count_stats(settings, vpls: int) -> dict:
    """Frame.stats of the second bounce from the frame's own VPL count: bounce2_vpls, the VPLs
    in the list (of 2G² slots), and bounce2_vpl_slots, the VPLs the gather visited (¼-res
    pixels × bounce2_vpls)."""
    return {"bounce2_vpls": vpls, "bounce2_vpl_slots": bounce2_evaluations(settings, vpls)}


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


#: the second bounce's passes, in frame order (frame.pass_list.FRAME_PASSES, after the blocked IL's
#: blur; recorded once per frame after the light loop)
BOUNCE2_PASSES = (Bounce2VplPass, Bounce2GatherPass, Bounce2UpsamplePass)
