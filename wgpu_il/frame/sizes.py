"""The frame's resolutions by name: every pass output's `size` (passes/base.py Output) is a key
of this one table, so a pass says which resolution it writes at, never how it is computed."""

from __future__ import annotations

from ..lights.emissive import vpl_side
from ..passes.bounce2 import bounce2_gather_size, bounce2_vpl_size
from ..passes.far_field import far_field_size


def frame_sizes(settings, shadow_map_side: int) -> dict[str, tuple[int, int]]:
    """(width, height) by name for `settings` (the frame's: a `shadows` alias resolved) and the
    direct light's shadow-map side (Renderer.shadow_map_size: 1024 unless set)."""
    s = settings
    full = (s.width, s.height)
    return {"full": full, "il": s.il_size, "rsm": (s.rsm_size, s.rsm_size),
            "vpl": (s.vpl_size, s.vpl_size), "shadow": s.shadow_size,
            "shadow_map": (shadow_map_side,) * 2,
            "far_vpl": (2 * s.far_size, s.far_size), "far_il": far_field_size(*full),
            "emissive": (vpl_side(s.emissive_vpls),) * 2,
            "bounce2_vpl": bounce2_vpl_size(s), "bounce2_il": bounce2_gather_size(s),
            "emissive_shadow": s.emissive_shadow_size}
