"""What the viewer reads from the renderer and its settings: the debug views it offers, the
settings' allowed values (from RenderSettings' field metadata), the grid size in effect."""

from __future__ import annotations

from .. import settings as settings_module

# ----------------------------------------------------------------------------- constants

#: Debug views in cycling order. Only those the current settings produce are offered; buffers
#: of the indirect-shadow structures (`shadow.*`, `grid.*`, `listmap.*`, occupancy maps) that a
#: renderer produces are appended after these, so new structures show up without a change here.
VIEW_ORDER = (
    "final",
    "gbuffer.position", "gbuffer.normal", "gbuffer.albedo", "gbuffer.depth",
    "rsm.position", "rsm.normal", "rsm.flux", "vpl.flux",
    "direct", "il.lowres", "il.upsampled", "indirect",
    "shadow.blocked",
)
EXTRA_VIEW_PREFIXES = ("shadow.", "grid.", "listmap.", "lightmap.", "occupancy")
#: Buffers that are part of the final image rather than views of their own.
HIDDEN_BUFFERS = ("hdr", "display")

#: The indirect-shadow grid's resolution setting (RenderSettings.grid: cells per axis, None = auto).
GRID_SETTING = "grid"
RSM_SIZES = (64, 128, 256, 512, 1024, 2048)
#: Settings the panel does not offer (the window decides the size; poison is for tests).
UNSHOWN_SETTINGS = ("width", "height", "poison")


def setting_choices(name: str):
    """Allowed values of setting `name` (its field's `choices`, settings.py), or None if free."""
    return settings_module.choices(name)


def shadow_structures() -> list[str]:
    """The indirect-shadow structures this build has (the `shadows` setting's choices but off)."""
    return [m for m in setting_choices("shadows") if m != "off"]


def grid_value(renderer) -> int:
    """The grid resolution in effect (the renderer resolves an automatic one)."""
    return renderer.grid_size()


def grid_note(renderer) -> str:
    """" (...)" when the grid size (the g key, the panel's slider) changes nothing with the
    current shadow structure: only those built on a grid (grid, occupancy; "auto" where it
    picks the grid) read it, and the status line said "grid = 16" for a light map's shadows."""
    from ..passes.structures import GridPass, OccupancyPass, structure_class

    mode = renderer.settings.shadows
    if mode == "auto" or (mode != "off" and issubclass(structure_class(mode),
                                                       (GridPass, OccupancyPass))):
        return ""
    return f" (no effect with shadows {mode}: the grid and occupancy structures use it)"


def shadows_traced(renderer) -> bool:
    return renderer.shadows_on()


def produced_buffers(renderer, scene=None, lights=None) -> list[str]:
    """Names of the buffers the renderer's current settings produce for `scene` lit by `lights`
    (what `render(scene, lights=lights, buffers=[...])` accepts: Renderer.buffer_names)."""
    return list(renderer.buffer_names(scene, lights=lights))
