"""Several lights in one frame: the per-light passes (RSM, shadow map, direct light, VPL maps,
the IL gather, the blocked IL) run once per light view into the same textures, and after each
view this pass adds them to the views' running sums: `direct` at full resolution, the IL and
the blocked IL at the low resolutions they are gathered at (`il.lowres`, the hybrid's
`il.far_lowres`, `shadow.blocked_lowres`). After the last punctual view the low-res sums are
copied back, and the IL upsampling and the blocked IL's blur run once on them (the renderer's
`UPSAMPLING_PASSES`): both filter with weights from the G-buffer alone, so they are linear in
what they filter and the upsampled sum equals the sum of the upsampled views. On the H100 the
per-view upsampling, blur and full-res sums were 0.28 ms of each extra view (cornell4, nine
views: upsample 0.40, far upsample 0.42, blur 0.99, light sum 0.62 ms). The emissive view,
gathered at its own resolutions, adds its upsampled IL and blurred blocked IL at full
resolution (`il.upsampled`, `shadow.blocked`). After the last view the full-res sums are copied
back, so the passes after the loop (temporal filter, composite) read light-summed values.

Why textures written per light and summed rather than texture arrays (layers): the light
loop reuses every existing pass and bind group as is, and a sum costs one read of two
textures and one write per summed texture and light view, compute writes (cheap on the H100).
Arrays would save those copies but need every pass's shaders to take a layer index.

Per texture, the first view is copied into sum 0; the k-th (k ≥ 1) adds sum (k−1)%2 to its own
into sum k%2; the final sum is copied back. The copies are compute dispatches (the shader's
`copy`), timed with the sums: on the H100 the frames of several views spent ~2.4 ms outside
every timed pass (spot + spot: 9.41 ms against 7.04 ms of passes; one spot 3.65 against 3.59)
whatever their number of views, with six full-res texture copies the only commands between the
passes; a compute pass of the same texels (a light sum) took 0.026 ms. A light over the `max_il_lights` budget adds its
direct light only; one over the `max_shadowed_lights` budget adds no blocked IL. A single light
never reaches this pass (bit-identical frames)."""

from __future__ import annotations

from ..gpu.bindings import StorageTexture, Texture, compute_pipelines
from .base import ComputePass, Output, shadows_on

#: the full-res textures summed over light views, each with its two ping-pong sums
SUMMED = ("direct", "il.upsampled", "shadow.blocked")
#: the punctual views' low-res textures summed before their one upsampling, by size name
LOWRES_SUMMED = {"il.lowres": "il", "il.far_lowres": "far_il", "shadow.blocked_lowres": "shadow"}


def sum_names(name: str) -> tuple[str, str]:
    return f"lights.sum0.{name}", f"lights.sum1.{name}"


#: the sums' textures (scratch: the frame's buffers are the summed textures themselves)
SUM_OUTPUTS = tuple(Output(n, "rgba32float", size, scratch=True)
                    for name, size in (*((name, "full") for name in SUMMED),
                                       *LOWRES_SUMMED.items())
                    for n in sum_names(name))


def summed_textures(settings, lowres: bool = False) -> list[str]:
    """The textures the frame sums over light views with these settings: `direct`, then the
    IL and blocked IL at full resolution, or (`lowres`) at the resolutions they are gathered."""
    names = ["direct"]
    if settings.gather.gathers:
        names += ["il.lowres", "il.far_lowres"][:1 + settings.gather.far_field] if lowres \
            else ["il.upsampled"]
    if shadows_on(settings):
        names.append("shadow.blocked_lowres" if lowres else "shadow.blocked")
    return names


class LightSumPass(ComputePass):
    name = "light_sum"
    shader = "light_sum.wgsl"
    uses_frame = False
    bindings = (Texture("contribution"), Texture("sum_before"), StorageTexture("sum_out"))
    outputs = SUM_OUTPUTS

    def __init__(self, gpu, settings=None, light_kind=None):
        super().__init__(gpu, settings, light_kind)
        self.copy_pipeline = compute_pipelines(self.device, self.shader, {0: self.group},
                                               ["copy"], WORKGROUP=self.workgroup)["copy"]

    def begin(self):
        """A new frame: no light summed yet."""
        self.counts = {}

    def add_light(self, encoder, ctx, il: bool = True, blocked: bool = True, direct: bool = True,
                  lowres: bool = False):
        """After one light view's passes: its contributions (direct, unless `direct` is false:
        the emissive view has none; IL when it casts indirect light, `il`; blocked IL when it
        also traces indirect shadows, `blocked`) into each texture's next sum, the IL and
        blocked IL at low resolution for a punctual view (`lowres`: not upsampled yet). The
        first light always has all three (both budgets are ≥ 1)."""
        t = ctx.textures
        for name in summed_textures(ctx.settings, lowres):
            if ((name != "direct" and not il) or (name.startswith("shadow.") and not blocked)
                    or (name == "direct" and not direct)):
                continue
            index = self.counts.get(name, 0)
            self.counts[name] = index + 1
            target = sum_names(name)[index % 2]
            if index == 0:
                self._copy(encoder, ctx, name, target)
                continue
            before = sum_names(name)[(index - 1) % 2]
            # one key a frame: the groups of every (texture, sum) pair are kept side by side
            bg = self.bind(ctx.generation, {
                "contribution": t[name], "sum_before": t[before], "sum_out": t[target]})
            self.dispatch(encoder, ctx, bg, *ctx.sizes[LOWRES_SUMMED.get(name, "full")])

    def _copy(self, encoder, ctx, source: str, target: str):
        """Texture `source` into `target` (the same size) by the shader's `copy`."""
        t = ctx.textures
        bg = self.bind(ctx.generation, {"contribution": t[source], "sum_before": t[source],
                                        "sum_out": t[target]})
        self.dispatch(encoder, ctx, bg, *t.texture(source).size[:2], pipeline=self.copy_pipeline)

    def finish_lowres(self, encoder, ctx):
        """The punctual views' low-res sums back into their textures, for the one upsampling."""
        self._copy_back(encoder, ctx, LOWRES_SUMMED)

    def finish(self, encoder, ctx):
        """The full-res sums of every view back into the per-view textures."""
        self._copy_back(encoder, ctx, SUMMED)

    def _copy_back(self, encoder, ctx, names):
        for name in names:
            count = self.counts.get(name, 0)
            if count:
                self._copy(encoder, ctx, sum_names(name)[(count - 1) % 2], name)
