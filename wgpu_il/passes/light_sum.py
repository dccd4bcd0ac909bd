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

Per texture, the first light is copied into sum 0; the k-th (k ≥ 1) adds sum (k−1)%2 to its own
into sum k%2; the final sum is copied back. A light over the `max_il_lights` budget adds its
direct light only; one over the `max_shadowed_lights` budget adds no blocked IL. A single light
never reaches this pass (bit-identical frames)."""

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

    def begin(self):
        """A new frame: no light summed yet."""
        self.counts = {}

    def add_light(self, encoder, ctx, il: bool = True, blocked: bool = True, direct: bool = True):
        """After one light view's passes: its contributions (direct, unless `direct` is false:
        the emissive view has none; IL when it casts indirect light, `il`; blocked IL when it
        also traces indirect shadows, `blocked`) into each texture's next sum. The first light
        always has all three (both budgets are ≥ 1)."""
        t = ctx.textures
        for name in summed_textures(ctx.settings):
            if ((name != "direct" and not il) or (name == "shadow.blocked" and not blocked)
                    or (name == "direct" and not direct)):
                continue
            index = self.counts.get(name, 0)
            self.counts[name] = index + 1
            target = sum_names(name)[index % 2]
            if index == 0:
                _copy(encoder, t.texture(name), t.texture(target), ctx.full)
                continue
            before = sum_names(name)[(index - 1) % 2]
            # one key a frame: the groups of every (texture, sum) pair are kept side by side
            bg = self.bind(ctx.generation, {
                "contribution": t[name], "sum_before": t[before], "sum_out": t[target]})
            self.dispatch(encoder, ctx, bg, *ctx.full)

    def finish(self, encoder, ctx):
        """The sums of every light back into the per-light textures."""
        t = ctx.textures
        for name, count in self.counts.items():
            _copy(encoder, t.texture(sum_names(name)[(count - 1) % 2]), t.texture(name),
                  ctx.full)


def _copy(encoder, source, target, size):
    encoder.copy_texture_to_texture({"texture": source}, {"texture": target},
                                    (size[0], size[1], 1))
