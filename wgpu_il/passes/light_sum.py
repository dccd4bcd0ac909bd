"""Several lights in one frame: the per-light passes (RSM, shadow map, direct light, VPL maps,
the IL gather and its upsampling, the blocked IL) run once per light into the same textures
(`direct`, `il.upsampled`, `shadow.blocked`), and after each light this pass adds them to the
lights' running sums. After the last light the sums are copied back into those textures, so the
passes after the loop (temporal filter, composite) read the light-summed values unchanged.

Why textures written per light and summed rather than texture arrays (layers): the light
loop reuses every existing pass and bind group as is, and the sum costs one read of two
textures and one write per summed texture and light: at 1280×1024, 3 × 21 MB read+write
per extra light, compute writes (cheap on the H100, ~0.01 ms each). Arrays would save those
copies but need every pass's shaders to take a layer index.

Light i = 0 is copied into sum A; light i ≥ 1 adds sum (i−1)%2 to its own into sum i%2; the
final sum is copied back. A single light never reaches this pass (bit-identical frames)."""

from __future__ import annotations

from ..bindings import StorageTexture, Texture
from .base import ComputePass, Output, shadows_on

#: the per-light textures summed over lights, each with its two ping-pong sums
SUMMED = ("direct", "il.upsampled", "shadow.blocked")


def sum_names(name: str) -> tuple[str, str]:
    return f"lights.sum0.{name}", f"lights.sum1.{name}"


#: the sums' textures (scratch: the frame's buffers are the summed textures themselves)
SUM_OUTPUTS = tuple(Output(n, "rgba32float", "full", scratch=True)
                    for name in SUMMED for n in sum_names(name))


def summed_textures(settings) -> list[str]:
    """The per-light textures the frame sums over lights with these settings."""
    names = ["direct"]
    if settings.il != "off":
        names.append("il.upsampled")
    if shadows_on(settings):
        names.append("shadow.blocked")
    return names


class LightSumPass(ComputePass):
    name = "light_sum"
    shader = "light_sum.wgsl"
    uses_frame = False
    bindings = (Texture("contribution"), Texture("sum_before"), StorageTexture("sum_out"))
    outputs = SUM_OUTPUTS

    def add_light(self, encoder, ctx, index: int):
        """After light `index`'s passes: its contributions into sum index % 2."""
        t = ctx.textures
        for name in summed_textures(ctx.settings):
            target = sum_names(name)[index % 2]
            if index == 0:
                _copy(encoder, t.texture(name), t.texture(target), ctx.full)
                continue
            before = sum_names(name)[(index - 1) % 2]
            bg = self.bind((ctx.generation, name, index % 2), {
                "contribution": t[name], "sum_before": t[before], "sum_out": t[target]})
            self.dispatch(encoder, ctx, bg, *ctx.full)

    def finish(self, encoder, ctx, count: int):
        """The sum of all `count` lights back into the per-light textures."""
        t = ctx.textures
        for name in summed_textures(ctx.settings):
            _copy(encoder, t.texture(sum_names(name)[(count - 1) % 2]), t.texture(name),
                  ctx.full)


def _copy(encoder, source, target, size):
    encoder.copy_texture_to_texture({"texture": source}, {"texture": target},
                                    (size[0], size[1], 1))
