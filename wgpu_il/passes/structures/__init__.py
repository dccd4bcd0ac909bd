"""Indirect-shadow structures (pass 5 of docs/PIPELINE.md's frame table), one module each, and the
registry that is the only list of them: settings validation, the CLI's choices, the renderer,
`compare-shadows` and the viewer all read `STRUCTURES` / `structure_names()`.

Adding a structure is one module (a `ShadowStructure` subclass, see base.py), one WGSL file that
defines `trace_segment` (its `trace_shader`) and one `register(...)` line; examples/
add_shadow_structure.py does it outside the package.
"""

from __future__ import annotations

from .base import ShadowStructure
from .brute import BrutePass
from .bvh import BvhStructure, choose_structure
from .grid import GridPass
from .lightmap import LightmapBucketsPass, LightmapPass
from .occupancy import OccupancyPass
from .proxies import ProxyStructure

#: shadows mode → structure class, in the order the CLI, the viewer and compare-shadows list them
STRUCTURES: dict[str, type[ShadowStructure]] = {}
#: shadows modes that name no structure but choose one per frame: mode → chooser(blocker
#: triangles, cpu adapter, storage_limit=) → (structure mode, why). "auto": the grid or the BVH
#: (bvh.py)
ALIASES: dict[str, object] = {}


def register(cls: type[ShadowStructure]) -> type[ShadowStructure]:
    """Add a structure under `cls.mode` (usable as a class decorator)."""
    if not cls.mode or cls.mode == "off":
        raise ValueError(f"{cls.__name__}.mode must name the structure (not 'off'), got {cls.mode!r}")
    STRUCTURES[cls.mode] = cls
    return cls


def unregister(mode: str) -> None:
    STRUCTURES.pop(mode, None)


def register_alias(mode: str, chooser) -> None:
    """A `shadows` mode resolved per frame by `chooser(blocker_triangles, cpu, storage_limit=)`
    → (mode, why)."""
    if mode in STRUCTURES or mode == "off":
        raise ValueError(f"alias {mode!r} would shadow a structure")
    ALIASES[mode] = chooser


def structure_names() -> tuple[str, ...]:
    return tuple(STRUCTURES)


def mode_names() -> tuple[str, ...]:
    """Every `shadows` value besides "off": the structures, then the aliases ("auto")."""
    return (*STRUCTURES, *ALIASES)


def is_alias(mode: str) -> bool:
    return mode in ALIASES


def resolve(mode: str, blocker_triangles: int, cpu: bool,
            storage_limit: int | None = None) -> tuple[str, str | None]:
    """(structure mode, why) for a `shadows` value: itself for a structure, the chooser's pick
    for an alias (`storage_limit`: the GPU's storage binding size, so that it picks a structure
    that fits)."""
    if mode in ALIASES:
        return ALIASES[mode](blocker_triangles, cpu, storage_limit=storage_limit)
    return mode, None


def structure_class(mode: str) -> type[ShadowStructure]:
    try:
        return STRUCTURES[mode]
    except KeyError:
        raise KeyError(f"no shadow structure {mode!r}; registered: {list(STRUCTURES)}") from None


register(GridPass)
register(LightmapPass)
register(LightmapBucketsPass)
register(OccupancyPass)
register(BvhStructure)
register(ProxyStructure)
register(BrutePass)
register_alias("auto", choose_structure)
