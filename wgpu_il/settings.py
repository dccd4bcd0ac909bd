"""Render settings: every option a user can set, its default, its range, and why."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .errors import SettingsError

IL_MODES = ("kernel", "naive4", "full", "off")
IL_SCALES = (1.0, 0.5, 0.25)
TONEMAPS = ("aces", "reinhard", "clamp")
#: indirect-shadow structures: "grid" (world-space 3D grid of triangle lists), "lightmap" (2D map
#: of triangle lists in the light's projection), "lightmap-buckets" (the same, each texel's list
#: split into light-space depth buckets), "occupancy" (the 3D grid with one bit per cell, no
#: triangle tests: approximate), "bvh" (a linear BVH built on the GPU every frame), "auto" (grid or
#: BVH by the blocker triangle count: passes/bvh.choose_structure) and "brute" (every segment
#: against every blocker triangle: the reference). docs/SHADOW_STRUCTURES.md compares them.
SHADOW_MODES = ("off", "grid", "lightmap", "lightmap-buckets", "occupancy", "bvh", "auto", "brute")
SHADOW_SCALES = (1.0, 0.5, 0.25)
#: direct-light visibility: "map" (the RSM's depth as a PCF-filtered shadow map) or "traced" (one
#: segment per pixel to the light through the BVH of shadows="bvh": hard, exact shadows)
DIRECT_SHADOW_MODES = ("map", "traced")


@dataclass
class RenderSettings:
    width: int = 640
    height: int = 512
    #: exposure in stops (EV): the linear image is scaled by 2^exposure before tonemapping
    exposure: float = 0.0
    tonemap: str = "aces"
    #: RSM resolution R (R×R texels); 256 as in the talk
    rsm_size: int = 256
    #: PCF radius r: (2r+1)² bilinear comparison taps in the direct-light shadow lookup
    pcf_radius: int = 1
    #: indirect light: "kernel" (nine-block smooth K×K), "naive4", "full" (every RSM texel), "off"
    il: str = "kernel"
    #: K, the kernel's side in RSM texels (odd); the talk's 15×15
    kernel: int = 15
    #: RSM level the kernel gathers from: each VPL merges 2^L×2^L RSM texels (flux summed).
    #: At L = 2 a 256² RSM gives a 64² VPL map, so the 15×15 kernel spans a quarter of the
    #: light's view and walls, boxes and floor exchange light; L = 0 gathers raw RSM texels,
    #: which at R = 256 reaches only ~6% of the view (light barely leaves its own surface).
    #: L = 3 reaches further but its 64×-flux VPLs show as blotches near receivers.
    vpl_level: int = 2
    #: indirect-light resolution as a fraction of the output (the talk: ½)
    il_scale: float = 0.5
    #: VPL singularity clamp in metres: E_j uses max(d², d_min²). 5 cm is about the spacing of
    #: merged VPLs on the Cornell floor at the default level (4 texels × ~7 mm): closer than
    #: that, one VPL stands for a patch rather than a point and 1/d² would blow up into a bright
    #: blotch. It biases transfer only within a few centimetres; 0 gives the unclamped sum.
    d_min: float = 0.05
    #: indirect shadows: "off" or one of SHADOW_MODES' structures ("brute": the reference)
    shadows: str = "off"
    #: grid cells per axis N (N³ cells); None: automatic. The triangle-list grid takes
    #: N ≈ 1.5·∛(blocker triangles), 8…128 (8…32 on a CPU adapter such as lavapipe), where a
    #: segment's cell steps and triangle tests cost about the same (passes/grid.py,
    #: auto_grid_size); the occupancy grid takes 64 on a GPU, 32 on a CPU adapter
    grid: int | None = None
    #: blocked-IL resolution as a fraction of the output: ¼ as in the talk (the blocked IL is
    #: smooth, and segments are the frame's dominant cost)
    shadow_scale: float = 0.25
    #: node pool size of the grid's or the light map's lists to start from; None sizes it from
    #: the triangles' bounding boxes. It grows on overflow either way (tests force a tiny pool)
    node_capacity: int | None = None
    #: light map texels per side S (S×S, over the light's projection) for shadows="lightmap" and
    #: "lightmap-buckets"; None: 256 on a GPU (the RSM's default size), 128 on a CPU adapter
    lightmap_size: int | None = None
    #: light-space depth buckets per light-map texel for shadows="lightmap-buckets" (1..16)
    lightmap_buckets: int = 4
    #: shadows="occupancy": cells ignored at each end of a segment that starts (ends) inside the
    #: grid, so that the receiver's and the VPL's own surfaces do not block it (0 blocks nearly
    #: everything: the first cell always holds the receiver's surface)
    occupancy_skip: int = 1
    #: shadows="bvh": refit the boxes on the last full build's hierarchy while the triangle set is
    #: unchanged (meshes only move), instead of rebuilding every frame (cheaper; the tree then
    #: fits moved geometry less tightly, so the trace may slow down)
    bvh_refit: bool = False
    #: direct-light shadows: "map" or "traced" (DIRECT_SHADOW_MODES); traced shadows are cast by
    #: the shadow_blockers (None: every mesh), through the same BVH as shadows="bvh"
    direct_shadows: str = "map"
    #: names of the meshes that cast indirect shadows (only they are inserted and traced, and the
    #: grid box fits them); None: every mesh
    shadow_blockers: tuple[str, ...] | None = None
    #: weight α of the reprojected history in the net indirect irradiance, 0 = off. The kernel
    #: gather flickers as the light moves; α = 0.8 lowers that noise to ~47 % at the price of
    #: lag (old light fades as α^frames). History resets when settings, size or scene change.
    temporal: float = 0.0
    #: fill every compute output with NaN before each frame, so unwritten texels show up (tests)
    poison: bool = False

    def __post_init__(self):
        self.validate()

    def replace(self, **changes) -> "RenderSettings":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise SettingsError(f"unknown setting(s) {sorted(unknown)}; known: "
                                f"{[f.name for f in dataclasses.fields(self)]}")
        return dataclasses.replace(self, **changes)

    def validate(self):
        def choice(name, options):
            if getattr(self, name) not in options:
                raise SettingsError(f"{name} must be one of {list(options)}, got {getattr(self, name)!r}")

        for name in ("width", "height", "rsm_size", "kernel", "pcf_radius", "vpl_level"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool):
                raise SettingsError(f"{name} must be an integer, got {v!r}")
        if self.width < 1 or self.height < 1:
            raise SettingsError(f"image size must be at least 1×1, got {self.width}×{self.height}")
        choice("il", IL_MODES)
        choice("tonemap", TONEMAPS)
        choice("shadows", SHADOW_MODES)
        choice("direct_shadows", DIRECT_SHADOW_MODES)
        if self.il_scale not in IL_SCALES:
            raise SettingsError(f"il_scale must be one of {list(IL_SCALES)}, got {self.il_scale!r}")
        if self.rsm_size < 8:
            raise SettingsError(f"rsm_size must be at least 8, got {self.rsm_size}")
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise SettingsError(f"kernel size K must be odd and ≥ 1, got {self.kernel}")
        if self.kernel > self.rsm_size:
            raise SettingsError(f"kernel size K={self.kernel} exceeds the RSM size {self.rsm_size}")
        if self.vpl_level < 0 or self.rsm_size % (1 << self.vpl_level):
            raise SettingsError(f"vpl_level {self.vpl_level} must be ≥ 0 and 2^level must divide "
                                f"rsm_size {self.rsm_size}")
        if self.il in ("kernel", "naive4") and self.kernel > self.vpl_size:
            raise SettingsError(
                f"kernel size K={self.kernel} exceeds the VPL map ({self.vpl_size}² texels = "
                f"rsm_size {self.rsm_size} / 2^vpl_level {self.vpl_level}); lower vpl_level or K")
        if not 0 <= self.pcf_radius <= 4:
            raise SettingsError(f"pcf_radius must be in 0..4, got {self.pcf_radius}")
        if not (self.d_min >= 0 and self.d_min < 1e3):
            raise SettingsError(f"d_min must be ≥ 0 metres, got {self.d_min}")
        if not (isinstance(self.temporal, (int, float)) and 0 <= self.temporal < 1):
            raise SettingsError(f"temporal (history weight) must be in [0, 1), got {self.temporal!r}")
        if not -40 <= self.exposure <= 40:
            raise SettingsError(f"exposure must be within ±40 EV, got {self.exposure}")
        if self.shadow_scale not in SHADOW_SCALES:
            raise SettingsError(f"shadow_scale must be one of {list(SHADOW_SCALES)}, "
                                f"got {self.shadow_scale!r}")
        for name, low, high in (("grid", 1, 1024), ("node_capacity", 1, 1 << 32),
                                ("lightmap_size", 8, 2048)):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or not low <= v <= high):
                raise SettingsError(f"{name} must be None or an integer in {low}..{high}, got {v!r}")
        for name, low, high in (("lightmap_buckets", 1, 16), ("occupancy_skip", 0, 16)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not low <= v <= high:
                raise SettingsError(f"{name} must be an integer in {low}..{high}, got {v!r}")
        if not isinstance(self.bvh_refit, bool):
            raise SettingsError(f"bvh_refit must be True or False, got {self.bvh_refit!r}")
        if self.shadow_blockers is not None and (
                isinstance(self.shadow_blockers, str) or not self.shadow_blockers
                or not all(isinstance(b, str) for b in self.shadow_blockers)):
            raise SettingsError("shadow_blockers must be None or a non-empty list of mesh names, "
                                f"got {self.shadow_blockers!r}")

    @property
    def shadow_size(self) -> tuple[int, int]:
        """Blocked-IL resolution (the same rounding as il_size)."""
        step = round(1 / self.shadow_scale)
        return (-(-self.width // step), -(-self.height // step))

    @property
    def vpl_size(self) -> int:
        return self.rsm_size >> self.vpl_level

    @property
    def il_size(self) -> tuple[int, int]:
        step = round(1 / self.il_scale)
        return (-(-self.width // step), -(-self.height // step))
