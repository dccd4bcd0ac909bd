"""What every pass shares: the one pass shape (`record(encoder, ctx)`, `key(settings)`), the
FrameContext it records from, declared outputs, the texture table they live in, and the
pipeline helpers built on `bindings` (docs/ARCHITECTURE.md "How to add a pass")."""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np
import wgpu

from ..gpu import resources as g
from ..gpu import shaders
from ..gpu.bindings import FRAME, FRAME_GROUP, Group, compute_pipelines, wgsl_for
from ..gpu.scene import VERTEX_BUFFERS
from ..gpu.uniforms import Packed


@dataclass(frozen=True)
class Output:
    name: str     # the Frame.buffers key, e.g. "gbuffer.position"
    format: str
    size: str     # which resolution: "full", "il" (indirect light), "rsm", "shadow" (blocked IL)
    render_target: bool = False  # written by rasterisation rather than by a compute shader
    #: internal state, not a buffer of the frame: never read back into Frame.buffers (the
    #: temporal history carries over frames, the packed G-buffer is stale where nothing is drawn)
    scratch: bool = False
    #: a render target its pass loads and draws over rather than clears: poison mode fills it
    #: too (cleared targets need no poison), so that stale texels are seen to be ignored
    loaded: bool = False


#: bind groups one pass keeps per texture generation (ComputePass.bind): a frame uses a few,
#: one per set of resources it binds (the light sum's ping-pong pairs: ~20 with many lights);
#: the cap bounds what a sequence of scenes leaves behind (each scene's emission buffer binds
#: anew: 30 scenes kept 30 bind groups, and the GPU buffers they bind)
BIND_GROUPS_KEPT = 64


class Textures:
    """Named textures of the frame, (re)allocated when a resolution changes, and named storage
    buffers that a pass writes and later passes of the frame bind (`buffer`)."""

    def __init__(self, device):
        self.device = device
        self.textures: dict[str, wgpu.GPUTexture] = {}
        self.buffers: dict[str, wgpu.GPUBuffer] = {}
        self.specs: dict[str, Output] = {}
        self.views: dict[str, object] = {}
        self._generation = 0

    def ensure(self, outputs, sizes: dict[str, tuple[int, int]]):
        for out in outputs:
            size = sizes[out.size]
            tex = self.textures.get(out.name)
            if tex is not None and tuple(tex.size[:2]) == tuple(size):
                continue
            if tex is not None:
                tex.destroy()
            usage = g.TARGET_RW if out.render_target else g.TEXTURE_RW
            if out.format.startswith("depth"):
                usage = (wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.RENDER_ATTACHMENT
                         | wgpu.TextureUsage.COPY_SRC)
            self.textures[out.name] = g.texture(self.device, out.name, size, out.format, usage)
            self.specs[out.name] = out
            self.views[out.name] = self.textures[out.name].create_view()
            self._generation += 1

    def __getitem__(self, name):
        return self.views[name]

    def buffer(self, name: str, size: int) -> wgpu.GPUBuffer:
        """Storage buffer `name` of at least `size` bytes, the same one for every pass that asks
        (the far field's coarse VPL records: passes/far_field.py). Made on first use, replaced
        by a larger one when a pass needs more; never shrunk or destroyed here, so that a frame
        recorded already keeps the one it bound (its bind groups key on the buffer's id, not on
        the texture generation, which would restart the temporal history)."""
        buffer = self.buffers.get(name)
        if buffer is None or buffer.size < size:
            # written as storage or by the queue (COPY_DST: the direct-only lights' records,
            # passes/direct_batch.py), read as storage or as a uniform array (the coarse VPLs)
            buffer = self.buffers[name] = self.device.create_buffer(
                label=name, size=size, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.UNIFORM
                | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST)
        return buffer

    def texture(self, name):
        return self.textures[name]

    def generation(self):
        """Changes whenever any texture was reallocated: bind groups must then be rebuilt."""
        return (id(self), self._generation)

    def poison(self, names):
        """Fill textures `names` with garbage (NaN, 0xABABABAB) before a frame (the `poison`
        setting): a pass that reads a texel nobody wrote this frame then shows it."""
        for name in names:
            tex, spec = self.textures[name], self.specs[name]
            if spec.render_target and not spec.loaded:
                continue  # cleared by their render pass anyway
            texel, dtype, channels = g.FORMATS[tex.format]
            w, h = tex.size[0], tex.size[1]
            garbage = {np.float32: np.nan, np.uint32: 0xABABABAB}.get(dtype, 0xAB)
            fill = np.full((h, w, channels), garbage, dtype)
            self.device.queue.write_texture({"texture": tex}, fill,
                                            {"bytes_per_row": w * texel, "rows_per_image": h}, (w, h, 1))


@dataclass
class FrameContext:
    """Everything a pass records from: made by the renderer once per frame (Renderer.render)."""

    gpu: object
    settings: object
    textures: Textures
    timer: object
    sizes: dict                 # "full", "il", "rsm", "vpl", "shadow" → (width, height)
    #: the frame's uniform slots (gpu.uniforms.FrameUniforms): camera, light views, pass params
    uniforms: object
    camera_offset: int          # CameraUniforms' slot in `uniforms`
    light_offset: int           # this light view's uniforms' slot (its kind's struct, lights/kinds.py)
    camera_view: object         # raster group 0 of the G-buffer: the camera uniform (dynamic)
    light_view: object          # raster group 0 of the RSM: the light uniform (dynamic)
    frame_group: object         # gpu.bindings.FRAME: camera, light, G-buffer (group 1 of screen passes)
    scene: object = None
    gpu_scene: object = None
    light: object = None        # the scene light
    light_kind: object = None   # lights.kinds.LightKind
    projection: object = None   # its RSM projection (core.projection.LightProjection)
    structure: object = None    # the ShadowStructure traced this frame (None: shadows off)
    #: shadows="auto": why it picked `structure` for this frame (frames in flight report it);
    #: None when the frame's shadows setting names a structure
    shadow_structure_why: str | None = None
    vpls: tuple = ("rsm", 0)    # texture prefix and side of the VPLs gathered
    #: direct_shadows="traced": the BVH its segments are traced through (else None)
    direct_bvh: object = None
    #: temporal filter: (history valid, previous clip_from_world, eye position)
    temporal: tuple = (False, None, None)
    #: which of the frame's lights the per-light passes record for (0: the first), of how many
    light_index: int = 0
    light_count: int = 1
    #: this light view casts indirect light (false beyond the `max_il_lights` budget)
    light_il: bool = True
    #: this light view has its shadow map (or traced direct shadows) and its blocked IL (false
    #: beyond the `max_shadowed_lights` budget: lit with visibility 1, renderer.SHADOW_PASSES)
    light_shadowed: bool = True
    #: this light view's share of the frame's trace budget (lights/trace_budget.py): its blocked IL
    #: thins its units this many times more than a light alone would (1: as alone)
    trace_thinning: int = 1
    #: the emissive meshes' view (lights/emissive.py): its own VPLs and passes, no direct light
    emissive_view: bool = False
    #: the frame's light views after this context (set through `light_views`); None: not a
    #: frame's context
    other_views: tuple | None = dataclasses.field(default=None, repr=False, compare=False)
    #: (lights, light views, lights casting IL, views casting IL, shadowed lights) for the
    #: frame's stats
    light_stats: tuple = (1, 1, 1, 1, 1)
    #: `uniforms` slots the frame's camera and light views fill (begin_frame); the passes' params
    #: follow them (recording the frame again starts over from here)
    uniform_mark: int = 0
    #: the camera the frame is seen from, as Frame.stats names it (frame.result.camera_stats)
    camera_stats: dict = dataclasses.field(default_factory=dict)

    @property
    def light_views(self) -> tuple:
        """The frame's light views, this context first (Renderer.begin_frame; () outside a
        frame). Not a stored tuple holding this context: that was a cycle (ctx → tuple → ctx)
        that kept each frame's context, and with it the scene's GPU copy and the textures,
        alive until Python's cyclic collector ran (up to 14 old scenes' GPU copies in a
        sequence of scenes; all of a deleted renderer's textures)."""
        return () if self.other_views is None else (self, *self.other_views)

    @light_views.setter
    def light_views(self, views):
        views = tuple(views)
        if views and views[0] is not self:
            raise ValueError("a frame's light views begin with its own context")
        self.other_views = views[1:] if views else None

    @property
    def emissive_context(self) -> FrameContext | None:
        """The frame's emissive view (lights/emissive.py), None without one: always the last
        of its light views (Renderer.begin_frame appends it after the punctual ones), so not a
        search of every view (a frame of 1,000 lights searched its views four times).
        """
        other = self.other_views
        return other[-1] if other and other[-1].emissive_view else None

    @property
    def full(self):
        return self.sizes["full"]

    @property
    def low(self):
        return self.sizes["il"]

    @property
    def cpu(self) -> bool:
        """A CPU adapter (lavapipe): structures pick smaller automatic sizes there."""
        return self.gpu.info.get("adapter_type") == "CPU"

    @property
    def generation(self):
        """Bind groups made from this key stay valid: the textures and the uniform buffer."""
        return (self.textures.generation(), self.uniforms.generation)

    @property
    def frame_offsets(self) -> tuple[int, int]:
        """The FRAME group's dynamic offsets: camera, light view."""
        return (self.camera_offset, self.light_offset)

    def replace(self, **changes) -> FrameContext:
        """A copy with some fields changed (e.g. timer=... to record a pass untimed): a shallow
        copy, as dataclasses.replace makes, without its __init__ over every field (23 µs a
        copy against ~3; a frame of nine light views makes eight)."""
        unknown = changes.keys() - self.__dataclass_fields__.keys()
        if unknown:
            raise TypeError(f"FrameContext has no field {', '.join(sorted(unknown))}")
        new = copy.copy(self)
        new.__dict__.update(changes)
        return new

    def copies(self, changes) -> list[FrameContext]:
        """One shallow copy per dict of `changes` (replace's, without its field check per copy:
        they are the light views' own fields, LightPlan.view_contexts). Why: copy.copy's
        __reduce_ex__ cost ~8 µs a view on lavapipe, 12 ms of every frame of 1,500 light views
        (benchmarks/many_lights.py)."""
        if changes:
            unknown = changes[0].keys() - self.__dataclass_fields__.keys()
            if unknown:
                raise TypeError(f"FrameContext has no field {', '.join(sorted(unknown))}")
        cls, base, out = type(self), self.__dict__, []
        for each in changes:
            new = object.__new__(cls)
            new.__dict__ = {**base, **each}
            out.append(new)
        return out


def shadows_on(settings) -> bool:
    """Indirect shadows are traced (they need indirect light to subtract from)."""
    return settings.shadows != "off" and settings.gather.gathers


def temporal_on(settings) -> bool:
    return settings.temporal > 0 and settings.gather.gathers


class Pass:
    """The pass shape. `name` (timed pass, and the key of Renderer.passes), `outputs`
    (textures it writes), `key(settings)` (what its pipelines depend on: a new key, a new
    instance; the renderer keeps one per key), `light_dependent` (its pipelines depend on the
    light kind: its shaders include the kind's `<light>`, or its far field has the kind's C,
    far_field.py: instances are kept per light kind too) and `record(encoder, ctx)`."""

    name = ""
    outputs: tuple[Output, ...] = ()
    light_dependent = False
    #: a pass added by frame.pass_list.register_pass says True when its record() reads nothing
    #: but what a frame replay's key holds (frame/replay.py: the settings, textures and their
    #: generation, sizes, timer, the frame's uniforms and bind groups) and what its
    #: replay_key(ctx) returns: its frames are then replayed (docs/ARCHITECTURE.md "How to add
    #: a pass"). The word is checked: a recording is compared with the next frame's, recorded
    #: once more, before its first replay and again every frame.replay.REVERIFY_EVERY (64)
    #: frames; where they differ the pass is recorded every frame from then on, with one
    #: warning. So an input the key misses shows stale frames at most 63 in a row, from its
    #: change to the next comparison (one that changes back before it: not found; check mode,
    #: WGPU_IL_CHECK_REPLAY=1, compares every frame). The built-in passes are listed in
    #: frame.replay.REPLAYABLE instead, and never compared again.
    replayable = False

    @staticmethod
    def key(settings):
        return ()

    def record(self, encoder, ctx: FrameContext):
        raise NotImplementedError

    def replay_key(self, ctx: FrameContext):
        """What else a `replayable` added pass's record() reads (an attribute it picks a
        texture or packs a value by), hashable: a recording is replayed only while this equals
        what it was when the frame was recorded. Objects, not their ids (the key keeps them).
        An input left out is caught by the comparisons (`replayable`), but only after up to 63
        stale frames: return every one."""
        return ()

    def frame_counters(self, ctx: FrameContext) -> tuple:
        """The counters (frame.counters.Counter) the frame of `ctx` reads back from this pass:
        none unless the pass keeps some."""
        return ()


class ComputePass(Pass):
    """A full-screen compute pass: one pipeline on its `bindings` (group 0) and, when
    `uses_frame`, the shared FRAME group (group 1); 2D dispatch over an output."""

    shader = ""
    workgroup = 8
    bindings: tuple = ()
    uses_frame = True

    def extra_groups(self, settings) -> dict:
        """Bind groups the pipeline has after group 0 and FRAME: index → gpu.bindings.Group (the far
        field's coarse VPL records); `dispatch(..., extra=...)` binds them."""
        return {}

    def extra_includes(self, settings) -> dict:
        """Generated includes of the shader besides <bindings> (and the light kind's <light>):
        name → WGSL file (the far field's <coarse_vpls>)."""
        return {}

    def __init__(self, gpu, settings=None, light_kind=None):
        self.gpu = gpu
        self.device = gpu.device
        cls = type(self)
        if cls.__dict__.get("_group") is None:
            cls._group = Group(cls.bindings, cls.name)
        self.group = cls._group
        groups = {0: self.group}
        if self.uses_frame:
            groups[FRAME_GROUP] = FRAME
        groups.update(self.extra_groups(settings))
        includes = {"light": light_kind.shader} if self.light_dependent else {}
        includes.update(self.extra_includes(settings))
        self.pipeline = compute_pipelines(self.device, self.shader, groups, includes=includes,
                                          WORKGROUP=self.workgroup,
                                          **self.constants(settings))["main"]
        self._bind_groups: dict = {}
        self._bind_key = None
        self._packed: dict[str, Packed] = {}
        self._workgroups = (None, None)  # ((width, height), workgroup counts) of the last dispatch

    def param_slot(self, ctx, key, make, name: str = "params") -> int:
        """The offset of a slot of the frame's uniforms holding make() (one struct's numpy
        record), packed again only when `key` (every input of make) changes."""
        packed = self._packed.get(name)
        if packed is None:
            packed = self._packed[name] = Packed()
        return ctx.uniforms.add(packed(key, make))

    def constants(self, settings) -> dict:
        """WGSL override constants of the pipeline (from the settings `key` names)."""
        return {}

    def bind(self, key, resources: dict):
        """Group 0 from named `resources`, rebuilt only when `key` (texture generation) or the
        resources bound change. Several lights per frame bind their own uniform buffers to the
        same pass: one bind group is kept per (key, resources), all dropped when `key` changes,
        the oldest when more than BIND_GROUPS_KEPT are."""
        values = tuple(resources.values())
        full_key = (key, tuple(map(id, values)))
        if key != self._bind_key:
            self._bind_groups = {}
            self._bind_key = key
        cached = self._bind_groups.get(full_key)
        if cached is None:
            if len(self._bind_groups) >= BIND_GROUPS_KEPT:
                del self._bind_groups[next(iter(self._bind_groups))]
            # the entry keeps the resources it binds, so that none of their ids can be reused
            # while it exists: the composite binds each scene's emission buffer, and a new
            # scene's buffer at a freed one's address found that scene's bind group (a fresh
            # red emitter drew the green of a scene rendered before it)
            cached = self._bind_groups[full_key] = (
                self.group.bind_group(self.device, resources), values)
        return cached[0]

    def dispatch(self, encoder, ctx, bind_group, width: int, height: int, offsets=(), extra=None,
                 pipeline=None):
        """One compute pass: group 0 (`offsets`: its dynamic uniforms' slots), the FRAME group,
        `extra`: index → bind group of the extra_groups; `pipeline`: another entry point of the
        pass's shader than main's."""
        cp = encoder.begin_compute_pass(label=g.pass_label(self.name),
                                        timestamp_writes=ctx.timer.writes(self.name))
        cp.set_pipeline(pipeline or self.pipeline)
        cp.set_bind_group(0, bind_group, offsets)
        if self.uses_frame:
            cp.set_bind_group(FRAME_GROUP, ctx.frame_group, ctx.frame_offsets)
        for index, group in (extra or {}).items():
            cp.set_bind_group(index, group)
        size, counts = self._workgroups
        if size != (width, height):
            counts = (g.workgroups(self.gpu, width, self.workgroup),
                      g.workgroups(self.gpu, height, self.workgroup))
            self._workgroups = ((width, height), counts)
        cp.dispatch_workgroups(counts[0], counts[1], 1)
        cp.end()


def scene_pipelines(device, shader: str, targets: list[str], groups: dict, label: str,
                    depth_bias_slope_scale: float = 0.0, constants: dict | None = None,
                    includes: dict | None = None, fragment_entry: str = "fs_main",
                    cull_single_sided: bool = True, sided_constant: str | None = None):
    """Rasterisation pipelines for the scene: {double_sided: pipeline}, on the layouts of
    `groups` (index → gpu.bindings.Group, declared to the shader by `#include <bindings>`).
    Single-sided glTF surfaces are culled from behind; double-sided ones are drawn from both
    sides. `constants`: WGSL override constants of the fragment stage. No `targets`: a depth-only
    pipeline without a fragment stage (the direct light's shadow map). `fragment_entry`: the
    fragment entry point writing those targets. `cull_single_sided=False`: single-sided
    surfaces are drawn from behind too (the light's views: a surface blocks light from either
    side, docs/FIDELITY.md "single-sided"). `sided_constant`: a WGSL override constant of the
    fragment stage set to whether the pipeline is the double-sided one."""
    module = device.create_shader_module(label=shader, code=shaders.load(
        shader, bindings=wgsl_for(groups), **(includes or {})))
    layout = device.create_pipeline_layout(
        bind_group_layouts=[groups[i].layout(device) for i in sorted(groups)])
    pipelines = {}
    for double_sided in (False, True):
        pipelines[double_sided] = device.create_render_pipeline(
            label=f"{label} ({'double' if double_sided else 'single'}-sided)",
            layout=layout,
            vertex={"module": module, "entry_point": "vs_main", "buffers": VERTEX_BUFFERS},
            primitive={"topology": "triangle-list", "front_face": "ccw",
                       "cull_mode": "back" if cull_single_sided and not double_sided
                       else "none"},
            depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                           "depth_compare": "less",
                           "depth_bias_slope_scale": depth_bias_slope_scale},
            fragment=None if not targets else {
                "module": module, "entry_point": fragment_entry,
                "targets": [{"format": f} for f in targets],
                "constants": {k: float(v) for k, v in {
                    **(constants or {}),
                    **({sided_constant: double_sided} if sided_constant else {})}.items()}},
        )
    return pipelines
