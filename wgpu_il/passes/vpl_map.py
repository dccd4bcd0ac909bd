"""Pass 2b, VPL map: the RSM merged into 2^L×2^L blocks (the talk's "multi-resolution RSM"
direction), so the K×K kernel covers a useful part of the light's view at R = 256. Level 0
skips this pass and the kernel gathers the RSM itself."""

from __future__ import annotations

from ..bindings import StorageTexture, Texture
from .base import ComputePass, Output


def vpl_map_on(settings) -> bool:
    """The kernel gathers from a merged level (the full gather reads the RSM itself)."""
    return settings.il in ("kernel", "naive4") and settings.vpl_level > 0


class VplMapPass(ComputePass):
    name = "vpl_map"
    shader = "vpl_downsample.wgsl"
    uses_frame = False
    bindings = (Texture("rsm_position"), Texture("rsm_normal"), Texture("rsm_flux"),
                StorageTexture("vpl_position"), StorageTexture("vpl_normal"),
                StorageTexture("vpl_flux"))
    outputs = (
        Output("vpl.position", "rgba32float", "vpl"),
        Output("vpl.normal", "rgba32float", "vpl"),
        Output("vpl.flux", "rgba32float", "vpl"),
    )

    @staticmethod
    def key(settings):
        return settings.vpl_level

    def constants(self, settings):
        return {"LEVEL": settings.vpl_level}

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.level = settings.vpl_level

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {
            "rsm_position": t["rsm.position"], "rsm_normal": t["rsm.normal"],
            "rsm_flux": t["rsm.flux"], "vpl_position": t["vpl.position"],
            "vpl_normal": t["vpl.normal"], "vpl_flux": t["vpl.flux"]})
        self.dispatch(encoder, ctx, bg, *ctx.sizes["vpl"])
