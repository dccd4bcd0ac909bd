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


def grid_value(renderer) -> int | None:
    """The grid resolution in effect (the renderer resolves an automatic one)."""
    value = getattr(renderer.settings, GRID_SETTING)
    if value is None and callable(getattr(renderer, "grid_size", None)):
        value = renderer.grid_size()
    return value


def shadows_traced(renderer) -> bool:
    on = getattr(renderer, "shadows_on", None)
    return bool(on()) if callable(on) else renderer.settings.shadows != "off"


def produced_buffers(renderer) -> list[str]:
    """Names of the buffers the renderer's current settings produce (what `render(buffers=[...])`
    accepts)."""
    public = getattr(renderer, "buffer_names", None)
    if callable(public):
        return list(public())
    il_off = renderer.settings.il == "off"
    names = list(dict.fromkeys(o.name for p in renderer._active_passes() for o in p.outputs
                               if not (o.name.startswith("il.") and il_off)))
    if shadows_traced(renderer) and renderer.settings.shadows == "grid":
        names.append("grid.occupancy")  # read from the grid's lists, not a texture
    return names
