"""The renderer: owns the passes and the frame's textures, and records one frame in the order of
PIPELINE.md's frame table (`_record_frame`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import gpu as g
from .device import get_gpu
from .errors import PoolOverflowError, SceneError
from .gpu_scene import GpuScene, frame_uniform_layout, material_layout
from .layouts import CAMERA, LIGHT
from .passes.base import Output, Textures
from .passes.blocked import BlockedLightPass
from .passes.blocked_blur import BlockedBlurPass
from .passes.bvh import BvhPass, choose_structure
from .passes.composite import CompositePass
from .passes.direct import DirectLightPass
from .passes.direct_traced import DirectTracedPass
from .passes.gbuffer import GBufferPass
from .passes.grid import GridPass, auto_grid_size, blocker_ranges
from .passes.indirect import IndirectLightPass
from .passes.lightmap import LightmapPass
from .passes.occupancy import OccupancyPass
from .passes.rsm import RsmPass
from .passes.temporal import TemporalFilterPass
from .passes.tonemap import TonemapPass
from .passes.upsample import BilateralUpsamplePass
from .passes.vpl_map import VplMapPass
from .projection import camera_clip_from_world, camera_ray_basis, light_projection
from .scene import Camera, DirectionalLight, Scene, SpotLight
from .settings import RenderSettings

#: normal offset of the shadow lookup, in shadow-map texels (direct.wgsl scales it by slope)
SHADOW_NORMAL_OFFSET = 1.5
#: blocked IL texture used by the composite when indirect shadows are off (never read then)
BLOCKED_PLACEHOLDER = Output("shadow.blocked", "rgba32float", "full")
#: frames re-recorded at most per render for indirect shadows: one grid pool growth (to 1.25×
#: the nodes counted) plus up to three VPL-chunk splits (64 → 16 → 4 → 1) always suffice
MAX_SHADOW_REBUILDS = 8
#: the debug view of each shadow structure in Frame.buffers, read from its buffers (not a texture):
#: grid.occupancy (N×N×N [z, y, x] uint32: triangles per cell; occupancy grid: 0/1 per cell),
#: lightmap.occupancy (S×S [y, x] uint32: list entries per texel, all buckets)
STRUCTURE_BUFFERS = {"grid": "grid.occupancy", "occupancy": "grid.occupancy",
                     "lightmap": "lightmap.occupancy", "lightmap-buckets": "lightmap.occupancy"}


@dataclass
class Frame:
    """One rendered frame: linear radiance, the display image, named buffers and GPU timings."""

    color: np.ndarray | None  # H×W×3 float32 linear radiance, W/(sr·m²) per unit RGB
    image: np.ndarray | None  # H×W×3 uint8 sRGB (both None from render(read_image=False))
    buffers: dict[str, np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)  # pass → GPU ms; empty if unsupported
    stats: dict[str, float] = field(default_factory=dict)
    cpu_ms: float = 0.0


class Renderer:
    def __init__(self, width: int = 640, height: int = 512, **settings):
        self.gpu = get_gpu()
        self.device = self.gpu.device
        self.settings = RenderSettings(width=width, height=height, **settings)
        self._check_limits(self.settings)
        d = self.device
        self.frame_bgl = frame_uniform_layout(d)
        self.material_bgl = material_layout(d)
        self.camera_buffer = g.uniform_buffer(d, CAMERA, "camera")
        self.light_buffer = g.uniform_buffer(d, LIGHT, "light")
        self.camera_bind_group = self._uniform_bind_group(self.camera_buffer)
        self.light_bind_group = self._uniform_bind_group(self.light_buffer)
        self.textures = Textures(d)
        self.timer = g.GpuTimer(self.gpu)
        self.gbuffer = GBufferPass(self.gpu, self.frame_bgl, self.material_bgl)
        self.rsm = RsmPass(self.gpu, self.frame_bgl, self.material_bgl)
        self.composite = CompositePass(self.gpu)
        self.tonemap = TonemapPass(self.gpu)
        self.il_upsample = BilateralUpsamplePass(self.gpu, "upsample", "il.lowres", "il.upsampled")
        self.temporal = TemporalFilterPass(self.gpu)
        self._history = None  # (key, previous clip_from_world) of the frame the history holds
        self._direct: dict[int, DirectLightPass] = {}
        self._direct_traced: DirectTracedPass | None = None
        self._indirect: dict[tuple, IndirectLightPass] = {}
        self._vpl_map: dict[int, VplMapPass] = {}
        self._blocked: dict[tuple, BlockedLightPass] = {}
        self._grid_pass: GridPass | None = None
        self._blocker_triangles = 0  # of the last frame with shadows="grid"/"brute" (auto N)
        self._lightmap_pass: LightmapPass | None = None
        self._occupancy_pass: OccupancyPass | None = None
        self._bvh_pass: BvhPass | None = None
        #: shadows="auto": (structure, why) chosen from the last frame's blocker count
        self._shadow_choice: tuple[str, str] | None = None
        self._blocked_blur: BlockedBlurPass | None = None
        self._scene_cache: tuple | None = None

    # -- configuration -------------------------------------------------------------------------

    def configure(self, **changes):
        """Change settings between frames (validated; textures follow on the next render)."""
        new = self.settings.replace(**changes)
        self._check_limits(new)
        self.settings = new

    def resize(self, width: int, height: int):
        self.configure(width=width, height=height)

    def _check_limits(self, s: RenderSettings):
        self.gpu.check_texture_size(s.width, s.height, "image size")
        self.gpu.check_texture_size(s.rsm_size, s.rsm_size, "RSM size")

    def _uniform_bind_group(self, buffer):
        return self.device.create_bind_group(layout=self.frame_bgl, entries=[
            {"binding": 0, "resource": {"buffer": buffer, "offset": 0, "size": buffer.size}}])

    def _direct_pass(self) -> DirectLightPass | DirectTracedPass:
        if self.settings.direct_shadows == "traced":
            if self._direct_traced is None:
                self._direct_traced = DirectTracedPass(self.gpu)
            return self._direct_traced
        r = self.settings.pcf_radius
        if r not in self._direct:
            self._direct[r] = DirectLightPass(self.gpu, r)
        return self._direct[r]

    def _indirect_pass(self) -> IndirectLightPass:
        key = (self.settings.il, self.settings.kernel)
        if key not in self._indirect:
            self._indirect[key] = IndirectLightPass(self.gpu, *key)
        return self._indirect[key]

    def _vpl_map_pass(self) -> VplMapPass | None:
        """The RSM-merging pass when the kernel gathers from a coarser level, else None."""
        s = self.settings
        if s.il not in ("kernel", "naive4") or s.vpl_level == 0:
            return None
        if s.vpl_level not in self._vpl_map:
            self._vpl_map[s.vpl_level] = VplMapPass(self.gpu, s.vpl_level)
        return self._vpl_map[s.vpl_level]

    # -- indirect shadows ----------------------------------------------------------------------

    def shadows_on(self) -> bool:
        """Indirect shadows are traced (they need indirect light to subtract from)."""
        return self.settings.shadows != "off" and self.settings.il != "off"

    def grid_size(self, blocker_triangles: int | None = None) -> int:
        """N: the `grid` setting; else for the occupancy grid 64 on a GPU / 32 on a CPU adapter
        (lavapipe); else for the triangle-list grid `auto_grid_size` of the blocker triangle
        count (given, or that of the last frame; before any frame, of 0)."""
        if self.settings.grid is not None:
            return self.settings.grid
        cpu = self.gpu.info.get("adapter_type") == "CPU"
        if self.settings.shadows == "occupancy":
            # its answer is only as fine as its cells: N sets the accuracy, not the speed
            return 32 if cpu else 64
        if blocker_triangles is None:
            blocker_triangles = self._blocker_triangles
        return auto_grid_size(blocker_triangles, cpu)

    @property
    def grid_pass(self) -> GridPass:
        """The grid build (also holds the blocker ranges and the trace's parameters)."""
        if self._grid_pass is None:
            self._grid_pass = GridPass(self.gpu)
        return self._grid_pass

    def lightmap_size(self) -> int:
        """S: the `lightmap_size` setting, or 256 on a GPU / 128 on a CPU adapter (lavapipe)."""
        if self.settings.lightmap_size is not None:
            return self.settings.lightmap_size
        return 128 if self.gpu.info.get("adapter_type") == "CPU" else 256

    @property
    def lightmap_pass(self) -> LightmapPass:
        """The light-map build (shadows="lightmap" and "lightmap-buckets")."""
        if self._lightmap_pass is None:
            self._lightmap_pass = LightmapPass(self.gpu)
        return self._lightmap_pass

    @property
    def occupancy_pass(self) -> OccupancyPass:
        """The occupancy-grid build (shadows="occupancy")."""
        if self._occupancy_pass is None:
            self._occupancy_pass = OccupancyPass(self.gpu)
        return self._occupancy_pass

    @property
    def bvh_pass(self) -> BvhPass:
        """The BVH build (shadows="bvh")."""
        if self._bvh_pass is None:
            self._bvh_pass = BvhPass(self.gpu)
        return self._bvh_pass

    def shadow_mode(self) -> str:
        """The structure traced: the `shadows` setting, or for "auto" the choice of
        passes/bvh.choose_structure by the blocker triangle count (of the last prepared frame;
        "grid" before any)."""
        if self.settings.shadows != "auto":
            return self.settings.shadows
        return self._shadow_choice[0] if self._shadow_choice else "grid"

    def shadow_structure(self):
        """The pass that builds this frame's indirect-shadow structure (grid, light map,
        occupancy grid or BVH); None for "brute", which tests every blocker triangle."""
        mode = self.shadow_mode()
        if mode == "bvh":
            return self.bvh_pass
        if mode == "grid":
            return self.grid_pass
        if mode in ("lightmap", "lightmap-buckets"):
            return self.lightmap_pass
        if mode == "occupancy":
            return self.occupancy_pass
        return None

    def _trace_structure(self):
        """What the blocked-IL pass binds: the built structure, or for "brute" the grid pass
        (only its blocker ranges and endpoint lift are read)."""
        return self.shadow_structure() or self.grid_pass

    def _prepare_shadows(self, scene, gpu_scene, light, projection):
        s = self.settings
        if s.shadows == "auto":
            count = int(blocker_ranges(scene, gpu_scene, s.shadow_blockers)[:, 1].sum())
            self._shadow_choice = choose_structure(count, self.gpu.info.get("adapter_type") == "CPU")
        mode = self.shadow_mode()
        if mode == "bvh":
            self.bvh_pass.refit = s.bvh_refit
            self.bvh_pass.prepare(scene, gpu_scene, s.shadow_blockers)
        elif mode in ("grid", "brute"):
            self._blocker_triangles = int(
                blocker_ranges(scene, gpu_scene, s.shadow_blockers)[:, 1].sum())
            self.grid_pass.prepare(scene, gpu_scene, self.grid_size(), s.shadow_blockers,
                                   s.node_capacity)
        elif mode == "occupancy":
            self.occupancy_pass.prepare(scene, gpu_scene, self.grid_size(), s.shadow_blockers,
                                        s.occupancy_skip)
        else:
            buckets = s.lightmap_buckets if mode == "lightmap-buckets" else 1
            self.lightmap_pass.prepare(scene, gpu_scene, self.lightmap_size(), buckets, projection,
                                       isinstance(light, SpotLight), s.shadow_blockers,
                                       s.node_capacity)

    def _structure_stats(self) -> dict:
        mode = self.shadow_mode()
        if self.settings.shadows == "auto":
            return dict(self._structure_stats_of(mode), shadow_structure=mode,
                        shadow_structure_why=self._shadow_choice[1])
        return self._structure_stats_of(mode)

    def _structure_stats_of(self, mode: str) -> dict:
        if mode == "bvh":
            return self.bvh_pass.stats()
        if mode == "grid":
            grid = self.grid_pass
            return dict(grid_nodes=grid.last_state["nodes"], grid_capacity=grid.capacity,
                        grid_rebuilds=grid.rebuilds, grid=grid.setup.n)
        if mode in ("lightmap", "lightmap-buckets"):
            lm = self.lightmap_pass
            return dict(lightmap_nodes=lm.last_state["nodes"], lightmap_capacity=lm.capacity,
                        lightmap_rebuilds=lm.rebuilds, lightmap_size=lm.setup.size,
                        lightmap_buckets=lm.setup.buckets, lightmap_texel_pad=lm.setup.texel_pad,
                        lightmap_near_depth=lm.setup.w_near)
        if mode == "occupancy":
            occ = self.occupancy_pass
            return dict(occupied_cells=occ.last_state["occupied"], grid=occ.setup.n,
                        occupancy_skip=occ.skip)
        return {}

    def _blocked_pass(self) -> BlockedLightPass:
        key = (self.settings.il, self.settings.kernel, self.shadow_mode())
        if key not in self._blocked:
            self._blocked[key] = BlockedLightPass(self.gpu, *key)
        return self._blocked[key]

    def _blocked_blur_pass(self) -> BlockedBlurPass:
        if self._blocked_blur is None:
            self._blocked_blur = BlockedBlurPass(self.gpu)
        return self._blocked_blur

    def _finish_shadows(self, gpu_scene, full, low) -> dict:
        """After the frame's submit: read the grid's node counter and the blocked pass's loop
        checks (tiny read-backs). On a pool overflow grow the pool, on loops cut short by the
        driver give each invocation fewer VPLs; then re-record the frame. Never a silently
        wrong image: what cannot be fixed raises (PoolOverflowError, DeviceLimitError)."""
        s, blocked = self.settings, self._blocked_pass()
        for _ in range(MAX_SHADOW_REBUILDS):
            structure = self.shadow_structure()
            if structure is None or structure.check():
                st = blocked.read_stats()
                if blocked.check(st):
                    break
            encoder = self.device.create_command_encoder(label="frame (rebuilt)")
            self._record_frame(encoder, gpu_scene, full, low)
            self.device.queue.submit([encoder.finish()])
        else:
            raise PoolOverflowError(f"indirect shadows still incomplete after "
                                    f"{MAX_SHADOW_REBUILDS} rebuilds of the frame")
        stats = {"segments_traced": st["segments"], "shadow_pixels": s.shadow_size[0] * s.shadow_size[1],
                 "shadow_offset": self._trace_structure().setup.offset,
                 "max_dda_steps": st["max_steps"],
                 "max_triangle_tests": st["max_visits"],
                 # per traced segment, on average: where the trace's time goes
                 "mean_dda_steps": st["steps"] / max(st["segments"], 1),
                 "mean_triangle_tests": st["visits"] / max(st["segments"], 1),
                 "vpl_chunk": blocked.chunk,
                 "blocked_retraces": blocked.retraces}
        stats.update(self._structure_stats())
        return stats

    def vpl_source(self) -> tuple[str, int]:
        """Texture prefix and side of the VPLs the IL (and blocked-IL) kernels gather."""
        if self._vpl_map_pass() is None:
            return "rsm", self.settings.rsm_size
        return "vpl", self.settings.vpl_size

    # -- scene ---------------------------------------------------------------------------------

    def upload(self, scene: Scene) -> GpuScene:
        """The scene's GPU copy; only meshes whose transform changed since the last frame are
        re-uploaded, into their own buffer ranges (GpuScene.sync: `last_upload`, `version`)."""
        if self._scene_cache and self._scene_cache[0] is scene:
            gpu_scene = self._scene_cache[1]
            gpu_scene.sync(scene)
        else:
            gpu_scene = GpuScene(self.gpu, scene, self.material_bgl)
        self._scene_cache = (scene, gpu_scene, gpu_scene.version)
        return gpu_scene

    # -- the frame -----------------------------------------------------------------------------

    def render(self, scene: Scene, camera: Camera | None = None, light=None,
               buffers="all", read_image: bool = True) -> Frame:
        """Render one frame. `buffers`: "all" reads every intermediate buffer back into
        Frame.buffers, a list names the ones wanted, () none (fastest: benchmarks, viewer).
        `read_image=False` skips reading back the frame itself too (Frame.color and .image are
        None): benchmarks use it, since a 1280×1024 float read-back takes longer than the frame
        and a GPU left idle that long lowers its clocks, which skews the timings."""
        camera = camera or scene.camera
        light = light or scene.light
        if camera is None:
            raise SceneError(f"scene {scene.name!r} has no camera: pass camera=Camera.look_at(...) "
                             "(CLI: --camera EX,EY,EZ:TX,TY,TZ[:YFOV_DEG])")
        if light is None:
            raise SceneError(f"scene {scene.name!r} has no light: pass light=SpotLight(...) or "
                             "DirectionalLight(...) (CLI: --light spot:PX,PY,PZ:TX,TY,TZ:CANDELA)")
        if not isinstance(light, (SpotLight, DirectionalLight)):
            raise SceneError(f"unsupported light type {type(light).__name__}")
        s = self.settings
        t0 = time.perf_counter()
        gpu_scene = self.upload(scene)
        full, low, rsm = (s.width, s.height), s.il_size, (s.rsm_size, s.rsm_size)
        passes = self._active_passes()
        outputs = [o for p in passes for o in p.outputs] + [BLOCKED_PLACEHOLDER]
        vpl = (s.vpl_size, s.vpl_size)
        self.textures.ensure(outputs, {"full": full, "il": low, "rsm": rsm, "vpl": vpl,
                                       "shadow": s.shadow_size})
        projection = self._write_uniforms(camera, light, gpu_scene)
        if self.shadows_on():
            self._prepare_shadows(scene, gpu_scene, light, projection)
        if s.direct_shadows == "traced" and not (self.shadows_on() and self.shadow_mode() == "bvh"):
            # the direct light's shadow segments need the BVH even without indirect BVH shadows
            self.bvh_pass.refit = s.bvh_refit
            self.bvh_pass.prepare(scene, gpu_scene, s.shadow_blockers)
        self._prepare_history(scene, camera)
        if s.poison:
            # not the temporal history, which carries last frame's light over
            self._poison(o.name for p in passes for o in p.outputs
                         if not o.name.startswith("temporal."))
        encoder = self.device.create_command_encoder(label="frame")
        self._record_frame(encoder, gpu_scene, full, low)
        self.device.queue.submit([encoder.finish()])
        # CPU time of uploading and encoding the frame; it excludes the waits that follow
        # (the shadow passes' counter read-back, the buffer read-back)
        cpu_ms = (time.perf_counter() - t0) * 1e3
        if s.direct_shadows == "traced":
            self.bvh_pass.check()
            self._direct_pass().check()
        shadow_stats = self._finish_shadows(gpu_scene, full, low) if self.shadows_on() else {}
        # the structure's debug view (STRUCTURE_BUFFERS) is read from its buffers
        debug = STRUCTURE_BUFFERS.get(self.shadow_mode()) if self.shadows_on() else None
        occupancy = debug is not None and (buffers == "all" or debug in buffers)
        if occupancy and buffers != "all":
            buffers = [b for b in buffers if b != debug]
        names = self._readback_names(passes, buffers, read_image)
        if not names and not self.timer.enabled and not self.shadows_on():
            # nothing is read back that would wait for the frame: wait for it here, so that a
            # render() call still ends with the frame done (benchmarks time it)
            self.device.queue.on_submitted_work_done_sync()
        data = g.read_textures(self.device, {n: self.textures.texture(n) for n in names})
        timings = self.timer.read()
        hdr = data.pop("hdr", None)
        display = data.pop("display", None)
        if hdr is not None and (buffers == "all" or "hdr" in buffers):
            data["hdr"] = hdr
        if display is not None and (buffers == "all" or "display" in buffers):
            data["display"] = display
        if occupancy:
            data[debug] = self.shadow_structure().occupancy()
        stats = {"pixels": full[0] * full[1], "triangles": gpu_scene.triangle_count,
                 "rsm_texels": rsm[0] * rsm[1], "rsm_texel_side": projection.texel_side}
        if s.il != "off":
            per_pixel = self._indirect_pass().vpl_evaluations_per_pixel(self.vpl_source()[1])
            stats["il_pixels"] = low[0] * low[1]
            stats["vpl_evaluations"] = low[0] * low[1] * per_pixel
        stats.update(shadow_stats)
        return Frame(color=None if hdr is None else hdr[..., :3].copy(),
                     image=None if display is None else display[..., :3].copy(), buffers=data,
                     timings=timings, stats=stats, cpu_ms=cpu_ms)

    def temporal_on(self) -> bool:
        return self.settings.temporal > 0 and self.settings.il != "off"

    def reset_history(self):
        """Forget the temporal filter's history (the next frame starts from its own IL)."""
        self._history = None

    def _prepare_history(self, scene, camera):
        """Is last frame's history usable? Not after a change of scene, size or settings
        (the textures may be new, or the light they hold came from other settings)."""
        clip = camera_clip_from_world(camera, self.settings.width / self.settings.height)
        key = (id(scene), self.textures.generation(), self.settings)
        valid = self._history is not None and self._history[0] == key
        previous = self._history[1] if valid else clip
        self._temporal_state = (valid, previous, camera.position)
        self._history = (key, clip) if self.temporal_on() else None

    def _active_passes(self):
        passes = [self.gbuffer, self.rsm, self._direct_pass()]
        if self._vpl_map_pass() is not None:
            passes.append(self._vpl_map_pass())
        if self.settings.il != "off":
            passes += [self._indirect_pass(), self.il_upsample]
        else:
            passes += [self.il_upsample]  # allocated (and cleared) so the composite can bind it
        if self.shadows_on():
            passes += [self._blocked_pass(), self._blocked_blur_pass()]
        if self.temporal_on():
            passes.append(self.temporal)
        return passes + [self.composite, self.tonemap]

    def _record_frame(self, encoder, gpu_scene, full, low):
        """The frame, in PIPELINE.md's order."""
        s, t = self.settings, self.textures
        self.timer.begin_frame()
        # 1. G-buffer from the camera
        self.gbuffer.record(encoder, self.timer, t, self.camera_bind_group, self.camera_buffer,
                            gpu_scene, full)
        # 2. RSM from the light (its depth is the shadow map)
        self.rsm.record(encoder, self.timer, t, self.light_bind_group, gpu_scene)
        # Direct light needs only the G-buffer and the shadow map (traced: and the BVH, built
        # here, before it, and reused by the indirect shadows when they trace the BVH too)
        if s.direct_shadows == "traced":
            self.bvh_pass.record(encoder, self.timer)
            self._direct_pass().record(encoder, self.timer, t, self.light_buffer, full,
                                       self.bvh_pass)
        else:
            self._direct_pass().record(encoder, self.timer, t, self.light_buffer, full)
        if self._vpl_map_pass() is not None:
            # 2b. merge RSM texels into the coarser VPL map the kernel gathers from
            self._vpl_map_pass().record(encoder, self.timer, t, (s.vpl_size, s.vpl_size))
        if s.il != "off":
            # 3. indirect light at low resolution, 4. bilateral upsampling
            self._indirect_pass().record(encoder, self.timer, t, self.light_buffer, low, full,
                                         s.d_min, self.vpl_source())
            self.il_upsample.record(encoder, self.timer, t, self.camera_buffer, low, full)
        if self.shadows_on():
            # 5. the shadow structure: grid of triangle lists, light map or occupancy grid (the
            # reference "brute" traces every triangle instead), 6. blocked IL at low resolution,
            # 7. its bilateral blur + upsampling
            structure = self.shadow_structure()
            if structure is not None and not (s.direct_shadows == "traced"
                                              and structure is self._bvh_pass):
                structure.record(encoder, self.timer)
            self._blocked_pass().record(encoder, self.timer, t, self.light_buffer,
                                        self._trace_structure(), s.shadow_size, full, s.d_min,
                                        self.vpl_source())
            self._blocked_blur_pass().record(encoder, self.timer, t, self.camera_buffer,
                                             s.shadow_size, full)
        if self.temporal_on():
            # 7b. blend the net IL with last frame's, reprojected (optional)
            valid, previous_clip, eye = self._temporal_state
            self.temporal.record(encoder, self.timer, t, full, s.temporal, valid, previous_clip,
                                 eye, self.shadows_on())
            self.composite.record(encoder, self.timer, t, full, True, False, "il.temporal")
            self.temporal.keep_history(encoder, t, full)
        else:
            # 8. composite
            self.composite.record(encoder, self.timer, t, full, s.il != "off", self.shadows_on())
        # 9. tonemap
        self.tonemap.record(encoder, self.timer, t, full, s.exposure, s.tonemap)
        self.timer.resolve(encoder)

    def _texture_buffer_names(self, passes) -> list[str]:
        return list(dict.fromkeys(
            o.name for p in passes for o in p.outputs
            if not (o.name.startswith("il.") and self.settings.il == "off")
            and not o.scratch))

    def buffer_names(self) -> list[str]:
        """Every name `render(buffers=[...])` accepts with the current settings."""
        names = self._texture_buffer_names(self._active_passes())
        debug = STRUCTURE_BUFFERS.get(self.shadow_mode()) if self.shadows_on() else None
        return names + ([debug] if debug else [])

    def _readback_names(self, passes, buffers, read_image=True):
        produced = self._texture_buffer_names(passes)
        image = ["hdr", "display"]
        if buffers == "all":
            wanted = [n for n in produced if read_image or n not in image]
        else:
            wanted = list(buffers)
            unknown = [n for n in wanted if n not in produced]
            if unknown:
                raise SceneError(f"unknown buffer(s) {unknown}; this frame has {produced}")
            if not read_image and any(n in image for n in wanted):
                raise SceneError("buffers 'hdr' and 'display' are the image itself: "
                                 "render(read_image=False) does not read them back")
        return list(dict.fromkeys(wanted + (image if read_image else [])))

    def _write_uniforms(self, camera: Camera, light, gpu_scene):
        s = self.settings
        clip = camera_clip_from_world(camera, s.width / s.height)
        self.device.queue.write_buffer(self.camera_buffer, 0, CAMERA.pack(
            clip_from_world=clip, world_from_clip=np.linalg.inv(clip),
            eye=[*camera.position, 1.0], viewport=[s.width, s.height, 1 / s.width, 1 / s.height],
            **camera_ray_basis(camera, s.width / s.height)))
        proj = light_projection(light, gpu_scene.bounds, s.rsm_size)
        if isinstance(light, SpotLight):
            cos_i, cos_o = np.cos(light.inner_cone_angle), np.cos(light.outer_cone_angle)
            position, cone = [*light.position, 1.0], [cos_i, cos_o, 1 / max(1e-3, cos_i - cos_o),
                                                      proj.tan_half_fov]
        else:
            position, cone = [0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0]
        self.device.queue.write_buffer(self.light_buffer, 0, LIGHT.pack(
            clip_from_world=proj.clip_from_world, position=position,
            direction=[*light.direction, 0.0], radiant=[*light.radiant_color, 0.0], cone=cone,
            rsm=[s.rsm_size, 1 / s.rsm_size, proj.texel_side, proj.texel_area],
            shadow=[SHADOW_NORMAL_OFFSET, 0.0, 1.0, 0.0]))
        return proj

    def _poison(self, names):
        for name in names:
            tex = self.textures.texture(name)
            spec = self.textures.specs[name]
            if spec.render_target and not spec.loaded:
                continue  # cleared by their render pass anyway
            texel, dtype, channels = g.FORMATS[tex.format]
            w, h = tex.size[0], tex.size[1]
            garbage = {np.float32: np.nan, np.uint32: 0xABABABAB}.get(dtype, 0xAB)
            fill = np.full((h, w, channels), garbage, dtype)
            self.device.queue.write_texture({"texture": tex}, fill,
                                            {"bytes_per_row": w * texel, "rows_per_image": h}, (w, h, 1))
