"""What a rendered frame returns: `Frame` (wgpu_il.renderer.Frame, re-exported there) and the
statistics of Frame.stats that follow from the frame's settings, sizes and light plan (the
indirect shadows' come from their counters: shadow_stats)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..passes.far_field import far_field_fused, far_field_size, far_vpl_evaluations, view_far_thinned


class Buffers(dict):
    """Frame.buffers: name → array, as read back. A name the frame did not read back was a
    bare KeyError('il.lowres') after render(..., buffers=()) (the fast path the viewer and the
    examples use); it now says how to ask for it."""

    def __missing__(self, name):
        from .readback import known_buffer_names, missing_buffer_text

        if isinstance(name, str) and name not in known_buffer_names():
            # a typo was told "ask for it, render(scene, buffers=['indirekt'])", which no frame has
            raise KeyError(f"{missing_buffer_text(name, self)}: no frame has it "
                           "(renderer.buffer_names(scene) lists the names a frame has)")
        read = ", ".join(self) or "none"
        raise KeyError(f"{name!r} was not read back by this frame (it read: {read}): ask for it, "
                       f"render(scene, buffers=[{name!r}]) or buffers='all' "
                       "(renderer.buffer_names(scene) lists the names a frame has)")


@dataclass(eq=False)  # by identity: the value == met its arrays ("truth value ... ambiguous")
class Frame:
    """One rendered frame: linear radiance, the display image, named buffers and GPU timings.

    With several light views (stats["light_views"] > 1: several lights, or a point light's six
    cube faces) `direct`, the IL and the blocked IL (il.lowres, il.far_lowres,
    shadow.blocked_lowres, il.upsampled, shadow.blocked) are summed over them, but the per-view
    intermediates (rsm.*, shadow_map.depth, vpl.*, vplfar.*) hold the last view's only;
    Renderer.light_view_hooks (viewer/light_views.LightCapture) copy out each view's.

    `buffers`: name → the frame's own numpy array (writable; Renderer.buffer_names(scene) lists
    the names), rows top to bottom, (H, W, C) at the buffer's own resolution (rsm.* R×R,
    il.lowres the IL's, shadow_map.depth S×S): float32 with C = 4 (xyz and a fourth value of
    the pass's, e.g. rsm.flux.w the patch's area; G-buffer and RSM depths C = 1); "hdr" the
    image as float32 RGBA and "display" as uint8 RGBA (alpha 1 and 255: `color` and `image`
    are their RGB); a structure's debug view uint32 (grid.occupancy N×N×N, docs/
    SHADOW_STRUCTURES.md)."""

    color: np.ndarray | None  # H×W×3 float32 linear radiance, W/(sr·m²) per unit RGB
    image: np.ndarray | None  # H×W×3 uint8 sRGB (both None from render(read_image=False))
    buffers: dict[str, np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)  # pass → GPU ms; empty if unsupported
    stats: dict[str, float] = field(default_factory=dict)
    cpu_ms: float = 0.0

    def __post_init__(self):
        if not isinstance(self.buffers, Buffers):
            self.buffers = Buffers(self.buffers)

    def __repr__(self) -> str:
        """One line: the dataclass's repr printed every array, 71 KB and 1,686 lines for a
        64×48 frame with its buffers (a list of frames in a notebook or a REPL drowned)."""
        image = self.color if self.color is not None else self.image
        size = "no image" if image is None else f"{image.shape[1]}×{image.shape[0]}"
        names = ", ".join(self.buffers) if len(self.buffers) <= 6 else \
            f"{', '.join(list(self.buffers)[:6])}, … ({len(self.buffers)})"
        gpu = f", {self.timings['frame']:.3g} ms GPU" if "frame" in self.timings else ""
        return f"Frame({size}, buffers=[{names}]{gpu}, cpu_ms={self.cpu_ms:.2f})"

    def _repr_png_(self) -> bytes | None:
        """Jupyter shows a Frame as its display image (PNG bytes; None without an image)."""
        if self.image is None:
            return None
        import imageio.v3 as iio

        return iio.imwrite("<bytes>", self.image, extension=".png")


def camera_stats(scene, camera) -> dict:
    """Frame.stats["camera"] (the index in `scene.cameras` of the frame's `camera`; None for a
    Camera of the caller's own, an orbit's, the viewer's) and ["camera_name"] (its name, ""
    for none). render() without camera= renders the scene's first camera (scene.camera)
    without a word on stderr, where the command line says which of several it uses: the
    Frame says it (by identity: the scene's own object, as an animated node poses it)."""
    index = next((i for i, c in enumerate(scene.cameras) if c is camera), None)
    return {"camera": index, "camera_name": camera.name}


def frame_stats(ctx, vpl_evaluations_per_pixel: int, emissive_vpls: int) -> dict:
    """Frame.stats of the frame of `ctx` but its indirect shadows': pixels, triangles, RSM
    texels, the VPL evaluations of the IL gathers (`vpl_evaluations_per_pixel`: the indirect
    pass's, per low-resolution pixel and IL-casting view), the light counts
    (LightPlan.light_stats) and the emissive view's VPLs (0 without it); the figures read
    from the frame's counters (the second bounce's VPL count) come from those
    (frame/counters.py, Renderer.make_frame)."""
    s, full, low, rsm = ctx.settings, ctx.sizes["full"], ctx.sizes["il"], ctx.sizes["rsm"]
    stats = {"pixels": full[0] * full[1], "triangles": ctx.gpu_scene.triangle_count,
             "rsm_texels": rsm[0] * rsm[1], "rsm_texel_side": ctx.projection.texel_side}
    if s.gather.gathers:
        stats["il_pixels"] = low[0] * low[1]
        stats["vpl_evaluations"] = low[0] * low[1] * vpl_evaluations_per_pixel
        stats["vpl_evaluations"] *= ctx.light_stats[3]
        if s.gather.far_field:
            far = far_field_size(*full)
            stats["far_field_pixels"] = far[0] * far[1]
            # each IL view's far field at its light kind's C (LightKind.far_divisor)
            views = [c for c in (ctx.light_views or (ctx,)) if c.light_il and not c.emissive_view]
            stats["vpl_evaluations"] += sum(far_vpl_evaluations(s, c.light_kind,
                                                                view_far_thinned(c))
                                            for c in views)
            # of those, the far fields the blocked-IL trace evaluates (far_field_fused): no
            # gather pass's time holds them (the bench's VPL rate leaves them out)
            in_trace = sum(far_vpl_evaluations(s, c.light_kind, view_far_thinned(c))
                           for c in views if far_field_fused(s, c.light_shadowed))
            if in_trace:
                stats["far_vpl_evaluations_in_trace"] = in_trace
    stats["lights"], stats["light_views"], stats["il_lights"] = ctx.light_stats[:3]
    stats["shadowed_lights"] = ctx.light_stats[4]
    thinning = [c.trace_thinning for c in ctx.light_views if not c.emissive_view]
    if any(m > 1 for m in thinning):
        # the shared trace budget's strides multiplier per light view (lights/trace_budget.py): what
        # the frame's blocked IL traced fewer segments for
        stats["trace_thinning"] = thinning
    stats["emissive_vpls"] = emissive_vpls
    stats.update(ctx.camera_stats)
    return stats


def shadow_stats(ctx, traces, st: dict, structures) -> dict:
    """Frame.stats of the indirect shadows of the frame of `ctx` from its trace passes' shared
    counters `st` (Renderer.trace_passes) and the structures it traced (frame_structures)."""
    s, structure = ctx.settings, ctx.structure
    stats = {"segments_traced": st["segments"], "shadow_pixels": s.shadow_size[0] * s.shadow_size[1],
             "shadow_offset": structure.offset,
             "max_dda_steps": st["max_steps"],
             "max_triangle_tests": st["max_visits"],
             # per traced segment, on average: where the trace's time goes
             "mean_dda_steps": st["steps"] / max(st["segments"], 1),
             "mean_triangle_tests": st["visits"] / max(st["segments"], 1)}
    for trace in traces:  # vpl_chunk, blocked_retraces; emissive_vpl_chunk, ...
        stats.update(trace.chunk_stats())
    stats.update(structure.stats_over_views(structures))
    if ctx.shadow_structure_why is not None:  # the frame's shadows were "auto": its pick, why
        stats.update(shadow_structure=s.shadows,  # (the frame's own: frames in flight)
                     shadow_structure_why=ctx.shadow_structure_why)
    return stats
