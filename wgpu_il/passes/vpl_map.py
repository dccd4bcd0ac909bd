"""Pass 2b, VPL map: the RSM merged into 2^L×2^L blocks (the talk's "multi-resolution RSM"
direction), so the K×K kernel covers a useful part of the light's view at R = 256. Level 0
skips this pass and the kernel gathers the RSM itself."""

from __future__ import annotations

from ..gpu.bindings import StorageTexture, Texture
from .base import ComputePass, Output


def vpl_map_on(settings) -> bool:
    """The kernel gathers from a merged level (the full gather reads the RSM itself)."""
    return settings.gather.kernel_based and settings.vpl_map_level > 0


class VplMapPass(ComputePass):
    name = "vpl_map"
    shader = "vpl_downsample.wgsl"
    uses_frame = False
    bindings = (Texture("rsm_position"), Texture("rsm_normal"), Texture("rsm_flux"),
                StorageTexture("vpl_position"), StorageTexture("vpl_normal"),
                StorageTexture("vpl_flux"))
    prefix = "vpl"  # of its outputs
    outputs = (
        Output("vpl.position", "rgba32float", "vpl"),
        Output("vpl.normal", "rgba32float", "vpl"),
        Output("vpl.flux", "rgba32float", "vpl"),
    )

    @classmethod
    def key(cls, settings):
        return cls.merge_level(settings)

    def constants(self, settings):
        # VPLs on a surface, not floating over depth edges (vpl_downsample.wgsl says why)
        return {"LEVEL": self.merge_level(settings), "SNAP_TO_SURFACE": True}

    @staticmethod
    def merge_level(settings) -> int:
        """L: 2^L×2^L RSM texels per merged VPL."""
        return settings.vpl_map_level

    def __init__(self, gpu, settings, light_kind=None):
        super().__init__(gpu, settings)
        self.level = self.merge_level(settings)

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {
            "rsm_position": t["rsm.position"], "rsm_normal": t["rsm.normal"],
            "rsm_flux": t["rsm.flux"], "vpl_position": t[f"{self.prefix}.position"],
            "vpl_normal": t[f"{self.prefix}.normal"], "vpl_flux": t[f"{self.prefix}.flux"]})
        self.dispatch(encoder, ctx, bg, *ctx.sizes[self.outputs[0].size])
