"""The renderer: owns the passes, the shadow structures and the frame's textures, and records one
frame from frame/pass_list.py's ordered list of (pass, enabled(settings)) (FRAME_PASSES, which
follows docs/PIPELINE.md's frame table, and the passes added by register_pass), which drives
both texture allocation and recording."""

from __future__ import annotations

import dataclasses
import functools
import time
import warnings

import wgpu

from .core.arguments import (
    buffer_request,
    check_scene_argument,
    frame_camera,
    frames_in_flight,
    read_image_flag,
    request_iterator,
)
from .core.limits import check_render_memory
from .core.numeric import check_placement, check_scene
from .core.threads import Closable, RendererLock, serialized
from .errors import PoolOverflowError, SceneError, SettingsError
from .frame.counters import frame_counters, read_counter_stats
from .frame.encoder import encode, merges_compute_passes
from .frame.pass_list import drop_removed, frame_passes
from .frame.pass_list import version as passes_version
from .frame.plan import BudgetWarning, LightPlan, LightPlans, requested_lights
from .frame.readback import check_request, possible_names, readback_names, split_image, texture_names
from .frame.replay import FrameReplay
from .frame.result import Frame, frame_stats, shadow_stats  # Frame: wgpu_il.renderer.Frame, as before
from .frame.sizes import frame_sizes
from .frame.view_uniforms import ViewUniforms
from .gpu import resources as g
from .gpu.bindings import FRAME, frame_resources
from .gpu.device import get_gpu
from .gpu.scene import CAMERA_VIEW, LIGHT_VIEW, GpuScene, material_key, material_layout
from .gpu.uniforms import FrameUniforms
from .lights.emissive import EmissiveLight
from .lights.kinds import SPOT
from .lights.loop import light_view_passes, record_light_views
from .lights.view_structures import ViewStructures, frame_structures
from .passes.base import FrameContext, Textures, shadows_on, temporal_on
from .passes.blocked import BlockedLightPass
from .passes.composite import CompositePass
from .passes.direct_traced import DirectTracedPass, direct_traced_on
from .passes.light_sum import LightSumPass
from .passes.shadow_map import shadow_map_side
from .passes.structures import STRUCTURES, is_alias, resolve, structure_class
from .passes.structures.base import blocker_triangle_count
from .passes.vpl_map import vpl_map_on
from .scene import Camera, Scene
from .settings import RenderSettings, checked_settings

#: frames re-recorded at most per render for indirect shadows: one grid pool growth (to 1.25×
#: the nodes counted) plus up to three VPL-chunk splits (64 → 16 → 4 → 1) always suffice
MAX_SHADOW_REBUILDS = 8


class Renderer(Closable):  # close(), `with Renderer(...) as r:` (core/threads.py)
    settings = checked_settings()  # assigned: checked as configure() checks (settings.py)

    def __init__(self, width: int = 640, height: int = 512, **settings):
        if isinstance(settings.get("settings"), RenderSettings):  # "unknown setting 'settings'"
            raise SettingsError("Renderer takes its settings as keywords: Renderer(**vars(settings))"
                                " (width and height included)")
        self.gpu = get_gpu()
        self.device = self.gpu.device
        self.lock = RendererLock()  # one thread at a time, none after close() (core/threads.py)
        self.settings = RenderSettings.create(width=width, height=height, **settings)
        d = self.device
        self.material_bgl = material_layout(d)
        #: every per-frame uniform (camera, light views, pass params): one buffer, one write
        self.uniforms = FrameUniforms(d)
        self._view_groups_cache = None  # (uniforms generation, CAMERA_VIEW group, LIGHT_VIEW group)
        self.textures = Textures(d)
        self.timer = g.GpuTimer(self.gpu)
        self.shared_compute_passes = merges_compute_passes(self.gpu, self.timer)
        self.replay = FrameReplay()  # a still frame's passes replayed (frame/replay.py)
        self._pass_cache: dict[tuple, object] = {}  # (class, key(settings), light kind) → pass
        #: (settings, {light kind: [passes]}) of the last resolves: a frame of several kinds
        #: asks for each kind's every frame
        self._active = (None, {}, -1)
        self._structures: dict[str, object] = {}  # shadows mode → ShadowStructure
        #: a light-space structure's instances of light views 1.. (lights/view_structures.py)
        self.view_structures = ViewStructures(self.structure_for)
        self._frame_group = None  # (texture generation, FRAME bind group)
        self._light_kind = SPOT  # of the last frame (passes are resolved for it before one)
        self._history = None  # (key, previous clip_from_world) of the frame the history holds
        self._temporal_state = (False, None, None)
        self._blocker_triangles = 0  # of the last frame with indirect shadows (auto N)
        #: shadows alias ("auto"): (settings, settings with the chosen structure), and why
        self._resolved = None
        self._shadow_choice_why = None
        self._scene_cache: tuple | None = None
        self._views = ViewUniforms()  # the camera's and light views' packed uniforms
        self._sizes_cache = None   # (settings, the frame's sizes by name)
        #: (settings, frame.readback.possible_names of them, frame_passes.version() they were read at)
        self._possible = (None, None, -1)
        self._textures_key = None  # (passes, several lights, sizes, textures) last ensured
        self._fence = None  # a 4-byte buffer read back to wait for the GPU (no timestamps)
        self._light_sum = None
        #: one warning per set of lights over the light budget (frame/plan.py)
        self._warn_budget = BudgetWarning()
        self._plans = LightPlans()  # LightPlan.of, the last one while its inputs repeat
        self._emissive = EmissiveLight(self.gpu)  # emissive meshes as a light view (lights/emissive.py)
        #: the FrameContext of each light of the last frame (one: the single-light frame)
        self._frame_lights: list[FrameContext] = []
        #: the last frame's FrameContext (tools record single passes from it)
        self.frame_context: FrameContext | None = None
        #: callables (encoder, ctx) recorded right after each light view's passes, while that
        #: view's RSM and shadow map are still in the textures the views share (the viewer's
        #: per-light debug views copy them out: viewer/light_views.py)
        self.light_view_hooks: list = []

    # -- configuration -------------------------------------------------------------------------

    @serialized
    def configure(self, **changes):
        """Change settings between frames (validated; textures follow on the next render)."""
        self.settings = self.settings.replace(**changes)  # checked (checked_settings)

    def resize(self, width: int, height: int):
        self.configure(width=width, height=height)

    def _check_limits(self, s: RenderSettings):
        # the GPU's texture limits, then the frame against the memory budget as the command
        # line checks it (Renderer(16384, 16384) on lavapipe ended in the OOM killer)
        check_render_memory(s.width, s.height, s.rsm_size, s.shadow_map_size,
                            "lower the width and height, rsm_size or shadow_map_size")
        cluster = s.vpl_size // s.far_size
        if s.gather.far_field and (s.vpl_size % s.far_size or cluster & (cluster - 1)):
            # after the texture limits: an RSM too large for the GPU is the first thing to fix
            raise SettingsError(f"far_vpls {s.far_vpls} must divide the VPL map's side "
                                f"{s.vpl_size} (rsm_size / 2^vpl_level) into power-of-two "
                                "clusters: choose a power-of-two rsm_size")

    # -- the passes ----------------------------------------------------------------------------

    def _instance(self, cls, settings: RenderSettings | None = None):
        kind = self._light_kind.key if getattr(cls, "light_dependent", False) else None
        s = self.frame_settings if settings is None else settings
        key = (cls, cls.key(s), kind)
        p = self._pass_cache.get(key)
        if p is None:
            p = self._pass_cache[key] = cls(self.gpu, s, self._light_kind)
        return p

    @property
    def frame_settings(self) -> RenderSettings:
        """`settings` with a `shadows` alias ("auto") resolved by the structure registry to
        what it picks for the last frame's blocker triangle count (0 before any)."""
        s = self.settings
        if not is_alias(s.shadows):
            return s
        mode, why = self._resolve(self._blocker_triangles)
        if self._resolved is None or self._resolved[0] is not s or self._resolved[1].shadows != mode:
            # the same object while the choice stands, so the pass cache and active list hold
            self._resolved = (s, dataclasses.replace(s, shadows=mode))
        self._shadow_choice_why = why
        return self._resolved[1]

    def _resolve(self, blocker_triangles: int) -> tuple[str, str | None]:
        return resolve(self.settings.shadows, blocker_triangles, self.gpu.info.get("adapter_type")
                       == "CPU", self.gpu.limit("max-storage-buffer-binding-size"))

    def scene_frame_settings(self, scene: Scene) -> RenderSettings:
        """frame_settings as a frame of `scene` would resolve a `shadows` alias: by its own
        blocker triangles, not the last frame's (buffer_names named the last scene's pick)."""
        s, current = self.settings, self.frame_settings
        if not (is_alias(s.shadows) and self.shadows_on()):
            return current
        mode, _ = self._resolve(sum(m.triangle_count for m in scene.meshes if s.shadow_blockers
                                    is None or m.name in s.shadow_blockers))
        return current if mode == current.shadows else dataclasses.replace(s, shadows=mode)

    def active_passes(self) -> list:
        """The passes the current settings run, in frame order (frame/pass_list.py)."""
        s, kind, version = self.frame_settings, self._light_kind, passes_version()
        if self._active[0] is not s or self._active[2] != version:  # register_pass
            if self._active[2] != version and drop_removed(self._pass_cache, self.textures):
                self._textures_key = None  # the dropped passes' ids may be new ones' now
            self._active = (s, {}, version)
        passes = self._active[1].get(id(kind))  # the kinds are lights/kinds.py's, never freed
        if passes is None:
            passes = self._active[1][id(kind)] = [self._instance(cls) for cls, on in frame_passes()
                                              if on(s)]
        return passes

    @property
    def passes(self) -> dict:
        """name → pass of the current settings (e.g. renderer.passes["blocked"])."""
        return {p.name: p for p in self.active_passes()}

    def shadows_on(self) -> bool:
        """Indirect shadows are traced (they need indirect light to subtract from)."""
        return shadows_on(self.settings)

    def temporal_on(self) -> bool:
        return temporal_on(self.settings)

    def shadow_map_size(self) -> int:
        """S: the `shadow_map_size` setting, or 1024 (passes/shadow_map.py)."""
        return shadow_map_side(self.settings, self.gpu.info.get("adapter_type") == "CPU")

    def vpl_source(self) -> tuple[str, int]:
        """Texture prefix and side of the VPLs the IL (and blocked-IL) kernels gather."""
        if not vpl_map_on(self.settings):
            return "rsm", self.settings.rsm_size
        return "vpl", self.settings.vpl_size

    # -- indirect shadows ----------------------------------------------------------------------

    def structure_for(self, mode: str):
        """The renderer's instance of shadow structure `mode` (made on first use)."""
        if mode not in self._structures:
            self._structures[mode] = structure_class(mode)(self.gpu)
        return self._structures[mode]

    @property
    def structure(self):
        """The structure this frame traces (passes/structures), None with shadows off."""
        return self.structure_for(self.frame_settings.shadows) if self.shadows_on() else None

    def trace_structure(self):
        """What the blocked-IL pass binds: the current structure (also for "brute")."""
        return self.structure_for(self.frame_settings.shadows)

    def shadow_structure(self):
        """The structure whose build this frame records; None for "brute" (nothing to build)."""
        if self.frame_settings.shadows not in STRUCTURES:  # "off"
            return None
        structure = self.structure_for(self.frame_settings.shadows)
        return structure if structure.name is not None else None

    @property
    def grid_pass(self):
        """The triangle-list grid (shadows="grid")."""
        return self.structure_for("grid")

    def grid_size(self, blocker_triangles: int | None = None) -> int:
        """N: the `grid` setting, else the current structure's automatic size (the occupancy
        grid: 64 on a GPU / 32 on a CPU adapter; the others `auto_grid_size` of the blocker
        triangle count given, or that of the last frame; before any frame, of 0)."""
        if blocker_triangles is None:
            blocker_triangles = self._blocker_triangles
        mode = self.frame_settings.shadows
        cls = structure_class(mode if mode != "off" else "grid")
        return cls.grid_size(self.settings, self.gpu.info.get("adapter_type") == "CPU",
                             blocker_triangles)

    def _finish_shadows(self, ctx) -> dict:
        """After the frame's submit: the structure's check (e.g. the grid's node counter) and
        the blocked pass's loop checks (tiny read-backs). On a pool overflow the structure
        grows, on loops cut short by the driver each invocation gets fewer VPLs; then the frame
        is re-recorded. Never a silently wrong image: what cannot be fixed raises
        (PoolOverflowError, DeviceLimitError)."""
        structures, traces = self.frame_structures(ctx), self.trace_passes(ctx)
        for _ in range(MAX_SHADOW_REBUILDS):
            if all([each.check() for each in structures]):  # every view's, each grows its pool
                st = traces[0].read_stats()
                if all([each.check(st) for each in traces]):  # each its own words and VPLs
                    break
            encoder = self.encode_frame(ctx, label="frame (rebuilt)")
            self.device.queue.submit([encoder.finish()])
        else:
            raise PoolOverflowError(f"indirect shadows still incomplete after "
                                    f"{MAX_SHADOW_REBUILDS} rebuilds of the frame")
        return self.shadow_stats(ctx, traces, st)

    def trace_passes(self, ctx) -> list:
        """Frame `ctx`'s blocked-IL passes: the lights', then the emissive view's if traced."""
        return [self._instance_of(BlockedLightPass, ctx.settings), *self._emissive.traced(ctx)]

    def shadow_stats(self, ctx, traces, st: dict) -> dict:
        """Frame.stats of the indirect shadows from the trace_passes' shared counters `st`."""
        return shadow_stats(ctx, traces, st, self.frame_structures(ctx))

    def frame_structures(self, ctx) -> list:
        """The structure instances frame `ctx` builds and traces, view 0's first (one per light
        view for a light-space structure: lights/view_structures.py); each is checked after it."""
        return frame_structures(ctx)

    # -- scene ---------------------------------------------------------------------------------

    def upload(self, scene: Scene) -> GpuScene:
        """The scene's GPU copy; only meshes moved since the last frame are re-uploaded (GpuScene.sync:
        `last_upload`, `version`); edited materials (gpu.scene.material_key): all afresh."""
        # what changed checked again before it is uploaded (the API may have edited it since
        # load_scene checked it): the whole scene for a full upload, a moved mesh's placement;
        # a still scene costs nothing
        if (self._scene_cache and self._scene_cache[0] is scene
                and self._scene_cache[1].material_key == material_key(scene.materials)):
            gpu_scene = self._scene_cache[1]
            try:
                gpu_scene.sync(scene, check_scene, check_placement)
            except SceneError:
                self._scene_cache = None  # its GPU copy holds what was refused
                raise
        else:
            check_scene(scene)
            gpu_scene = GpuScene(self.gpu, scene, self.material_bgl)
        self._scene_cache = (scene, gpu_scene, gpu_scene.version)
        return gpu_scene

    @property
    def gpu_scene(self) -> GpuScene | None:
        """The GPU copy of the last scene rendered."""
        return self._scene_cache[1] if self._scene_cache else None

    # -- the frame -----------------------------------------------------------------------------

    @serialized
    def render(self, scene: Scene, camera: Camera | None = None, light=None,
               buffers="all", read_image: bool = True, lights=None) -> Frame:
        """Render one frame. `camera`: a Camera, or one of `scene.cameras` by name (str) or index
        (int); None renders the scene's first camera (scene.camera), of several too, without a
        word (the command line says which in one line): Frame.stats["camera"] (its index in
        scene.cameras, None for a Camera of your own) and ["camera_name"] say which camera
        a frame is seen from. `light` (one) or `lights` (a list) replace the scene's lights;
        by default every light of `scene.lights` is rendered, each with its own shadow map, RSM,
        IL and blocked IL, summed (passes/light_sum.py). `buffers`: "all" reads every intermediate buffer back into
        Frame.buffers, a name or a list names the ones wanted, () none (fastest: benchmarks, viewer).
        `read_image=False` skips reading back the frame itself too (Frame.color and .image are
        None): benchmarks use it, since a 1280×1024 float read-back takes longer than the frame
        and a GPU left idle that long lowers its clocks, which skews the timings.

        render() waits for its frame (checks, read-backs); `frames()` keeps several in flight."""
        t0 = time.perf_counter()
        buffers, read_image = buffer_request(buffers), read_image_flag(read_image)
        self.check_buffers(buffers, read_image)
        ctx, passes = self.begin_frame(scene, camera, light, lights)
        structure = ctx.structure
        self.device.queue.submit([self.encode_frame(ctx).finish()])
        # CPU ms of the upload and recording, without the read-backs' waits that follow
        cpu_ms = (time.perf_counter() - t0) * 1e3
        for direct in dict.fromkeys(p for p in passes if isinstance(p, DirectTracedPass)):
            direct.check(ctx)  # one per light kind of the frame, each on its own counter
        shadow_stats = self._finish_shadows(ctx) if structure is not None else {}
        # the structure's debug view (its debug_buffer) is read from its buffers
        debug = structure.debug_buffer if structure is not None else None
        occupancy = debug is not None and (buffers == "all" or debug in buffers)
        if occupancy and buffers != "all":
            buffers = [b for b in buffers if b != debug]
        names = self.readback_names(self.readable_passes(ctx, passes), buffers, read_image)
        if not names and not self.timer.enabled and structure is None:
            # nothing read back would wait for the frame: wait here, so render() ends with the
            # frame done (benchmarks time it); not queue.on_submitted_work_done_sync(), whose
            # wgpu-py 0.32 version raises a cffi TypeError
            self._wait_for_gpu()
        data = g.read_textures(self.device, {n: self.textures.texture(n) for n in names})
        timings = self.timer.read()
        if occupancy:
            data[debug] = structure.debug_view()
        # the counters' Frame.stats after any re-recording (_finish_shadows); untimed passes
        counter_stats = read_counter_stats(self.device, frame_counters(passes, ctx)) | {
            "untimed_passes": self.timer.untimed}
        return self.make_frame(ctx, data, buffers, timings, shadow_stats, cpu_ms, counter_stats)

    def _wait_for_gpu(self):
        """Return once the work submitted so far is done (a 4-byte read-back after it)."""
        if self._fence is None:
            self._fence = self.device.create_buffer(label="fence", size=4,
                                                    usage=wgpu.BufferUsage.COPY_SRC)
        self.device.queue.read_buffer(self._fence)

    @serialized  # a closed renderer refused at the call, not at the first frame
    def frames(self, scene: Scene, requests, depth: int = 3, buffers=(), read_image: bool = True,
               recover: str = "rerender"):
        """Render a sequence of `scene` with `depth` frames in flight (frame.loop.FrameLoop):
        yields one Frame per request, in order, each bit for bit what render() gives.
        `requests`: an iterable of frame.loop.FrameRequest, (camera, light) pairs or None (the
        scene's own camera and lights), each taken just before its frame is recorded. `recover`:
        "rerender" re-renders an overflowed frame with render() before yielding it (offscreen
        sequences); "flag" yields it with stats["overflowed"] set (live loops). `buffers` as
        render()'s, but "all" leaves out the structure's debug view (grid.occupancy: read
        after the frame, render() only; asked by name, it is an error). A request refused (the
        project's errors) is raised after the frames before it are yielded."""
        from .frame.loop import FrameLoop

        check_scene_argument(scene, "frames()")  # here, not at the first frame the caller pulls
        loop = FrameLoop(self, depth=frames_in_flight(depth), buffers=buffer_request(buffers),
                         read_image=read_image_flag(read_image), recover=recover)
        return loop.run(scene, request_iterator(requests))

    def begin_frame(self, scene: Scene, camera: Camera | None = None, light=None, lights=None):
        """Upload the scene, allocate textures, write the uniforms and prepare the structure and
        the temporal history: (FrameContext, the active passes of each light kind it has).
        `light` may be one light or a list of them (as `lights`); None: the scene's lights.
        The frame's per-view contexts travel on ctx.light_views (encode_frame records them)."""
        check_scene_argument(scene)
        camera = frame_camera(scene, camera)
        lights = requested_lights(scene, self.settings, light, lights)
        if camera is None:
            raise SceneError(f"scene {scene.name!r} has no camera: pass camera=Camera.look_at(...) "
                             "(CLI: --camera EX,EY,EZ:TX,TY,TZ[:YFOV_DEG])")
        # which lights, their kinds and the light budget (frame/plan.py)
        plan = self._plans(self.settings, scene, lights, self._emissive.has_area)
        lights, light, budget, emissive = plan.lights, plan.lights[0], plan.budget, plan.emissive
        self._light_kind = kind = plan.kinds[0]
        s = self.settings
        gpu_scene = self.upload(scene)
        if is_alias(s.shadows) and self.shadows_on():  # "auto" picks by this frame's blockers
            self._blocker_triangles = blocker_triangle_count(scene, gpu_scene, s.shadow_blockers)
        s = self.frame_settings
        structure = self.structure
        # every light's views: one for a spot or directional light, six for a point light
        views = self._views.light_views(lights, plan.kinds, gpu_scene.bounds, s.rsm_size,
                                        self.shadow_map_size(), gpu_scene.near_geometry,
                                        (id(gpu_scene), gpu_scene.version))
        self._warn_budget(budget, self.settings)
        passes = self.active_passes()
        for other in plan.other_kinds:
            self._light_kind = other
            passes = passes + self.active_passes()
        self._light_kind = kind
        sizes = self._sizes()
        # the same passes, views and sizes as the last frame: every texture is there already
        textures_key = (tuple(map(id, passes)), len(views) + emissive > 1, emissive, sizes,
                        self.textures.generation())
        if textures_key != self._textures_key:
            sum_outputs = list(LightSumPass.outputs) if len(views) + emissive > 1 else []
            self.textures.ensure([o for p in passes for o in p.outputs]
                                 + list(CompositePass.placeholders) + sum_outputs
                                 + (self._emissive.outputs(s) if emissive else []), sizes)
            self._textures_key = (*textures_key[:4], self.textures.generation())
        # the frame's uniforms: the camera first, then each light view (offsets that stay the
        # same from frame to frame: render bundles bake them), then the passes' params as they
        # are recorded (encode_frame, from `uniform_mark` on)
        uniforms = self.uniforms
        uniforms.begin()
        camera_offset = uniforms.add(self._views.camera(camera, s.width, s.height))
        view_offsets = uniforms.add_all(self._views.light_slots(views))
        camera_view, light_view = self._view_groups()
        ctx = FrameContext(
            gpu=self.gpu, settings=s, textures=self.textures, timer=self.timer, sizes=sizes,
            uniforms=uniforms, camera_offset=camera_offset, light_offset=view_offsets[0],
            camera_view=camera_view, light_view=light_view,
            frame_group=self._frame_bind_group(), scene=scene, gpu_scene=gpu_scene, light=light,
            light_kind=kind, projection=views[0][2], structure=structure,
            vpls=self.vpl_source(), light_count=len(views), uniform_mark=uniforms.mark(),
            shadow_structure_why=self._shadow_choice_why if is_alias(self.settings.shadows) else None,
            camera_stats=self._views.camera_stats(scene, camera))
        if direct_traced_on(s):
            # one BVH instance: the indirect shadows' own when shadows="bvh" (one build a frame)
            ctx.direct_bvh = self.structure_for("bvh")
            if ctx.direct_bvh is not structure:
                ctx.direct_bvh.prepare_frame(ctx)
        self._frame_lights = plan.view_contexts(ctx, views, view_offsets)
        # before the emissive view: it traces view 0's structure (a complete map answers any
        # segment exactly), never a light-space map of its own
        self.view_structures.prepare(self._frame_lights)
        emissive_view = (self._emissive.view(ctx, len(views), plan.emissive_shadowed)
                         if emissive else None)
        if emissive_view is not None:
            self._frame_lights.append(emissive_view)
        ctx.light_views = tuple(self._frame_lights)
        ctx.light_stats = plan.light_stats(views, shadows_on(ctx.settings))
        if structure is not None:
            structure.prepare_frame(ctx)
            setup = getattr(structure, "setup", None)
            self._blocker_triangles = int(getattr(setup, "triangles", self._blocker_triangles))
        ctx.temporal = self._prepare_history(scene, camera)
        self.frame_context = ctx
        if s.poison:
            # not the temporal history, which carries last frame's light over
            self.textures.poison(o.name for p in passes for o in p.outputs
                                 if not o.name.startswith("temporal."))
        return ctx, passes

    def _sizes(self) -> dict:
        """The frame's resolutions by name (frame/sizes.py), made once per (frame) settings."""
        s = self.frame_settings
        if self._sizes_cache is None or self._sizes_cache[0] is not s:
            self._sizes_cache = (s, frame_sizes(s, self.shadow_map_size()))
        return self._sizes_cache[1]

    def encode_frame(self, ctx, label: str = "frame"):
        """A command encoder with the frame recorded (not finished): its consecutive compute
        passes share one where the per-pass timestamps allow (frame/encoder.py), every pass
        timed (a frame of more passes than the query set held is recorded again)."""
        return encode(self.device, self.shared_compute_passes, self.timer,
                      lambda encoder: self._record_frame(encoder, ctx), label)

    def make_frame(self, ctx, data: dict, buffers, timings: dict, shadow_stats: dict,
                   cpu_ms: float, counter_stats: dict) -> Frame:
        """The Frame of `ctx` from its read-back textures (`data`: name → array, "hdr" and
        "display" the image), GPU timings, shadow statistics and the statistics of the counters
        its passes declare (frame/counters.py: the second bounce's VPL count), each read from
        this frame's own values."""
        hdr, display = split_image(data, buffers)
        s = ctx.settings
        per_pixel = s.gather.vpl_evaluations_per_pixel(s.kernel, ctx.vpls[1]) if s.gather.gathers else 0
        stats = frame_stats(ctx, per_pixel, self._emissive.count(ctx))
        stats.update(counter_stats)
        stats.update(shadow_stats)
        return Frame(color=None if hdr is None else hdr[..., :3].copy(),
                     image=None if display is None else display[..., :3].copy(), buffers=data,
                     timings=timings, stats=stats, cpu_ms=cpu_ms)

    def _instance_of(self, cls, settings):
        """The pass instance of `cls` for `settings` (the settings a frame in flight was
        recorded with, which may differ from the current ones)."""
        kind = self._light_kind.key if getattr(cls, "light_dependent", False) else None
        return self._pass_cache[(cls, cls.key(settings), kind)]

    def _frame_bind_group(self):
        """The shared FRAME group (camera, light view, G-buffer) of every light view (their
        slots are its dynamic offsets), rebuilt only when textures or the uniform buffer are."""
        generation = (self.textures.generation(), self.uniforms.generation)
        if self._frame_group is None or self._frame_group[0] != generation:
            self._frame_group = (generation, FRAME.bind_group(self.device, frame_resources(
                self.textures, self.uniforms)))
        return self._frame_group[1]

    def _view_groups(self):
        """Group 0 of the scene rasterisation: (camera view, light view), on the uniform buffer."""
        cached = self._view_groups_cache
        if cached is None or cached[0] != self.uniforms.generation:
            d = self.device
            cached = self._view_groups_cache = (
                self.uniforms.generation, CAMERA_VIEW.bind_group(d, {"camera": self.uniforms}),
                LIGHT_VIEW.bind_group(d, {"light": self.uniforms}))
        return cached[1], cached[2]

    def reset_history(self):
        """Forget the temporal filter's history (the next frame starts from its own IL)."""
        self._history = None

    def _prepare_history(self, scene, camera):
        """Is last frame's history usable? Not after a change of scene, size or settings
        (the textures may be new, or the light they hold came from other settings).
        Returns (valid, previous clip_from_world, eye) for the temporal pass."""
        clip = self._views.clip_from_world  # packed by begin_frame for this camera
        key = (id(scene), self.textures.generation(), self.settings)
        valid = self._history is not None and self._history[0] == key
        previous = self._history[1] if valid else clip
        on = self.temporal_on()  # the eye only for the temporal pass (2 µs a frame otherwise)
        self._temporal_state = (valid, previous, camera.position if on else None)
        self._history = (key, clip) if on else None
        return self._temporal_state

    def _record_frame(self, encoder, ctx):
        """The frame: the passes that are on (frame/pass_list.py), in order; with several lights, the per-light
        ones once per light (lights.loop.record_light_views)."""
        # the passes' params are added again from the frame's light views on (a frame recorded
        # once more after an overflow gets the same slots), then written with one write_buffer
        self.uniforms.rewind(ctx.uniform_mark)
        self.timer.begin_frame()
        # the frame's own views (ctx.light_views, made by begin_frame): a frame in flight keeps
        # them even once the next frame has begun
        contexts = ctx.light_views or (ctx,)
        if len(contexts) > 1:  # recorded, or replayed (frame/replay.py)
            views = list(contexts)
            self.replay.record_views(encoder, ctx, views, light_view_passes(self, views),
                                     lambda: record_light_views(self, encoder, views),
                                     self.light_view_hooks)
        else:  # recorded, or the last frame's recording replayed (frame/replay.py)
            # each hook run as the lock's (core/threads.py: a use of the renderer from it, or
            # a thread it waits for, is an error, not a deadlock)
            hooks = [functools.partial(self.lock.run_hook, h) for h in self.light_view_hooks]
            self.replay.record(encoder, ctx, self.active_passes(), hooks)
        self.timer.resolve(encoder)
        self.uniforms.flush(self.device.queue)

    @serialized
    def buffer_names(self, scene: Scene | None = None, light=None, lights=None) -> list[str]:
        """Every name `render(scene, light=light, lights=lights, buffers=[...])` accepts with
        the current settings (frames() the same but the structure's debug buffer): the textures
        of the passes readable_passes gives, with the emissive view's when the light plan the
        frame would make has it (frame/plan.py), and the structure's debug view. Without a
        scene: those of a scene that does not emit."""
        passes, s = self.active_passes(), self.frame_settings
        if scene is not None:
            check_scene_argument(scene, "buffer_names()")
            if (s := self.scene_frame_settings(scene)) is not self.frame_settings:  # auto's pick
                passes = [self._instance(cls, s) for cls, on in frame_passes() if on(s)]
            with warnings.catch_warnings():  # the frame warns of its lights, not its listing
                warnings.simplefilter("ignore")
                plan = LightPlan.of(self.settings, scene,
                                    requested_lights(scene, self.settings, light, lights),
                                    self._emissive.has_area)
            if plan.emissive:  # planned: wanted, with emitting area, within max_il_lights
                passes = self._with_emissive(passes, s, plan.emissive_shadowed)
        debug = structure_class(s.shadows).debug_buffer if shadows_on(s) else None
        return texture_names(passes) + ([debug] if debug else [])

    def readable_passes(self, ctx, passes) -> list:
        """The passes whose textures the frame of `ctx` can read back: `passes` and, when the
        frame has the emissive view, that view's (emissive.blocked_lowres)."""
        view = ctx.emissive_context
        return passes if view is None else self._with_emissive(passes, ctx.settings,
                                                               view.light_shadowed)

    def _with_emissive(self, passes, settings, shadowed: bool) -> list:
        """`passes` and the emissive view's, for the frame's `settings`: the one place both the
        listing (buffer_names) and the read-back (readable_passes) take them from."""
        return list(passes) + self._emissive.passes(settings, shadowed)

    def check_buffers(self, buffers, read_image: bool = True, pipelined: bool = False):
        """`buffers` against the names any frame of these settings may read back, at the call
        (before any work: frame.readback.check_request); `pipelined`: frames()' (no debug view)."""
        if buffers != "all" and buffers:  # render(buffers=()) every frame: nothing to look up
            if self._possible[0] is not self.settings or self._possible[2] != passes_version():
                self._possible = (self.settings, possible_names(frame_passes(), self.settings),
                                  passes_version())
            check_request(buffers, read_image, self._possible[1], pipelined)

    def readback_names(self, passes, buffers, read_image=True) -> list[str]:
        """The textures a frame of `passes` reads back for `buffers` (and the image)."""
        fresh = self._possible[0] is self.settings and self._possible[2] == passes_version()
        possible = self._possible[1] if fresh else None
        return readback_names(passes, buffers, read_image, possible)
