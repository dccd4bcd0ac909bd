"""The indirect-light gathers (the `il` setting): one typed entry per mode, read by the settings,
the passes and the HUD instead of comparisons with mode strings (docs/PIPELINE.md "Indirect
light", "The hybrid gather").

A gather is what the IL pass (passes/indirect.py) sums per receiver, plus whether the hybrid's
far field (passes/far_field.py) is added to it:

- "hybrid": the kernel as near field, plus every coarse VPL of the far field, so every RSM
  texel is counted once (the full gather's energy at a fraction of its cost);
- "kernel": the talk's nine-block smooth K×K kernel around the receiver's projection;
- "naive4": the talk's naive blend of four K×K kernels (the same weights per texel);
- "full": every RSM texel (the reference);
- "off": no indirect light.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..gpu.layouts import IL_FULL, IL_HYBRID, IL_KERNEL, IL_NAIVE4


@dataclass(frozen=True)
class Gather:
    """One `il` mode. `near` is the IL pass's own gather ("kernel", "naive4", "full"; None when
    nothing is gathered), `far_field` adds the hybrid's coarse VPLs, `shader_code` is
    indirect.wgsl's IL_MODE override and `blocked_code` blocked_il.wgsl's (naive4's per-texel
    weights sum to the nine-block ones, so the blocked pass weighs both as the kernel)."""

    name: str
    near: str | None
    far_field: bool = False
    shader_code: int | None = None
    blocked_code: int | None = None

    @property
    def gathers(self) -> bool:
        """Whether there is indirect light at all (every mode but "off")."""
        return self.near is not None

    @property
    def kernel_based(self) -> bool:
        """Whether the IL pass gathers a K×K kernel from the VPL map (K must fit the map, and
        the VPL map pass runs), rather than every RSM texel."""
        return self.near in ("kernel", "naive4")

    @property
    def single_pass(self) -> bool:
        """Whether the IL pass's gather is the whole indirect light (the upsampler reads it), as
        opposed to the hybrid's near field, to which the far field is added."""
        return self.gathers and not self.far_field

    def vpl_evaluations_per_pixel(self, kernel: int, rsm_size: int) -> int:
        """VPLs the IL pass evaluates per receiver (texels outside the map or empty counted)."""
        return {"kernel": (kernel + 1) ** 2, "naive4": 4 * kernel ** 2, "full": rsm_size ** 2,
                None: 0}[self.near]


#: the `il` modes, the default first (settings.IL_MODES is this registry's keys)
GATHERS: dict[str, Gather] = {g.name: g for g in (
    Gather("hybrid", "kernel", far_field=True, shader_code=IL_KERNEL, blocked_code=IL_HYBRID),
    Gather("kernel", "kernel", shader_code=IL_KERNEL, blocked_code=IL_KERNEL),
    Gather("naive4", "naive4", shader_code=IL_NAIVE4, blocked_code=IL_KERNEL),
    Gather("full", "full", shader_code=IL_FULL, blocked_code=IL_FULL),
    Gather("off", None),
)}


def gather(name: str) -> Gather:
    """The registered gather `name` (settings validation has refused unknown ones)."""
    return GATHERS[name]
